"""Sanding toward a target depth map: fit, law, loop, optimum, CLI (beyond the thesis).

Grids are 4 mm and the optimum's segments 0.1 s to keep the tests fast; the claims
are physical (a disk pad's geometry and Preston's law), not tuned to one fixture.
"""

import math

import numpy as np
import pytest

from robosand.config import Config
from robosand.control.laws import ForceLaw, LawInput
from robosand.removal import Grid
from robosand.depthmap import (FirstOrderForceLoop, ForceLoop, IdealForceLoop, MapAwareLaw, RobustPolySurface,
                             target_from_heights, uniform_target)
from robosand.depthmap.scenarios import bump_scenario, stroke_scenario
from robosand.depthmap.runs import run_mode, run_modes

DX = 4e-3


def fast(cfg):
    return cfg.replace("target", segment=0.1)


def test_robust_fit_recovers_a_polynomial_under_a_bump():
    g = Grid.covering(-0.3, 0.3, -0.3, 0.3, 5e-3)
    X, Y = np.meshgrid(g.x, g.y)
    panel = 1e-3 + 2e-3 * X - 1e-3 * Y + 0.05 * X * X + 0.02 * X * Y - 0.03 * Y * Y  # a curved panel
    bump = 80e-6 * np.exp(-((X - 0.05) ** 2 + (Y + 0.03) ** 2) / (2 * 0.04 ** 2))
    rng = np.random.default_rng(1)
    h = panel + bump + 2e-6 * rng.standard_normal(X.shape)
    fit = RobustPolySurface(order=2).fit(X, Y, h)
    assert np.max(np.abs(fit.predict(X, Y) - panel)) < 1.5e-6  # within the scan noise (2 um)
    ols = np.linalg.lstsq(np.column_stack([X.ravel() ** i * Y.ravel() ** j for i in range(3) for j in range(3 - i)]),
                          h.ravel(), rcond=None)[0]
    basis = lambda x, y: np.column_stack([np.ravel(x) ** i * np.ravel(y) ** j for i in range(3) for j in range(3 - i)])  # noqa: E731
    # plain least squares with a constant term fits the mean exactly: it lifts the nominal by the bump's mean
    # height over the scan (2 pi sigma^2 H / area), and by more under the bump's peak
    lift = float(np.mean(basis(X, Y) @ ols - panel.ravel()))
    assert lift == pytest.approx(2 * math.pi * 0.04 ** 2 * 80e-6 / 0.6 ** 2, rel=0.1)
    px, py = 0.05, -0.03
    peak_panel = 1e-3 + 2e-3 * px - 1e-3 * py + 0.05 * px * px + 0.02 * px * py - 0.03 * py * py
    ols_bias = float((basis(px, py) @ ols)[0]) - peak_panel
    robust_err = abs(float(fit.predict(px, py)) - peak_panel)
    assert ols_bias > 2 * lift and ols_bias > 5 * robust_err  # 7.2 um against 0.7 um here
    tm = target_from_heights(g, h)
    assert tm.max == pytest.approx(80e-6, abs=6e-6)


def test_uniform_target_and_bad_input(cfg):
    from robosand.errors import InputError

    g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-2)
    m = np.zeros(g.shape, bool)
    m[3:5, 3:5] = True
    t = uniform_target(g, 25e-6, m)
    assert t.depth.sum() == pytest.approx(4 * 25e-6)
    with pytest.raises(InputError):
        uniform_target(g, -1.0, m)
    with pytest.raises(InputError):
        target_from_heights(g, np.zeros((2, 2)))


def test_force_loops_follow_the_protocol():
    ideal = IdealForceLoop(600.0)
    lag = FirstOrderForceLoop(0.0625, lambda f: 600.0 - f, dt=0.01)
    assert isinstance(ideal, ForceLoop) and isinstance(lag, ForceLoop)
    assert ideal.step(-3.0) == (0.0, 600.0)
    for _ in range(25):  # 0.25 s = 4 tau: within 2 % of a step (thesis 6.1's settling time)
        f, w = lag.step(20.0)
    assert 0.98 * 20 <= f <= 20.0 and w == pytest.approx(600.0 - f)


def test_coverage_forecasts_hold_the_plans_time():
    from robosand.depthmap import raster_forecast, stroke_forecast

    g = Grid.covering(-0.3, 0.3, -0.3, 0.3, 5e-3)
    # a raster spends 1 / (lane * speed) seconds per m^2 per coverage
    tau = raster_forecast(g, (0.01, -0.02), 0.15, 0.03, 0.15, 2)
    assert tau.sum() == pytest.approx(2 * 0.3 ** 2 / (0.03 * 0.15), rel=1e-9)
    # the stroke x = A sin(2 pi t / P), P = 2 pi A / v: all of its time, most of it near the ends (1 / v)
    st = stroke_forecast(g, 0.2, 0.18, 3)
    P = 2 * math.pi * 0.2 / 0.18
    assert st.sum() == pytest.approx(3 * P, rel=1e-9)
    col = st.sum(axis=0)
    assert col[np.argmin(np.abs(g.x - 0.19))] > 2 * col[np.argmin(np.abs(g.x))]


def test_forecasts_by_direction_split_the_plans_time():
    from robosand.depthmap import raster_forecast, stroke_forecast

    g = Grid.covering(-0.3, 0.3, -0.3, 0.3, 5e-3)
    for cov in (1, 2, 3):
        tot = raster_forecast(g, (0.01, -0.02), 0.15, 0.03, 0.15, cov)
        fc = raster_forecast(g, (0.01, -0.02), 0.15, 0.03, 0.15, cov, by_direction=True)
        assert fc.directions == ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
        np.testing.assert_allclose(fc.total, tot, rtol=1e-12)
        # coverages alternate x lanes (the first), y lanes; each lane direction half of its coverages' time
        x_share = fc.time[:2].sum() / tot.sum()
        assert x_share == pytest.approx(((cov + 1) // 2) / cov, rel=1e-12)
        assert fc.time[0].sum() == pytest.approx(fc.time[1].sum(), rel=1e-12)
    st = stroke_forecast(g, 0.2, 0.18, 3, by_direction=True)
    np.testing.assert_allclose(st.total, stroke_forecast(g, 0.2, 0.18, 3), rtol=1e-12)
    assert len(st.directions) == 2


def test_a_field_on_its_lanes_is_read_along_them_only():
    """A raster's field planned on its lanes (``along_lanes``): the pad centre reads the field only where its lanes
    run, so a field that presses only between the lanes removes nothing (the field read along the lanes is zero),
    where the mass stencil across the lanes would credit it with a sixth of a uniform field's removal; and a
    uniform field removes the same volume either way (the interpolation of a constant is that constant)."""
    from robosand.depthmap import ForceField, raster_forecast

    R, dx = 0.0635, 0.016
    g = Grid(-0.24, -0.24, dx, 31, 31)  # lanes 2 cells apart on cell centres: rows 9, 11, ..., 21
    fc = raster_forecast(g, (0.0, 0.0), 0.096, 2 * dx, 0.15, 1, by_direction=True, lanes=True)
    rows = fc.time[:2].sum(axis=(0, 2))
    lane_rows = np.flatnonzero(rows > 1e-9 * rows.max())
    assert lane_rows.tolist() == list(range(9, 22, 2))
    between = np.zeros((4,) + g.shape)
    between[:2, 10:21:2, :] = 10.0  # 10 N on the rows between the lanes, in the lanes' layers (+x, -x)
    uniform = np.full((4,) + g.shape, 10.0)
    rho = 1e-9
    out = {}
    for along in (False, True):
        F = ForceField(g, fc, R=R, max_force=35.0, along_lanes=along)
        out[along] = (F._forward(F.tau_tot, between, rho), F._forward(F.tau_tot, uniform, rho))
    peak = float(out[True][1].max())
    assert peak > 0
    assert float(np.abs(out[True][0]).max()) <= 1e-12 * peak  # read along its lanes: nothing between them
    # across the lanes the symmetric mass (tau S g + S (tau g)) / 2 reads on each lane (10 + 10) / 6 N from its two
    # neighbouring rows in the first half and nothing in the second: a sixth of a uniform field's 10 N (the pad's
    # footprint spans several lanes, so the ratio holds at the peak)
    assert float(out[False][0].max()) == pytest.approx(peak / 6.0, rel=0.05)
    assert float(out[True][1].sum()) == pytest.approx(float(out[False][1].sum()), rel=1e-9)
    assert float(out[True][1].sum()) * dx * dx == pytest.approx(rho * 10.0 * fc.time.sum() * math.pi * R * R, rel=1e-9)


def test_field_per_direction_follows_a_loop_that_rises_fast_and_falls_slowly():
    """Planned per direction of motion, the field may rise along a lane as fast as the loop rises and
    must fall only as fast as it falls: after the peak the +x layer tails off downstream (to +x), the
    -x layer upstream, mirror images of each other on a symmetric target."""
    from robosand.depthmap.forceloop import LoopResponse
    from robosand.depthmap.forecast import stroke_forecast
    from robosand.depthmap.plan import ForceField

    g = Grid.covering(-0.3, 0.3, -0.08, 0.08, 0.01)
    X, Y = np.meshgrid(g.x, g.y)
    T = 20e-6 * np.exp(-X ** 2 / (2 * 0.04 ** 2)) * (np.abs(Y) < 0.05)
    fc = stroke_forecast(g, 0.25, 0.15, 4, by_direction=True)
    lv = np.linspace(0.0, 35.0, 8)
    resp = LoopResponse(0.0, lv, np.full(8, 400.0), np.full(8, 20.0))  # rises 20x faster than it falls
    cell_time = g.dx / 0.15
    F = ForceField(g, fc, R=0.0635, max_force=35.0, smooth=1e-3, slew_weight=3.0,
                   slew_step=lambda f: resp.fall_rate(f) * cell_time, rise_step=lambda f: resp.rise_rate(f) * cell_time)
    rho = 3e-7
    F.iterate(T, rho, 800)
    j = int(np.argmin(np.abs(g.y)))
    gp, gm = F.g[0][j], F.g[1][j]  # the +x and the -x layer along the stroke
    np.testing.assert_allclose(gp, gm[::-1], atol=0.05 * gp.max())  # mirror images
    fall_step = 20.0 * cell_time
    assert gp.max() > 5.0
    assert np.max(-np.diff(gp)) <= 1.5 * fall_step  # falls along +x no faster than the loop (soft penalty)
    assert np.max(np.diff(gp)) > 3 * fall_step  # rises faster than it may fall
    assert F.layer_for(0.1, 0.01) == 0 and F.layer_for(-0.1, 0.0) == 1 and F.layer_for(0.0, 0.0) == 1


def test_planned_law_respects_the_limits_and_presses_on_the_bump(cfg):
    from robosand.depthmap import raster_forecast

    g = Grid.covering(-0.2, 0.2, -0.2, 0.2, DX)
    X, Y = np.meshgrid(g.x, g.y)
    tm = uniform_target(g, 1.0, np.ones(g.shape, bool))
    tm = type(tm)(g, 40e-6 * np.exp(-(X ** 2 + Y ** 2) / (2 * 0.05 ** 2)))
    sd = cfg.sander
    law = MapAwareLaw(tm, k_p=cfg.material.k_p, R=sd.pad_radius, E=sd.eccentricity, max_force=35.0,
                      force_rate=300.0, forecast=raster_forecast(g, (0, 0), 0.12, 0.03, 0.15, 2))
    prev, seen = 0.0, []
    for i in range(160):  # one lane through the bump's centre, left to right
        x = -0.12 + 0.15 * 0.01 * i
        s = LawInput(dt=0.01, x=x, vx=0.15, v_l=0.15, force=prev, omega=sd.orbit_speed)
        f = law.command(s)
        assert 0.0 <= f <= 35.0 and abs(f - prev) <= 300.0 * 0.01 + 1e-9  # force and rate limits
        law.record(s, f, sd.orbit_speed)
        prev = f
        seen.append((abs(x), f))
    near = max(f for ax, f in seen if ax < 0.02)
    far = max(f for ax, f in seen if ax > 0.1)
    assert near > 2 * far  # the field presses where the bump is, not on its rim


def test_map_aware_law_hovers_at_target_and_presses_where_material_remains(cfg):
    g = Grid.covering(-0.2, 0.2, -0.2, 0.2, DX)
    sd = cfg.sander
    law = MapAwareLaw(uniform_target(g, 20e-6, np.ones(g.shape, bool)), k_p=cfg.material.k_p, R=sd.pad_radius,
                      E=sd.eccentricity, max_force=35.0)
    s = LawInput(dt=0.01, vx=0.15, v_l=0.15, omega=sd.orbit_speed)
    assert isinstance(law, ForceLaw) and law.name == "map-aware"
    f = law.command(s)
    assert f > 0
    zero = MapAwareLaw(uniform_target(g, 0.0, np.ones(g.shape, bool)), k_p=cfg.material.k_p, R=sd.pad_radius,
                       E=sd.eccentricity, max_force=35.0)
    assert zero.command(s) == 0.0


def _default_run(make_scenario):
    """The default scenario at the tests' settings, every mode on the ideal loop."""
    cfg = fast(Config())
    sc = make_scenario(cfg, dx=DX)
    return cfg, sc, run_modes(cfg, sc, ideal=True)


@pytest.fixture(scope="module")
def bump_default():
    return _default_run(bump_scenario)


@pytest.fixture(scope="module")
def bump_closed(bump_default):
    """``closed(mode)``: ``run_mode`` of the default bump without ``--ideal`` (the twin's closed loop of Fig. 6.6 as
    the stack models it), run once per mode for the tests below that read it (deterministic)."""
    cfg, sc, _ = bump_default
    runs = {}

    def closed(mode):
        if mode not in runs:
            runs[mode] = run_mode(cfg, sc, mode, ideal=False)
        return runs[mode]

    return closed


def test_bump_map_aware_beats_constant_force_tenfold(bump_default):
    cfg, sc, res = bump_default
    ma, cf = res["map-aware"].metrics, res["constant-force"].metrics
    assert ma["rms_error_m"] <= cf["rms_error_m"] / 10
    # constant force takes the peak off only by sanding the whole raster about the bump's height deep
    assert cf["oversand_max_m"] >= 0.8 * 50e-6
    # the map-aware law never over-sands by much more than its tolerance (plus the force-rate limit)
    assert ma["oversand_max_m"] <= cfg.target.tolerance + 1e-6
    assert ma["max_force_n"] <= cfg.target.max_force + 1e-9
    # the incremental map equals the batch removal map of the actual forces
    assert res["map-aware"].info["incremental_vs_batch_max_m"] < 1e-12


def test_bump_optimum_bounds_every_mode(bump_default):
    cfg, sc, res = bump_default
    opt = res["optimum"].metrics["rms_error_m"]
    for m, r in res.items():
        assert r.metrics["rms_error_m"] >= opt * 0.98, m


def test_bump_map_aware_within_twice_the_optimum(bump_default):
    _, _, res = bump_default
    assert res["map-aware"].metrics["rms_over_optimum"] <= 2.0


def first_order(cfg):
    """The first-order stand-in for a force loop's bandwidth (tau = 0.25 s settling / 4)."""
    from robosand.rpm import RpmModel

    rpm = RpmModel(cfg.twin.sander.free_rpm, -cfg.twin.sander.rpm_drop_per_n)
    tau = cfg.controller.settling_target / 4  # 6.1: settling within 2 % takes 4 time constants of a first-order lag
    return FirstOrderForceLoop(tau, lambda f: float(rpm.omega(f)), 1.0 / cfg.target.rate)


@pytest.mark.parametrize("height,sigma,at,k_p", [(30e-6, 0.045, (0.03, -0.02), 1.0e-9),
                                                 (70e-6, 0.07, (-0.01, 0.02), 1.8e-9)])
def test_other_bumps_and_k_p_with_the_first_order_loop(height, sigma, at, k_p):
    cfg = fast(Config()).replace("material", k_p=k_p)
    sc = bump_scenario(cfg, height=height, sigma=sigma, at=at, dx=DX)
    res = {m: run_mode(cfg, sc, m, loop=first_order(cfg)) for m in ("constant-force", "map-aware")}
    assert res["map-aware"].info["loop"] == "FirstOrderForceLoop"
    assert res["map-aware"].metrics["rms_error_m"] <= res["constant-force"].metrics["rms_error_m"] / 10
    assert res["map-aware"].metrics["oversand_max_m"] <= cfg.target.tolerance + 2e-6


def test_loop_response_measures_lag_and_the_slew_of_the_twins_depth_limits():
    """The twin's loop slews at what its push-depth limits drive through the slow SEA pole:
    up at (K d_max - f) / tau_1, down at (f - K d_min) / tau_1 (first-order dominant pole) wherever a
    full step saturates the command (within ~25 N of the end it is headed for, at the twin's gains);
    a first-order lag has lag tau; an ideal loop is unlimited."""
    from robosand.twin.cell import twin_force_loop as TwinForceLoop
    from robosand.depthmap.forceloop import measure_response

    for d_min, d_max in ((-0.01, 0.03), (-0.02, 0.03)):
        cfg = Config().replace("controller", d_min=d_min, d_max=d_max)
        K, t1 = cfg.plant.stiffness, cfg.plant.tau_1
        r = measure_response(TwinForceLoop(cfg, 0.01), 35.0, 0.01)
        assert r.limited
        for f in (10.0, 20.0):
            assert float(r.rise_rate(f)) == pytest.approx((K * d_max - f) / t1, rel=0.15)
            assert float(r.fall_rate(f)) == pytest.approx((f - K * d_min) / t1, rel=0.15)
        assert r.lag < 0.02  # the rate feed-forward follows ramps
        # the fastest fall from the top to 10 N takes the exponential's time, tau_1 ln((35 - Kd)/(10 - Kd))
        t = float(r.fall_time(10.0))
        assert t == pytest.approx(t1 * math.log((35 - K * d_min) / (10 - K * d_min)), rel=0.15)
        assert float(r.fall_level(t)) == pytest.approx(10.0, abs=0.5)
    fo = measure_response(FirstOrderForceLoop(0.0625, lambda f: 600.0, dt=0.01), 35.0, 0.01)
    assert fo.lag == pytest.approx(0.0625, rel=0.1)
    assert not measure_response(IdealForceLoop(600.0), 35.0, 0.01).limited


def test_map_aware_reference_never_outruns_a_slewing_loop(bump_default, bump_closed):
    """On a closed loop the law commands only what the loop it knows can follow (the stack's model of its
    loop, here run as the loop itself), so it tracks its reference."""
    from robosand.depthmap.forceloop import ClosedForceLoop, measure_response

    cfg, sc, _ = bump_default
    r = bump_closed("map-aware")
    assert r.info["slew_limited"]
    resp = measure_response(ClosedForceLoop.from_knowledge(cfg, None, 0.01), cfg.target.max_force, 0.01)
    dfr = np.diff(r.force_ref) / 0.01
    lvl = r.force_ref[:-1]
    assert np.all(dfr <= resp.rise_rate(lvl) * (1 + 1e-9) + 1e-9)
    assert np.all(-dfr <= resp.fall_rate(lvl) * (1 + 1e-9) + 1e-9)
    e = r.force - r.force_ref
    assert float(np.sqrt(np.mean(e * e))) <= 1.0  # the operator loop's tracking target (1 N)


def test_bump_with_the_twin_force_loop_beats_constant_force_tenfold(bump_closed):
    """Without --ideal the twin's closed loop of Fig. 6.6 (FF + PI on the SEA plant at 1 kHz) is in the loop."""
    res = {m: bump_closed(m) for m in ("constant-force", "map-aware")}
    assert res["map-aware"].info["loop"] == "ClosedForceLoop"
    assert res["map-aware"].metrics["rms_error_m"] <= res["constant-force"].metrics["rms_error_m"] / 10


def test_bump_with_the_twin_force_loop_within_twice_the_optimum(bump_default, bump_closed):
    """The 2x target under the twin's closed loop, which slews (35 N takes about 1 s to unload)."""
    cfg, sc, res = bump_default
    ma = bump_closed("map-aware")
    assert ma.metrics["rms_error_m"] <= 2.0 * res["optimum"].metrics["rms_error_m"]


def test_slew_limited_optimum_respects_the_loops_rates(bump_default, bump_closed):
    """The yardstick for a loop that slews: its rates, fitted to the measured response, are the saturating
    first-order physics (a_r = K d_max / tau_1, a_f = -K d_min / tau_1, b = 1 / tau_1); the forces obey them
    between segments; more constraints can only cost (>= the optimum), and an unlimited loop's is the optimum."""
    from robosand.depthmap.forceloop import ideal_response, measure_response
    from robosand.twin.cell import twin_force_loop as TwinForceLoop
    from robosand.depthmap.optimum import affine_rates

    cfg, sc, res = bump_default
    c, pl = cfg.controller, cfg.plant
    resp = measure_response(TwinForceLoop(cfg, 0.01), cfg.target.max_force, 0.01)
    ar, br, af, bf = affine_rates(resp, cfg.target.max_force)
    assert ar == pytest.approx(pl.stiffness * c.d_max / pl.tau_1, rel=0.05)
    assert af == pytest.approx(-pl.stiffness * c.d_min / pl.tau_1, rel=0.05)
    assert br == pytest.approx(1 / pl.tau_1, rel=0.05) and bf == pytest.approx(1 / pl.tau_1, rel=0.05)
    r = run_mode(cfg, sc, "optimum-loop", ideal=False)
    seg = r.info["segment_s"]
    fs = r.force_ref[::int(round(seg / 0.01))]
    up, dn = np.diff(fs), -np.diff(fs)
    assert np.all(up <= seg * (ar - br * fs[:-1]) + 1e-3) and np.all(dn <= seg * (af + bf * fs[:-1]) + 1e-3)
    opt = res["optimum"].metrics["rms_error_m"]
    assert r.metrics["rms_error_m"] >= opt * 0.999
    # the map-aware law under that loop is measured against it (bench/target.py); here only that it is a bound
    ma = bump_closed("map-aware")
    assert ma.metrics["rms_error_m"] >= 0.98 * r.metrics["rms_error_m"]
    from robosand.depthmap.forceloop import LoopResponse
    from robosand.depthmap.optimum import slew_limited_optimum
    from robosand.removal import removal_map

    # a loop that slews far faster than any step the optimum takes (35 N per tick): the rows are there but
    # never bind, so the same optimum comes out of the constrained QP
    p, sd = sc.path, cfg.sander
    lv = np.linspace(0.0, cfg.target.max_force, 8)
    fast_loop = LoopResponse(0.0, lv, np.full(8, 1e5), np.full(8, 1e5))
    assert fast_loop.limited
    f, info = slew_limited_optimum(sc.grid, sc.target.depth, sc.swept, p.t, p.xy, sd.orbit_speed, cfg.material.k_p,
                                   sd.pad_radius, sd.eccentricity, cfg.target.max_force, fast_loop, cfg.target.segment)
    assert "rates" in info  # the constrained problem was solved, not the unconstrained one
    d = removal_map(sc.grid, p.t, p.xy, f, sd.orbit_speed, cfg.material.k_p, sd.pad_radius, sd.eccentricity)
    e = (d - sc.target.depth)[sc.swept]
    assert float(np.sqrt(np.mean(e * e))) == pytest.approx(opt, rel=1e-3)
    # and an ideal loop's is the optimum itself
    f0, _ = slew_limited_optimum(sc.grid, sc.target.depth, sc.swept, p.t, p.xy, sd.orbit_speed, cfg.material.k_p,
                                 sd.pad_radius, sd.eccentricity, cfg.target.max_force, ideal_response(35.0),
                                 cfg.target.segment)
    np.testing.assert_allclose(f0, res["optimum"].force, atol=1e-9)


@pytest.fixture(scope="module")
def stroke_default():
    return _default_run(stroke_scenario)


def test_stroke_map_aware_no_worse_than_constant_mrr(stroke_default):
    _, _, res = stroke_default
    assert res["map-aware"].metrics["rms_error_m"] <= res["constant-mrr"].metrics["rms_error_m"]


def test_stroke_end_deficit_is_geometric(stroke_default):
    # thesis 7.1: the ends are under-sanded; even the optimum leaves most of the rim of the band
    _, sc, res = stroke_default
    for r in res.values():
        assert r.metrics["residual_max_m"] >= 0.6 * 25e-6


def test_stroke_map_aware_within_ten_percent_of_optimum(stroke_default):
    _, _, res = stroke_default
    assert res["map-aware"].metrics["rms_over_optimum"] <= 1.10


def test_stroke_with_the_twin_force_loop_within_ten_percent_of_optimum(stroke_default):
    """The stroke's target under the twin's loop that slews: the field's slew steps use the time the pad
    takes across each cell (it dwells at the turnarounds, where the force has time to change)."""
    cfg, sc, res = stroke_default
    ma = run_mode(cfg, sc, "map-aware", ideal=False)
    assert ma.metrics["rms_error_m"] <= 1.10 * res["optimum"].metrics["rms_error_m"]
    assert ma.metrics["rms_error_m"] <= res["constant-mrr"].metrics["rms_error_m"]


def test_stroke_first_order_loop_no_worse_than_constant_mrr():
    cfg = fast(Config()).replace("material", k_p=1.1e-9)
    sc = stroke_scenario(cfg, dx=DX, periods=2)
    ma = run_mode(cfg, sc, "map-aware", loop=first_order(cfg))
    mrr = run_mode(cfg, sc, "constant-mrr", loop=first_order(cfg))
    assert ma.metrics["rms_error_m"] <= mrr.metrics["rms_error_m"]
    # and with the twin's closed loop
    ma = run_mode(cfg, sc, "map-aware", ideal=False)
    mrr = run_mode(cfg, sc, "constant-mrr", ideal=False)
    assert ma.metrics["rms_error_m"] <= mrr.metrics["rms_error_m"]


def test_cli_target_json_and_maps(run_cli, tmp_path):
    import json

    f = tmp_path / "m.npz"
    code, out, err = run_cli("simulate", "target", "--scenario", "stroke", "--ideal", "--periods", "1", "--grid", "6mm",
                             "--mode", "map-aware", "--mode", "constant-mrr", "--json", "--save-maps", f)
    assert code == 0, err
    d = json.loads(out)
    assert set(d["metrics"]) == {"map-aware", "constant-mrr"}
    assert {"rms_error_m", "residual_max_m", "oversand_max_m", "max_force_n"} <= set(d["metrics"]["map-aware"])
    z = np.load(f)
    assert {"x", "y", "depth", "target"} <= set(z.files) and z["depth"].shape == (z["y"].size, z["x"].size)
    code, out, err = run_cli("simulate", "target", "--scenario", "bump", "--bump-at", "nonsense")
    assert code == 2 and "--bump-at" in err and "Traceback" not in err


def _scan_files(tmp_path, noise=2e-6, seed=3):
    """A curved panel with a 40 um Bondo bump (sigma 50 mm) at (20, -10) mm, scanned every 2 mm with noise,
    and its CAD surface (the panel alone), as PLY point clouds."""
    from robosand.perception.io import Cloud, write_cloud

    rng = np.random.default_rng(seed)
    X, Y = np.meshgrid(np.arange(-0.3, 0.3, 2e-3), np.arange(-0.25, 0.25, 2e-3))
    panel = 2e-3 * X - 1e-3 * Y + 0.05 * X * X - 0.03 * Y * Y
    bump = 40e-6 * np.exp(-((X - 0.02) ** 2 + (Y + 0.01) ** 2) / (2 * 0.05 ** 2))
    scan, cad = tmp_path / "scan.ply", tmp_path / "cad.ply"
    z = panel + bump + rng.normal(0.0, noise, X.shape)
    write_cloud(scan, Cloud(np.column_stack([X.ravel(), Y.ravel(), z.ravel()])))
    write_cloud(cad, Cloud(np.column_stack([X.ravel(), Y.ravel(), panel.ravel()])))
    return scan, cad


def test_heights_on_grid_is_the_mean_per_cell():
    from robosand.depthmap.maps import heights_on_grid

    g = Grid(0.0, 0.0, 0.01, 3, 2)
    pts = np.array([[0.0, 0.0, 1.0], [0.004, -0.004, 3.0], [0.02, 0.01, 5.0], [0.5, 0.5, 9.0], [np.nan, 0.0, 1.0]])
    h = heights_on_grid(g, pts)
    assert h[0, 0] == pytest.approx(2.0) and h[1, 2] == pytest.approx(5.0)  # off-grid and NaN points skipped
    assert np.isnan(h[0, 1]) and np.isnan(h[1, 0])


def test_scan_scenario_recovers_the_bump_and_sands_it(tmp_path):
    """From a noisy scan: the target is the bump (against the CAD surface, or a robust fit), the raster covers
    it, and the map-aware law beats constant force tenfold."""
    from robosand.depthmap.scenarios import scan_scenario

    cfg = fast(Config())
    scan, cad = _scan_files(tmp_path)
    for nominal, tol in ((cad, 0.01), (None, 0.05)):
        sc = scan_scenario(cfg, scan, nominal=nominal, dx=DX)
        X, Y = np.meshgrid(sc.grid.x, sc.grid.y)
        true = 40e-6 * np.exp(-((X - 0.02) ** 2 + (Y + 0.01) ** 2) / (2 * 0.05 ** 2))
        err = (sc.target.depth - true)[sc.swept]
        assert float(np.sqrt(np.mean(err ** 2))) <= tol * 40e-6  # the scan's noise is smoothed out of the target
        cx, cy = sc.info["raster_center_m"]
        assert abs(cx - 0.02) < 0.01 and abs(cy + 0.01) < 0.01  # the raster is centred on the repair
        assert 2.5 * 0.05 <= sc.info["raster_half_m"] <= 3.2 * 0.05  # and covers it (2 % of its height)
    res = {m: run_mode(cfg, sc, m) for m in ("constant-force", "map-aware")}
    assert res["map-aware"].metrics["rms_error_m"] <= res["constant-force"].metrics["rms_error_m"] / 10


def test_cli_scan_scenario_bad_input_one_line(run_cli, tmp_path):
    code, out, err = run_cli("simulate", "target", "--scenario", "scan")
    assert code == 2 and "--scan" in err and "Traceback" not in err
    code, out, err = run_cli("simulate", "target", "--scenario", "scan", "--scan", tmp_path / "none.ply")
    assert code == 2 and "none.ply" in err and "Traceback" not in err
    flat = tmp_path / "flat.npy"
    X, Y = np.meshgrid(np.linspace(-0.1, 0.1, 50), np.linspace(-0.1, 0.1, 50))
    np.save(flat, np.column_stack([X.ravel(), Y.ravel(), 0.01 * X.ravel()]))  # a plane: nothing to sand
    code, out, err = run_cli("simulate", "target", "--scenario", "scan", "--scan", flat, "--nominal", flat)
    assert code == 2 and "nothing stands above" in err


def test_errors_name_the_parameter_or_the_callers_option():
    """Library errors name the parameter (``passes``, ``mode``); ``simulate target`` passes its options."""
    from robosand.cli.simulate_target import OPTIONS
    from robosand.errors import InputError

    cfg = Config()
    with pytest.raises(InputError, match=r"^passes: expected a whole number >= 1, got 0$"):
        bump_scenario(cfg, passes=0)
    with pytest.raises(InputError, match=r"^--passes: expected a whole number"):
        bump_scenario(cfg, passes=0, names=OPTIONS)
    with pytest.raises(InputError, match=r"^--target: must be a depth >= 0"):
        stroke_scenario(cfg, depth=-1e-6, names=OPTIONS)
    sc = stroke_scenario(cfg, dx=4e-3, periods=0.25)
    with pytest.raises(InputError, match=r"^mode: expected one of constant-force, constant-mrr, map-aware, optimum, "
                                         r"optimum-loop, got 'fast'$"):
        run_mode(cfg, sc, "fast")


@pytest.mark.parametrize("ideal", [True, False], ids=["ideal", "model-loop"])
def test_the_plans_chosen_count_is_handed_to_the_law_bit_for_bit(ideal):
    """A flat raster's count is chosen by planning the map-aware law on each candidate count (plan_coverages); the
    chosen count's planned law is handed to the run (TargetScenario.plan_law) instead of being planned again. The run
    on the handed plan is the run of a law built and planned afresh, to the last bit (forces, orbit speeds, depth),
    on the ideal loop and on the stack's model of its loop (whose slew limits the count's plans measured at the tick
    the run steps)."""
    import dataclasses

    from robosand.profile import knowledge

    cfg = Config()
    know = knowledge(None, cfg)
    sc = bump_scenario(cfg, sigma=0.02, dx=0.008, know=know, ideal=ideal)  # a small bump, coarse cells: 5 s of CPU
    assert sc.plan_law["plan"]["coverages"] == sc.info["coverages"] == sc.info["coverage_plan"]["coverages"]
    fresh = dataclasses.replace(sc, plan_law=None)
    a = run_mode(cfg, sc, "map-aware", ideal=ideal, know=know)
    assert sc.plan_law["law"] is None  # taken (and spent: a second run plans its own)
    b = run_mode(cfg, fresh, "map-aware", ideal=ideal, know=know)
    for k in ("force", "force_ref", "omega", "depth"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.metrics == b.metrics
