"""Analysis of a run log: force tracking (Fig. 7.8), predicted removal (Figs. 7.6-7.7), safety.

Works on any run log, from the twin or the cell: the force reference and the
measured force come from ``/sander/force``, the pad path from ``/sander/pose``
and the orbit speed from ``/sander/rpm``; the removal map is
:func:`robosand.removal.removal_map` over that path (one physics), with k_p,
R and E from the configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import RPM, Config
from ..removal import Grid, removal_map
from .runlog import Run

from ..calibration.estimator import clean_rpm  # thesis 4.3, written once

__all__ = ["moving_average", "track_metrics", "RunAnalysis", "analyze_run"]


def moving_average(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of ``x`` over ``window`` seconds (uneven sampling allowed).

    Fig. 7.8 smooths the measured force "using a moving average of the raw
    measured data"; each output is the mean of the samples within
    ``t_i +- window / 2`` (fewer at the ends).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.size == 0 or not window > 0:
        return x.copy()
    c = np.concatenate([[0.0], np.cumsum(x)])
    lo = np.searchsorted(t, t - 0.5 * window, side="left")
    hi = np.searchsorted(t, t + 0.5 * window, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def track_metrics(grid: Grid, depth: np.ndarray, xy: np.ndarray, R: float) -> dict:
    """Uniformity of the depth along the pad centre's track, away from its ends.

    A sample of the pad centre's (contact) track is *interior* when the track
    also passes within a cell and a half of the points a pad radius ahead and
    behind it along the direction of travel: the pad swept its whole diameter
    over that point. Near a turnaround or the end of a path it did not, and
    Eq. 3.16 (which expects the pad to travel its full diameter) under-predicts
    there (7.1). For the thesis's stroke these are the cells ``|x| <= A - R`` on
    ``y = 0`` of :func:`robosand.scenarios.stroke_metrics`; stops in the middle
    of a path stay interior (their over-sanding is the non-uniformity to see).
    """
    out = {"interior_cells": 0, "interior_mean_depth_m": float("nan"), "interior_cov": float("nan"),
           "interior_min_over_mean": float("nan"), "peak_over_interior_mean": float("nan"),
           "max_depth_m": float(depth.max()) if depth.size else 0.0,
           "volume_m3": float(depth.sum() * grid.dx ** 2)}
    if xy.shape[0] < 2:
        return out
    from scipy.spatial import cKDTree

    # direction of travel per sample; a sample at rest keeps the last direction
    step = np.diff(xy, axis=0, append=xy[-1:] + (xy[-1:] - xy[-2:-1]))
    n = np.hypot(step[:, 0], step[:, 1])
    moving = n > 1e-12
    if not np.any(moving):
        return out
    idx = np.where(moving, np.arange(n.size), -1)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(moving))
    idx[idx < 0] = first
    u = step[idx] / n[idx, None]
    tree = cKDTree(xy)
    tol = 1.5 * grid.dx
    ahead, _ = tree.query(xy + R * u, distance_upper_bound=tol)
    behind, _ = tree.query(xy - R * u, distance_upper_bound=tol)
    inner_xy = xy[np.isfinite(ahead) & np.isfinite(behind)]
    ix = np.rint((inner_xy[:, 0] - grid.x0) / grid.dx).astype(np.int64)
    iy = np.rint((inner_xy[:, 1] - grid.y0) / grid.dx).astype(np.int64)
    ok = (ix >= 0) & (ix < grid.nx) & (iy >= 0) & (iy < grid.ny)
    if not np.any(ok):
        return out
    inner = np.unique(np.column_stack([iy[ok], ix[ok]]), axis=0)
    di = depth[inner[:, 0], inner[:, 1]]
    mean = float(di.mean())
    out.update(interior_cells=int(inner.shape[0]), interior_mean_depth_m=mean)
    if mean > 0:
        out.update(interior_cov=float(di.std() / mean), interior_min_over_mean=float(di.min() / mean),
                   peak_over_interior_mean=float(depth.max() / mean))
    return out


@dataclass
class RunAnalysis:
    """Everything ``robosand analyze`` reports, plus the arrays for its figures."""

    summary: dict
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reference_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    measured_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    smoothed_n: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rpm_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rpm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    grid: Grid | None = None
    depth: np.ndarray | None = None

    def to_json(self) -> dict:
        return self.summary


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2))) if a.size else float("nan")


def analyze_run(run: Run, cfg: Config, *, window: float = 0.5, dx: float | None = None,
                contact_force: float = 0.0, exact: bool = True) -> RunAnalysis:
    """Analyze a run read by :func:`~robosand.runtime.runlog.read_run`.

    Parameters
    ----------
    run : Run
    cfg : Config
        k_p (``material.k_p``), R and E (``sander``), the rpm cleaning (``trials``)
        and the default cell size (``stroke.grid``).
    window : float
        Moving-average window of the measured force (s), Fig. 7.8.
    dx : float, optional
        Removal-map cell size (m).
    contact_force : float
        Samples with a measured force at or below this are off the surface (N).
    exact : bool
        Mean sanding speed from Eq. 3.8 (default) or Eq. 3.17.
    """
    f = run.force
    ok = np.isfinite(f.reference_n) & np.isfinite(f.measured_n)
    t, ref, meas = f.t[ok], f.reference_n[ok], f.measured_n[ok]
    smooth = moving_average(t, meas, window)
    summary: dict = {
        "path": str(run.path), "duration_s": run.duration_s, "messages": run.messages, "topics": run.topics,
        "truncated": run.truncated, "problem": run.problem, "bad_messages": run.bad_messages,
        "force_samples": int(t.size),
        "force_tracking_rmse_n": _rmse(meas, ref),
        "force_tracking_rmse_smoothed_n": _rmse(smooth, ref),
        "force_tracking_mean_error_n": float(np.mean(meas - ref)) if t.size else float("nan"),
        "max_force_n": float(np.max(meas)) if t.size else float("nan"),
        "max_reference_n": float(np.max(ref)) if t.size else float("nan"),
        "moving_average_window_s": float(window),
        "safety_events": run.safety_events,
        "faults": sorted({x for e in run.safety_events for x in e["faults"]}),
    }
    res = RunAnalysis(summary, t, ref, meas, smooth)
    # orbit speed: thesis 4.3's cleaning, then onto the path's times
    tr = cfg.trials
    rpm = clean_rpm(run.rpm.rpm, tr.rpm_median_window, tr.rpm_pinned) if run.rpm.t.size else np.zeros(0)
    res.rpm_t, res.rpm = run.rpm.t, rpm
    summary["mean_rpm"] = float(np.mean(rpm)) if rpm.size else None
    summary["removal"] = _removal(run, cfg, res, dx, contact_force, exact)
    return res


def _removal(run: Run, cfg: Config, res: RunAnalysis, dx: float | None, contact_force: float, exact: bool) -> dict:
    p = run.pose
    good = np.all(np.isfinite(p.position), axis=1) if p.t.size else np.zeros(0, bool)
    tp, xy = p.t[good], p.position[good, :2]
    R, E, k_p = cfg.sander.pad_radius, cfg.sander.eccentricity, cfg.material.k_p
    base = {"k_p": k_p, "pad_radius_m": R, "eccentricity_m": E}
    if tp.size < 2 or res.t.size == 0:
        return {**base, "available": False, "reason": "needs /sander/pose and /sander/force messages"}
    # keep the pose samples inside the force record (no extrapolated forces)
    inside = (tp >= res.t[0]) & (tp <= res.t[-1])
    tp, xy = tp[inside], xy[inside]
    if tp.size < 2:
        return {**base, "available": False, "reason": "/sander/pose and /sander/force do not overlap in time"}
    force = np.interp(tp, res.t, res.measured_n)
    force = np.where(force > contact_force, force, 0.0)
    if res.rpm.size:
        omega = np.interp(tp, res.rpm_t, res.rpm) * RPM
        omega_source = "/sander/rpm"
    else:
        omega = np.full(tp.size, cfg.sander.orbit_speed)
        omega_source = "config sander.orbit_speed (no /sander/rpm)"
    dx = cfg.stroke.grid if dx is None else dx
    m = R + 2 * dx
    grid = Grid.covering(xy[:, 0].min() - m, xy[:, 0].max() + m, xy[:, 1].min() - m, xy[:, 1].max() + m, dx)
    depth = removal_map(grid, tp, xy, force, omega, k_p, R, E, exact=exact)
    res.grid, res.depth = grid, depth
    contact = force[:-1] > 0
    metrics = track_metrics(grid, depth, xy[:-1][contact], R)
    return {**base, "available": True, "omega_source": omega_source, "grid": grid.to_dict(),
            "path_samples": int(tp.size), "contact_samples": int(contact.sum()),
            "path_length_m": float(np.sum(np.hypot(*np.diff(xy, axis=0).T))), **metrics}
