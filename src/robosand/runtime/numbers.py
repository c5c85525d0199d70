"""A run's numbers, each defined once: force tracking RMSE and removed depth.

``teleop`` (from the loop's record), ``analyze`` (from the run log) and the report compute them with
these functions on the same samples, so one run has one number of each:

* the samples are the loop's ticks as the run log holds them (:class:`RunSamples`): time on the log's
  clock (integer nanoseconds), force reference and measured force (``/sander/force``), the pad centre
  from the joints (``/sander/pose``), the raw tachometer (``/sander/rpm``), the supervisor's state and
  the faults it reported (``/safety``);
* a fault that makes the readings wrong (:data:`UNRELIABLE_KINDS`: the F/T sensor's, the tachometer's,
  a loop stall) makes a *faulted span* (:func:`fault_spans`): from the first sample the fault spoiled
  (a frozen or stale force repeats its value exactly, a pinned tachometer reads pinned, a stall is the
  tick before the late one) to the end of the retract it caused (the next ``idle`` or ``stopped``
  tick). Those samples are excluded from both numbers, and reported: how long, which faults. Faults
  that leave the readings right (an E-stop, a lost controller, an IK failure) only end the sanding;
* :func:`force_tracking_rmse`: measured against reference force while ``sanding``, outside faulted
  spans (finite samples);
* :func:`removed_depth`: :func:`robosand.removal.removal_map` (one physics) over the pad's path,
  with the measured force while the pad presses (``approach``, ``sanding``, ``retract``: the force
  is on the part until the retract unloads it) and 0 elsewhere and in faulted spans, and the orbit
  speed from the tachometer cleaned as thesis 4.3 does.

A log without the supervisor's states (another tool's) counts every sample as sanding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..calibration.estimator import clean_rpm  # thesis 4.3, written once
from ..config import RPM, Config, SafetyConfig
from ..removal import Grid, removal_map

__all__ = ["RunSamples", "UNRELIABLE_KINDS", "PRESSING", "log_clock", "fault_spans", "excluded",
           "tracking_mask", "force_tracking_rmse", "removed_depth", "track_metrics"]

#: supervisor states in which the pad presses on the part (its force removes material)
PRESSING = ("approach", "sanding", "retract")
#: faults after which the logged force, rpm or timing are not what the pad did
UNRELIABLE_KINDS = ("ft-dropout", "ft-nan", "ft-spike", "ft-stuck", "rpm-pin", "loop-stall")
_ENDS = ("idle", "stopped")  # the retract a fault began is over


def log_clock(t) -> np.ndarray:
    """Loop times (s) as the run log stores and reads them back: integer nanoseconds (the writer's
    ``int(t * 1e9)``, the reader's ``ns * 1e-9``), so the loop's record and its log share one clock."""
    return np.trunc(np.asarray(t, dtype=float) * 1e9) * 1e-9


@dataclass
class RunSamples:
    """One row per loop tick: what the loop logged on that tick (SI; rpm in rpm, as the tachometer reads).

    ``state`` is None for a log without the supervisor's states; ``faults`` lists ``(tick, kinds)`` for
    the ticks on which the supervisor reported faults (each fault once, on the tick it appeared).
    """

    t: np.ndarray
    reference_n: np.ndarray
    measured_n: np.ndarray
    xy: np.ndarray
    rpm: np.ndarray
    state: np.ndarray | None = None
    faults: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.t.size)

    @classmethod
    def from_record(cls, rec: dict, faults=()) -> "RunSamples":
        """The loop's own record (:meth:`robosand.runtime.record.LoopRecord.arrays`): the same numbers
        its run log holds, on the log's clock."""
        return cls(log_clock(rec["t"]), np.asarray(rec["f_ref"], float), np.asarray(rec["f_meas"], float),
                   np.column_stack([rec["pad_x"], rec["pad_y"]]).astype(float), np.asarray(rec["rpm"], float),
                   np.asarray(rec["state"]).astype(str), [(int(i), tuple(k)) for i, k in faults])

    @classmethod
    def from_run(cls, run) -> "RunSamples":
        """A run log (:func:`robosand.runtime.runlog.read_run`): one sample per ``/sander/force`` message;
        the pose, rpm and safety message of the same tick (same time stamp) beside it. A log whose topics
        are not stamped tick by tick is interpolated (pose, rpm) or held (state) at the force's times."""
        f = run.force
        t = np.asarray(f.t, float)
        p = run.pose
        xy = np.full((t.size, 2), np.nan)
        if p.t.size:
            for k in range(2):
                xy[:, k] = _at(t, p.t, p.position[:, k])
        rpm = _at(t, run.rpm.t, run.rpm.rpm) if run.rpm.t.size else np.full(t.size, np.nan)
        state, faults = None, []
        sf = run.safety
        known = {"idle", "approach", "sanding", "retract", "stopped"}
        if sf.t.size and t.size and any(s in known for s in sf.state):
            idx = np.clip(np.searchsorted(sf.t, t, side="right") - 1, 0, sf.t.size - 1)
            state = np.asarray(sf.state, dtype=object)[idx].astype(str)
            state[t < sf.t[0]] = "idle"
        if sf.t.size and t.size:
            at = np.searchsorted(t, np.asarray(sf.t), side="left")
            for i, kinds in zip(at, sf.faults):
                if kinds and i < t.size:
                    faults.append((int(i), tuple(kinds)))
        return cls(t, np.asarray(f.reference_n, float), np.asarray(f.measured_n, float), xy, rpm, state, faults)


def _at(t: np.ndarray, ts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` (sampled at ``ts``) at the times ``t``: the value of the same time stamp where there is one,
    else linear interpolation over the finite samples (NaN outside them)."""
    ts, v = np.asarray(ts, float), np.asarray(v, float)
    if ts.size == t.size and np.array_equal(ts, t):
        return v.copy()
    out = np.full(t.size, np.nan)
    ok = np.isfinite(v)
    if ok.sum() >= 1:
        tv, vv = ts[ok], v[ok]
        out = np.interp(t, tv, vv, left=np.nan, right=np.nan)
    i = np.clip(np.searchsorted(ts, t), 0, max(ts.size - 1, 0))
    same = (ts.size > 0) & (ts[i] == t)
    out[same] = v[i[same]]
    return out


# --------------------------------------------------------------------------------------------
# Faulted spans
# --------------------------------------------------------------------------------------------


def fault_spans(s: RunSamples, safety: SafetyConfig | None = None, rpm_pinned: float = 6e7) -> tuple[np.ndarray, list]:
    """The samples that faults made unreliable: ``(mask, spans)``.

    ``spans`` lists ``{"faults", "t_start_s", "t_end_s", "seconds"}`` (merged where they overlap).
    ``safety`` gives the tachometer's plausible band (the supervisor's ``orbit_speed_min`` and ``_max``)
    and the loop's lateness rule uses the median tick period, as the supervisor's does.
    """
    n = len(s)
    mask = np.zeros(n, bool)
    raw: list[tuple[int, int, set]] = []
    if n == 0:
        return mask, []
    c = safety if safety is not None else SafetyConfig()
    for i, kinds in s.faults:
        bad = {k for k in kinds if k in UNRELIABLE_KINDS}
        if not bad or not 0 <= i < n:
            continue
        a = min(_onset(k, i, s, c, rpm_pinned) for k in bad)
        b = i + 1
        if s.state is None:
            b = n  # no states: nothing says when the retract ended
        else:
            while b < n and s.state[b] not in _ENDS:
                b += 1
        raw.append((a, b, bad))
    raw.sort(key=lambda r: r[0])
    merged: list[list] = []
    for a, b, k in raw:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
            merged[-1][2] |= k
        else:
            merged.append([a, b, set(k)])
    spans = []
    for a, b, k in merged:
        mask[a:b] = True
        t0, t1 = float(s.t[a]), float(s.t[min(b, n - 1)])
        spans.append({"faults": sorted(k), "t_start_s": t0, "t_end_s": t1, "seconds": t1 - t0})
    return mask, spans


def _onset(kind: str, i: int, s: RunSamples, c: SafetyConfig, rpm_pinned: float) -> int:
    """The first sample fault ``kind`` (reported on tick ``i``) spoiled, as the log shows it."""
    j = i
    if kind in ("ft-dropout", "ft-stuck"):
        # a stale or frozen sensor repeats its last reading exactly (a live one never does: noise)
        f = s.measured_n
        while j > 0 and f[j - 1] == f[j]:
            j -= 1
        return min(i, j + 1)
    if kind == "rpm-pin":
        lo, hi = c.orbit_speed_min / RPM, c.orbit_speed_max / RPM
        r = s.rpm
        while j > 0 and (r[j - 1] >= 0.5 * rpm_pinned or not lo <= r[j - 1] <= hi):
            j -= 1
        return j
    if kind == "loop-stall":
        # the sample before a late tick held over the stall (removal_map: sample i holds to t[i + 1])
        d = np.diff(s.t)
        dt = float(np.median(d)) if d.size else 0.0
        while j > 0 and d[j - 1] - dt > max(0.25 * dt, 5e-4):
            j -= 1
        return j
    return i  # ft-nan, ft-spike: seen on the sample they spoil


def excluded(s: RunSamples, spans: list) -> dict:
    """What :func:`fault_spans` took out: seconds in all, which faults, and the spans."""
    return {"seconds": float(sum(sp["seconds"] for sp in spans)),
            "faults": sorted({k for sp in spans for k in sp["faults"]}), "spans": spans}


# --------------------------------------------------------------------------------------------
# The two numbers
# --------------------------------------------------------------------------------------------


def tracking_mask(s: RunSamples, unreliable: np.ndarray) -> np.ndarray:
    """The samples force tracking is measured on: sanding, finite, outside faulted spans."""
    ok = np.isfinite(s.reference_n) & np.isfinite(s.measured_n) & ~unreliable
    if s.state is not None:
        ok &= s.state == "sanding"
    return ok


def force_tracking_rmse(s: RunSamples, unreliable: np.ndarray) -> float | None:
    """RMSE (N) of the measured against the reference force over :func:`tracking_mask`; None if empty."""
    k = tracking_mask(s, unreliable)
    if not np.any(k):
        return None
    e = s.measured_n[k] - s.reference_n[k]
    return float(math.sqrt(float(np.mean(e * e))))


@dataclass
class Removal:
    """:func:`removed_depth`'s answer: the summary (JSON), the map and the force it was computed with."""

    summary: dict
    grid: Grid | None = None
    depth: np.ndarray | None = None
    force: np.ndarray | None = None


def removed_depth(s: RunSamples, unreliable: np.ndarray, cfg: Config, *, k_p: float | None = None,
                  dx: float | None = None, contact_force: float = 0.0, exact: bool = True) -> Removal:
    """The depth the run removed, predicted from its samples (Eq. 3.1/3.9 through the removal map).

    Parameters
    ----------
    s : RunSamples
    unreliable : (N,) bool
        The faulted spans' samples (:func:`fault_spans`): no removal is booked on them.
    cfg : Config
        R and E (``sander``), the rpm cleaning (``trials``), the default cell size (``stroke.grid``) and,
        without ``k_p``, ``material.k_p``.
    k_p : float, optional
        Preston's constant the stack knows (its profile's); default ``cfg.material.k_p``.
    dx : float, optional
        Cell size of the map (m).
    contact_force : float
        Measured forces at or below this press nothing (N).
    exact : bool
        Mean sanding speed from Eq. 3.8 (default) or Eq. 3.17.
    """
    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    k_p = cfg.material.k_p if k_p is None else float(k_p)
    base = {"k_p": k_p, "pad_radius_m": R, "eccentricity_m": E}
    good = np.all(np.isfinite(s.xy), axis=1) if len(s) else np.zeros(0, bool)
    if good.sum() < 2:
        return Removal({**base, "available": False, "reason": "needs /sander/pose and /sander/force messages"})
    t, xy = s.t[good], s.xy[good]
    f = s.measured_n[good]
    press = np.isfinite(f) & (f > contact_force) & ~unreliable[good]
    if s.state is not None:
        press &= np.isin(s.state[good], PRESSING)
    force = np.where(press, f, 0.0)
    r = s.rpm
    tr = cfg.trials
    if np.any(np.isfinite(r)):
        rr = clean_rpm(np.where(np.isfinite(r), r, tr.rpm_pinned), tr.rpm_median_window, tr.rpm_pinned)
        omega = rr[good] * RPM
        omega_source = "/sander/rpm"
    else:
        omega = np.full(t.size, cfg.sander.orbit_speed)
        omega_source = "config sander.orbit_speed (no /sander/rpm)"
    dx = cfg.stroke.grid if dx is None else dx
    m = R + 2 * dx
    grid = Grid.covering(xy[:, 0].min() - m, xy[:, 0].max() + m, xy[:, 1].min() - m, xy[:, 1].max() + m, dx)
    depth = removal_map(grid, t, xy, force, omega, k_p, R, E, exact=exact)
    contact = force[:-1] > 0
    metrics = track_metrics(grid, depth, xy[:-1][contact], R)
    return Removal({**base, "available": True, "omega_source": omega_source, "grid": grid.to_dict(),
                    "path_samples": int(t.size), "contact_samples": int(contact.sum()),
                    "path_length_m": float(np.sum(np.hypot(*np.diff(xy, axis=0).T))), **metrics},
                   grid, depth, force)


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
