"""Analysis of a run log: force tracking (Fig. 7.8), predicted removal (Figs. 7.6-7.7), safety.

Works on any run log, from the twin or the cell: the force reference and the
measured force come from ``/sander/force``, the pad path from ``/sander/pose``,
the orbit speed from ``/sander/rpm`` and the supervisor's states and faults from
``/safety``. The force tracking RMSE and the removed depth are
:mod:`robosand.runtime.numbers`' (the functions ``teleop``'s summary uses, on the
same samples: while sanding, faulted spans excluded and listed); the removal map
is :func:`robosand.removal.removal_map` over the path (one physics), with R and
E from the configuration and k_p the stack's (the run's, as its log records it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..removal import Grid
from .numbers import (RunSamples, excluded, fault_spans, force_tracking_rmse, removed_depth, track_metrics,
                      tracking_mask)
from .runlog import Run

from ..calibration.estimator import clean_rpm  # thesis 4.3, written once  # noqa: F401 (re-exported)

__all__ = ["moving_average", "track_metrics", "RunAnalysis", "analyze_run", "run_k_p"]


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
    unreliable: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # per sample of ``t``: faulted

    def to_json(self) -> dict:
        return self.summary


def run_k_p(run: Run, cfg: Config, k_p: float | None = None) -> tuple[float, str]:
    """The k_p to predict a run's removal with, and where it came from: ``k_p`` if given (a profile's),
    else the one the run's log records (``teleop`` writes the stack's), else ``material.k_p``."""
    if k_p is not None:
        return float(k_p), "given"
    meta = run.metadata.get("robosand", {}) if isinstance(run.metadata, dict) else {}
    try:
        v = float(meta["k_p"])
        if v > 0 and v == v and v != float("inf"):
            return v, "the run log's metadata"
    except (KeyError, TypeError, ValueError):
        pass
    return float(cfg.material.k_p), "config material.k_p"


def analyze_run(run: Run, cfg: Config, *, window: float = 0.5, dx: float | None = None,
                contact_force: float = 0.0, exact: bool = True, k_p: float | None = None) -> RunAnalysis:
    """Analyze a run read by :func:`~robosand.runtime.runlog.read_run`.

    Parameters
    ----------
    run : Run
    cfg : Config
        R and E (``sander``), the rpm cleaning (``trials``), the tachometer's band and the loop's
        lateness rule for the faulted spans (``safety``) and the default cell size (``stroke.grid``).
    window : float
        Moving-average window of the measured force (s), Fig. 7.8.
    dx : float, optional
        Removal-map cell size (m).
    contact_force : float
        Samples with a measured force at or below this are off the surface (N).
    exact : bool
        Mean sanding speed from Eq. 3.8 (default) or Eq. 3.17.
    k_p : float, optional
        Preston's constant to predict with (see :func:`run_k_p`).
    """
    s = RunSamples.from_run(run)
    unreliable, spans = fault_spans(s, cfg.safety, cfg.trials.rpm_pinned)
    f = run.force
    ok = np.isfinite(s.reference_n) & np.isfinite(s.measured_n)
    t, ref, meas = s.t[ok], s.reference_n[ok], s.measured_n[ok]
    rel = ~unreliable[ok]  # the moving average leaves the faulted spans out (NaN there)
    smooth = np.full(t.size, np.nan)
    smooth[rel] = moving_average(t[rel], meas[rel], window)
    track = tracking_mask(s, unreliable)[ok]
    rmse_s = (float(np.sqrt(np.mean((smooth[track] - ref[track]) ** 2))) if np.any(track) else None)
    summary: dict = {
        "path": str(run.path), "duration_s": run.duration_s, "messages": run.messages, "topics": run.topics,
        "truncated": run.truncated, "problem": run.problem, "bad_messages": run.bad_messages,
        "force_samples": int(f.t.size),
        "tracking_samples": int(track.sum()),
        "states": "/safety" if s.state is not None else "none in the log: every sample counts as sanding",
        "force_tracking_rmse_n": force_tracking_rmse(s, unreliable),
        "force_tracking_rmse_smoothed_n": rmse_s,
        "force_tracking_mean_error_n": float(np.mean(meas[track] - ref[track])) if np.any(track) else None,
        "max_force_n": float(np.max(meas)) if t.size else float("nan"),
        "max_reference_n": float(np.max(ref)) if t.size else float("nan"),
        "moving_average_window_s": float(window),
        "excluded": excluded(s, spans),
        "safety_events": run.safety_events,
        "faults": sorted({x for e in run.safety_events for x in e["faults"]}),
    }
    res = RunAnalysis(summary, t, ref, meas, smooth)
    res.unreliable = unreliable[ok]
    # orbit speed: thesis 4.3's cleaning (the figure's; the removal cleans the tick-aligned series itself)
    tr = cfg.trials
    rpm = clean_rpm(run.rpm.rpm, tr.rpm_median_window, tr.rpm_pinned) if run.rpm.t.size else np.zeros(0)
    res.rpm_t, res.rpm = run.rpm.t, rpm
    summary["mean_rpm"] = float(np.mean(rpm)) if rpm.size else None
    k, source = run_k_p(run, cfg, k_p)
    rem = removed_depth(s, unreliable, cfg, k_p=k, dx=dx, contact_force=contact_force, exact=exact)
    res.grid, res.depth = rem.grid, rem.depth
    summary["removal"] = {**rem.summary, "k_p_source": source}
    return res
