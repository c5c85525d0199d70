"""The map-aware law's over-sand guard, as pure functions (the field choice calls them every tick).

The guard holds every cell under the pad to ``T + allowance + tolerance`` over the force
loop's memory: the depth this tick's reference still adds there, with a first-order loop
``tau_f df/dt = f_ref - f`` from the actual force ``f0``, is affine in the reference. Ahead of
the pad, with a loop that slews, it checks that the loop's fastest fall still meets the bound
at every position the pad reaches while the force could still be falling.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["least_room", "memory_gains", "memory_bound", "brake_bound"]


def least_room(ceiling: np.ndarray, depth: np.ndarray, gx: np.ndarray, gy: np.ndarray, window, x: float, y: float,
               R: float, step: int = 1, weight: np.ndarray | None = None) -> float | None:
    """Least room ``ceiling - depth`` (m) over the cells under the pad centred at ``(x, y)``.

    ``window``: the ``(rows, cols)`` slices the pad can touch there (``RemovalMap.window``); every
    ``step``-th cell is read. None when the pad is off the map. ``weight``: the pad's footprint on the
    grid (a contact footprint, :func:`~robosand.removal.contact_footprint`, whose cells carry the
    relative pressure): the room of each cell is divided by what the footprint delivers there, so the
    bound holds where the pressure peaks (None: the flat pad, uniform under the disk).
    """
    sy, sx = window
    X = gx[sx][::step] - x
    Y = gy[sy][::step] - y
    if X.size == 0 or Y.size == 0:
        return None
    room = ceiling[sy, sx][::step, ::step] - depth[sy, sx][::step, ::step]
    if weight is None:
        under = (X[None, :] ** 2 + Y[:, None] ** 2) <= R * R
        room = room[under]
    else:
        n, hk = weight.shape[0], weight.shape[0] // 2
        dx = float(gx[1] - gx[0]) if gx.size > 1 else 1.0
        ix = np.rint(X / dx).astype(np.int64) + hk
        iy = np.rint(Y / dx).astype(np.int64) + hk
        okx, oky = (ix >= 0) & (ix < n), (iy >= 0) & (iy < n)
        W = np.zeros(room.shape)
        W[np.ix_(oky, okx)] = weight[np.ix_(iy[oky], ix[okx])]
        under = W > 1e-6 * float(weight.max())
        room = room[under] / W[under]
    return float(room.min()) if room.size else None


def memory_gains(rho: float, force: float, tau: float, dt: float) -> tuple[float, float]:
    """``(A, B)``: over the loop's memory ``h = dt + tau`` a reference ``f`` delivers ``A f + B`` (m).

    ``A = rho (h - phi)`` per newton of reference, ``B = rho f0 phi`` from the decaying actual force
    ``f0``, ``phi = tau (1 - exp(-h / tau))`` (``phi = 0`` for an ideal loop).
    """
    h = dt + tau
    phi = tau * (1.0 - math.exp(-h / tau)) if tau > 0 else 0.0
    return rho * (h - phi), rho * max(force, 0.0) * phi


def memory_bound(room: float, tolerance: float, a: float, b: float) -> float:
    """The largest reference (N) whose delivery over the loop's memory stays within ``room + tolerance``."""
    return (room + tolerance - b) / a if a > 0 else math.inf


def brake_bound(room_at, response, f_prev: float, x: float, y: float, vx: float, vy: float, a: float, dt: float,
                tolerance: float, max_force: float, spacing: float) -> float:
    """The largest force now from which the loop's fastest fall still meets the guard ahead.

    ``room_at(x, y)``: the guard's room at a pad position (None off the map). The bound
    ``g_j = (room_j + tolerance) / a`` at the positions ``p + u t_j`` the pad reaches while the force
    could still be falling from ``f_prev`` (every ``spacing / |u|`` s, at least a tick), and the force
    ``F`` now must satisfy ``fall(F, t_j) <= g_j``: ``F <= fall_level(fall_time(g_j) - t_j)``.
    """
    speed = math.hypot(vx, vy)
    horizon = float(response.fall_time(0.0) - response.fall_time(f_prev))
    if horizon <= 0 or not (a > 0 and speed > 0):
        return math.inf
    step_t = max(dt, spacing / speed)
    tj = np.arange(1, int(horizon / step_t) + 2) * step_t
    bounds = np.full(tj.size, math.inf)
    for i, t in enumerate(tj):
        room = room_at(x + vx * t, y + vy * t)
        if room is not None:
            bounds[i] = max((room + tolerance) / a, 0.0)
    ok = np.isfinite(bounds)
    if not ok.any():
        return math.inf
    gb = np.minimum(bounds[ok], max_force)
    return float(np.min(response.fall_level(response.fall_time(gb) - tj[ok])))
