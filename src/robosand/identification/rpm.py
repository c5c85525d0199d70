"""The sander's orbit speed against normal force (thesis 5.2, Figs. 5.3-5.4).

The force is smoothed by a first-order low-pass (time constant 0.15 s), spikes of the rpm
are removed by a median filter (31 samples), and a straight line rpm(f) is fitted to the
filtered pairs. Readings pinned at 6e7 rpm (thesis 4.3) are dropped before filtering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..rpm import RpmModel


def lowpass_first_order(x, dt: float, tau: float) -> np.ndarray:
    """``tau y' + y = x`` sampled exactly for a held input, starting at ``y[0] = x[0]``."""
    from scipy import signal

    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return x
    a = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
    y, _ = signal.lfilter([a], [1.0, a - 1.0], x, zi=[(1.0 - a) * x[0]])
    return y


def median_filter(x, window: int) -> np.ndarray:
    """Centred running median of ``window`` samples (edges: the nearest sample repeated)."""
    from scipy import ndimage

    return ndimage.median_filter(np.asarray(x, dtype=float), size=max(int(window), 1), mode="nearest")


@dataclass
class RpmFit:
    """The fitted rpm model and the filtered data behind it."""

    model: RpmModel
    r2: float
    t: np.ndarray
    force: np.ndarray
    rpm: np.ndarray
    force_filtered: np.ndarray
    rpm_filtered: np.ndarray
    kept: np.ndarray  # mask of the samples used (not pinned)

    def to_json(self) -> dict:
        return {"intercept_rpm": self.model.intercept_rpm, "slope_rpm_per_n": self.model.slope_rpm_per_n,
                "r2": self.r2, "samples": int(self.kept.sum()), "dropped_pinned": int((~self.kept).sum())}


def fit_rpm(t, force, rpm, *, tau: float = 0.15, window: int = 31, pinned: float = 6e7) -> RpmFit:
    """Fit ``rpm = intercept + slope * f`` to low-passed force and median-filtered rpm (thesis 5.2)."""
    t = np.asarray(t, dtype=float)
    force = np.asarray(force, dtype=float)
    rpm = np.asarray(rpm, dtype=float)
    kept = rpm < 0.5 * pinned
    if kept.sum() < 3:
        raise ValueError("fewer than 3 rpm readings that are not pinned")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    ff = lowpass_first_order(force, dt, tau)[kept]
    rf = median_filter(rpm[kept], window)
    if np.ptp(ff) == 0.0:
        raise ValueError("the filtered force is constant: the slope cannot be fitted")
    slope, intercept = np.polyfit(ff, rf, 1)
    pred = intercept + slope * ff
    ss = float(np.sum((rf - rf.mean()) ** 2))
    r2 = 1.0 - float(np.sum((rf - pred) ** 2)) / ss if ss > 0 else float("nan")
    return RpmFit(RpmModel(float(intercept), float(slope)), r2, t, force, rpm, ff, rf, kept)
