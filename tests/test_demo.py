"""`robosand demo`: one self-contained report with every chapter."""

import re


def test_demo_writes_a_self_contained_report(quick_demo):
    out, res = quick_demo  # `robosand demo --out DIR --quick --json`, exit 0 (tests/conftest.py)
    html = (out / "report.html").read_text()
    # every chapter the thesis has a figure for, in one file
    for fig in ("fig_3_2", "fig_4_1", "fig_4_6", "fig_5_1", "fig_5_4", "fig_6_1", "fig_6_5", "fig_6_9",
                "fig_7_1", "fig_7_3", "fig_7_7_twin", "fig_7_8_twin"):
        assert f"id='{fig}'" in html, fig
    assert len(res["sections"]) >= 8
    # self-contained: figures embedded, nothing fetched from elsewhere
    assert not re.search(r"(src|href)=['\"]https?://", html)
    assert html.count("data:image/png;base64,") >= 20
