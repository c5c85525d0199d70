"""Nothing outside robosand.twin reads the twin's truth: an AST walk of every module in src/robosand.

Truth reads are attribute reads of ``.twin``, ``.plant``, ``.twin_sander`` or ``.twin_trials`` on a
configuration (any name or attribute ending in ``cfg`` or ``config``, or ``self.cfg``) and imports of the
twin's truth modules (``twin.truth``, ``twin.cell``). The application layer (robosand.app) may call into
the twin's constructors and its cell (``twin.cell``) to build the twin it runs; reports and the twin data
commands may read
``twin.truth.truth_table`` only, to show the truth beside what was identified. Anything else fails.
"""

from __future__ import annotations

import ast
from pathlib import Path

import robosand

SRC = Path(robosand.__file__).parent
TRUTH_ATTRS = {"twin", "plant", "twin_sander", "twin_trials"}
TRUTH_MODULES = {"truth", "cell"}
ALLOWED_TRUTH_IMPORTS = {"app": {"cell", "truth"}, "report": {"truth"}, "cli": {"truth"}}


def _is_config(node: ast.AST) -> bool:
    if isinstance(node, ast.Name):
        return node.id.lower().endswith(("cfg", "config"))
    if isinstance(node, ast.Attribute):
        return node.attr.lower().endswith(("cfg", "config"))
    return False


def _unit(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0].removesuffix(".py")


def truth_reads(path: Path) -> list[str]:
    unit = _unit(path)
    out = []
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in TRUTH_ATTRS and _is_config(node.value):
            out.append(f"{path.relative_to(SRC)}:{node.lineno}: reads the twin's truth (.{node.attr} on a config)")
        if isinstance(node, ast.ImportFrom) and node.module:
            parts = node.module.split(".")
            if "twin" in parts:
                i = parts.index("twin")
                mods = set(parts[i + 1:i + 2]) or {a.name for a in node.names}
                bad = (mods & TRUTH_MODULES) - ALLOWED_TRUTH_IMPORTS.get(unit, set())
                if bad:
                    out.append(f"{path.relative_to(SRC)}:{node.lineno}: imports the twin's truth module {sorted(bad)}")
    return out


def test_nothing_outside_the_twin_reads_the_truth():
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        if _unit(path) in ("twin", "config"):  # the twin; config defines the sections
            continue
        bad += truth_reads(path)
    assert bad == [], "\n".join(bad)


def test_the_walk_finds_a_truth_read(tmp_path):
    """The walk is not blind: it flags each kind of read it must."""
    src = SRC / "knowledge_probe_for_test.py"
    try:
        src.write_text("def f(cfg, self):\n    a = cfg.plant.stiffness\n    b = self.cfg.twin.material.k_p\n"
                       "    c = cfg.twin_sander.free_rpm\n    from .twin.truth import truth_table\n"
                       "    d = cfg.material.k_p\n")
        found = truth_reads(src)
    finally:
        src.unlink()
    assert len(found) == 4  # three config reads and one truth import; cfg.material is the stack's own
