"""Sanding toward a target on curved parts: the map-aware law, its estimate and the optimums with the
pad's contact footprints (thesis 8.1), against a twin that differs from the defaults.

Grids are 4 mm and the optimum's segments 0.1 s (as in tests/test_target.py).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from odd_twin import K_P as K_P_TWIN, odd_toml
from robosand.config import load_config
from robosand.contact import Curvature
from robosand.depthmap.scenarios import bump_scenario
from robosand.twin.panels import get_panel

DX = 4e-3
TWIN_PAD = 1.2e6  # the odd twin's own pad (Pa/m); the stack plans with sander.pad_stiffness, 1.41e6


@pytest.fixture(scope="module")
def odd_cell(tmp_path_factory):
    """The odd twin (its own pad, 1.2e6 Pa/m) commissioned the user's way, once: ``(config, profile dir)``."""
    import contextlib
    import io

    from robosand.cli import main

    d = tmp_path_factory.mktemp("odd_contact")
    toml = odd_toml().replace("[twin.sander]\n", f"[twin.sander]\npad_stiffness = {TWIN_PAD}\n")
    (d / "odd.toml").write_text(toml)
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["commission", "--backend", "twin", "--config", str(d / "odd.toml"), "--out", str(d / "cell"),
                     "--seed", "3", "--json"])
    assert code == 0, err.getvalue()
    return load_config(d / "odd.toml").replace("target", segment=0.1), d / "cell"


# (panel, bump sigma): the moose nose's bump is narrower so that the raster keeps the pad on the part
CASES = {"sidewall": ("sidewall", 60e-3), "moose-nose": ("moose-nose", 46e-3)}
# the modes each odd-loop case needs: the loop's optimum only where the rule reads it (the moose nose)
ODD_MODES = {"sidewall": ("map-aware", "optimum"), "moose-nose": ("map-aware", "optimum", "optimum-loop")}


@pytest.fixture(scope="module", params=[(name, 0) for name in CASES], ids=lambda p: f"{p[0]}-seed{p[1]}")
def curved_run(request, odd_cell):
    """``simulate target --profile CELL --surface panel:NAME``: the stack plans on the commissioned profile (its
    k_p, rpm model, pad.json, and its plant and controller as the map-aware law's model of the loop); the
    twin's closed loop (the profile's controller on the twin's plant) and the twin's pad and k_p sand."""
    from robosand.app.contoured import contoured_target, estimate_contact
    from robosand.profile import knowledge

    cfg, cell = odd_cell
    name, seed = request.param
    panel, sigma = CASES[name]
    know = knowledge(cell, cfg)
    rng = np.random.default_rng(seed)
    sc = bump_scenario(cfg, height=rng.uniform(45e-6, 55e-6), sigma=sigma * rng.uniform(0.97, 1.0),
                       at=tuple(rng.uniform(-5e-3, 5e-3, 2)), dx=DX, know=know,
                       contact=estimate_contact(cfg, get_panel(panel), know, know.pad_stiffness))
    res, k_twin = contoured_target(cfg, sc, ODD_MODES[name], know, get_panel(panel), know.pad_stiffness, ideal=False)
    return name, sc, res, k_twin, know, cfg


@pytest.mark.slow
def test_map_aware_on_curved_panels_on_the_profile_within_twice_the_optimum(curved_run):
    """The bump on the sidewall (a cylinder) and on the moose nose (doubly curved) on the odd twin's closed loop,
    the stack on the odd twin's commissioned profile: the final map's RMS error against the target within 2x of
    the optimum's (docs/target.md's metric), or within 2x of the loop optimum's where the loop's slew limits make
    that more than 1.3x the optimum's (the moose nose: measured 1.34x on seed 0, 1.74x / 1.86x on seeds 1 / 2).
    Measured (seeds 0-2): sidewall 1.32x / 1.33x / 1.38x; moose nose 2.29x / 2.58x / 2.67x the optimum,
    1.71x / 1.48x / 1.44x the loop optimum (docs/target.md, "Curved parts")."""
    from robosand.depthmap.forceloop import ClosedForceLoop, measure_response
    from robosand.profile import knowledge

    name, sc, res, k_twin, know, cfg = curved_run
    assert k_twin == TWIN_PAD
    assert know.k_p == pytest.approx(K_P_TWIN, rel=0.02)  # the profile's calibration, chapter 4
    # the stack plans with the profile's pad.json (identified within 3 %), not sander.pad_stiffness
    assert know.pad_stiffness == pytest.approx(TWIN_PAD, rel=0.03)
    assert abs(know.pad_stiffness / cfg.sander.pad_stiffness - 1.0) > 0.1
    # the law measured the profile's model of its loop (plant.json, controller.json), not the thesis's design
    dt0 = float(np.median(np.diff(sc.path.t)))
    lag = measure_response(ClosedForceLoop.from_knowledge(cfg, know, dt0), cfg.target.max_force, dt0).lag
    thesis = measure_response(ClosedForceLoop.from_knowledge(cfg, knowledge(None, cfg), dt0), cfg.target.max_force,
                              dt0).lag
    assert res["map-aware"].info["tau_s"] == lag != thesis
    ma, op = res["map-aware"].metrics["rms_error_m"], res["optimum"].metrics["rms_error_m"]
    if "optimum-loop" in res and res["optimum-loop"].metrics["rms_error_m"] > 1.3 * op:
        ref = res["optimum-loop"].metrics["rms_error_m"]
    else:
        ref = op
    assert ma <= 2.0 * ref, (name, ma, op, ref)
    # both sanded on the twin's curved article: the pad touched less than its flat disk
    for r in res.values():
        assert 0.0 < r.metrics["contact_area_m2"] < math.pi * 0.0635 ** 2



@pytest.fixture(scope="module")
def default_cell(tmp_path_factory):
    """The default twin (the thesis's plant and controller, its own pad of 1.2e6 Pa/m) commissioned once: its
    profile directory."""
    import contextlib
    import io

    from robosand.cli import main

    d = tmp_path_factory.mktemp("default_contact") / "cell"
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["commission", "--backend", "twin", "--out", str(d), "--seed", "3", "--json"])
    assert code == 0, err.getvalue()
    return d


def test_default_twin_profile_loop_model_slews_as_the_saturated_sea(default_cell):
    """What the map-aware law plans the default twin's curved field with: its model of the loop (the profile's plant
    and controller) slews as the SEA's slow pole allows once the push-depth command saturates, rising at
    ``(K d_max - f) / tau_1`` and falling at ``(f - K d_min) / tau_1`` (K 4000 N/m, tau_1 1.8 s, d in [-10, +30] mm:
    64 -> 50 N/s and 24 -> 39 N/s over 3-30 N; docs/target.md, "A loop that slews"), within 3 %: the law's rates
    are the loop's, so what is left on the curved parts below is not a mis-measured loop."""
    from robosand.config import Config
    from robosand.depthmap.forceloop import ClosedForceLoop, measure_response
    from robosand.profile import knowledge

    cfg = Config()
    know = knowledge(default_cell, cfg)
    r = measure_response(ClosedForceLoop.from_knowledge(cfg, know, 0.01), cfg.target.max_force, 0.01)
    K, tau1, c = cfg.twin.plant.stiffness, cfg.twin.plant.tau_1, cfg.controller
    sel = (r.levels > 0.1 * cfg.target.max_force) & (r.levels < 0.85 * cfg.target.max_force)
    f = r.levels[sel]
    assert sel.sum() >= 5
    np.testing.assert_allclose(r.rise[sel], (K * c.d_max - f) / tau1, rtol=0.03)
    np.testing.assert_allclose(r.fall[sel], (f - K * c.d_min) / tau1, rtol=0.03)


def test_curved_job_estimate_on_the_profiles_loops(default_cell, odd_cell):
    """The job estimate the curved bumps below plan their rasters with (``bump_scenario(contact=estimate_contact(...))``,
    as ``simulate target --surface`` does): on the twin's moose nose the contact footprint at the peak changes the
    coverage's depth by under 3 % (the patch is wider than two lanes), so the raster's count stays the flat pad's,
    2; and the margin of the loop is the profile's loop's. On the default twin's (falls 24-39 N/s) the peak asks on
    2 coverages more than the loop can follow, and the estimate says 3 (seeds 0-2); on the odd twin's (falls 35-74
    N/s above 3 N, rises 140 N/s, k_p 1.5x so the peak asks less force) it follows all of it on 2."""
    from robosand.app.contoured import estimate_contact
    from robosand.config import Config
    from robosand.depthmap.estimate import job_estimate, scenario_plan
    from robosand.profile import knowledge

    eta = {}
    for twin, (cfg, cell) in {"default": (Config().replace("target", segment=0.1), default_cell), "odd": odd_cell}.items():
        know = knowledge(cell, cfg)
        con = estimate_contact(cfg, get_panel("moose-nose"), know, know.pad_stiffness)
        for seed in (0, 1, 2):
            rng = np.random.default_rng(seed)
            sc = bump_scenario(cfg, height=rng.uniform(45e-6, 55e-6), sigma=CASES["moose-nose"][1] * rng.uniform(0.97, 1.0),
                               at=tuple(rng.uniform(-5e-3, 5e-3, 2)), dx=DX, know=know, contact=con)
            e = job_estimate(sc.target, scenario_plan(sc, cfg), k_p=know.k_p, rpm=know.rpm, R=cfg.sander.pad_radius,
                             E=cfg.sander.eccentricity, max_force=cfg.target.max_force, **con)
            assert abs(e["footprint_factor"] - 1.0) < 0.03
            assert sc.info["coverages"] == e["coverages"] == 2 == e["coverages_planned"]
            assert e["coverages_loop"] == (3 if twin == "default" else 2), (twin, seed, e["slew_efficiency"])
            eta[twin, seed] = e["slew_efficiency"]
    assert all(eta["default", s] < eta["odd", s] for s in (0, 1, 2))


# the default twin's closed loop on its own profile, seed 0 of each part (the moose nose's seed 0: 9 lanes, one over
# the bump's peak, and the raster's diagonal move between coverages across it)
DEFAULT_LOOP_CASES = [pytest.param("sidewall", 0, id="sidewall-seed0"), pytest.param("moose-nose", 0, id="moose-nose-seed0")]


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", DEFAULT_LOOP_CASES)
def test_map_aware_on_curved_panels_default_twin_loop_on_its_profile(default_cell, name, seed):
    """The default twin's closed loop (the profile's controller on the twin's plant, which slews: rises 50-64 N/s,
    falls 24-39 N/s), the stack on the default twin's commissioned profile: the bump's final RMS error within 2x of
    the optimum's, or of the loop optimum's where that is more than 1.3x the optimum's (the rule above). Measured,
    sidewall seeds 0 / 1 / 2: 0.640 / 0.465 / 0.436 um against the optimum's 0.260 / 0.241 / 0.226 and the loop
    optimum's 0.364 / 0.311 / 0.293 (1.40x / 1.29x / 1.30x the optimum); without the field's brake 0.808 / 0.721 /
    0.692 um. Moose nose seeds 0 / 1 / 2 (2 coverages): 1.841 / 2.515 / 2.401 um against the loop optimum's 0.940 /
    1.290 / 1.229 (1.96x / 1.95x / 1.95x); seed 0 was 3.054 um (3.25x) before the raster's diagonal move between
    coverages, which crosses its bump, had a field layer of its own (docs/target.md, "Curved parts")."""
    from robosand.app.contoured import contoured_target, estimate_contact
    from robosand.config import Config
    from robosand.profile import knowledge

    cfg = Config().replace("target", segment=0.1)
    know = knowledge(default_cell, cfg)
    rng = np.random.default_rng(seed)
    sc = bump_scenario(cfg, height=rng.uniform(45e-6, 55e-6), sigma=CASES[name][1] * rng.uniform(0.97, 1.0),
                       at=tuple(rng.uniform(-5e-3, 5e-3, 2)), dx=DX, know=know,
                       contact=estimate_contact(cfg, get_panel(name), know, know.pad_stiffness))
    res, _ = contoured_target(cfg, sc, ("map-aware", "optimum", "optimum-loop"), know, get_panel(name),
                              know.pad_stiffness, ideal=False)
    ma, op, ol = (res[m].metrics["rms_error_m"] for m in ("map-aware", "optimum", "optimum-loop"))
    ref = ol if ol > 1.3 * op else op
    assert ma <= 2.0 * ref, (name, seed, ma, op, ol)

def _bowl():  # the moose nose upside down: concave both ways (the pad presses at its rim)
    return dataclasses.replace(get_panel("moose-nose"), name="bowl", param=-0.06)


# (part, seed): convex both ways (seed 0's sigma of 45.0 mm makes the raster 9 lanes, one over the peak: 3.17x with the
# forecast's time spread evenly between the lanes, 1.84x with it on the lanes, 1.73x with the plan cell at a sixteenth
# of the force bound), concave both ways, convex one way (bowl seed 1 and sidewall seed 2 are left out for the suite's
# time)
IDEAL_CASES = [pytest.param("moose-nose", 0, id="moose-nose-seed0"),
               pytest.param("moose-nose", 1, id="moose-nose-seed1"), pytest.param("moose-nose", 2, id="moose-nose-seed2"),
               pytest.param("bowl", 0, id="bowl-seed0"), pytest.param("sidewall", 1, id="sidewall-seed1")]


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", IDEAL_CASES)
def test_map_aware_on_curved_panels_ideal_loop_within_twice_the_optimum(name, seed):
    """The force as commanded (the ideal loop) on the default twin, which sands with its own pad (1.2e6 Pa/m)
    while the stack plans with sander.pad_stiffness (1.41e6 Pa/m) on the part's nominal surface: a bump of
    45-55 um, up to 5 mm off the raster's centre, on a doubly convex, a doubly concave and a singly curved part.
    The final map's RMS error within 2x of the optimum's computed with the twin's own contact physics."""
    from robosand.app.contoured import contoured_target
    from robosand.config import Config
    from robosand.profile import knowledge

    cfg = Config().replace("target", segment=0.1)
    assert cfg.twin.sander.pad_stiffness != cfg.sander.pad_stiffness  # the stack's pad is not the twin's
    panel = _bowl() if name == "bowl" else get_panel(name)
    rng = np.random.default_rng(seed)
    sigma = CASES[name][1] if name in CASES else 46e-3
    sc = bump_scenario(cfg, height=rng.uniform(45e-6, 55e-6), sigma=sigma * rng.uniform(0.97, 1.0),
                       at=tuple(rng.uniform(-5e-3, 5e-3, 2)), dx=DX)
    res, _ = contoured_target(cfg, sc, ("map-aware", "optimum"), knowledge(None, cfg), panel,
                              cfg.sander.pad_stiffness, ideal=True)
    ma, op = res["map-aware"].metrics, res["optimum"].metrics
    assert ma["rms_error_m"] <= 2.0 * op["rms_error_m"], (name, seed, ma["rms_error_m"], op["rms_error_m"])


def test_tangent_linearization_is_exact_in_full_contact_and_not_in_partial():
    """The optimums linearize each footprint ``P(f) = f x relative footprint`` around the planned force by a
    +-5 % central difference. In full contact ``P`` is affine in the force (``F / (pi R^2)`` plus the force-free
    ``k (d0 - gap)``), so the tangent reproduces ``P`` at any other full-contact force; in partial contact
    (8 /m, the ellipse inside the pad) it does not. Both from the closed forms of contact.pad (W.1, W.2)."""
    from robosand.removal import contact_footprint

    R, dx, k = 0.0635, 2e-3, 1.41e6

    def P(s, f):
        return f * contact_footprint(s, (0.0, 0.0), f, R, dx, k)

    def tangent_error(s, f0, f):
        d = (P(s, 1.05 * f0) - P(s, 0.95 * f0)) / (0.1 * f0)
        return np.abs(P(s, f0) + d * (f - f0) - P(s, f)).max() / P(s, f).max()

    gentle = Curvature(0.1, 0.1)  # full contact from F = k pi R^2 R^2 (0.1 - 0.05) = 3.6 N
    assert tangent_error(gentle, 20.0, 30.0) < 1e-9
    assert tangent_error(gentle, 20.0, 8.0) < 1e-9
    assert tangent_error(Curvature(8.0, 8.0), 20.0, 8.0) > 0.05


def test_cli_target_surface_json_and_contact_area(run_cli):
    """``--surface curvature:8,8`` at constant force: partial contact, the contact ellipse's area
    ``2 pi d / sqrt(kx ky)`` with ``d = sqrt(F sqrt(kx ky) / (pi k))`` (the ramp from rest is 2 % of the run)."""
    code, out, err = run_cli("simulate", "target", "--scenario", "stroke", "--ideal", "--periods", "0.25",
                             "--grid", "6mm", "--mode", "constant-force", "--surface", "curvature:8,8",
                             "--pad-stiffness", "1.41e6", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["surface"] == "curvature:8,8" and d["pad_stiffness"] == 1.41e6
    m = d["metrics"]
    F = d["modes"]["constant-force"]["info"]["force_n"]
    from robosand.config import Config

    k = Config().twin.sander.pad_stiffness  # the default twin's own pad (its truth), which sanded
    dd = math.sqrt(F * 8.0 / (math.pi * k))
    assert math.sqrt(2 * dd / 8.0) < 0.0635  # the ellipse inside the pad: partial contact
    assert m["contact_area_m2"] == pytest.approx(2 * math.pi * dd / 8.0, rel=0.03)
    # the job estimate's coverage on the same part: the stroke's pass through the target's peak (the band's cell
    # nearest its centreline, q off it) cuts J(q) = (4/3) k e sqrt(2 e / 8), e = d - 8 q^2 / 2, at the force bound
    # with the stack's pad, against the flat pad's chord 2 F sqrt(R^2 - q^2) / (pi R^2)
    g, R, F0, k0 = d["grid"], 0.0635, Config().target.max_force, 1.41e6
    q = float(np.min(np.abs(g["y0"] + g["dx"] * np.arange(g["ny"]))))
    d0 = math.sqrt(F0 * 8.0 / (math.pi * k0))
    e = d0 - 4.0 * q * q
    J = 4.0 / 3.0 * k0 * e * math.sqrt(2 * e / 8.0)
    assert d["job_estimate"]["footprint_factor"] == pytest.approx(J / (2 * F0 * math.sqrt(R * R - q * q) / (math.pi * R * R)),
                                                                  rel=3e-3)


@pytest.mark.parametrize("args, word", [
    (("--surface", "curvature:8"), "--surface"),
    (("--surface", "panel:nope"), "--surface"),
    (("--surface", "bumpy"), "--surface"),
    (("--pad-stiffness", "-3"), "--pad-stiffness"),
    (("--pad-stiffness", "0"), "--pad-stiffness"),
])
def test_cli_target_surface_bad_input_exit_2(run_cli, args, word):
    code, out, err = run_cli("simulate", "target", "--scenario", "stroke", "--ideal", "--grid", "6mm", *args)
    assert code == 2
    assert word in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_concave_part_runs_without_nan():
    """A bowl (the moose nose upside down): the pad touches at its rim; the law's estimate and the final map
    stay finite and the removal's volume is what the force did (Preston's law is linear in the pressure)."""
    from robosand.app.contoured import realize_surface
    from robosand.config import Config
    from robosand.removal import removal_map

    cfg = Config()
    bowl = dataclasses.replace(get_panel("moose-nose"), name="bowl", param=-0.06)
    sc = bump_scenario(cfg, height=50e-6, sigma=40e-3, dx=6e-3)
    hf = realize_surface(bowl, sc.grid)
    p, sd = sc.path, cfg.sander
    f = np.full(p.t.size, 15.0)
    d = removal_map(sc.grid, p.t, p.xy, f, sd.orbit_speed, cfg.material.k_p, sd.pad_radius, sd.eccentricity,
                    surface=hf, pad_stiffness=1.41e6)
    d0 = removal_map(sc.grid, p.t, p.xy, f, sd.orbit_speed, cfg.material.k_p, sd.pad_radius, sd.eccentricity)
    assert np.all(np.isfinite(d))
    assert d.sum() == pytest.approx(d0.sum(), rel=1e-9)


@pytest.mark.parametrize("lanes", [9, 10])
def test_lane_forecast_puts_the_plans_time_on_its_lanes(lanes):
    """The forecast a curved part plans with (``raster_forecast(lanes=True)``): on any grid, fine or a plan's coarse
    cells, each lane of the raster's first coverage holds ``2 half / speed`` seconds (its length at the plan's
    speed), centred on the lane that ``raster_path`` runs (the time's centroid across the lanes, to round-off),
    split by its direction; the even forecast holds ``(2 half)^2 / (lane speed)`` over the square."""
    from robosand.depthmap.forecast import raster_forecast
    from robosand.depthmap.paths import raster_path
    from robosand.removal import Grid

    lane, speed, centre = 0.03, 0.15, (0.0123, -0.0071)
    half = 0.5 * lane * (lanes - 1) + 0.004  # the number of lanes raster_path runs
    path = raster_path(centre, half, lane, speed, 2.0, 100.0, 1)
    assert path.info["lanes"] == lanes
    v = path.velocity
    ys = np.unique(np.round(path.xy[:-1][(np.abs(v[:, 1]) < 1e-9) & (np.abs(v[:, 0]) > 0)][:, 1], 9))
    assert ys.size == lanes
    for dx in (4e-3, 12e-3):
        g = Grid.covering(centre[0] - half - 0.07, centre[0] + half + 0.07, centre[1] - half - 0.07,
                          centre[1] + half + 0.07, dx)
        fc = raster_forecast(g, centre, half, lane, speed, 1, by_direction=True, lanes=True)
        assert fc.lanes["lane"] == lane and fc.time[2:].sum() == 0.0  # one coverage: lanes along x only
        rows = fc.time.sum(axis=(0, 2))
        for y in ys:  # each lane's two rows
            near = np.abs(g.y - y) < dx
            assert rows[near].sum() == pytest.approx(2 * half / speed, rel=1e-9)
            assert (rows[near] * g.y[near]).sum() / rows[near].sum() == pytest.approx(y, abs=1e-12)
        # the lanes alternate: the first toward +x
        assert fc.time[0].sum() == pytest.approx(((lanes + 1) // 2) * 2 * half / speed, rel=1e-9)
        even = raster_forecast(g, centre, half, lane, speed, 1)
        assert even.sum() == pytest.approx((2 * half) ** 2 / (lane * speed), rel=1e-9)


def test_planned_stroke_concave_along_the_motion_on_the_odd_twin_profile(odd_cell):
    """``simulate stroke --profile CELL --surface curvature:-1,-1`` in the closed loop: the force planned along the
    stroke with what the profile knows (k_p, rpm model, pad.json) is the loop's reference; the twin's loop (the
    profile's controller on the twin's plant), its sander, its k_p and its own pad sand a part concave along the
    motion. The centreline keeps the flat part's depth per pass on the same loop (the thesis's MRR law), interior
    CoV <= 1 %. The reference is
    the plan corrected three times by what the stack's model of its loop leaves of it. Measured: CoV 0.13 %, mean
    -0.07 % of the flat part's (the flat part's own CoV 0.98 % on this loop); the memoryless law 1.72 %, +2.85 %."""
    from robosand.app.contoured import contact_stroke
    from robosand.app.offline import simulate_twin_stroke
    from robosand.profile import knowledge
    from robosand.removal import removal_map
    from robosand.scenarios import stroke_metrics

    cfg, cell = odd_cell
    know = knowledge(cell, cfg)
    sd, s = cfg.sander, Curvature(-1.0, -1.0)
    flat = simulate_twin_stroke(cfg, "constant-mrr", know, dx=2e-3).metrics

    def on_part(memoryless):
        r = contact_stroke(cfg, s, know.pad_stiffness, False, know=know, memoryless=memoryless, dx=2e-3)
        d = removal_map(r.grid, r.path.t, r.path.xy, r.force, r.omega_m, K_P_TWIN, sd.pad_radius, sd.eccentricity,
                        surface=s, pad_stiffness=TWIN_PAD)
        return stroke_metrics(r.grid, d, r.path.amplitude, sd.pad_radius, r.force)

    m = on_part(False)
    assert m["interior_cov"] <= 0.01
    assert m["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.02)
    c = on_part(True)
    assert c["interior_cov"] > 0.01  # the memoryless law on the same loop misses the 1 %


def test_the_field_brake_lets_a_slewing_loop_meet_the_field_ahead():
    """The curved field's brake (``FieldChoice._field_brake``): the pad moving +x at 0.15 m/s over a +x layer of 30 N
    that drops to 0 N about 0.15 m ahead (1 s away), a loop that falls at a constant 25 N/s: the force now may be at most
    what falls to 0 in 1 s, 25 N (less by up to one look-ahead step, half a plan cell: 0.25 N per mm); a force the loop
    can drop to zero in one step is never bounded (the early return is exact against the full bound)."""
    from types import SimpleNamespace

    from robosand.depthmap.choice import FieldChoice
    from robosand.depthmap.forceloop import LoopResponse
    from robosand.depthmap.forecast import Forecast
    from robosand.depthmap.plan import ForceField
    from robosand.removal import Grid

    g = Grid.covering(-0.2, 0.2, -0.05, 0.05, 0.01)
    fc = Forecast(np.ones((2,) + g.shape), ((1.0, 0.0), (-1.0, 0.0)))
    field = ForceField(g, fc, R=0.0635, max_force=35.0)
    X = np.meshgrid(g.x, g.y)[0]
    field.g[0] = np.where(X < -0.1 + 0.15, 30.0, 0.0)  # 0 from about 0.15 m ahead of the pad on
    lv = np.linspace(0.0, 35.0, 36)
    c, v, cell = 25.0, 0.15, 0.008
    me = SimpleNamespace(response=LoopResponse(0.004, lv, np.full(lv.size, 60.0), np.full(lv.size, c)),
                         plan_cell=cell, field=field, max_force=35.0)
    step = 0.5 * cell / v
    F = FieldChoice._field_brake(me, -0.1, 0.0, v, 0.0, 0.01, 30.0)
    # the field is 0 from the first zero cell's centre on (bilinear), d ahead: the first look-ahead point there, at
    # most one step later, bounds it (the ramp before it falls 30 N per cell, far faster than the loop)
    d = float(g.x[np.flatnonzero(field.g[0][0] == 0.0)[0]]) + 0.1
    assert 0.15 <= d <= 0.15 + g.dx
    assert c * d / v - 1e-9 <= F <= c * (d / v + step) + 1e-9
    # moving -x the -x layer (all zero) reads: the force must be one the loop can drop to 0 within the first step
    assert FieldChoice._field_brake(me, -0.1, 0.0, -v, 0.0, 0.01, 30.0) == pytest.approx(c * step, rel=1e-9)
    for cap in np.linspace(0.1, 35.0, 40):
        full = FieldChoice._field_brake(me, -0.1, 0.0, -v, 0.0, 0.01, 30.0)
        assert min(cap, FieldChoice._field_brake(me, -0.1, 0.0, -v, 0.0, 0.01, 30.0, cap)) == min(cap, full)
