"""The report's "Contoured panels" section: its tables against physics written here."""

import math

import pytest


def test_contoured_panels_section(tmp_path):
    from robosand.config import Config
    from robosand.report.demo import DemoContext, SECTIONS
    from robosand.report.sections_contact import section_contact

    assert "robosand.report.sections_contact:section_contact" in SECTIONS
    cfg = Config()
    (tmp_path / "figures").mkdir()
    s = section_contact(DemoContext(cfg, tmp_path, quick=True))
    tables = [b for b in s.blocks if hasattr(b, "rows")]
    press = {r[0]: r for r in tables[0].rows}
    R = cfg.sander.pad_radius
    # flat: the whole pad at the uniform f / (pi R^2) of Eq. 3.9
    assert press["flat"][1] == pytest.approx(math.pi * R * R * 1e4, rel=1e-9)
    assert press["flat"][3] * 1e3 == pytest.approx(20.0 / (math.pi * R * R), rel=1e-9)
    # the pad over the edge: no pressure where there is no part, so less area and more peak pressure
    assert press["pad over the edge"][2] < 100 and press["pad over the edge"][4] > 1
    stroke = {r[0]: r for r in tables[1].rows}
    flat_mrr = stroke["flat"][5]
    for part in ("panel:sidewall", "panel:moose-nose", "curvature 8, 8 /m"):
        row = stroke[part]
        # convex parts: the pad bears on the centreline, which cuts deeper than the flat model says
        assert row[1] > stroke["flat"][1] and row[2] < -5
        assert row[5] == pytest.approx(flat_mrr, rel=0.02) and row[6] <= 1.0
