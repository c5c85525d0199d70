"""Benchmark: processing a 1e6-point organized twin scan of the sidewall panel (thesis 2.2.1), against Open3D.

Targets: the whole ``scan process`` (read + table removal + normals + write) <= 0.5 s; normal error on the
panel's interior (more than one neighbourhood from the edge) median <= 0.5 deg, p95 <= 1.5 deg at 0.5 mm
noise; table points removed >= 99.5 %, panel points kept >= 99 %; >= 5x faster than Open3D
(``segment_plane`` + ``estimate_normals`` KNN 30) and more accurate.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.perception import Cloud, ProcessParams, SurfaceMap, process_cloud, process_file  # noqa: E402
from robosand.perception.io import write_ply  # noqa: E402
from robosand.twin.lidar import TABLE, TOP, LidarSpec, simulate_scan  # noqa: E402
from robosand.twin.panels import get_panel  # noqa: E402

cfg = Config()
panel = get_panel("sidewall")
t0 = time.perf_counter()
scan = simulate_scan(panel, lines=1000, beams=1000, spec=LidarSpec.from_config(cfg), seed=0)
t_sim = time.perf_counter() - t0
cloud = scan.to_cloud()
tmp = Path(tempfile.mkdtemp())
src = tmp / "scan.ply"
write_ply(src, cloud)
label = scan.label[cloud.line, cloud.beam]
truth = scan.truth[cloud.line, cloud.beam]
n_true = panel.normal(truth[:, 0], truth[:, 1])
k = cfg.scan.normal_window
# Interior: farther from the panel's edge than the window's extent (k cells of the scan's spacing).
spacing = max(np.diff(scan.origins[:, 0]).mean(), cfg.scan.scanner_height * np.diff(scan.angles).mean())
margin = k * spacing
x0, x1, y0, y1 = panel.bounds
interior = ((truth[:, 0] > x0 + margin) & (truth[:, 0] < x1 - margin) & (truth[:, 1] > y0 + margin)
            & (truth[:, 1] < y1 - margin) & (label == TOP))


def errors(kept_idx, normals):
    m = interior[kept_idx]
    e = np.einsum("ij,ij->i", normals[m], n_true[kept_idx][m])
    e = np.degrees(np.arccos(np.clip(np.abs(e), -1, 1)))
    return float(np.median(e)), float(np.percentile(e, 95)), int(m.sum()), int(interior.sum())


def fractions(kept_mask):
    return 100 * (1 - kept_mask[label == TABLE].mean()), 100 * kept_mask[label == TOP].mean()


rows = []
params = ProcessParams.from_config(cfg)
best, med, res = best_of(lambda: process_file(src, tmp / "out.ply", params), repeat=5)
kept_idx = np.flatnonzero(res.kept)
md, p95, nint, nall = errors(kept_idx, res.cloud.normals)
tr, pk = fractions(res.kept)
rows.append(("robosand, organized " + f"{k}x{k}", f"{best:.3f}", f"{med:.3f}", f"{md:.3f}", f"{p95:.3f}",
             f"{tr:.3f}", f"{pk:.3f}"))
timings = res.timings
plane = res.plane.coef

# The same cloud without its organization: robosand's KD-tree path.
flat = Cloud(cloud.points)
for kk in (30,):
    b2, m2, r2 = best_of(lambda: process_cloud(flat, ProcessParams.from_config(cfg, knn=kk)), repeat=2)
    ki = np.flatnonzero(r2.kept)
    a, c, _, _ = errors(ki, r2.cloud.normals)
    t_, p_ = fractions(r2.kept)
    rows.append((f"robosand, kd-tree KNN {kk} (no read/write)", f"{b2:.3f}", f"{m2:.3f}", f"{a:.3f}", f"{c:.3f}",
                 f"{t_:.3f}", f"{p_:.3f}"))

o3d_note = ""
try:
    import open3d as o3d

    def run_o3d():
        pc = o3d.io.read_point_cloud(str(src))
        _, inl = pc.segment_plane(distance_threshold=cfg.scan.table_threshold, ransac_n=3, num_iterations=1000)
        part = pc.select_by_index(inl, invert=True)
        part.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
        part.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
        o3d.io.write_point_cloud(str(tmp / "o3d.ply"), part)
        return inl, part

    b3, m3, (inl, part) = best_of(run_o3d, repeat=3)
    kept = np.ones(len(cloud), bool)
    kept[np.asarray(inl)] = False
    ki = np.flatnonzero(kept)
    a, c, _, _ = errors(ki, np.asarray(part.normals))
    t_, p_ = fractions(kept)
    rows.append((f"Open3D {o3d.__version__} (segment_plane + KNN 30)", f"{b3:.3f}", f"{m3:.3f}", f"{a:.3f}",
                 f"{c:.3f}", f"{t_:.3f}", f"{p_:.3f}"))
    o3d_note = f"speed-up over Open3D (best times): {b3 / best:.1f}x"

    # Open3D with a neighbourhood as large as robosand's window (k^2 points): accuracy at equal support.
    def run_o3d_big():
        pc = o3d.io.read_point_cloud(str(src))
        _, inl = pc.segment_plane(distance_threshold=cfg.scan.table_threshold, ransac_n=3, num_iterations=1000)
        part = pc.select_by_index(inl, invert=True)
        part.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(k * k))
        part.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
        return inl, part

    b4, m4, (inl, part) = best_of(run_o3d_big, repeat=1)
    a, c, _, _ = errors(ki, np.asarray(part.normals))
    rows.append((f"Open3D, KNN {k * k} (= window's points; no write)", f"{b4:.3f}", f"{m4:.3f}", f"{a:.3f}",
                 f"{c:.3f}", f"{t_:.3f}", f"{p_:.3f}"))
except ImportError as exc:
    o3d_note = f"Open3D not installed ({exc}); only robosand measured"

print_table(f"Sidewall scan, {len(cloud)} points (1000 x 1000 rays, 0.5 mm noise); "
            f"interior = {nint} points more than {margin * 1e3:.0f} mm from the edge",
            rows, ("pipeline", "best (s)", "median (s)", "normal err median (deg)", "p95 (deg)",
                   "table removed (%)", "panel kept (%)"))
print(o3d_note)
print("robosand stages, last run (s): " + ", ".join(f"{k_}={v:.3f}" for k_, v in timings.items()))
print(f"table plane: {np.round(plane, 7).tolist()}; twin scan of 1e6 rays: {t_sim:.3f} s")
sm = SurfaceMap.from_cloud(res.cloud.points, res.cloud.normals, cfg.scan.surface_cell)
xs = np.random.default_rng(0).uniform(x0, x1, 20000).tolist()
ys = np.random.default_rng(1).uniform(y0, y1, 20000).tolist()
t0 = time.perf_counter()
for a_, b_ in zip(xs, ys):
    sm.query1(a_, b_)
print(f"SurfaceMap.query1: {(time.perf_counter() - t0) / len(xs) * 1e6:.2f} us per call ({sm})")
