"""Eqs. 3.1-3.19 against independent numerics and the thesis's claims."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from robosand import model as m

E = 0.1875 * 0.0254  # 3/16 in
R = 0.0635
KP = 1.362e-9


def v_quadrature(omega, vl, e=E):
    """Eq. 3.7 by quadrature of Eq. 3.6 over one orbit."""
    f = lambda th: math.hypot(vl + e * omega * math.cos(th), e * omega * math.sin(th))
    return quad(f, 0.0, 2 * math.pi, limit=200, points=[math.pi])[0] / (2 * math.pi)


@pytest.mark.parametrize("omega,vl", [(600, 0.18), (622.66, 0.09), (400, 0.0), (100, 0.3), (10, 1.0),
                                      (600, 600 * E), (1.0, 2.0), (0.0, 0.1)])
def test_mean_velocity_matches_quadrature(omega, vl):
    q = v_quadrature(omega, vl)
    assert m.mean_velocity(omega, vl, E) == pytest.approx(q, rel=1e-9, abs=1e-12)  # plain numbers (a tick)
    arr = m.mean_velocity(np.array([omega, omega]), np.array([vl, vl]), E)  # arrays
    assert arr == pytest.approx([q, q], rel=1e-9, abs=1e-12)


def test_mean_velocity_limits_are_finite():
    a = 600 * E
    # v_l = 0: the closed form reduces to E*omega (Eq. 3.17 exact there)
    assert m.mean_velocity(600.0, 0.0, E) == pytest.approx(a, rel=1e-14)
    # v_l = omega*E: 0*inf in the first term; the limit is 4 a / pi (mean of 2a|cos(th/2)|)
    v = m.mean_velocity(600.0, a, E)
    assert np.isfinite(v) and v == pytest.approx(4 * a / math.pi, rel=1e-12)
    # continuity across the singular point
    for eps in (1e-12, 1e-8, 1e-5):
        assert m.mean_velocity(600.0, a * (1 + eps), E) == pytest.approx(v, rel=10 * eps + 1e-9)
        assert m.mean_velocity(600.0, a * (1 - eps), E) == pytest.approx(v, rel=10 * eps + 1e-9)
    assert m.mean_velocity(0.0, 0.0, E) == 0.0


def test_fig_3_2_claim():
    """3.7 / Fig. 3.2: at 600 rad/s and 0.18 m/s with E = 3/16 in the error of Eq. 3.17 is 0.099 %."""
    err = 100 * m.simple_velocity_error(600.0, 0.18, E)
    assert round(float(err), 3) == 0.099
    # and it stays between 0 and about 0.1 % over 0..0.18 m/s at >= 600 rad/s
    w, v = np.meshgrid(np.linspace(600, 700, 11), np.linspace(0, 0.18, 19))
    e = 100 * m.simple_velocity_error(w, v, E)
    assert e.min() >= 0 and e.max() <= 0.0992


def test_orbital_velocity_eq_3_2_reduces_to_3_3():
    t = np.linspace(0, 1, 7)
    assert np.allclose(m.orbital_velocity(0.03, t, 0.0, 622.0, E), E * 622.0)
    # with pad spin: the extremes are |r wp -/+ E wm|
    v = m.orbital_velocity(0.03, np.linspace(0, 2 * np.pi / 600, 2001), 22.0, 622.0, E)
    assert v.max() == pytest.approx(0.03 * 22 + E * 622, rel=1e-6)
    assert v.min() == pytest.approx(abs(E * 622 - 0.03 * 22), rel=1e-4)


def test_mean_dwell_time_is_eq_3_14_integrated():
    vl = 0.12
    num = quad(lambda y: math.sqrt(R * R - y * y), -R, R)[0] / (R * vl)  # Eq. 3.14
    assert m.mean_dwell_time(R, vl) == pytest.approx(num, rel=1e-10)
    # Eq. 3.14 averages the full crossing, Eq. 3.13 / 2 (see 3.4-3.5): twice the chord at y = 0 over v_l
    assert 2 * R / vl / m.mean_dwell_time(R, vl) == pytest.approx(4 / math.pi)


def test_removal_rate_is_preston():
    assert m.removal_rate(KP, 2000.0, 3.0) == pytest.approx(KP * 2000 * 3)


def test_depth_per_pass_eq_3_16_and_3_18():
    f, vl, w = 26.7, 0.135, 622.66
    p = f / (math.pi * R * R)
    h16 = KP * p * m.mean_velocity(w, vl, E) * math.pi * R / (2 * vl)
    h18 = math.pi * KP * p * R * E * w / (2 * vl)
    assert m.depth_per_pass(f, vl, w, KP, R, E) == pytest.approx(h16, rel=1e-12)
    assert m.depth_per_pass(f, vl, w, KP, R, E, exact=False) == pytest.approx(h18, rel=1e-12)


def test_force_for_depth_eq_3_19():
    h, vl, w = 5e-6, 0.18, 622.66
    p = 2 * h * vl / (math.pi * KP * E * w * R)  # Eq. 3.19
    assert m.force_for_depth(h, vl, w, KP, R, E, exact=False) == pytest.approx(p * math.pi * R * R, rel=1e-12)
    assert m.force_for_depth(h, 0.0, w, KP, R, E) == 0.0
    assert m.force_for_depth(h, np.array([0.0, 0.1]), w, KP, R, E)[0] == 0.0


@settings(max_examples=200, deadline=None)
@given(h=st.floats(1e-8, 1e-3), vl=st.floats(1e-4, 0.5), w=st.floats(50, 1500),
       kp=st.floats(1e-10, 1e-8), r=st.floats(0.01, 0.1), e=st.floats(1e-3, 1e-2), exact=st.booleans())
def test_round_trip_3_18_3_19(h, vl, w, kp, r, e, exact):
    f = m.force_for_depth(h, vl, w, kp, r, e, exact=exact)
    assert f >= 0 and np.isfinite(f)
    assert m.depth_per_pass(f, vl, w, kp, r, e, exact=exact) == pytest.approx(h, rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(w=st.floats(0, 2000), vl=st.floats(0, 5), e=st.floats(1e-4, 2e-2))
def test_mean_velocity_properties(w, vl, e):
    v = m.mean_velocity(w, vl, e)
    a = w * e
    assert np.isfinite(v)
    # the mean of |b + a e^{i th}| lies between max(a, b) and a + b, and (Jensen) above sqrt(a^2 + b^2)*0.9
    assert max(a, vl) * (1 - 1e-9) - 1e-15 <= v <= (a + vl) * (1 + 1e-9) + 1e-15
    assert v <= math.sqrt(a * a + vl * vl) * (1 + 1e-9) + 1e-15  # Jensen: mean <= rms
    # symmetric in a and b (Eq. 3.8's form), and even in v_l
    if e > 0 and w > 0:
        assert m.mean_velocity(vl / e, a, e) == pytest.approx(v, rel=1e-9, abs=1e-15)
    assert m.mean_velocity(w, -vl, e) == v


def test_vectorized_broadcasting():
    w = np.array([[500.0], [600.0]])
    vl = np.array([0.0, 0.09, 0.18])
    v = m.mean_velocity(w, vl, E)
    assert v.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert v[i, j] == pytest.approx(m.mean_velocity(float(w[i, 0]), float(vl[j]), E))
    assert m.depth_per_pass(np.ones(3), vl + 0.01, 600.0, KP, R, E).shape == (3,)
