"""The layers hold: an AST walk of every import in src/robosand (function-local imports included).

A module's unit is its top-level package or module under ``robosand`` (``runtime``, ``twin``,
``model``, ...). The rules say which units a unit never imports; and no two units import each
other, directly or round a longer loop.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import robosand

SRC = Path(robosand.__file__).parent

BASE = ("model", "units", "errors", "io", "ports", "lti")
FACES_ABOVE_KNOWLEDGE = ("twin", "runtime", "devices", "depthmap", "app", "report", "cli")


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, int]]:
    """Every robosand module ``path`` imports (absolute names), with its line."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "robosand"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "robosand":
                continue
            if mod == "robosand":  # from robosand import x / from .. import x: x is a unit (or an attribute)
                out += [(f"robosand.{a.name}", node.lineno) for a in node.names
                        if (SRC / a.name / "__init__.py").is_file() or (SRC / f"{a.name}.py").is_file()]
            else:
                out.append((mod, node.lineno))
    return out


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _edges() -> list[tuple[str, str, str, int]]:
    """(importing unit, imported unit, file, line) for every import between two different units."""
    edges = []
    for path in sorted(SRC.rglob("*.py")):
        src_unit = _unit(_module_name(path))
        for mod, line in _imports(path):
            dst = _unit(mod)
            if dst and src_unit and dst != src_unit:
                edges.append((src_unit, dst, str(path.relative_to(SRC)), line))
    return edges


EDGES = _edges()


def _violations(units, forbidden) -> list[str]:
    return [f"{f}:{line}: {a} imports {b}" for a, b, f, line in EDGES if a in units and b in forbidden]


def test_the_walk_sees_the_imports_it_must():
    """The walk itself: it finds known imports, top-level and function-local, relative and absolute."""
    pairs = {(a, b) for a, b, _, _ in EDGES}
    assert ("cli", "app") in pairs  # cli/teleop.py imports the app layer inside the command function
    assert ("runtime", "ports") in pairs and ("twin", "ports") in pairs and ("devices", "ports") in pairs
    assert ("app", "twin") in pairs and ("app", "runtime") in pairs
    # top-level modules are units too: closedloop.py imports scenarios.py and lti.py
    assert ("closedloop", "scenarios") in pairs and ("closedloop", "lti") in pairs


def _all_units() -> set[str]:
    return {p.stem if p.suffix == ".py" else p.name for p in SRC.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}


def test_every_unit_a_rule_names_exists():
    """A renamed package would make its rule vacuous: every unit the rules name is in src/robosand."""
    named = set(BASE) | set(KNOWLEDGE) | set(FACES_ABOVE_KNOWLEDGE)
    assert named <= _all_units(), sorted(named - _all_units())


def test_base_imports_nothing_above_itself():
    # model, units, errors, io, ports and lti import only each other (and, by the cycle test, no two both ways)
    bad = [f"{f}:{line}: {a} imports {b}" for a, b, f, line in EDGES if a in BASE and b not in BASE]
    assert not bad, "\n".join(bad)


KNOWLEDGE = ("removal", "rpm", "config", "perception", "kinematics", "normalization", "calibration", "identification",
             "control", "closedloop", "profile")


def test_physics_and_knowledge_never_import_the_world_the_loop_or_above():
    bad = _violations(KNOWLEDGE, FACES_ABOVE_KNOWLEDGE)
    assert not bad, "\n".join(bad)


def test_twin_never_imports_the_loop_drivers_or_above():
    bad = _violations(("twin",), ("runtime", "devices", "app", "report", "cli"))
    assert not bad, "\n".join(bad)


def test_devices_never_import_the_loop_the_world_or_above():
    bad = _violations(("devices",), ("runtime", "twin", "app", "report", "cli"))
    assert not bad, "\n".join(bad)


def test_depthmap_never_imports_the_world_the_loop_or_above():
    bad = _violations(("depthmap",), ("twin", "runtime", "devices", "app", "report", "cli"))
    assert not bad, "\n".join(bad)


def test_runtime_never_imports_the_world_the_drivers_or_above():
    bad = _violations(("runtime",), ("twin", "devices", "app", "report", "cli"))
    assert not bad, "\n".join(bad)


def _cycles(edges) -> list[list[str]]:
    """Strongly connected components with more than one unit (Tarjan)."""
    graph: dict[str, set] = {}
    for a, b, *_ in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_cycles():
    assert _cycles([("a", "b", "", 0), ("b", "c", "", 0), ("c", "a", "", 0), ("c", "d", "", 0)]) == [["a", "b", "c"]]
    assert _cycles([("a", "b", "", 0), ("b", "c", "", 0)]) == []


def test_no_import_cycle_between_units():
    cycles = _cycles(EDGES)
    detail = [f"{a} -> {b} ({f}:{line})" for a, b, f, line in EDGES
              if any(a in c and b in c for c in cycles)]
    assert not cycles, f"{cycles}\n" + "\n".join(detail)
