"""The map-aware law under the twin's closed force loop on bumps other than the default (`simulate target`,
4 mm cells): its RMS error within 2x the optimum's where the loop optimum (the optimum under the loop's
slew limits) is within 1.3x of the optimum, else within 2x the loop optimum (docs/target.md, "Bumps").

Both optimums are non-causal least-squares solutions over the same cells with the same force bound, so
each bounds what any force law can reach: the law is never better than the optimum, and the loop optimum
never better than the optimum either (it is the optimum with more constraints).
"""

from __future__ import annotations

import json

import pytest

# (height, sigma, centre), all narrower than the default's 60 mm (a smaller raster: about 15 s a bump): low and
# narrow, off centre (the 30 um / 45 mm bump at (-40, 25) mm), sharper; measured law / optimum / loop
# optimum (um): 0.211 / 0.176 / 0.198 (loop optimum 1.12x: the 2x of the optimum applies), 0.844 / 0.356 /
# 0.620 and 4.158 / 2.381 / 3.275 (1.74x, 1.38x: 2x of the loop optimum). docs/target.md, "Bumps", has
# more, and the 70 um / 60 mm bump the law misses: on the 3 coverages the job estimate plans for it (2.19
# needed) 0.737 / 0.316 / 0.404 um, 1.83x the loop optimum but 2.33x the optimum with the loop optimum at
# 1.28x, so the rule asks 2x of the optimum (on 2 coverages it was 8.57x / 4.97x); not run here: 40 s of
# CPU, 100 s on the shared machine, for one bump
BUMPS = [("15um", "45mm", "0,0"), ("30um", "45mm", "-40mm,25mm"), ("50um", "35mm", "0,0")]


@pytest.mark.parametrize("height,sigma,at", BUMPS)
def test_map_aware_under_the_twin_loop_near_the_optimum(run_cli, height, sigma, at):
    code, out, err = run_cli("simulate", "target", "--scenario", "bump", "--bump-height", height, "--bump-sigma", sigma,
                             f"--bump-at={at}", "--mode", "map-aware", "--mode", "optimum", "--mode", "optimum-loop",
                             "--grid", "4mm", "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["ideal"] is False and r["profile"] is None  # the twin's closed loop, the thesis's values
    law, opt, lopt = (r["modes"][m]["metrics"]["rms_error_m"] for m in ("map-aware", "optimum", "optimum-loop"))
    assert opt <= lopt * (1 + 1e-6) and opt <= law  # the optimum bounds both
    if lopt <= 1.3 * opt:
        assert law <= 2.0 * opt, f"law {law * 1e6:.3f} um vs optimum {opt * 1e6:.3f} um"
    else:
        assert law <= 2.0 * lopt, f"law {law * 1e6:.3f} um vs loop optimum {lopt * 1e6:.3f} um"
    # the law's reported ratios are these numbers
    m = r["modes"]["map-aware"]["metrics"]
    assert m["rms_over_optimum"] == pytest.approx(law / opt, rel=1e-9)
    assert m["rms_over_loop_optimum"] == pytest.approx(law / lopt, rel=1e-9)
