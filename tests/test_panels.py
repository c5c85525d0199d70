"""The twin's panels (App. A) and its gantry LIDAR (2.2.1)."""

import numpy as np
import pytest

from robosand.errors import InputError
from robosand.twin.lidar import TABLE, TOP, WALL, LidarSpec, simulate_scan
from robosand.twin.panels import PANEL_NAMES, get_panel


@pytest.mark.parametrize("name", PANEL_NAMES)
def test_normals_are_the_height_gradient(name):
    # n = (-dh/dx, -dh/dy, 1)/|.| for a height field: compare with central differences of height().
    p = get_panel(name).with_bump(2e-3, 0.03, 0.05, -0.02)
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = p.bounds
    x = rng.uniform(x0 + 0.01, x1 - 0.01, 200)
    y = rng.uniform(y0 + 0.01, y1 - 0.01, 200)
    e = 1e-6
    hx = (p.height(x + e, y) - p.height(x - e, y)) / (2 * e)
    hy = (p.height(x, y + e) - p.height(x, y - e)) / (2 * e)
    n = np.stack([-hx, -hy, np.ones_like(hx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.allclose(p.normal(x, y), n, atol=1e-6)
    assert np.allclose(np.linalg.norm(p.normal(x, y), axis=-1), 1.0)


def test_heights_and_footprint():
    sw = get_panel("sidewall")
    R, w, t = sw.param, sw.half_width, sw.thickness
    # Circular arc of radius R with its long edges at the panel thickness: crown = t + R - sqrt(R^2 - w^2).
    assert sw.height(0.0, 0.0) == pytest.approx(t + R - np.sqrt(R * R - w * w))
    assert sw.height(0.0, w) == pytest.approx(t)
    assert np.isnan(sw.height(10.0, 0.0)) and np.isnan(sw.normal(10.0, 0.0)).all()
    mn = get_panel("moose-nose")
    x0, x1, y0, y1 = mn.bounds
    assert mn.height(x1, y1) == pytest.approx(mn.thickness)          # corners at the thickness
    assert mn.height(0, 0) == pytest.approx(mn.thickness + mn.param)  # crown
    assert get_panel("flat").normal(0.1, 0.1) == pytest.approx([0, 0, 1])
    assert sw.contains([0, 0], [0, 0.3]).tolist() == [True, False]
    b = sw.with_bump(3e-3, 0.02, 0.1, 0.0)
    assert b.height(0.1, 0.0) - sw.height(0.1, 0.0) == pytest.approx(3e-3)
    assert sw.bumps == ()  # with_bump returns a copy
    with pytest.raises(InputError):
        get_panel("round")
    with pytest.raises(InputError):
        sw.with_bump(1e-3, 0.0, 0, 0)


@pytest.mark.parametrize("name,y0", [("sidewall", 0.0), ("moose-nose", 0.35), ("flat", -0.3)])
def test_rays_hit_the_exact_surface(name, y0):
    p = get_panel(name).with_bump(4e-3, 0.02, 0.0, 0.05)
    spec = LidarSpec(scanner_y=y0, range_noise=0.0, dropout_base=0.0)
    s = simulate_scan(p, lines=120, beams=300, spec=spec, seed=1)
    t = s.truth
    top = s.label == TOP
    # A hit on the top lies on the height field; on the table at z = 0; every hit lies on its beam.
    assert np.abs(t[top][:, 2] - p.height(t[top][:, 0], t[top][:, 1])).max() < 1e-7
    assert np.abs(t[s.label == TABLE][:, 2]).max() < 1e-9
    ray = (t[..., 1] - y0) * np.cos(s.angles) - (spec.height - t[..., 2]) * np.sin(s.angles)
    assert np.abs(ray).max() < 1e-9
    assert top.sum() > 0.2 * top.size
    if name == "moose-nose":  # a head beside the panel sees its side (19 mm tall there at 0.35 m)
        assert (s.label == WALL).any()
    # The first surface along the beam: no point of the ray before the hit is below the surface.
    L, B = s.shape
    for f in (0.5, 0.9, 0.99):
        q = s.origins[:, None, :] + f * (t - s.origins[:, None, :])
        h = np.where(p.contains(q[..., 0], q[..., 1]), p.height(q[..., 0], q[..., 1]), 0.0)
        assert (q[..., 2] >= h - 1e-7).all()


def test_noise_and_dropouts():
    p = get_panel("flat")
    s = simulate_scan(p, lines=200, beams=200, spec=LidarSpec(range_noise=1e-3), seed=3)
    ok = ~s.dropped
    r_err = np.linalg.norm(s.points - s.origins[:, None], axis=-1) - np.linalg.norm(s.truth - s.origins[:, None],
                                                                                      axis=-1)
    assert np.std(r_err[ok]) == pytest.approx(1e-3, rel=0.05)        # range noise along the beam, 1 sigma
    assert np.isnan(s.points[s.dropped]).all()
    # Dropouts rise toward grazing incidence: a wide field of view reaches the table at up to 75 deg.
    w = simulate_scan(p, lines=50, beams=600, spec=LidarSpec(half_fov=np.radians(75), height=0.5), seed=4)
    inc = np.degrees(w.incidence)
    low = w.dropped[(inc < 50)].mean()
    band = (inc > 70) & (inc < 76)
    high = w.dropped[band].mean()
    # The model: p = base + (1 - base) ((inc - 60) / 30)^2 above 60 deg (config scan.dropout_onset).
    expect = np.mean(0.002 + 0.998 * ((inc[band] - 60) / 30) ** 2)
    assert low < 0.01
    assert high == pytest.approx(expect, abs=4 * np.sqrt(expect / band.sum()))
    assert w.dropped[(inc > 60) & (inc < 65)].mean() < high


def test_scan_validation():
    p = get_panel("flat")
    with pytest.raises(InputError):
        simulate_scan(p, lines=0, beams=10)
    with pytest.raises(InputError):
        simulate_scan(p, lines=10, beams=10, spec=LidarSpec(height=0.001))
    c = simulate_scan(p, lines=20, beams=30).to_cloud()
    assert c.organized and c.shape == (20, 30) and len(c) <= 600
