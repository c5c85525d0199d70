"""Thesis 6.1-6.2: FF + PI design, the discrete controller, the MRR force law, the closed loop."""

import math
import time

import numpy as np
import pytest

from robosand.config import Config
from robosand.control import ForceController, MrrLaw, mrr_force
from robosand.control.design import closed_loop, design_controller, settling_overshoot, step_metrics
from robosand.model import depth_per_pass, force_for_depth
from robosand.twin.plant import SeaPlant, sweep_data
from robosand.rpm import RpmModel


@pytest.fixture(scope="module")
def twin_design():
    cfg = Config()
    p = SeaPlant(cfg)
    return cfg, p, design_controller(p.num, p.den, settling=0.25, band=cfg.controller.settling_band)


def test_feedforward_only_is_slow_and_p_gain_reaches_a_quarter_second(twin_design):
    cfg, p, d = twin_design
    band = cfg.controller.settling_band
    assert d.k_ff == pytest.approx(1 / p.dcgain)           # Eq. 6.1
    # FF alone: the slow pole tau_1 dominates, T_s ~ tau_1 ln(1/band) = 5.39 s (measured 5.41 s; 2 %)
    tau_1 = cfg.plant.tau_1
    assert d.ff_settling_time_s == pytest.approx(tau_1 * math.log(1 / band), rel=0.02)
    # K_P: the theoretical settling ln(1/band) / min|Re p| of the P loop's poles (roots of D + K_P N,
    # computed here) meets the 0.25 s target at the chosen gain and misses it 1 % below
    def ts_theory(k):
        poles = np.roots(np.polyadd(p.den, k * np.asarray(p.num)))
        return math.log(1 / band) / np.min(-poles.real)
    assert ts_theory(d.k_p_gain) == pytest.approx(0.25, rel=1e-6)
    assert ts_theory(0.99 * d.k_p_gain) > 0.25
    # the thesis's K_P = 18 K_ff: measured 17.24 on the twin's tau_1 = 1.8 s and 5 % band (margin 5 %)
    assert d.k_p_gain_normalized == pytest.approx(18, rel=0.05)
    # the step response of FF + P: "about a quarter of a second" (Fig. 6.4); measured 0.268 s (margin 10 %)
    assert d.p_settling_time_s == pytest.approx(0.25, rel=0.10)
    assert d.p_overshoot_percent < 0.5                       # 6.1: all poles real, no overshoot
    num, den = closed_loop(p.num, p.den, d.k_ff, d.k_p_gain, 0.0)
    assert np.all(np.abs(np.roots(den).imag) < 1e-9)         # "all poles are on the real axis"
    num, den = closed_loop(p.num, p.den, d.k_ff, d.k_p_gain, d.k_i_gain)
    assert len(den) - 1 == 4                                 # "the resulting system is fourth order"


def test_closed_loop_is_the_loop_of_fig_6_2(twin_design):
    """control.feedback's closed loop against the polynomials of (K_ff + C) G / (1 + C G), written out."""
    cfg, p, d = twin_design
    N, D = np.asarray(p.num, float), np.asarray(p.den, float)
    for kp, ki, a in ((d.k_p_gain, d.k_i_gain, 1.0), (3 * d.k_ff, 0.0, 0.5), (18 * d.k_ff, 15 * d.k_ff, 2.0)):
        num, den = closed_loop(N, D, d.k_ff, kp, ki, a)
        if ki == 0.0:
            want_num, want_den = (d.k_ff + kp) * a * N, np.polyadd(D, kp * a * N)
        else:  # multiply through by s: ((K_ff + K_P) s + K_I) N / (s D + (K_P s + K_I) N)
            want_num = np.polymul([d.k_ff + kp, ki], a * N)
            want_den = np.polyadd(np.polymul(D, [1.0, 0.0]), np.polymul([kp, ki], a * N))
        scale = want_den[0] / den[0]
        assert np.allclose(num * scale, want_num, rtol=1e-9, atol=0)
        assert np.allclose(den * scale, want_den, rtol=1e-9, atol=0)


def test_k_i_minimizes_the_worst_settling_over_the_scaled_plants(twin_design):
    """Fig. 6.5: no K_I on an independent grid beats the designed one's worst case by more than 2 %."""
    cfg, p, d = twin_design
    band, scales = cfg.controller.settling_band, cfg.controller.scales

    def worst(k_i_gain):
        return max(step_metrics(*closed_loop(p.num, p.den, d.k_ff, d.k_p_gain, k_i_gain, a), band)[0]
                   for a in scales)

    designed = worst(d.k_i_gain)
    assert designed == pytest.approx(max(r["settling_time_s"] for r in d.robustness), rel=1e-9)
    grid = np.linspace(2.0, 38.0, 10) * d.k_ff
    best = min(worst(g) for g in grid)
    assert designed <= 1.02 * best
    # the thesis's K_I = 15 K_ff on this twin: 0.76 s at 1 x G, slower than the designed gains' 0.22 s
    ts15, _, _, _ = step_metrics(*closed_loop(p.num, p.den, d.k_ff, 18 * d.k_ff, 15 * d.k_ff), band)
    assert ts15 == pytest.approx(0.76, abs=0.02)
    assert worst(15 * d.k_ff) > designed


def test_the_k_i_search_fast_path_agrees_with_python_control(twin_design):
    """fast_step_metrics (zero-order-hold recursion) against control.step_response + step_info."""
    from robosand.control.design import fast_step_metrics

    cfg, p, d = twin_design
    for kp_n, ki_n, a, band in ((17.2, 10.5, 1.0, 0.05), (18, 15, 0.5, 0.05), (5, 2, 2.0, 0.02), (30, 40, 1.5, 0.05)):
        cl = closed_loop(p.num, p.den, d.k_ff, kp_n * d.k_ff, ki_n * d.k_ff, a)
        ts, os_, t, _ = step_metrics(*cl, band)
        fts, fos, _, _ = fast_step_metrics(*cl, band)
        assert fts == pytest.approx(ts, abs=1.01 * (t[1] - t[0]))   # within one sample of the grid
        assert fos == pytest.approx(os_, abs=1e-3)


def test_integral_removes_the_steady_state_error_of_mis_scaled_plants(twin_design):
    cfg, p, d = twin_design
    band = cfg.controller.settling_band
    for a in (0.5, 2.0):
        num, den = closed_loop(p.num, p.den, d.k_ff, d.k_p_gain, 0.0, a)
        assert abs(num[-1] / den[-1] - 1) > 0.02             # FF + P alone leaves an error on a scaled plant
        ts, os_, t, y = step_metrics(*closed_loop(p.num, p.den, d.k_ff, d.k_p_gain, d.k_i_gain, a), band, t_end=6.0)
        assert ts <= 1.5                                      # 6.1: errors corrected within about 1.5 s
        assert abs(y[-1] - 1) < 0.01                          # and the integral drives them to zero
        assert os_ < 30
    worst = max(r["settling_time_s"] for r in d.robustness)
    assert worst <= 1.2                                       # 6.1: worst case about one second (measured 0.46 s)
    assert all(r["stable"] for r in d.robustness)


def _true_plant_step(cfg, design, t_end=3.0, limits=True, f0=15.0, f1=20.0):
    """The designed gains in the discrete controller on the twin's true plant: a force step f0 -> f1.

    Returns the settling time and the overshoot in percent of the step.
    """
    from robosand.closedloop import run_force_loop

    dt = 1.0 / cfg.controller.rate
    kw = dict(d_min=cfg.controller.d_min, d_max=cfg.controller.d_max) if limits else {}
    ctrl = design.controller(dt, **kw)
    plant = SeaPlant(cfg).discrete(dt)
    n = int(t_end / dt)
    f, _, _ = run_force_loop(ctrl, plant, np.full(n, f1), f0=f0)
    return settling_overshoot(np.arange(n) * dt, f - f0, f1 - f0, cfg.controller.settling_band)


@pytest.mark.parametrize("plant_values,seeds", [
    ({}, (0, 1, 2)),
    ({"stiffness": 9000.0, "tau_1": 1.1}, (3,)),   # a stiffer, faster arm
    ({"stiffness": 2000.0, "tau_1": 2.6}, (4,)),   # a softer, slower arm
])
def test_gains_from_an_identified_model_hold_on_the_true_plant(plant_values, seeds):
    from robosand.identification.plant import identify_plant

    cfg = Config().replace("plant", **plant_values) if plant_values else Config()
    for seed in seeds:
        s = sweep_data(cfg, np.random.default_rng(seed), duration=60.0)
        r = identify_plant(s.t, s.d, s.force, s.t[1] - s.t[0])
        assert r.fit_percent >= 90
        d = design_controller(r.num, r.den, settling=0.25, band=cfg.controller.settling_band)
        ts, os_ = _true_plant_step(cfg, d)
        assert ts <= 1.2 and os_ <= 30, (plant_values, seed, ts, os_)   # target: <= 1.2 s, <= 30 %
        ts, os_ = _true_plant_step(cfg, d, f0=0.0, f1=20.0)            # from contact: saturates d_max
        assert ts <= 1.2 and os_ <= 30, (plant_values, seed, ts, os_)


def test_discrete_controller_matches_the_continuous_design(twin_design):
    cfg, p, d = twin_design
    ts, os_ = _true_plant_step(cfg, d, limits=False, f0=0.0, f1=20.0)
    assert ts == pytest.approx(d.settling_time_s, rel=0.1, abs=0.02)
    assert os_ == pytest.approx(d.overshoot_percent, abs=1.0)


def test_controller_law_limits_and_antiwindup():
    c = ForceController(k_ff=1e-3, k_p_gain=2e-3, k_i_gain=1e-2, dt=1e-3, d_min=0.0, d_max=0.01)
    # the law of Fig. 6.2, one step: K_ff f_ref + K_P e + K_I e dt
    assert c.step(5.0, 3.0) == pytest.approx(1e-3 * 5 + 2e-3 * 2 + 1e-2 * 2 * 1e-3)
    c.reset()
    for _ in range(5000):  # a force that never comes: saturated at d_max
        d = c.step(100.0, 0.0)
    assert d == 0.01 and c.saturated
    assert c.integral == 0.0  # conditional integration: nothing wound up while saturated
    # no windup: as soon as the force is reached the output leaves the limit
    assert c.step(100.0, 100.0) < 0.01 * 1.0001 and c.step(8.0, 8.0) == pytest.approx(8e-3, rel=1e-6)
    b = ForceController(1e-3, 2e-3, 1e-2, 1e-3, d_min=0.0, d_max=0.01, antiwindup="backcalc")
    for _ in range(5000):
        b.step(100.0, 0.0)
    plain = 100.0 * 5.0  # what sum(e) dt would be without anti-windup
    assert b.integral < 0.1 * plain


def test_controller_step_is_cheap():
    c = ForceController(2.5e-4, 4e-3, 2.5e-3, 1e-3, d_min=-0.01, d_max=0.03)
    step = c.step
    n = 100_000
    t0 = time.perf_counter()
    for k in range(n):
        step(20.0, 19.5)
    per = (time.perf_counter() - t0) / n
    assert per < 20e-6  # target: well under 20 us per step (a 1 kHz loop in Python)


def test_mrr_force_is_the_fixed_point_of_eq_3_19_at_the_model_rpm(cfg):
    sd, kp = cfg.sander, cfg.material.k_p
    rpm = RpmModel(6100.0, -12.0)
    v = np.linspace(0.0, 0.18, 19)
    h = 5e-6
    f = mrr_force(h, v, rpm, cfg, f_max=1e3)
    # Eq. 3.18 (simple speed) at omega_m = rpm(f) gives back the depth per pass
    got = depth_per_pass(f[1:], v[1:], rpm.omega(f[1:]), kp, sd.pad_radius, sd.eccentricity, exact=False)
    assert np.allclose(got, h, rtol=1e-10)
    assert f[0] == 0.0  # v_l -> 0: no force keeps a depth per pass
    assert mrr_force(h, 1e-12, rpm, cfg) == pytest.approx(0.0, abs=1e-6)
    # a sander that slows under load needs more force than Eq. 3.19 at its free speed
    free = force_for_depth(h, v[1:], rpm.omega(0.0), kp, sd.pad_radius, sd.eccentricity, exact=False)
    assert np.all(f[1:] > free)
    # scalar path agrees with the vectorized one
    assert mrr_force(h, 0.09, rpm, cfg, f_max=1e3) == pytest.approx(float(f[9]), rel=1e-12)


def test_mrr_force_clamps_and_handles_a_stalling_sander(cfg):
    rpm = RpmModel(6100.0, -12.0)
    assert mrr_force(5e-6, 0.18, rpm, cfg, f_max=10.0) == 10.0
    stall = RpmModel(300.0, -100.0)  # stalls at 3 N: no equilibrium for a large depth
    assert mrr_force(1e-3, 0.18, stall, cfg, f_max=50.0) == 50.0
    flat = RpmModel(5946.0, 0.0)     # constant rpm: exactly Eq. 3.19 x area
    sd = cfg.sander
    assert mrr_force(5e-6, 0.1, flat, cfg) == pytest.approx(
        float(force_for_depth(5e-6, 0.1, 5946 * math.pi / 30, cfg.material.k_p, sd.pad_radius, sd.eccentricity,
                              exact=False)), rel=1e-12)
    law = MrrLaw(rpm, cfg.material.k_p, sd.pad_radius, sd.eccentricity, f_max=60.0)
    assert law(5e-6, -0.1) == law(5e-6, 0.1)  # speed, not velocity


def test_the_old_gain_keywords_work_one_release_with_a_warning():
    new = ForceController(1e-3, k_p_gain=2e-3, k_i_gain=1e-2, dt=1e-3)
    with pytest.warns(DeprecationWarning, match="k_p_gain"):
        old = ForceController(1e-3, k_p=2e-3, k_i=1e-2, dt=1e-3)
    assert old.step(5.0, 3.0) == new.step(5.0, 3.0) == pytest.approx(1e-3 * 5 + 2e-3 * 2 + 1e-2 * 2e-3)
    with pytest.warns(DeprecationWarning):
        assert old.k_p == 2e-3 and old.k_i == 1e-2
    with pytest.raises(TypeError):
        ForceController(1e-3, 2e-3, 1e-2, 1e-3, k_p=2e-3)
