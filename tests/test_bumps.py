"""The map-aware law under the twin's closed force loop on bumps other than the default, as a user runs it:
``robosand commission --backend twin`` once, on a twin whose truth differs from the defaults (tests/odd_twin.py:
stiffness x1.5, the poles moved, a 10 ms delay, rpm slope x1.3, k_p 2.05e-9), then ``simulate target --scenario
bump --profile DIR`` (4 mm cells): the law's RMS error within 2x the optimum's (docs/target.md, "Bumps").

The law plans with the profile's knowledge and measures the profile's model of its loop; the twin's truth
sands. Both optimums are non-causal least-squares solutions over the same cells with the same force bound, so
each bounds what any force law can reach: the law is never better than the optimum, and the loop optimum (the
optimum under the slew limits of the loop the run steps) never better than the optimum either. Each raster makes
the count its plan predicts best (the least RMS residual of the capacity's count at the force bound and two more).
On the default twin, whose loop slews about half as fast, the off-centre 30 um / 45 mm bump missed 2x on the
capacity's 2 coverages and meets it on the plan's 4.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import pytest

from odd_twin import odd_toml

# (height, sigma, centre) on the odd twin's profile (seed 3), measured law / optimum / loop optimum (um), on the count
# the plan chooses: the shallower bump (2 coverages) 0.125 / 0.082 / 0.086 (1.51x); the off-centre 30 um / 45 mm bump
# at (-40, 25) mm (2) 0.397 / 0.352 / 0.368 (1.13x); the sharper bump, narrower than the pad (3), 2.315 / 2.208 / 2.259
# (1.05x; 1.09x on 2: the optimum itself leaves 16 um of its peak). The benchmark (bench/bumps.py) runs eight, all
# within 2x on this twin and on the default twin (docs/target.md, "Bumps"). The loop optimum, a slew-limited solve over
# the whole path, only on the off-centre row; the sharper bump runs its capacity's 2 coverages, named (its optimum's
# solve on 3 costs minutes), and its plan's count is checked without the run
BUMPS = [
    pytest.param("20um", "60mm", "0,0", False, None, id="shallower"),
    pytest.param("30um", "45mm", "-40mm,25mm", True, None, id="off-centre-30um-45mm"),
    pytest.param("50um", "35mm", "0,0", False, 2, id="sharper"),
]


def run(*args):
    from robosand.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cell(commissioned_twin):
    """The odd twin commissioned once (seed 3; shared with tests/test_profile_runs.py): its configuration
    (``twin.toml``, the twin's truth) and the profile the stack knows (``cell/``)."""
    return commissioned_twin(odd_toml(delay_s=0.010), seed=3)


@pytest.fixture(scope="module")
def default_cell(commissioned_twin):
    """The default twin commissioned once (no configuration: its truth is the defaults; seed 0, shared with
    tests/test_teleop.py)."""
    return commissioned_twin(None, seed=0)


def target_run(cell, height, sigma, at, config=None, loop_optimum=True, passes=None):
    code, out, err = run("simulate", "target", "--scenario", "bump", "--bump-height", height, "--bump-sigma", sigma,
                         f"--bump-at={at}", "--mode", "map-aware", "--mode", "optimum",
                         *(("--mode", "optimum-loop") if loop_optimum else ()),
                         *(("--passes", passes) if passes else ()),
                         "--grid", "4mm", "--profile", cell / "cell", *(("--config", config) if config else ()), "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["ideal"] is False and r["profile"] == str(cell / "cell")  # the twin's closed loop, the profile's knowledge
    law, opt = (r["modes"][m]["metrics"]["rms_error_m"] for m in ("map-aware", "optimum"))
    lopt = r["modes"]["optimum-loop"]["metrics"]["rms_error_m"] if loop_optimum else math.inf
    assert opt <= lopt * (1 + 1e-6) and opt <= law  # the optimum bounds both
    return r, law, opt, lopt


def plan_count(r):
    """The count the plan chose, checked against its own predicted residuals: of the capacity's whole coverages at the
    force bound and two more, the least predicted, the fewest within 2 % of it."""
    cp = r["info"]["coverage_plan"]
    first = max(2, math.ceil(r["job_estimate"]["coverages_needed"] - 1e-9))
    assert cp["counts"] == [first, first + 1, first + 2]
    least = min(cp["predicted_rms_m"])
    pick = min(n for n, p in zip(cp["counts"], cp["predicted_rms_m"]) if p <= 1.02 * least)
    assert r["info"]["coverages"] == cp["coverages"] == pick == r["job_estimate"]["coverages_planned"]
    return pick


def test_the_default_twins_slower_loop_meets_2x_on_the_off_centre_bump_on_the_plans_count(default_cell):
    """The off-centre 30 um / 45 mm bump at (-40, 25) mm on the default twin, whose loop rises and falls half as fast
    as the odd twin's: on the capacity's 2 coverages it missed 2x (0.787 um against the optimum's 0.356, 2.21x); its
    plan predicts 0.685 / 0.589 / 0.536 um on 2 / 3 / 4 coverages, and on 4 the law meets 2x (0.434 um, 1.23x measured)."""
    r, law, opt, _ = target_run(default_cell, "30um", "45mm", "-40mm,25mm", loop_optimum=False)
    assert plan_count(r) == 4
    assert law <= 2.0 * opt, f"law {law * 1e6:.3f} um vs optimum {opt * 1e6:.3f} um ({law / opt:.2f}x)"


@pytest.mark.parametrize("height,sigma,at,loop_optimum,passes", BUMPS)
def test_map_aware_on_the_profile_within_2x_the_optimum(cell, height, sigma, at, loop_optimum, passes):
    r, law, opt, lopt = target_run(cell, height, sigma, at, cell / "twin.toml", loop_optimum, passes)
    assert law <= 2.0 * opt, f"law {law * 1e6:.3f} um vs optimum {opt * 1e6:.3f} um ({law / opt:.2f}x)"
    m = r["modes"]["map-aware"]["metrics"]  # the law's reported ratios are these numbers
    assert m["rms_over_optimum"] == pytest.approx(law / opt, rel=1e-9)
    if loop_optimum:
        assert m["rms_over_loop_optimum"] == pytest.approx(law / lopt, rel=1e-9)
    # the coverages: from target.coverages (2), or the capacity at the force bound where the peak needs more (the job
    # estimate: Preston's k_p F E omega / (lane v) a coverage at the profile's k_p and rpm line), the plan's count
    e, c = r["job_estimate"], json.loads((cell / "commission.json").read_text())
    assert e["k_p"] == pytest.approx(c["k_p"], rel=1e-12)  # the profile's, not the twin's 2.05e-9
    rpm = c["rpm"]["intercept_rpm"] + c["rpm"]["slope_rpm_per_n"] * 35.0  # the profile's rpm line at the bound (5.2)
    assert e["orbit_speed_rad_s"] == pytest.approx(rpm * 2 * math.pi / 60, rel=1e-9)
    per = 35.0 * e["orbit_speed_rad_s"] * 4.7625e-3 * c["k_p"] / (0.030 * 0.15)
    assert e["depth_per_coverage_m"] == pytest.approx(per, rel=1e-9)
    first = max(2, math.ceil(e["peak_depth_m"] / per - 1e-9))
    if passes is None:
        assert r["info"]["coverage_plan"]["counts"][0] == first
        plan_count(r)
        return
    assert r["info"]["coverages"] == passes == e["coverages_planned"] and "coverage_plan" not in r["info"]
    from robosand.config import load_config
    from robosand.depthmap.scenarios import bump_scenario
    from robosand.profile import knowledge
    from robosand.units import parse_quantity

    cfg = load_config(cell / "twin.toml")
    sc = bump_scenario(cfg, height=parse_quantity(height, "length"), sigma=parse_quantity(sigma, "length"), dx=0.004,
                       know=knowledge(cell / "cell", cfg))
    cp = sc.info["coverage_plan"]
    assert cp["counts"][0] == first and cp["coverages"] == 3  # measured 3.73 / 3.60 / 3.56 um on 2 / 3 / 4 (1.05x on 3)


@pytest.mark.parametrize("moves", [False, True], ids=["no-move-layer", "move-layer"])
def test_a_move_between_coverages_takes_no_lane_time(moves):
    """The raster's diagonal move from one coverage to the next is no lane of the forecast: the time spent on it leaves
    the forecast's remainder alone. On a 3-coverage raster (the default bump's), once the pad has run coverages 1 and 2
    and both moves, the time the field still counts on along x is the third coverage's own forecast
    (``raster_forecast(3) - raster_forecast(2)``, an independent computation) in every cell of the part's core (5 cm
    inside the lane ends, where the pad runs at the plan's speed). Booked to the nearest layer (-x, its tie), the moves
    took 21 % of it (11.9 s of 15.1 s in the core, whole cells along the diagonal): the re-plan then counted on less
    sanding along x than the third coverage made, and its guard cut through the slow loop (docs/target.md, "Bumps").
    With the moves in the forecast (``moves``) they are booked to their own layer, and after both its time along the
    diagonal is used up (the path ran it at the plan's speed)."""
    import numpy as np

    from robosand.config import load_config
    from robosand.depthmap.forecast import coarse_of, raster_forecast
    from robosand.depthmap.paths import raster_path
    from robosand.depthmap.plan import ForceField
    from robosand.depthmap.scenarios import bump_scenario

    cfg = load_config(None)
    sc = bump_scenario(cfg, height=50e-6, sigma=0.06, passes=3, dx=0.004)
    p, i, R = sc.path, sc.path.info, cfg.sander.pad_radius
    cg, _ = coarse_of(sc.grid, R / 4)

    def fc(n):
        return raster_forecast(cg, i["center"], i["half"], i["lane"], i["speed"], n, by_direction=True, lanes=True,
                               moves=moves)

    F = ForceField(cg, fc(3), R=R, max_force=35.0, used_radius=R / 4, along_lanes=True)
    v, t = p.velocity, p.t
    k = int(np.searchsorted(t, raster_path(i["center"], i["half"], i["lane"], i["speed"], cfg.motion.max_acceleration,
                                           cfg.target.rate, 2).duration))
    while not (v[k, 1] == 0.0 and v[k, 0] != 0.0):  # through the second move, to the third coverage's first lane
        k += 1
    for j in range(k):
        F.spend(p.xy[j, 0], p.xy[j, 1], t[j + 1] - t[j], v[j, 0], v[j, 1])
    X, Y = np.meshgrid(cg.x, cg.y)
    core = (np.abs(X - i["center"][0]) < i["half"] - 0.05) & (np.abs(Y - i["center"][1]) < i["half"] - 0.05)
    left, third = F.tau_rem()[:2][:, core], (fc(3).time - fc(2).time)[:2][:, core]
    assert left.sum() == pytest.approx(third.sum(), rel=1e-3)  # 15.147 s both (11.889 s with the moves booked)
    assert np.abs(left - third).max() <= 0.01 * third.max()  # cell by cell (3e-5 s of 0.107 s)
    if moves:  # the move layer: both moves run, its time in the core used up (the path crosses it at the plan's speed)
        assert len(F.directions) == 5
        mv, rem = fc(3).time[4][core], F.tau_rem()[4][core]
        assert rem.sum() <= 0.02 * mv.sum()


def test_the_moves_forecast_lies_on_their_line():
    """The raster's moves between coverages in the forecast (``moves``): one layer for the diagonal from the last lane
    of one coverage to the first of the next (an odd number of lanes), holding ``length / speed`` for each move (the
    length from the raster's geometry, written here) with its time on the line itself (each cell's time-weighted
    distance from the line within a cell's width, the centroid on it); the lanes' layers unchanged. With an even number
    of lanes the move runs along an edge, a lane's direction: no layer added."""
    import numpy as np

    from robosand.depthmap.forecast import raster_forecast
    from robosand.removal import Grid

    for (cx, cy), half, cov in (((0.0, 0.0), 0.18, 3), ((0.05, 0.03), 0.12, 4), ((-0.04, 0.025), 0.135, 3), ((0.02, -0.01), 0.1, 3)):
        g = Grid(cx - 0.2, cy - 0.2, 0.004, 101, 101)
        a = raster_forecast(g, (cx, cy), half, 0.03, 0.15, cov, by_direction=True, lanes=True, moves=True)
        b = raster_forecast(g, (cx, cy), half, 0.03, 0.15, cov, by_direction=True, lanes=True)
        assert np.array_equal(a.time[:4], b.time)
        n = int(2 * half / 0.03 + 1e-9) + 1
        if n % 2 == 0:
            assert len(a.directions) == 4
            continue
        e = (n - 1) / 2 * 0.03  # the outer lanes' offset: the moves from (half, e) to (-e, -half), (e, half) to (-half, -e)
        L = math.hypot(half + e, half + e)
        assert a.directions[4] == pytest.approx((-1 / math.sqrt(2), -1 / math.sqrt(2)), abs=1e-6)
        assert a.time[4].sum() == pytest.approx((cov - 1) * L / 0.15, rel=1e-9)
        X, Y = np.meshgrid(g.x - cx, g.y - cy)
        ux, uy = a.directions[4]
        d1 = (X - half) * uy - (Y - e) * ux  # signed distances from the moves' lines (through (half, e), (e, half))
        d2 = (X - e) * uy - (Y - half) * ux
        w = a.time[4]
        one = abs(half - e) < 1e-12  # the outer lanes on the square's edge: both moves on one line
        for d, near in (((d1, True),) if one else ((d1, np.abs(d1) <= np.abs(d2)), (d2, np.abs(d2) < np.abs(d1)))):
            wn = w * near
            assert wn.sum() == pytest.approx(w.sum() * (1.0 if one else 0.5), rel=0.02)  # each move its share
            assert abs((wn * d).sum() / wn.sum()) <= 0.05 * g.dx  # the centroid on its line
            assert (wn * np.abs(d)).sum() / wn.sum() <= 0.5 * g.dx  # and the time on it (bilinear: within a cell)

