"""Sanding scenarios: the thesis's sinusoidal stroke (6.2, 7.1) and its metrics.

The stroke moves the pad along ``x(t) = A sin(2 pi t / T)`` on ``y = 0`` with the
period chosen for a given peak speed, ``T = 2 pi A / v_max``. Two force laws:

* ``constant-force``: the same force everywhere;
* ``constant-mrr``: the force of Eq. 3.19 (x pad area) at every instant, for a
  constant depth per pass.

``ideal=True`` takes the force exactly as commanded and the orbit speed
constant; :func:`robosand.closedloop.simulate_stroke` runs the same scenario under the
closed force loop of Fig. 6.6.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .config import Config
from .control.laws import CONSTANT_MODES
from .errors import InputError, option_name, require_positive
from .model import force_for_depth
from .removal import Grid, removal_map

MODES = CONSTANT_MODES


@dataclass
class StrokePath:
    """A sampled stroke: times, positions and path speed (all SI)."""

    t: np.ndarray
    xy: np.ndarray
    v_l: np.ndarray  # analytic |dx/dt| at each sample
    amplitude: float
    period: float


def stroke_period(amplitude: float, peak_speed: float) -> float:
    """Period of the stroke ``x = A sin(2 pi t / T)`` whose peak speed is ``v_max``: ``T = 2 pi A / v_max`` (6.2)."""
    return 2.0 * math.pi * amplitude / peak_speed


def stroke_path(amplitude: float, peak_speed: float, periods: float, rate: float, *, names=None) -> StrokePath:
    """Samples of ``x(t) = A sin(2 pi t / T)``, ``T = 2 pi A / v_max``, at ``rate`` Hz.

    ``names`` maps a parameter to what errors call it (:func:`robosand.errors.option_name`)."""
    require_positive(option_name(names, "amplitude"), amplitude)
    require_positive(option_name(names, "peak_speed"), peak_speed)
    require_positive(option_name(names, "periods"), periods)
    require_positive(option_name(names, "rate"), rate)
    T = stroke_period(amplitude, peak_speed)
    n = int(round(periods * T * rate)) + 1
    t = np.arange(n) / rate
    w = 2.0 * math.pi / T
    x = amplitude * np.sin(w * t)
    xy = np.column_stack([x, np.zeros_like(x)])
    v_l = np.abs(amplitude * w * np.cos(w * t))
    return StrokePath(t, xy, v_l, amplitude, T)


def stroke_grid(amplitude: float, R: float, dx: float, margin: float = 0.01) -> Grid:
    """A grid covering the swept band of the stroke with a margin."""
    return Grid.covering(-amplitude - R - margin, amplitude + R + margin, -R - margin, R + margin, dx)


@dataclass
class StrokeResult:
    """A simulated stroke: the map, the path, the forces and the metrics."""

    mode: str
    grid: Grid
    depth: np.ndarray
    path: StrokePath
    force: np.ndarray
    omega_m: np.ndarray
    force_ref: np.ndarray
    metrics: dict
    elapsed_s: float
    ideal: bool = True
    extra: dict = field(default_factory=dict)

    def centerline(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, depth) along the row nearest y = 0."""
        j = int(np.argmin(np.abs(self.grid.y)))
        return self.grid.x, self.depth[j]

    def to_json(self) -> dict:
        x, d = self.centerline()
        return {"mode": self.mode, "ideal": self.ideal, "grid": self.grid.to_dict(),
                "centerline": {"x_m": x.tolist(), "depth_m": d.tolist()},
                "metrics": self.metrics, "elapsed_s": self.elapsed_s}


def stroke_metrics(grid: Grid, depth: np.ndarray, amplitude: float, R: float, force: np.ndarray) -> dict:
    """Uniformity metrics on the centreline y = 0; interior means |x| <= A - R."""
    j = int(np.argmin(np.abs(grid.y)))
    x, d = grid.x, depth[j]
    interior = np.abs(x) <= amplitude - R
    if not np.any(interior):
        # a stroke shorter than the pad has no interior: use the cells under the centre
        interior = np.abs(x) <= max(grid.dx, 0.0)
    di = d[interior]
    mean = float(di.mean()) if di.size else 0.0
    cov = float(di.std() / mean) if mean > 0 else float("nan")
    peak = float(d.max() / mean) if mean > 0 else float("nan")
    return {"interior_cov": cov, "peak_over_interior_mean": peak, "mean_depth_m": mean,
            "max_force_n": float(np.max(force)) if np.size(force) else 0.0}


def simulate_stroke(cfg: Config, mode: str, *, force: float | None = None, depth: float | None = None,
                    periods: float = 1.0, dx: float | None = None, amplitude: float | None = None,
                    peak_speed: float | None = None, rate: float | None = None, ideal: bool = True,
                    exact: bool = True, closed_loop: Callable | None = None, names=None,
                    k_p_plan: float | None = None, k_p_removal: float | None = None) -> StrokeResult:
    """Simulate the thesis's stroke in one mode and return its removal map and metrics.

    ``ideal=True`` takes the force as commanded and the rpm constant. Otherwise
    ``closed_loop(cfg, path, mode, f_ref, depth) -> (force, omega_m, f_ref)`` supplies the
    dynamics: :func:`robosand.closedloop.simulate_stroke` passes the loop of Fig. 6.6. ``names`` maps a
    parameter (``mode``, ``force``, ``depth``, ``dx``, ``amplitude``, ``peak_speed``, ``periods``, ``rate``)
    to what errors call it, e.g. the caller's option (:func:`robosand.errors.option_name`).
    ``k_p_plan`` is the k_p the constant-MRR law plans with (the stack's), ``k_p_removal`` the one
    that removes (the simulated cell's); both default to ``material.k_p``.
    """
    if mode not in MODES:
        raise InputError(f"{option_name(names, 'mode')}: expected one of {', '.join(MODES)}, got {mode!r}")
    sc, sd, mat = cfg.stroke, cfg.sander, cfg.material
    A = sc.amplitude if amplitude is None else amplitude
    vmax = sc.peak_speed if peak_speed is None else peak_speed
    dx = sc.grid if dx is None else dx
    rate = sc.rate if rate is None else rate
    require_positive(option_name(names, "dx"), dx)
    t0 = time.perf_counter()
    path = stroke_path(A, vmax, periods, rate, names=names)
    R, E = sd.pad_radius, sd.eccentricity
    if mode == "constant-force":
        f_cmd = sc.force if force is None else force
        if not f_cmd >= 0:
            raise InputError(f"{option_name(names, 'force')}: must not be negative, got {f_cmd!r}")
        f_ref = np.full(path.t.size, float(f_cmd))
    else:
        h = sc.depth if depth is None else depth
        if not h >= 0:
            raise InputError(f"{option_name(names, 'depth')}: must not be negative, got {h!r}")
        # Eq. 3.19 x pad area at every instant, at the nominal orbit speed
        f_ref = force_for_depth(h, path.v_l, sd.orbit_speed, mat.k_p if k_p_plan is None else k_p_plan, R, E,
                                exact=exact)
    if ideal:
        f = f_ref
        omega = np.full(path.t.size, sd.orbit_speed)
    else:
        if closed_loop is None:
            raise ValueError("simulate_stroke(ideal=False) needs closed_loop: use robosand.closedloop.simulate_stroke")
        f, omega, f_ref = closed_loop(cfg, path, mode, f_ref, depth if mode == "constant-mrr" else None)
    grid = stroke_grid(A, R, dx)
    d = removal_map(grid, path.t, path.xy, f, omega, mat.k_p if k_p_removal is None else k_p_removal, R, E,
                    exact=exact)
    metrics = stroke_metrics(grid, d, A, R, f)
    return StrokeResult(mode, grid, d, path, np.asarray(f), np.asarray(omega), np.asarray(f_ref), metrics,
                        time.perf_counter() - t0, ideal)
