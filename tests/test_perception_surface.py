"""SurfaceMap: the lookup of surface point and normal at a commanded location (2.2.2)."""

import time

import numpy as np
import pytest

from robosand.errors import InputError
from robosand.perception import SurfaceMap
from robosand.twin.panels import get_panel


def _dense(panel, h=1e-3, holes=0.0, seed=0):
    x0, x1, y0, y1 = panel.bounds
    X, Y = np.meshgrid(np.arange(x0, x1 + 1e-9, h), np.arange(y0, y1 + 1e-9, h))
    x, y = X.ravel(), Y.ravel()
    keep = np.random.default_rng(seed).random(x.size) >= holes
    x, y = x[keep], y[keep]
    return np.column_stack([x, y, panel.height(x, y)]), panel.normal(x, y)


@pytest.fixture(scope="module")
def sidewall_map():
    p = get_panel("moose-nose").with_bump(3e-3, 0.03, 0.05, 0.05)
    pts, nrm = _dense(p, holes=0.3)   # 30 % dropouts
    return p, SurfaceMap.from_cloud(pts, nrm, cell=2e-3)


def test_query_matches_the_surface(sidewall_map):
    p, sm = sidewall_map
    x0, x1, y0, y1 = p.bounds
    rng = np.random.default_rng(3)
    x = rng.uniform(x0 + 0.005, x1 - 0.005, 5000)
    y = rng.uniform(y0 + 0.005, y1 - 0.005, 5000)
    pt, n, on = sm.query(x, y)
    assert on.all()
    assert np.allclose(pt[:, :2], np.column_stack([x, y]))
    # Bilinear over 2 mm cells of a surface with curvature <= ~1/0.3 m: height error << 0.1 mm.
    assert np.abs(pt[:, 2] - p.height(x, y)).max() < 5e-5
    ang = np.degrees(np.arccos(np.clip(np.sum(n * p.normal(x, y), -1), -1, 1)))
    assert ang.max() < 0.3
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0)


def test_off_part_is_clamped(sidewall_map):
    p, sm = sidewall_map
    x0, x1, y0, y1 = p.bounds
    pt, n, on = sm.query(np.array([x1 + 0.1, 0.0, x0 - 1.0]), np.array([0.0, y1 + 0.05, y0 - 1.0]))
    assert not on.any()
    # The nearest point of the part: on its border.
    assert pt[0, 0] == pytest.approx(x1, abs=2e-3) and pt[0, 1] == pytest.approx(0.0, abs=2e-3)
    assert pt[1, 1] == pytest.approx(y1, abs=2e-3)
    assert pt[2, 0] == pytest.approx(x0, abs=2e-3) and pt[2, 1] == pytest.approx(y0, abs=2e-3)
    assert np.isfinite(pt).all() and np.isfinite(n).all()
    cx, cy = sm.clamp(x1 + 0.1, 0.0)
    assert isinstance(cx, float) and cx <= sm.bounds[1] + 1e-12
    assert sm.clamp(0.01, 0.02) == (0.01, 0.02)
    b = sm.bounds
    assert b[0] == pytest.approx(x0, abs=2e-3) and b[3] == pytest.approx(y1, abs=2e-3)


def test_query1_is_query_and_fast(sidewall_map):
    p, sm = sidewall_map
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.4, 0.4, 300)
    y = rng.uniform(-0.3, 0.3, 300)
    pt, n, on = sm.query(x, y)
    for i in range(300):
        r = sm.query1(float(x[i]), float(y[i]))
        assert np.allclose(r[:3], pt[i], atol=1e-12) and np.allclose(r[3:6], n[i], atol=1e-12)
        assert r[6] == bool(on[i]) and all(type(v) is float for v in r[:6])
    xs, ys = x.tolist(), y.tolist()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(10):
            for a, b in zip(xs, ys):
                sm.query1(a, b)
        best = min(best, (time.perf_counter() - t0) / 3000)
    assert best < 20e-6   # the operator loop's budget per lookup


def test_bad_input():
    with pytest.raises(InputError):
        SurfaceMap.from_cloud(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(InputError):
        SurfaceMap.from_cloud(np.zeros((5, 3)), np.zeros((4, 3)))
    pts = np.random.default_rng(0).uniform(size=(100, 3))
    with pytest.raises(InputError):
        SurfaceMap.from_cloud(pts, np.tile([0, 0, 1.0], (100, 1)), cell=0.0)
