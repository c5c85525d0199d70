"""Scripted pad paths for the target scenarios: the thesis's stroke and an operator-like raster.

A path is sampled at the loop's rate; sample ``i`` holds from ``t[i]`` to
``t[i+1]`` (as in :mod:`robosand.removal`), with the velocity of that interval.
The raster moves lane by lane like an operator: each straight segment (a lane,
the step to the next lane) starts and ends at rest with a trapezoidal speed
profile of bounded acceleration, so the pad slows down at every turnaround.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, option_name, require_positive

__all__ = ["Path", "raster_path", "stroke_target_path", "polyline_path"]


@dataclass
class Path:
    """Sampled pad path: times (N,), positions (N, 2), interval velocities (N-1, 2)."""

    t: np.ndarray
    xy: np.ndarray
    kind: str = ""
    info: dict | None = None

    @property
    def velocity(self) -> np.ndarray:
        dt = np.diff(self.t)
        return np.diff(self.xy, axis=0) / dt[:, None]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def _trapezoid_time(L: float, v: float, a: float) -> tuple[float, float, float]:
    """(accel time, cruise time, peak speed) of a rest-to-rest move of length L."""
    if L * a >= v * v:
        return v / a, (L - v * v / a) / v, v
    vp = math.sqrt(L * a)
    return vp / a, 0.0, vp


def polyline_path(waypoints, speed: float, accel: float, rate: float, kind: str = "polyline", *,
                  names=None) -> Path:
    """Rest-to-rest trapezoidal moves through ``waypoints`` (K, 2), sampled at ``rate`` Hz.

    ``names`` maps a parameter to what errors call it (:func:`robosand.errors.option_name`)."""
    require_positive(option_name(names, "speed"), speed)
    require_positive(option_name(names, "accel"), accel)
    require_positive(option_name(names, "rate"), rate)
    P = np.asarray(waypoints, dtype=float)
    seg = np.diff(P, axis=0)
    L = np.hypot(seg[:, 0], seg[:, 1])
    keep = L > 1e-12
    P = np.vstack([P[:1], P[1:][keep]])
    seg, L = seg[keep], L[keep]
    prof = [_trapezoid_time(float(l), speed, accel) for l in L]
    dur = np.array([2 * ta + tc for ta, tc, _ in prof])
    t0 = np.concatenate([[0.0], np.cumsum(dur)])
    n = int(math.floor(t0[-1] * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    if t[-1] < t0[-1]:
        t = np.append(t, t0[-1])
    k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(L) - 1)
    tau = t - t0[k]
    ta = np.array([p[0] for p in prof])[k]
    tc = np.array([p[1] for p in prof])[k]
    vp = np.array([p[2] for p in prof])[k]
    d = np.where(tau < ta, 0.5 * accel * tau ** 2,
                 np.where(tau < ta + tc, 0.5 * vp * ta + vp * (tau - ta),
                          0.5 * vp * ta + vp * tc + vp * (tau - ta - tc) - 0.5 * accel * (tau - ta - tc) ** 2))
    d = np.clip(d, 0.0, L[k])
    xy = P[k] + seg[k] / L[k][:, None] * d[:, None]
    return Path(t, xy, kind)


def raster_path(center, half: float, lane: float, speed: float, accel: float, rate: float,
                coverages: int = 2, *, names=None) -> Path:
    """An operator's raster over the square ``center +- half``: lanes ``lane`` apart.

    Coverage 1 runs lanes along x, stepping in y; coverage 2 runs lanes along y,
    stepping in x (a cross-hatch), and so on alternately. The pad stops at every
    lane end (bounded acceleration), as a person reverses the tool.
    """
    if not half > 0:
        raise InputError(f"{option_name(names, 'half')}: the raster's half-size must be positive, got {half!r}")
    require_positive(option_name(names, "lane"), lane)
    if not (isinstance(coverages, int) and coverages >= 1):
        raise InputError(f"{option_name(names, 'coverages')}: expected a whole number >= 1, got {coverages!r}")
    cx, cy = float(center[0]), float(center[1])
    from .forecast import raster_lanes

    offs = raster_lanes(half, lane)  # lanes symmetric about the centre
    n = offs.size
    pts = []
    for c in range(coverages):
        for i, o in enumerate(offs):
            a, b = (-half, half) if i % 2 == 0 else (half, -half)
            if c % 2 == 0:
                pts += [(cx + a, cy + o), (cx + b, cy + o)]
            else:
                pts += [(cx + o, cy + a), (cx + o, cy + b)]
    p = polyline_path(pts, speed, accel, rate, "raster", names=names)
    p.info = {"center": (cx, cy), "half": half, "lane": lane, "speed": speed, "coverages": coverages, "lanes": n}
    return p


def stroke_target_path(amplitude: float, peak_speed: float, periods: float, rate: float, *, names=None) -> Path:
    """The thesis's stroke ``x = A sin(2 pi t / T)`` (6.2, 7.1) as a :class:`Path`."""
    from ..scenarios import stroke_path

    sp = stroke_path(amplitude, peak_speed, periods, rate, names=names)
    return Path(sp.t, sp.xy, "stroke", {"amplitude": amplitude, "peak_speed": peak_speed, "periods": periods,
                                        "period": sp.period})
