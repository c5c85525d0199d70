"""The twin's operator: a pseudo-random sanding path and a trigger-like force (thesis ch. 4).

In the thesis's k_p trials the operator steered the sander with the Xbox
controller "to give a pseudo random path" (ch. 4), at a trial's maximum speed
and maximum force (App. A). The twin's operator does the same:

* **path** (:func:`operator_paths`): the stick points at a random waypoint on the
  panel at a random fraction of the trial's maximum speed; when the pad gets near
  the waypoint a new one is drawn. The velocity follows the stick with a bounded
  acceleration (smooth, no jumps), the speed along the surface never exceeds the
  trial's maximum, and the pad brakes before the panel's edges, so its centre
  stays on the panel with the whole pad on it.
* **trigger** (:func:`trigger_profiles`): the force is off while logging starts
  (the pad touches down after a lead-in), then the trigger is held at random
  levels between a minimum fraction and full, each for a random time; the force
  follows the trigger through a first-order lag (finger plus force loop), and is
  released again for the last lead-in.

Both are batched over trials (arrays of shape ``(B, N, ...)``): one Python loop
over time steps serves every trial at once, which keeps generating the 32
trials of App. A fast.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["operator_paths", "trigger_profiles"]

_SWITCH = 0.03  # m: a new waypoint is drawn when the pad centre is this close to the current one


def operator_paths(n: int, dt: float, v_max: np.ndarray, a_max: float, half_extent: np.ndarray,
                   rng: np.random.Generator, *, speed_min_fraction: float = 0.5,
                   gradient: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-random, smooth operator paths for ``B`` trials at once.

    Parameters
    ----------
    n, dt : int, float
        Number of samples and their interval (s).
    v_max : array (B,)
        Each trial's maximum speed along the surface (m/s).
    a_max : float
        Maximum acceleration in the plane (m/s^2).
    half_extent : array (B, 2)
        The pad centre stays in ``|x| <= hx, |y| <= hy`` (m).
    rng : numpy.random.Generator
    speed_min_fraction : float
        The stick's speed is drawn uniformly in ``[speed_min_fraction, 1] * v_max`` per waypoint.
    gradient : callable, optional
        ``gradient(xy (B, 2)) -> (B, 2)``: the panel's slope ``(dz/dx, dz/dy)``; the plan speed is
        reduced so that the speed along the surface, ``|v_xy| sqrt(1 + (grad . u)^2)``, stays within
        ``v_max``. ``None`` is a flat panel.

    Returns
    -------
    xy, v : arrays (B, n, 2)
        Plan position (m) and plan velocity (m/s) of the pad centre at each sample. Positions are
        integrated with the trapezoidal rule, so that central differences of ``xy`` recover ``v``.
    """
    v_max = np.asarray(v_max, dtype=float)
    B = v_max.shape[0]
    H = np.maximum(np.asarray(half_extent, dtype=float), 0.0)
    # Waypoints keep a margin from the edges so that turning at full speed under a_max stays inside.
    margin = np.minimum(v_max[:, None] ** 2 / max(a_max, 1e-9) + _SWITCH, 0.5 * H)
    inner = H - margin

    def draw(mask):
        k = int(mask.sum())
        wp[mask] = rng.uniform(-1.0, 1.0, (k, 2)) * inner[mask]
        cruise[mask] = rng.uniform(speed_min_fraction, 1.0, k) * v_max[mask]

    p = rng.uniform(-1.0, 1.0, (B, 2)) * inner
    v = np.zeros((B, 2))
    wp = np.empty((B, 2))
    cruise = np.empty(B)
    draw(np.ones(B, dtype=bool))
    xy = np.empty((B, n, 2))
    vel = np.empty((B, n, 2))
    dv_max = a_max * dt
    brake = np.sqrt(a_max)  # braking at a_max / 2 per axis leaves room for steering
    for k in range(n):
        xy[:, k] = p
        vel[:, k] = v
        d = wp - p
        dist = np.hypot(d[:, 0], d[:, 1])
        near = dist < _SWITCH
        if near.any():
            draw(near)
            d = wp - p
            dist = np.hypot(d[:, 0], d[:, 1])
        u = d / np.maximum(dist, 1e-12)[:, None]
        v_des = u * cruise[:, None]
        # Brake before the edges: toward a wall, |v_axis| <= sqrt(2 (a/2) gap).
        gap = np.maximum(H - np.abs(p), 0.0)
        cap = brake * np.sqrt(gap)
        toward = np.sign(v_des) == np.sign(p)
        v_des = np.where(toward, np.clip(v_des, -cap, cap), v_des)
        dv = v_des - v
        dn = np.hypot(dv[:, 0], dv[:, 1])
        dv *= np.minimum(1.0, dv_max / np.maximum(dn, 1e-300))[:, None]
        v_new = v + dv
        if gradient is not None:
            g = gradient(p)
            s = np.hypot(v_new[:, 0], v_new[:, 1])
            s3 = np.sqrt(s**2 + (g[:, 0] * v_new[:, 0] + g[:, 1] * v_new[:, 1]) ** 2)
        else:
            s3 = np.hypot(v_new[:, 0], v_new[:, 1])
        v_new *= np.minimum(1.0, v_max / np.maximum(s3, 1e-300))[:, None]
        p = p + 0.5 * (v + v_new) * dt
        v = v_new
    return xy, vel


def trigger_profiles(B: int, n: int, dt: float, rng: np.random.Generator, *, lead_in: float = 0.3,
                     time_constant: float = 0.3, min_fraction: float = 0.5, hold_min: float = 1.0,
                     hold_max: float = 6.0) -> np.ndarray:
    """Force as a fraction of the trial's maximum, shaped like an operator's trigger, ``(B, n)`` in [0, 1].

    Zero for the first and last ``lead_in`` seconds (pad off the panel); in between, levels drawn
    uniformly in ``[min_fraction, 1]``, each held for a time drawn uniformly in
    ``[hold_min, hold_max]``, followed through a first-order lag of ``time_constant``.
    """
    t = np.arange(n) * dt
    n_holds = int(np.ceil(n * dt / max(hold_min, dt))) + 2
    durations = rng.uniform(hold_min, hold_max, (B, n_holds))
    levels = rng.uniform(min_fraction, 1.0, (B, n_holds))
    ends = lead_in + np.cumsum(durations, axis=1)
    target = np.empty((B, n))
    for b in range(B):
        target[b] = levels[b, np.minimum(np.searchsorted(ends[b], t, side="right"), n_holds - 1)]
    on = (t >= lead_in) & (t < n * dt - lead_in)
    target *= on
    # Exact discretization of the first-order lag tau y' + y = u.
    a = float(np.exp(-dt / time_constant)) if time_constant > 0 else 0.0
    y = np.empty_like(target)
    acc = np.zeros(B)
    for k in range(n):  # batched over trials; scipy.signal would cost more to import than this loop
        acc = a * acc + (1.0 - a) * target[:, k]
        y[:, k] = acc
    return np.clip(y, 0.0, 1.0)
