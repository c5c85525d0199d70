"""The README's Architecture section describes the house as it is.

Every ``robosand.xxx`` it names imports (a module, or an attribute of one); every package and
top-level module of src/robosand is named in it; its layer paragraphs come in the order of the
layers; and the import rules it states are the ones tests/test_layers.py enforces.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

import robosand

import test_layers

ROOT = Path(__file__).resolve().parent.parent
SRC = Path(robosand.__file__).parent
LAYERS = ("Base", "Physics", "Knowledge", "Laws", "World", "Loop", "Drivers", "Application", "Faces")


def _section() -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index("\n## Architecture\n")
    end = text.index("\n## ", start + 1)
    return text[start:end]


SECTION = _section()
NAMES = sorted(set(re.findall(r"\brobosand(?:\.[A-Za-z_][A-Za-z0-9_]*)+", SECTION)))


def _resolve(dotted: str):
    """The object ``dotted`` names: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError as exc:
            if exc.name is None or not ".".join(parts[:k]).startswith(exc.name):
                raise  # the module exists but one of its own imports is missing
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_the_section_names_modules():
    assert len(NAMES) >= 25  # the layer paragraphs alone name 25 units


@pytest.mark.parametrize("name", NAMES)
def test_every_name_in_the_section_imports(name):
    _resolve(name)


def test_every_package_and_top_level_module_is_named():
    units = test_layers._all_units()
    assert len(units) >= 25 and {"app", "lti", "ports", "depthmap", "twin", "runtime"} <= units
    named = {n.split(".")[1] for n in NAMES}
    assert units <= named, f"not named in the README's Architecture section: {sorted(units - named)}"


def test_one_paragraph_per_layer_in_order():
    overview = SECTION[:SECTION.index("The modules in detail")]  # the layer paragraphs, then the rules
    heads = re.findall(r"^\*\*([A-Za-z]+)\*\* \(`robosand\.", overview, re.M)
    assert heads == list(LAYERS)
    # every unit sits in exactly one layer paragraph
    paras = dict(re.findall(r"^\*\*([A-Za-z]+)\*\* (\(.*?\))\.", overview, re.M | re.S))
    members = {h: re.findall(r"`robosand\.([a-z_]+)`", p) for h, p in paras.items()}
    flat = [u for h in LAYERS for u in members[h]]
    assert sorted(flat) == sorted(test_layers._all_units())
    assert members["Base"] == list(test_layers.BASE)


def _rules() -> list[tuple[list[str], list[str]]]:
    """(units, forbidden) of each rule bullet: 'X, Y ... never import(s) A, B ...'."""
    out = []
    for line in re.findall(r"^\* (.*never imports? .*)$", SECTION, re.M):
        who, _, what = re.split(r"(never imports?)", line)
        out.append((re.findall(r"`([a-z_]+)`", who), re.findall(r"`([a-z_]+)`", what)))
    return out


def test_the_stated_rules_are_the_enforced_ones():
    rules = _rules()
    assert len(rules) == 5
    knowledge, faces = list(test_layers.KNOWLEDGE), list(test_layers.FACES_ABOVE_KNOWLEDGE)
    assert (knowledge, faces) in rules
    assert (["twin"], ["runtime", "devices", "app", "report", "cli"]) in rules
    assert (["devices"], ["runtime", "twin", "app", "report", "cli"]) in rules
    assert (["depthmap"], ["twin", "runtime", "devices", "app", "report", "cli"]) in rules
    assert (["runtime"], ["twin", "devices", "app", "report", "cli"]) in rules
    base = re.search(r"^\* (.*) import nothing above themselves;$", SECTION, re.M)
    assert base is not None and re.findall(r"`([a-z_]+)`", base.group(1)) == list(test_layers.BASE)
    # and the layer test enforces exactly these: each rule's forbidden units are not imported
    for units, forbidden in rules:
        assert not test_layers._violations(tuple(units), tuple(forbidden))
