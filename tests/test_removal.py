"""The removal-map simulator against physics: volume, Eq. 3.13 across a pass, brute force."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosand.errors import InputError
from robosand.model import mean_velocity
from robosand.removal import Grid, RemovalMap, pad_kernel, removal_map, sample_weights

E = 0.1875 * 0.0254
R = 0.0635
KP = 1.362e-9
W = 622.66


def brute_force(grid, t, xy, force, omega, exact=True):
    """Evaluate every cell centre at every step (what mr_sim does): O(samples x cells)."""
    X, Y = np.meshgrid(grid.x, grid.y)
    out = np.zeros(grid.shape)
    w = sample_weights(t, xy, force, omega, KP, R, E, exact=exact)
    for i in range(len(t) - 1):
        out += w[i] * (((X - xy[i, 0]) ** 2 + (Y - xy[i, 1]) ** 2) <= R * R)
    return out


def test_kernel_area_is_the_pad_area():
    for dx in (1e-3, 2.5e-3, 0.7e-3):
        K = pad_kernel(R, dx)
        assert K.sum() * dx * dx == pytest.approx(math.pi * R * R, rel=1e-12)
        assert K.max() == pytest.approx(1.0, abs=1e-2)  # interior cells fully covered (up to the exact-area rescale)


def test_volume_is_conserved():
    g = Grid.covering(-0.3, 0.3, -0.2, 0.2, 1e-3)
    rng = np.random.default_rng(1)
    n = 5000
    t = np.cumsum(rng.uniform(0.005, 0.015, n))
    xy = np.column_stack([0.1 * np.sin(t), 0.05 * np.cos(1.7 * t)])
    f = rng.uniform(0, 30, n)
    om = rng.uniform(550, 650, n)
    d = removal_map(g, t, xy, f, om, KP, R, E)
    dt = np.diff(t)
    v_l = np.hypot(*np.diff(xy, axis=0).T) / dt
    expected = np.sum(KP * f[:-1] * mean_velocity(om[:-1], v_l, E) * dt)  # sum of k_p f v dt
    assert d.sum() * g.dx ** 2 == pytest.approx(expected, rel=1e-9)
    assert d.min() >= 0


def test_a_straight_pass_matches_eq_3_13():
    """A pass at constant speed: depth(y) = k_p p v * 2 sqrt(R^2 - y^2) / v_l (Eqs. 3.1, 3.13)."""
    vl, f = 0.1, 20.0
    g = Grid.covering(-0.2, 0.2, -0.08, 0.08, 0.5e-3)
    t = np.arange(0, 3.0 + 1e-9, 1e-3)
    xy = np.column_stack([-0.15 + vl * t, np.zeros_like(t)])
    d = removal_map(g, t, xy, f, W, KP, R, E)
    i = int(np.argmin(np.abs(g.x - 0.0)))  # x = 0 is crossed fully
    y = g.y
    hdot = KP * f / (math.pi * R * R) * mean_velocity(W, vl, E)
    inside = np.abs(y) < R - 2 * g.dx
    analytic = hdot * 2 * np.sqrt(np.maximum(R * R - y ** 2, 0)) / vl
    assert np.allclose(d[inside, i], analytic[inside], rtol=0.01, atol=1e-3 * analytic.max())
    # the mean across the band is Eq. 3.16: h = h_dot * pi R / (2 v_l)
    band = d[np.abs(y) <= R, i].sum() * g.dx / (2 * R)
    assert band == pytest.approx(hdot * math.pi * R / (2 * vl), rel=0.01)


def test_matches_brute_force_and_converges():
    rng = np.random.default_rng(7)
    errs = []
    for dx in (4e-3, 2e-3, 1e-3):
        g = Grid.covering(-0.15, 0.15, -0.12, 0.12, dx)
        n = 400
        t = np.linspace(0, 4, n)
        xy = np.column_stack([0.05 * np.sin(1.3 * t), 0.03 * np.sin(0.7 * t + 1)])
        f = 15 + 5 * np.sin(t)
        d = removal_map(g, t, xy, f, W, KP, R, E)
        ref = brute_force(g, t, xy, f, W)
        errs.append(np.abs(d - ref).sum() / ref.sum())
    assert errs[-1] < 0.01
    assert errs[0] > errs[1] > errs[2]
    del rng


def test_incremental_map_equals_batch():
    g = Grid.covering(-0.2, 0.2, -0.15, 0.15, 1e-3)
    t = np.linspace(0, 2, 300)
    xy = np.column_stack([0.25 * np.sin(2 * t), 0.1 * np.cos(3 * t)])  # leaves the grid at times
    f = 10 + 10 * np.cos(t) ** 2
    batch = removal_map(g, t, xy, f, W, KP, R, E)
    inc = RemovalMap(g, R)
    for (x, y), w in zip(xy[:-1], sample_weights(t, xy, f, W, KP, R, E)):
        inc.add(x, y, w)
    assert np.allclose(inc.depth, batch, rtol=1e-9, atol=1e-12 * batch.max())


def test_zero_force_and_off_grid():
    g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-3)
    t = np.linspace(0, 1, 50)
    xy = np.zeros((50, 2))
    assert not removal_map(g, t, xy, 0.0, W, KP, R, E).any()
    far = xy + 1.0
    assert not removal_map(g, t, far, 20.0, W, KP, R, E).any()


@pytest.mark.parametrize("kw,msg", [
    (dict(t=np.array([0.0, 1.0, 0.5])), "must not decrease"),
    (dict(xy=np.zeros((3, 3))), "xy"),
    (dict(force=np.ones(4)), "force"),
    (dict(t=np.array([0.0, np.nan, 1.0])), "NaN"),
])
def test_bad_input(kw, msg):
    g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-3)
    args = dict(t=np.array([0.0, 0.5, 1.0]), xy=np.zeros((3, 2)), force=1.0)
    args.update(kw)
    with pytest.raises(InputError, match=msg):
        removal_map(g, args["t"], args["xy"], args["force"], W, KP, R, E)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 200), seed=st.integers(0, 2**31 - 1), dx=st.sampled_from([1e-3, 2e-3, 3e-3]))
def test_volume_property(n, seed, dx):
    rng = np.random.default_rng(seed)
    g = Grid.covering(-0.3, 0.3, -0.3, 0.3, dx)
    t = np.cumsum(rng.uniform(0, 0.02, n))
    xy = rng.uniform(-0.2, 0.2, (n, 2))
    f = rng.uniform(0, 40, n)
    d = removal_map(g, t, xy, f, W, KP, R, E)
    w = sample_weights(t, xy, f, W, KP, R, E)
    assert d.sum() * dx * dx == pytest.approx(w.sum() * math.pi * R * R, rel=1e-8, abs=1e-20)
    assert d.min() >= 0
