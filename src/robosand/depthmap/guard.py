"""The map-aware law's over-sand guard, as pure functions (the field choice calls them every tick).

The guard holds every cell under the pad to ``T + allowance + tolerance`` over the force
loop's memory: the depth this tick's reference still adds there, with a first-order loop
``tau_f df/dt = f_ref - f`` from the actual force ``f0``, is affine in the reference. Ahead of
the pad, with a loop that slews, it checks that the loop's fastest fall still meets the bound
at every position the pad reaches while the force could still be falling.

The room is a minimum over the cells under the pad, looked up at the pad and at every position of
the look-ahead each tick. :class:`RoomBound` keeps a lower bound of the room per block of cells, up
to date stamp by stamp (the depth only grows, so the room only shrinks where a stamp fell): a
position whose bound already shows that its room cannot hold the reference below what the tick has
chosen is not looked up (:func:`brake_bound`'s ``lower_at`` and ``cap``). The guard's result is the
same to the bit; only the work changes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["least_room", "memory_gains", "memory_bound", "brake_bound", "RoomBound"]


def _run(i: np.ndarray, ok: np.ndarray, step: int):
    """``(a, b)``: the ok indices are ``i[a:b]``, running by ``step``; None if they are not one such run."""
    k = np.flatnonzero(ok)
    if not k.size or k[-1] - k[0] != k.size - 1:
        return None
    a, b = int(k[0]), int(k[-1]) + 1
    if i[b - 1] - i[a] != step * (b - 1 - a) or (b - a > 2 and not np.all(np.diff(i[a:b]) == step)):
        return None
    return a, b


def least_room(ceiling: np.ndarray, depth: np.ndarray, gx: np.ndarray, gy: np.ndarray, window, x: float, y: float,
               R: float, step: int = 1, weight: np.ndarray | None = None, peak: float | None = None) -> float | None:
    """Least room ``ceiling - depth`` (m) over the cells under the pad centred at ``(x, y)``.

    ``window``: the ``(rows, cols)`` slices the pad can touch there (``RemovalMap.window``); every
    ``step``-th cell is read. None when the pad is off the map. ``weight``: the pad's footprint on the
    grid (a contact footprint, :func:`~robosand.removal.contact_footprint`, whose cells carry the
    relative pressure): the room of each cell is divided by what the footprint delivers there, so the
    bound holds where the pressure peaks (None: the flat pad, uniform under the disk); ``peak``: its maximum, if
    the caller keeps it (a guard's footprint is looked up every tick and never changes once made).
    """
    sy, sx = window
    if weight is None:  # the flat pad: a masked minimum, no copies of the cells under it
        rs, cs = slice(sy.start, sy.stop, step), slice(sx.start, sx.stop, step)
        X = gx[cs] - x
        Y = gy[rs] - y
        if X.size == 0 or Y.size == 0:
            return None
        under = np.add.outer(Y * Y, X * X) <= R * R
        least = float(np.min(ceiling[rs, cs] - depth[rs, cs], where=under, initial=math.inf))
        return None if least == math.inf and not under.any() else least
    X = gx[sx][::step] - x
    Y = gy[sy][::step] - y
    if X.size == 0 or Y.size == 0:
        return None
    # a contact footprint
    n, hk = weight.shape[0], weight.shape[0] // 2
    dx = float(gx[1] - gx[0]) if gx.size > 1 else 1.0
    ix = np.rint(X / dx).astype(np.int64) + hk
    iy = np.rint(Y / dx).astype(np.int64) + hk
    under, W, box = pressed(weight, ix, iy, (Y.size, X.size), step, peak)
    if box is None:
        return None
    rs, cs = box  # only the cells the footprint presses: the box around them (a narrow contact patch, a small box)
    room = ceiling[sy, sx][::step, ::step][rs, cs] - depth[sy, sx][::step, ::step][rs, cs]
    return float(np.minimum.reduce(np.divide(room, W, out=room), axis=None, where=under, initial=math.inf))


_PRESSED: dict = {}  # the cells a guard's footprint presses in a window, by the footprint and the window's layout


def pressed(weight: np.ndarray, ix: np.ndarray, iy: np.ndarray, shape, step: int, peak: float | None):
    """``(the window's pressed cells, the footprint there (1 elsewhere), the box of the window's cells around them
    (None: none pressed))`` for a window of ``shape`` whose cells fall on the footprint's cells ``iy x ix``: made by
    :func:`_pressed` once per footprint and layout, then kept (a weak reference tells a footprint whose id was
    reused)."""
    key = (id(weight), peak, step, ix.tobytes(), iy.tobytes())
    got = _PRESSED.get(key)
    if got is None or got[0]() is not weight:
        got = _pressed(weight, ix, iy, shape, step, peak)
        if len(_PRESSED) >= 256:
            _PRESSED.clear()
        _PRESSED[key] = got
    return got[1:]


_OFFSETS: dict = {}  # pressed_offsets' answers, by the same keys and the arrays' row strides


def pressed_offsets(weight: np.ndarray, ix: np.ndarray, iy: np.ndarray, shape, step: int, peak: float | None,
                    strides: tuple):
    """The cells of :func:`pressed` as offsets from the window's first cell in arrays whose rows are ``strides``
    cells apart (one int64 array per stride), and the footprint at them (a 1-D array, the same order); None when none
    is pressed. Kept per footprint, layout and strides: a look-up at a position is then a ``take`` of the pressed
    cells (:meth:`~.removed.RemovalEstimate.rooms`)."""
    key = (id(weight), peak, step, ix.tobytes(), iy.tobytes(), strides)
    got = _OFFSETS.get(key)
    if got is None or got[0]() is not weight:
        import weakref

        under, W, box = pressed(weight, ix, iy, shape, step, peak)
        if box is None:
            got = (weakref.ref(weight), None)
        else:
            pr, pc = np.nonzero(under)
            r, c = step * (box[0].start + pr), step * (box[1].start + pc)
            got = (weakref.ref(weight), (tuple(r * int(S) + c for S in strides), W[pr, pc]))
        if len(_OFFSETS) >= 256:
            _OFFSETS.clear()
        _OFFSETS[key] = got
    return got[1]


def _pressed(weight: np.ndarray, ix: np.ndarray, iy: np.ndarray, shape, step: int, peak: float | None):
    """``(a weak reference to weight, the window's pressed cells, the footprint there (1 elsewhere), the box of the
    window's cells around them (None: none pressed))``, the last three over that box, for a window whose cells fall on the footprint's cells ``iy x ix``. A window's layout repeats from tick to tick
    (the same offsets of its cells from the pad wherever the whole window is on the map): kept, so a look-up is
    a subtraction, a division and a minimum."""
    import weakref

    n = weight.shape[0]
    okx, oky = (ix >= 0) & (ix < n), (iy >= 0) & (iy < n)
    W = np.zeros(shape)
    cx, cy = _run(ix, okx, step), _run(iy, oky, step)
    if cx is not None and cy is not None:  # the usual case: the footprint's cells a block of the window's
        W[cy[0]:cy[1], cx[0]:cx[1]] = weight[iy[cy[0]]:iy[cy[1] - 1] + 1:step, ix[cx[0]]:ix[cx[1] - 1] + 1:step]
    else:
        W[np.ix_(oky, okx)] = weight[np.ix_(iy[oky], ix[okx])]
    under = W > 1e-6 * (float(weight.max()) if peak is None else peak)
    if not under.any():
        return weakref.ref(weight), under, W, None
    r, c = np.flatnonzero(under.any(1)), np.flatnonzero(under.any(0))
    box = (slice(int(r[0]), int(r[-1]) + 1), slice(int(c[0]), int(c[-1]) + 1))
    return weakref.ref(weight), under[box], np.where(under, W, 1.0)[box], box


class RoomBound:
    """A lower bound of the room ``ceiling - depth`` over any window of ``span x span`` cells (module docstring).

    ``blocks``: the least room of each ``block x block`` cells (NaN where a cell is NaN: a bound over it is
    NaN, unknown); ``least[p, q]``: the least of the ``m x m`` blocks from block ``(p, q)``, ``m`` the most
    blocks a window can touch, so ``least[r0 // block, c0 // block]`` bounds the window whose first cell is
    ``(r0, c0)``. :meth:`update` after a stamp over the ``(rows, cols)`` slices of the map.
    """

    def __init__(self, ceiling: np.ndarray, depth: np.ndarray, block: int, span: int):
        self.ceiling, self.depth, self.block = ceiling, depth, max(int(block), 1)
        ny, nx = ceiling.shape
        b = self.block
        self.m = m = (int(span) - 1) // b + 2
        # the blocks with m - 1 blocks of +inf after the last ones (the sliding minimum's edge)
        self._blocks = np.full((-(-ny // b) + m - 1, -(-nx // b) + m - 1), np.inf)
        self.blocks = self._blocks[:-(-ny // b), :-(-nx // b)]
        self.least = np.empty(self.blocks.shape)
        self.update(slice(0, ny), slice(0, nx))

    def update(self, rows: slice, cols: slice) -> None:
        """The blocks over the cells ``rows x cols``, and the bounds they enter, again (the depth grew there)."""
        b, m = self.block, self.m
        ny, nx = self.ceiling.shape
        r0, r1 = max(rows.start, 0), min(rows.stop, ny)
        c0, c1 = max(cols.start, 0), min(cols.stop, nx)
        if r0 >= r1 or c0 >= c1:
            return
        by0, by1, bx0, bx1 = r0 // b, -(-r1 // b), c0 // b, -(-c1 // b)
        R0, R1, C0, C1 = by0 * b, min(by1 * b, ny), bx0 * b, min(bx1 * b, nx)
        room = self.ceiling[R0:R1, C0:C1] - self.depth[R0:R1, C0:C1]
        if room.shape != ((by1 - by0) * b, (bx1 - bx0) * b):  # the map's last partial blocks: pad with +inf
            full = np.full(((by1 - by0) * b, (bx1 - bx0) * b), np.inf)
            full[:room.shape[0], :room.shape[1]] = room
            room = full
        room = room.reshape(by1 - by0, b, -1).min(axis=1)  # down each block's rows, then along them
        self.blocks[by0:by1, bx0:bx1] = room.reshape(by1 - by0, bx1 - bx0, b).min(axis=2)
        # the sliding minimum over m x m blocks, where those blocks enter it (m - 1 shifted minima per axis)
        p0, q0 = max(by0 - m + 1, 0), max(bx0 - m + 1, 0)
        sub = self._blocks[p0:by1 + m - 1, q0:bx1 + m - 1]
        n = by1 - p0
        acc = sub[:n].copy()
        for k in range(1, m):
            np.minimum(acc, sub[k:k + n], out=acc)
        n = bx1 - q0
        out = acc[:, :n].copy()
        for k in range(1, m):
            np.minimum(out, acc[:, k:k + n], out=out)
        self.least[p0:by1, q0:bx1] = out

    def lower(self, r0, c0):
        """Lower bounds of the room over the windows whose first cells are ``(r0, c0)`` (inside the map)."""
        return self.least[r0 // self.block, c0 // self.block]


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
                tolerance: float, max_force: float, spacing: float, *, lower_at=None, cap: float = math.inf,
                rooms_at=None, tj=None) -> float:
    """The largest force now from which the loop's fastest fall still meets the guard ahead.

    ``room_at(x, y)``: the guard's room at a pad position (None off the map). The bound
    ``g_j = (room_j + tolerance) / a`` at the positions ``p + u t_j`` the pad reaches while the force
    could still be falling from ``f_prev`` (every ``spacing / |u|`` s, at least a tick), and the force
    ``F`` now must satisfy ``fall(F, t_j) <= g_j``: ``F <= fall_level(fall_time(g_j) - t_j)``.

    ``lower_at(xs, ys)``: lower bounds of the room at many positions (NaN: none known; a finite bound
    promises a room that is not None there), e.g. :meth:`RoomBound.lower`. A position whose bound alone
    gives ``g_j >= max_force`` needs no look-up (its term is the same); one whose bound's term is above
    ``cap`` cannot bring the result below ``cap`` and is not looked up: the result is exact where it is
    below ``cap`` and at least ``cap`` otherwise (``min(cap, brake_bound(...))`` is unchanged).

    ``rooms_at(xs, ys)``: the rooms at many positions at once, NaN where it does not say (then ``room_at`` is asked):
    the same rooms, fewer calls.

    ``tj``: the look-ahead's times (:func:`fall_times` with these arguments), if the caller has them.
    """
    if tj is None:
        tj = fall_times(response, f_prev, math.hypot(vx, vy), dt, spacing) if a > 0 else None
    if tj is None or not a > 0:
        return math.inf
    look = np.arange(tj.size)
    known_least = math.inf  # the least term of the positions whose bound settles them (module docstring)
    if lower_at is not None:
        lb = np.asarray(lower_at(x + vx * tj, y + vy * tj), dtype=float)
        gl = np.maximum((lb + tolerance) / a, 0.0)  # NaN where no bound is known
        term = fall_cap(response, np.minimum(gl, max_force), tj)
        # settled: g_j >= max_force whatever the room (the term is the one the room gives), or a term above cap
        # by more than the interpolation's round-off (the room's is too: the term grows with g)
        settled = (gl >= max_force) | (term > cap + 1e-9 * max(abs(cap), 1.0))
        if settled.any():
            known_least = float(np.min(term[settled]))
            look = np.flatnonzero(~settled)
    if not look.size:
        return known_least

    # the terms the rooms give at the positions looked up (inf where none: off the map, a NaN room)
    px, py = x + vx * tj[look], y + vy * tj[look]
    known = np.asarray(rooms_at(px, py), dtype=float) if rooms_at is not None else np.full(look.size, np.nan)
    for k in np.flatnonzero(known != known).tolist():
        room = room_at(float(px[k]), float(py[k]))
        known[k] = math.nan if room is None else room
    term = fall_cap(response, np.minimum(np.maximum((known + tolerance) / a, 0.0), max_force), tj[look])
    term[known != known] = math.inf
    return min(float(np.min(term)), known_least)


def fall_times(response, f_prev: float, speed: float, dt: float, spacing: float):
    """The times ``t_j`` (s) ahead at which the loop's fastest fall from ``f_prev`` may still be under way, every
    ``spacing / speed`` (at least a tick ``dt``) up to its whole fall; None when there is none (no force to fall from,
    or no motion)."""
    horizon = float(response.fall_time(0.0) - response.fall_time(f_prev))
    if horizon <= 0 or not speed > 0:
        return None
    step_t = max(dt, spacing / speed)
    return np.arange(1, int(horizon / step_t) + 2) * step_t


def fall_cap(response, level, t):
    """The largest force now from which the loop's fastest fall is down to ``level`` within ``t``:
    ``fall_level(fall_time(level) - t)`` (either may be an array)."""
    return response.fall_level(response.fall_time(level) - t)
