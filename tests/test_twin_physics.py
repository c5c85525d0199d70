"""The twin's own physics (robosand.twin.plant.TwinArm, twin.sander): outside the stack's model class.

Every expected number is computed here from the twin's [twin.*] values with the closed forms of the
parts in series (a first-order z servo, a stick band, a delay line, the pad's flat Winkler stiffness),
not by the twin's code; and on a twin whose values differ from the defaults.
"""

import dataclasses
import math

import numpy as np
import pytest

from robosand.config import RPM, Config
from robosand.twin.plant import SeaPlant, TwinArm
from robosand.twin.sander import SanderTwin


def twin(**plant):
    """The defaults with [twin.plant] values replaced (the twin's truth only)."""
    cfg = Config()
    return dataclasses.replace(cfg, twin=dataclasses.replace(cfg.twin, plant=dataclasses.replace(cfg.twin.plant,
                                                                                                 **plant)))


@pytest.mark.parametrize("over", [{}, {"stiffness": 6000.0, "tau_1": 1.2, "gantry_tau": 0.008, "sea_travel": 0.015}])
@pytest.mark.parametrize("force", [5.0, 20.0, 35.0])
def test_a_lift_unloads_the_part_as_fast_as_the_z_servo_moves(over, force):
    cfg = twin(**over)
    p = cfg.twin.plant
    dt = 1e-3
    arm = TwinArm(cfg, dt)
    pen0 = force / p.stiffness
    arm.reset(force)
    assert arm.step(pen0) == pytest.approx(force, rel=1e-9)  # at rest pressing: the SEA's steady state
    lift = 0.030  # the loop's retract: hover gap 5 mm + push range 25 mm
    arm.command_moved(lift + pen0)  # the commanded face goes to 30 mm outside the part
    f = [arm.step(-lift) for _ in range(200)]
    # the axis trails the move by L e^{-t/tau} (to the stick band); the pad leaves once the face it can
    # reach (springs at the end of their stroke) is outside the part: L e^{-t/tau} < lift - travel
    L = lift + pen0 - arm.stick
    t_off = p.gantry_tau * math.log(L / (lift - p.sea_travel - arm.stick))
    k_off = next(k for k, v in enumerate(f) if v == 0.0)
    assert abs(k_off * dt - t_off) <= 1.5 * dt
    assert all(v == 0.0 for v in f[k_off:])
    # through the arm's slow pole alone (the stack's model class) the same lift unloads several times slower
    G = SeaPlant(cfg).contact(dt)
    G.reset(force)
    g = [G.step(-lift) for _ in range(int(2.0 / dt))]
    k_slow = next(k for k, v in enumerate(g) if v < 2.0)
    assert k_slow * dt > 3 * t_off


def test_the_z_bearing_friction_leaves_the_axis_in_its_stick_band():
    for fric, stiff in ((20.0, 2.0e6), (50.0, 1.0e6)):
        cfg = twin(z_friction=fric, z_servo_stiffness=stiff)
        arm = TwinArm(cfg, 1e-3)
        arm.reset(0.0, penetration=-0.01)
        arm.command_moved(-0.004)  # a 4 mm push: the axis trails it
        for _ in range(300):
            arm.step(-0.006)
        assert arm.lag == pytest.approx(fric / stiff, rel=1e-9)  # stuck where friction balances the servo


@pytest.mark.parametrize("delay", [0.004, 0.010])
def test_the_transport_delay_shifts_the_force_by_whole_samples(delay):
    dt = 1e-3
    a, b = TwinArm(twin(delay=0.0), dt), TwinArm(twin(delay=delay), dt)
    for arm in (a, b):
        arm.reset(10.0)
    n = int(round(delay / dt))
    pen0 = 10.0 / 4000.0
    u = pen0 + 1e-3 * np.sin(2 * np.pi * 3.0 * np.arange(400) * dt)  # inside the springs' stroke: no cap
    fa = [a.step(v) for v in u]
    fb = [b.step(v) for v in u]
    # the delayed arm repeats the undelayed one n samples later (the first n samples: the held preload)
    assert np.allclose(fb[n:], fa[:-n], rtol=0, atol=1e-9)


def test_the_sander_is_not_quite_linear_in_force():
    cfg = Config()
    s = cfg.twin.sander
    st = SanderTwin(cfg, np.random.default_rng(0))
    f = np.linspace(0.0, 40.0, 401)
    w = st.true_omega(f) / RPM
    assert np.allclose(w, s.free_rpm - s.rpm_drop_per_n * f - s.rpm_curvature * f ** 2, atol=1e-9)
    # the least-squares line over 0-40 N against the square term c f^2: off by c L^2 / 6 at the ends and
    # by -c L^2 / 12 in the middle (continuous fit; 401 samples: within 1 %)
    line = np.polyval(np.polyfit(f, w, 1), f)
    L = 40.0
    assert (line - w)[0] == pytest.approx(s.rpm_curvature * L ** 2 / 6, rel=0.01)
    assert (line - w)[200] == pytest.approx(-s.rpm_curvature * L ** 2 / 12, rel=0.01)
    assert st.true_omega1(25.0) == pytest.approx(float(st.true_omega(25.0)), rel=1e-12)
