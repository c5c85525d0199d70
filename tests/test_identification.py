"""Thesis 5.1, 5.2, 6.3: ARX + bilinear transform, rpm(f), normalization offsets."""

import numpy as np
import pytest

from robosand.config import Config
from robosand.identification.arx import ArxModel, d2c_tustin, fit_percent, select_order, simulate_continuous
from robosand.identification.normalization import fit_normalization
from robosand.identification.plant import identify_plant
from robosand.identification.rpm import fit_rpm, lowpass_first_order
from robosand.twin.plant import DiscretePlant, SeaPlant, normalization_data, rpm_log_data, sweep_data


@pytest.mark.parametrize("num,den,dt", [
    ([4000 * 250 * 100 / 1.8], np.poly([-1 / 1.8, -100, -250]), 0.002),
    ([2.0, 3.0], [1.0, 5.0, 6.0], 0.01),
    ([1.0, 0.5, 2.0], [1.0, 3.0, 3.0, 1.0], 0.05),
])
def test_tustin_round_trip(num, den, dt):
    import control

    gz = control.sample_system(control.tf(list(num), list(den)), dt, method="tustin")
    nz, dz = np.ravel(gz.num[0][0]), np.ravel(gz.den[0][0])
    ns, ds = d2c_tustin(nz, dz, dt)
    # the bilinear transform is a bijection: the same polynomials come back (den monic)
    n0 = np.trim_zeros(np.asarray(num, float), "f") / den[0]
    assert np.allclose(ds, np.asarray(den, float) / den[0], rtol=1e-6, atol=1e-9 * np.max(np.abs(ds)))
    assert np.allclose(ns[-n0.size:], n0, rtol=1e-6)
    assert np.allclose(ns[:-n0.size], 0.0, atol=1e-6 * np.max(np.abs(n0)))
    # and back to discrete again
    g2 = control.sample_system(control.tf(ns.tolist(), ds.tolist()), dt, method="tustin")
    assert np.allclose(np.ravel(g2.den[0][0]), dz, rtol=1e-8, atol=1e-10)


def test_arx_least_squares_is_exact_without_noise():
    # a discrete system that is exactly ARX(2, 2): least squares recovers it
    rng = np.random.default_rng(1)
    u = rng.standard_normal(2000)
    from scipy import signal

    num, den = [0.0, 0.5, -0.2], [1.0, -1.2, 0.5]
    y = signal.lfilter(num, den, u)
    m = ArxModel(2, 2, method="ls", center=False, strictly_proper=False).fit(u, y, 0.01)
    assert np.allclose(m.den_, den, atol=1e-9)
    assert np.allclose(m.num_, num, atol=1e-9)
    assert m.fit_percent_ == pytest.approx(100.0, abs=1e-6)
    # a system with no gain at Nyquist (B(-1) = 0) is recovered exactly under the constraint too
    num2 = [0.0, 0.3, 0.3]
    y2 = signal.lfilter(num2, den, u)
    m2 = ArxModel(2, 2, method="ls", center=False).fit(u, y2, 0.01)
    assert np.allclose(m2.num_, num2, atol=1e-9) and np.allclose(m2.den_, den, atol=1e-9)
    ns, ds = m2.to_continuous()
    assert ns.size < ds.size  # strictly proper after the bilinear transform


@pytest.fixture(scope="module")
def sweeps():
    cfg = Config()
    return cfg, [sweep_data(cfg, np.random.default_rng(s), duration=60.0) for s in (0, 1)]


def test_identified_plant_has_the_twins_dc_gain_and_fits_the_sweep(sweeps):
    cfg, data = sweeps
    true = SeaPlant(cfg).dcgain
    for s in data:
        r = identify_plant(s.t, s.d, s.force, s.t[1] - s.t[0])
        assert r.dc_gain == pytest.approx(true, rel=0.03)  # target: DC gain within 3 %
        assert r.fit_percent >= 95.0                         # target: fit >= 95 % on noisy sweeps
        # the dominant (slow SEA) pole is the twin's, within 5 %
        slow = max(np.roots(r.den).real)
        assert slow == pytest.approx(-1 / cfg.plant.tau_1, rel=0.05)
        assert r.to_json()["continuous"]["den"][0] == 1.0


@pytest.mark.parametrize("plant_values,seed", [({}, 1), ({"stiffness": 9000.0, "tau_1": 1.1}, 5),
                                               ({"stiffness": 2000.0, "tau_1": 2.6}, 6)])
def test_output_error_recovers_the_twins_dc_gain_where_least_squares_is_biased(plant_values, seed):
    """Against the twin's true DC gain (not the fit criterion the refinement minimizes).

    Measured on 3 seeds per arm: least squares -4.8 % (default arm), +0.4 % (stiffer), -28 % (softer);
    output error within 0.2 % on all.
    """
    cfg = Config().replace("plant", **plant_values) if plant_values else Config()
    s = sweep_data(cfg, np.random.default_rng(seed), duration=60.0)
    dt = s.t[1] - s.t[0]
    true = SeaPlant(cfg).dcgain
    err = {}
    for method in ("ls", "oe"):
        num, den = ArxModel(3, 3, method=method).fit(s.d, s.force, dt).to_continuous()
        err[method] = abs(num[-1] / den[-1] / true - 1)
    assert err["oe"] < 0.005, err                    # 0.5 %: the identification test's 3 % with margin
    assert err["oe"] < err["ls"], err


def test_continuous_simulation_matches_discrete_plant():
    num, den = [2.0], [1.0, 3.0, 2.0]
    t = np.arange(0, 5, 0.001)
    u = np.sin(3 * t)
    dp = DiscretePlant(num, den, 0.001)
    y1 = dp.simulate(u)
    y2 = simulate_continuous(num, den, t, u)
    assert fit_percent(y2, y1) > 99.5  # ZOH and FOH of a smooth input agree


def test_order_selection_prefers_enough_poles(sweeps):
    _, data = sweeps
    s = data[0]
    k = slice(0, None, 4)  # fewer samples keep the test fast
    ch = select_order(s.d[k], s.force[k], 4 * (s.t[1] - s.t[0]), how="aic", max_order=3)
    assert ch.na >= 2 and len(ch.table) == 6


def test_rpm_fit_recovers_the_twins_sander():
    cfg = Config()
    d = rpm_log_data(cfg, np.random.default_rng(4))
    fit = fit_rpm(d.t, d.force, d.rpm, tau=0.15, window=31, pinned=cfg.trials.rpm_pinned)
    assert fit.model.intercept_rpm == pytest.approx(cfg.twin_sander.free_rpm, rel=0.01)
    # low-passed noisy force biases the slope toward zero a little (errors in variables): within 15 %
    assert fit.model.slope_rpm_per_n == pytest.approx(-cfg.twin_sander.rpm_drop_per_n, rel=0.15)
    assert fit.r2 > 0.9
    assert (~fit.kept).sum() <= cfg.twin_sander.max_pinned_start  # the 6e7 start-up pins are dropped


def test_lowpass_time_constant():
    # a step (from sample 1) through tau y' + y = x reaches 1 - 1/e after tau (y[k] uses x[k])
    dt, tau = 0.01, 0.15
    x = np.ones(200)
    x[0] = 0.0
    y = lowpass_first_order(x, dt, tau)
    assert y[int(round(tau / dt))] == pytest.approx(1 - np.exp(-1), abs=0.01)


def test_normalization_fit_recovers_slopes():
    cfg = Config()
    d = normalization_data(cfg, np.random.default_rng(0), points=40, noise=1e-4)
    fit = fit_normalization(d.force, d.angle_x, d.angle_y)
    assert fit.slope_x == pytest.approx(cfg.plant.norm_slope_x, rel=0.05)
    assert fit.slope_y == pytest.approx(cfg.plant.norm_slope_y, rel=0.05)
    ax, ay = fit.offsets(20.0)
    assert ax == pytest.approx(cfg.plant.norm_intercept_x + 20 * cfg.plant.norm_slope_x, abs=2e-4)
