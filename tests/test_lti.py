"""The sampled plant and the one-sided series-elastic contact (robosand.lti), against scipy and the
contact's physics: the pad cannot pull, and a pad that lifts off touches down again from rest."""

import math

import numpy as np
import pytest
from scipy import signal

from robosand.lti import DiscretePlant, SeriesElasticContact, series_elastic_tf

PLANTS = [([2.0], [1.0, 3.0, 2.0]), ([5.0, 1.0], [1.0, 0.4, 4.0]), ([6.0], [1.0, 6.0, 11.0, 6.0]),
          ([1.0, 2.0], [1.0, 2.0])]  # real, complex, third order, direct feedthrough


@pytest.mark.parametrize("num,den", PLANTS)
def test_plant_steps_like_scipys_zero_order_hold(num, den):
    dt = 2e-3
    rng = np.random.default_rng(len(den))
    u = rng.standard_normal(400)
    ad, bd, cd, dd, _ = signal.cont2discrete(signal.tf2ss(num, den), dt, method="zoh")
    x = np.zeros(ad.shape[0])
    ref = np.zeros(u.size)
    for k, uk in enumerate(u):  # the state-space ZOH written out: an independent sampling of the same G
        ref[k] = (cd @ x)[0] + dd[0, 0] * uk
        x = ad @ x + bd[:, 0] * uk
    p = DiscretePlant(num, den, dt)
    got = np.array([p.step(uk) for uk in u])
    np.testing.assert_allclose(got, ref, atol=1e-9 * max(1.0, np.abs(ref).max()))
    p.reset()
    np.testing.assert_allclose(p.simulate(u), ref, atol=1e-9 * max(1.0, np.abs(ref).max()))
    assert p.dc_gain == pytest.approx(num[-1] / den[-1], rel=1e-9)  # G(0)


def test_reset_to_a_steady_force_holds_it():
    num, den = series_elastic_tf(4000.0, (0.5, 0.02, 0.005))
    assert num[0] / den[-1] == pytest.approx(4000.0)
    p = DiscretePlant(num, den, 1e-3)
    p.reset(y0=20.0)
    ys = [p.step(20.0 / 4000.0) for _ in range(2000)]  # the input that holds 20 N: 5 mm push
    np.testing.assert_allclose(ys, 20.0, rtol=1e-9)
    with pytest.raises(ValueError):
        DiscretePlant([1.0], [1.0, 2.0, 1.0], 1e-3)  # a double pole
    with pytest.raises(ValueError):
        series_elastic_tf(4000.0, (0.5, -0.1))


@pytest.mark.parametrize("taus,k", [((0.5, 0.02, 0.005), 4000.0), ((0.3, 0.05, 0.01), 2500.0), ((0.2, 0.04), 6000.0)])
def test_the_pad_cannot_pull_and_touches_down_from_rest(taus, k):
    dt = 1e-3
    num, den = series_elastic_tf(k, taus)
    n = 6000
    t = np.arange(n) * dt
    pen = np.where(t < 1.0, 5e-3, np.where(t < 1.8, -8e-3, 4e-3))  # press, lift off, press again
    c = SeriesElasticContact(DiscretePlant(num, den, dt))
    f = np.array([c.step(p) for p in pen])
    assert f.min() >= 0.0
    lin = DiscretePlant(num, den, dt).simulate(pen)  # the linear plant would pull
    assert lin.min() < -1.0
    first_neg = int(np.argmax(lin < 0))
    np.testing.assert_allclose(f[:first_neg], lin[:first_neg], atol=1e-9)  # identical while it presses
    lifted = (t > t[first_neg] + 0.05) & (t < 1.8)
    assert np.all(f[lifted] == 0.0)  # off the part: no force at all
    # touching down again: the response of the plant from rest (relaxed springs) to the new push
    i1 = int(np.argmax(t >= 1.8))
    fresh = DiscretePlant(num, den, dt).simulate(pen[i1:])
    np.testing.assert_allclose(f[i1 + 1:], fresh[1:], atol=1e-9)
    assert f[-1] == pytest.approx(k * 4e-3, rel=1e-3)  # settles at the spring's k x push


def test_drive_closes_the_same_contact_as_step():
    """The unrolled closed loop (drive) and step-by-step contact give the same forces, lift-off included,
    on the twin's plant under its FF + PI design and on a second-order arm (the generic path)."""
    from robosand.twin.cell import twin_design
    from robosand.twin.plant import plant_coefficients as plant_tf
    from robosand.config import Config

    dt = 1e-3
    cfg = Config()
    design = twin_design(cfg)
    ref = np.concatenate([np.full(800, 25.0), np.zeros(1500), np.full(2500, 10.0)])
    noise = 0.05 * np.random.default_rng(4).standard_normal(ref.size)
    for num, den in (plant_tf(cfg), series_elastic_tf(3000.0, (0.4, 0.03))):
        a = SeriesElasticContact(DiscretePlant(num, den, dt))
        fa, fma, ua = a.drive(design.controller(dt, d_min=-0.01, d_max=0.03).step, ref, noise)
        b = SeriesElasticContact(DiscretePlant(num, den, dt))
        cb = design.controller(dt, d_min=-0.01, d_max=0.03)
        fb = []
        for r, e in zip(ref, noise):
            fk = b.force  # the force now, before this step
            fb.append(fk)
            b.step(cb.step(r, fk + e))
        np.testing.assert_allclose(fa, fb, atol=1e-12)
        np.testing.assert_allclose(np.asarray(fma) - np.asarray(fa), noise, atol=1e-12)
        assert min(fa) >= 0.0 and min(ua) < 0.0  # it pulled the push back off the part; the force stayed >= 0
        assert a.force == pytest.approx(b.force, abs=1e-12)
    f = np.asarray(fa)
    assert np.any(f[800:2300] == 0.0)  # lifted off while asked for nothing


def test_the_law_model_and_the_closed_loop_simulation_step_the_same_contact():
    """TwinForceLoop (the loop the map-aware law measures) at the control rate equals run_force_loop (the loop
    of `simulate stroke`) on the same reference: one plant, one contact, one reset rule."""
    from robosand.closedloop import run_force_loop
    from robosand.twin.cell import twin_design
    from robosand.twin.plant import plant_coefficients as plant_tf
    from robosand.config import Config
    from robosand.twin.cell import twin_force_loop as TwinForceLoop

    cfg = Config().replace("plant", stiffness=2500.0, tau_1=1.2)  # a twin that differs from the defaults
    dt = 1.0 / cfg.controller.rate
    loop = TwinForceLoop(cfg, dt)
    loop._sigma = 0.0  # noiseless: the same numbers expected to round-off
    ref = np.concatenate([np.full(1500, 30.0), np.zeros(2500), np.full(1000, 12.0)])
    got = np.array([loop.step(r)[0] for r in ref])
    d = twin_design(cfg)
    ctrl = d.controller(dt, d_min=cfg.controller.d_min, d_max=cfg.controller.d_max, tau_ff=d.slowest_time_constant)
    f, _, _ = run_force_loop(ctrl, DiscretePlant(*plant_tf(cfg), dt), ref, f0=0.0)
    np.testing.assert_allclose(got, f, atol=1e-9)
    assert f.min() >= 0.0 and f[-1] == pytest.approx(12.0, abs=0.5)  # never pulls; settles on the new level
