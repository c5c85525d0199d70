"""Table removal (RANSAC + least squares) and normals (windowed PCA / KD-tree) on the twin's scans (2.2.1)."""

import time

import numpy as np
import pytest

from robosand.perception import Cloud, ProcessParams, fit_table_plane, normals_knn, normals_organized, process_cloud
from robosand.perception.normals import smallest_eigvec
from robosand.twin.lidar import TABLE, TOP, LidarSpec, simulate_scan
from robosand.twin.panels import PANEL_NAMES, get_panel


def _angles(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1)))


@pytest.fixture(scope="module")
def scans():
    # 400 x 400 rays: ~2.4 mm spacing, small enough for a fast test.
    return {n: simulate_scan(get_panel(n), lines=400, beams=400, seed=7) for n in PANEL_NAMES}


def _interior(s, tr, margin):
    x0, x1, y0, y1 = s.panel.bounds
    return ((tr[:, 0] > x0 + margin) & (tr[:, 0] < x1 - margin) & (tr[:, 1] > y0 + margin)
            & (tr[:, 1] < y1 - margin))


@pytest.mark.parametrize("name", PANEL_NAMES)
def test_process_twin_scan(scans, name):
    s = scans[name]
    cloud = s.to_cloud()
    res = process_cloud(cloud, ProcessParams(window=11))
    lab = s.label[cloud.line, cloud.beam]
    # Table at z = 0 (the twin's frame): plane (0, 0, 1, 0) to within the noise's reach.
    a, b, c, d = res.plane.coef
    assert c > 0.99999 and abs(d) < 2e-4
    assert 1 - res.kept[lab == TABLE].mean() >= 0.995       # table points removed
    assert res.kept[lab == TOP].mean() >= 0.99              # panel points kept
    o = res.cloud
    tr = s.truth[o.line, o.beam]
    inner = _interior(s, tr, 0.04) & (s.label[o.line, o.beam] == TOP)
    err = _angles(o.normals[inner], s.panel.normal(tr[inner, 0], tr[inner, 1]))
    # 11 x 11 windows of ~2.4 mm at 0.5 mm range noise: the plane-fit slope error is
    # sigma sqrt(12) / (k^2 h) ~ 0.4 deg per axis, so a median ~0.5 deg and p95 ~1.1 deg.
    assert np.median(err) < 0.8 and np.percentile(err, 95) < 1.6
    assert (o.normals[:, 2] > 0).all()                      # oriented toward the scanner


def test_flat_panel_top_is_not_the_table(scans):
    # The flat panel's top is a big plane too; the table is the one with nothing below it.
    res = process_cloud(scans["flat"].to_cloud())
    assert abs(res.plane.coef[3]) < 2e-4                    # z = 0, not z = thickness


def test_tilted_table_and_unorganized(scans):
    s = scans["moose-nose"]
    cloud = s.to_cloud()
    th = np.radians(5.0)
    R = np.array([[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
    pts = cloud.points @ R.T + [0.1, -0.2, 0.3]
    res = process_cloud(Cloud(pts), ProcessParams(knn=50))
    n = res.plane.coef[:3]
    assert _angles(n[None], (R @ [0, 0, 1])[None])[0] < 0.02  # least-squares refined plane, 1e5 inliers
    lab = s.label[cloud.line, cloud.beam]
    assert 1 - res.kept[lab == TABLE].mean() >= 0.995 and res.kept[lab == TOP].mean() >= 0.99
    assert res.method.startswith("kd-tree")


def test_smallest_eigvec_matches_eigh():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(500, 3, 3))
    C = A @ A.transpose(0, 2, 1) * 10.0 ** rng.uniform(-8, 2, (500, 1, 1))
    v, lam = smallest_eigvec(C[:, 0, 0], C[:, 0, 1], C[:, 0, 2], C[:, 1, 1], C[:, 1, 2], C[:, 2, 2])
    w, V = np.linalg.eigh(C)
    assert np.allclose(lam, w[:, 0], rtol=1e-6, atol=1e-9 * w[:, 2])
    assert np.allclose(np.abs(np.einsum("ij,ij->i", v, V[:, :, 0])), 1.0, atol=1e-6)


def test_normals_of_planes_with_holes():
    rng = np.random.default_rng(1)
    n_true = np.array([0.2, -0.3, 0.9])
    n_true /= np.linalg.norm(n_true)
    u = np.cross(n_true, [1, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n_true, u)
    i, j = np.meshgrid(np.arange(60), np.arange(50), indexing="ij")
    grid = (i[..., None] * u + j[..., None] * v) * 1e-3 + 0.5
    grid[rng.random(i.shape) < 0.3] = np.nan                  # 30 % dropouts inside the windows
    nrm, cnt = normals_organized(grid, 9)
    ok = np.isfinite(grid).all(-1)
    assert np.isfinite(nrm[ok]).all() and np.isnan(nrm[~ok]).all()
    assert _angles(nrm[ok], np.broadcast_to(n_true, nrm[ok].shape)).max() < 1e-4
    k = normals_knn(grid[ok], 20)
    assert _angles(k, np.broadcast_to(n_true, k.shape)).max() < 1e-4


@pytest.mark.parametrize("pts", [np.empty((0, 3)), np.zeros((1, 3)), np.ones((2, 3)), np.zeros((1000, 3)),
                                 np.column_stack([np.linspace(0, 1, 5000)] * 3)])
def test_degenerate_clouds_end_quickly(pts):
    # Empty, < 3 points, all equal, all collinear: no plane, no hang (cf. RANSAC hangs on degenerate input).
    t0 = time.perf_counter()
    pl = fit_table_plane(pts)
    res = process_cloud(Cloud(pts))
    assert time.perf_counter() - t0 < 2.0
    assert not pl.found and res.plane.coef is None
    assert len(res.cloud) == 0 or np.isfinite(res.cloud.normals).all()


def test_one_plane_and_no_table():
    rng = np.random.default_rng(2)
    xy = rng.uniform(-0.5, 0.5, (20000, 2))
    plane = np.column_stack([xy, np.full(len(xy), 0.2)])
    # Every point on one plane: that plane is the table, and nothing is left (documented result).
    res = process_cloud(Cloud(plane))
    assert res.plane.found and len(res.cloud) == 0
    # No table in view (only a curved panel top): no plane holds 10 % of the points; nothing is removed.
    p = get_panel("moose-nose")
    x0, x1, y0, y1 = p.bounds
    x = rng.uniform(x0, x1, 30000)
    y = rng.uniform(y0, y1, 30000)
    cloud = Cloud(np.column_stack([x, y, p.height(x, y) + rng.normal(0, 5e-4, x.size)]))
    res = process_cloud(cloud)
    assert not res.plane.found and res.to_json()["table_plane"] is None
    assert len(res.cloud) == len(cloud)


def test_duplicated_points_and_bounded_ransac():
    s = simulate_scan(get_panel("sidewall"), lines=150, beams=150, seed=1)
    pts = s.to_cloud().points
    dup = np.concatenate([pts, pts, pts])
    res = process_cloud(Cloud(dup), ProcessParams(knn=30))
    assert res.plane.found and abs(res.plane.coef[3]) < 5e-4
    t0 = time.perf_counter()
    fit_table_plane(np.random.default_rng(0).normal(size=(200000, 3)), max_iterations=10 ** 6, max_time=0.2)
    assert time.perf_counter() - t0 < 1.5                    # the time bound holds on pure noise


def test_noisy_scan_spec():
    # A coarser, noisier scan still meets the removal fractions with a threshold of 6 sigma.
    s = simulate_scan(get_panel("sidewall"), lines=200, beams=200, spec=LidarSpec(range_noise=1e-3), seed=5)
    cloud = s.to_cloud()
    res = process_cloud(cloud, ProcessParams(threshold=6e-3))
    lab = s.label[cloud.line, cloud.beam]
    assert 1 - res.kept[lab == TABLE].mean() >= 0.995 and res.kept[lab == TOP].mean() >= 0.99


def test_nonfinite_points_in_code_built_clouds():
    s = simulate_scan(get_panel("flat"), lines=120, beams=120, seed=2)
    c = s.to_cloud()
    pts = c.points.copy()
    pts[::50] = np.nan
    pts[1::97, 2] = np.inf
    for cloud in (Cloud(pts, line=c.line, beam=c.beam, shape=c.shape), Cloud(pts)):
        res = process_cloud(cloud, ProcessParams(knn=20))
        assert res.points_in == len(pts) and res.plane.found and len(res.plane.inliers) == len(pts)
        assert not res.kept[::50].any() and np.isfinite(res.cloud.points).all()
        assert np.isfinite(res.cloud.normals).all() and len(res.cloud) == res.kept.sum()


def test_row_blocks_equal_one_block(scans, monkeypatch):
    # Bounded memory: normals computed in row blocks (with window context) equal the one-block result.
    import robosand.perception.normals as nm

    s = scans["moose-nose"]
    grid = s.points.copy()
    one, c1 = normals_organized(grid, 9)
    monkeypatch.setattr(nm, "BLOCK_CELLS", 4000)
    many, c2 = normals_organized(grid, 9)
    assert np.array_equal(c1, c2)
    # (single-precision eigen solution: equal to ~1e-5 where two eigenvalues are close)
    assert np.allclose(np.nan_to_num(one, nan=9.0), np.nan_to_num(many, nan=9.0), atol=1e-4)
