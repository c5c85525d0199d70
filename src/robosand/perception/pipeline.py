"""The scan processing of thesis 2.2.1 as one call: read, drop the table, estimate normals, write."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import ScanConfig
from ..errors import InputError
from .io import Cloud, read_cloud, write_cloud
from .normals import normals_knn, normals_organized
from .table import TablePlane, fit_table_plane, remove_table


@dataclass
class ProcessParams:
    """Processing parameters (SI); defaults are config section ``scan``'s (not restated here)."""

    threshold: float = ScanConfig.table_threshold
    ransac_iterations: int = ScanConfig.ransac_iterations
    ransac_time: float = ScanConfig.ransac_time
    min_table_fraction: float = ScanConfig.min_table_fraction
    window: int = ScanConfig.normal_window
    knn: int = ScanConfig.normal_knn
    max_unorganized: int = ScanConfig.max_unorganized_points
    min_points: int = 6
    seed: int = 0

    @classmethod
    def from_config(cls, cfg, **over) -> "ProcessParams":
        s = cfg.scan
        p = cls(threshold=s.table_threshold, ransac_iterations=s.ransac_iterations, ransac_time=s.ransac_time,
                min_table_fraction=s.min_table_fraction, window=s.normal_window, knn=s.normal_knn,
                max_unorganized=s.max_unorganized_points)
        for k, v in over.items():
            if v is not None:
                setattr(p, k, v)
        return p


@dataclass
class ProcessResult:
    """The part's points with normals, the table plane and the timings."""

    cloud: Cloud
    plane: TablePlane
    points_in: int
    kept: np.ndarray          # mask over the input's points: kept in the output
    method: str
    timings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"points_in": self.points_in, "points_out": len(self.cloud),
                "table_plane": None if self.plane.coef is None else [float(c) for c in self.plane.coef],
                "table_found": bool(self.plane.found), "table_points": int(self.plane.inliers.sum()),
                "normals": self.method, "timings_s": self.timings,
                "elapsed_s": float(sum(self.timings.values()))}


def process_cloud(cloud: Cloud, params: ProcessParams | None = None, source: str | None = None,
                  progress=None) -> ProcessResult:
    """Drop the table and estimate the normals of what remains (thesis 2.2.1).

    Points whose normal cannot be fitted (fewer than ``min_points`` valid neighbours, or a
    degenerate neighbourhood such as all points on a line) are dropped from the output.
    An empty cloud gives an empty result (no table found). An unorganized cloud with more than
    ``params.max_unorganized`` points above the table is an InputError (naming ``source``) before
    the normals: they would take minutes. ``progress(stage)``, if given, hears each stage's name.
    """
    say = progress or (lambda _stage: None)
    p = params or ProcessParams()
    if p.threshold <= 0 or not np.isfinite(p.threshold):
        raise InputError(f"--threshold: must be positive, got {p.threshold}")
    if p.window < 3:
        raise InputError(f"--window: must be at least 3, got {p.window}")
    t = {}
    import scipy.ndimage  # noqa: F401  (imported before the clock starts: timings are the work, not imports)
    import scipy.spatial  # noqa: F401

    t0 = time.perf_counter()
    n_in = len(cloud)
    P = cloud.points
    finite = np.isfinite(P[:, 0] + P[:, 1] + P[:, 2])
    full = cloud
    if not finite.all():  # a Cloud built in code may hold NaN/Inf points: they are dropouts
        cloud = cloud.subset(finite)
    pts = cloud.points
    say("table plane")
    plane = fit_table_plane(pts, threshold=p.threshold, max_iterations=p.ransac_iterations, max_time=p.ransac_time,
                            min_fraction=p.min_table_fraction, seed=p.seed)
    keep = remove_table(pts, plane, p.threshold)
    t["table_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say("normals")
    if cloud.organized:
        kidx = np.flatnonzero(keep)
        li, be = np.take(cloud.line, kidx), np.take(cloud.beam, kidx)
        if li.size:
            # The grid of the kept points' bounding box (plus the window) is all the normals need.
            h = p.window // 2
            r0, c0 = max(int(li.min()) - h, 0), max(int(be.min()) - h, 0)
            r1, c1 = int(li.max()) + h + 1, int(be.max()) + h + 1
            grid = np.full((r1 - r0, c1 - c0, 3), np.nan)
            grid[li - r0, be - c0] = np.take(pts, kidx, axis=0)
            nrm_grid, _ = normals_organized(grid, p.window, p.min_points)
            nrm = nrm_grid[li - r0, be - c0]
        else:
            nrm = np.empty((0, 3))
        method = f"organized {p.window}x{p.window} window"
    else:
        n_keep = int(np.count_nonzero(keep))
        if n_keep > p.max_unorganized:
            raise InputError(f"{source or 'the cloud'}: {n_keep:,} points above the table in an unorganized cloud, "
                             f"more than scan.max_unorganized_points ({p.max_unorganized:,}): thin it first "
                             "(a voxel grid) or raise that key")
        nrm = normals_knn(pts[keep], p.knn) if keep.any() else np.empty((0, 3))
        method = f"kd-tree {p.knn} nearest"
    ok = np.isfinite(nrm[:, 0] + nrm[:, 1] + nrm[:, 2])
    idx = np.flatnonzero(keep)[ok]
    kept = np.zeros(n_in, bool)
    kept[np.flatnonzero(finite)[idx]] = True
    if full is not cloud:  # the plane's inlier mask over the caller's points
        inl = np.zeros(n_in, bool)
        inl[finite] = plane.inliers
        plane.inliers = inl
    out = Cloud(np.take(pts, idx, axis=0), nrm if ok.all() else nrm[ok],
                None if cloud.line is None else np.take(cloud.line, idx),
                None if cloud.beam is None else np.take(cloud.beam, idx), cloud.shape)
    t["normals_s"] = time.perf_counter() - t0
    return ProcessResult(out, plane, n_in, kept, method, t)


def process_file(src: str | Path, dst: str | Path, params: ProcessParams | None = None,
                 progress=None) -> ProcessResult:
    """Read ``src``, process it, write ``dst`` (PLY with x y z nx ny nz [line beam], or .pcd/.npy);
    ``progress(stage)``, if given, hears each stage's name."""
    say = progress or (lambda _stage: None)
    t0 = time.perf_counter()
    say("reading")
    cloud = read_cloud(src)
    t_read = time.perf_counter() - t0
    res = process_cloud(cloud, params, source=str(src), progress=progress)
    if len(res.cloud) == 0:  # an empty part is no result: never replace a good file with it
        from ..errors import InputError

        raise InputError(f"{src}: no point of {res.points_in} is left after dropping the table (is --threshold "
                         f"in the unit meant?); nothing written to {dst}")
    t0 = time.perf_counter()
    say("writing")
    write_cloud(dst, res.cloud)
    res.timings = {"read_s": t_read, **res.timings, "write_s": time.perf_counter() - t0}
    return res
