"""The map-aware law's removal estimate: the removal so far on the target's grid, from what the loop delivered.

Each tick's delivered force, orbit speed and position are stamped into a :class:`~robosand.removal.RemovalMap`
(Eqs. 3.1, 3.9; on a curved part the contact footprint at the delivered force), and the depth rate per newton
``rho`` the choice plans with comes from the same constants. In real time on a curved part the stamps are made by
a worker process (:class:`~.replan.ProcessStamp`); :meth:`RemovalEstimate.hold` says what the guard reads while
one is outstanding.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.laws import LawInput
from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from ..removal import RemovalMap, tick_depth
from .guard import RoomBound, pressed_offsets  # (at import: a function's own import is ~2 us on each tick's call)
from .maps import TargetMap

__all__ = ["RemovalEstimate"]


class RemovalEstimate:
    """The removal so far on the target's grid (m), from what the loop delivered each tick."""

    def __init__(self, target: TargetMap, *, k_p: float, R: float, E: float, exact: bool = True,
                 surface=None, pad_stiffness: float | None = None):
        self.surface = surface
        self.pad_stiffness = None if pad_stiffness is None else float(pad_stiffness)
        if surface is not None and not (self.pad_stiffness is not None and self.pad_stiffness > 0
                                        and math.isfinite(self.pad_stiffness)):
            raise ValueError(f"pad_stiffness: a surface needs a positive modulus, got {pad_stiffness!r}")
        self.target_map = target
        self.grid = target.grid
        self.gx, self.gy = self.grid.x, self.grid.y
        self.target = np.asarray(target.depth, dtype=float)
        self.k_p, self.R, self.E, self.exact = float(k_p), float(R), float(E), exact
        self._inv_area = 1.0 / float(pad_area(self.R))
        self.reset()

    def reset(self) -> None:
        if self.surface is None:
            self.map = RemovalMap(self.grid, self.R)
        else:
            self.map = RemovalMap(self.grid, self.R, surface=self.surface, pad_stiffness=self.pad_stiffness)
        self._bound = None  # (ceiling, RoomBound): the guard's room bound, kept with the map
        self._held = None  # the depth the guard reads this tick while stamps are outstanding (hold)
        self._bound_extra = 0.0  # the room bound's margin for the worker's stamps it has not taken in (hold)
        if getattr(self, "_stamper", None) is not None:
            self._stamper.close()
        self._stamper = None  # the stamp worker (ProcessStamp) while a real-time run holds a curved estimate
        self.stamp_stats = None

    # the worker's stamps: at most this many outstanding when the guard reads the map (the last tick's), each
    # counted by this factor times the largest pressure concentration solved so far (start_stamps)
    stale, stale_margin = 1, 1.5
    stale_wait = 3e-4  # s: how long the guard waits for the last stamp before it counts it by the bound

    def start_stamps(self) -> None:
        """A real-time run: a curved part's stamps in a worker process (:class:`~.replan.ProcessStamp`) from now on.
        Its depth is the tick's as soon as the worker has made the tick's stamp (about 3 ms on the sidewall's scan:
        before the next tick at 100 Hz); a guard that reads the map before then counts the outstanding stamp at a
        bound (:meth:`hold`)."""
        if self.surface is None or self._stamper is not None:
            return
        from .replan import ProcessStamp

        self._stamper = ProcessStamp(self.map)
        self._bounded = 0  # the worker's stamps the room bound has taken in
        if self._bound is not None:  # the bound reads the map's cells, now the shared block's
            self._bound[1].depth = self.map.depth
        self._stamper.start()

    def end_stamps(self) -> dict | None:
        """Every stamp made and the worker ended (the map is the estimate's own again); its statistics."""
        st, self._stamper, self._held, self._bound_extra = self._stamper, None, None, 0.0
        if st is None:
            return None
        st.close()
        if self._bound is not None:  # the map's own cells again, with every stamp
            self._bound[1].depth = self.map.depth
            self._update_bound(st, st.made)
        self.stamp_stats = st.stats()
        return self.stamp_stats

    def _update_bound(self, st, made: int) -> None:
        """The room bound over the windows of the worker's stamps made since it last looked (:meth:`room_lower`)."""
        for k in range(self._bounded, made):
            x, y = st.position(k)
            self._bound[1].update(*self.map.window(x, y))
        self._bounded = made

    def hold(self) -> None:
        """Before the guard reads the map (every tick): with a stamp worker, wait until at most :attr:`stale` stamps
        are outstanding (:meth:`~.replan.ProcessStamp.sync`: all of them, if the worker makes them within
        :attr:`stale_wait`, 0.3 ms), and
        if one is, read the map plus a bound of its depth everywhere: its depth ``w`` times ``stale_margin`` times
        ``peak_force / F_lo``, the largest force x relative peak of the footprints solved so far over the lower of
        its two force nodes (the peak pressure grows with the force at a given shape, so below the largest forces
        seen the bound is loose; ``stale_margin`` covers a shape that concentrates the pressure more than any seen:
        on the sidewall's scan the peak force at 35 N varies by +-4 % over the part). One stamp outstanding is one
        tick's removal, at most about 0.13 um on the sidewall at the force bound (35 N): well within the
        guard's 1 um tolerance, even were the bound not there."""
        st = self._stamper
        if st is None:
            return
        n = st.sync(self.stale if st.peak_force > 0 else 0, wait=self.stale_wait)
        self._held = None
        if n:
            self._held = _Raised(self.map.depth, self._stamp_bound(st, st.posted - n))
        if self._bound is not None:  # the room bound's stamps not yet taken in (record() takes them in)
            if not st.peak_force > 0:
                self._update_bound(st, st.made)
            self._bound_extra = self._stamp_bound(st, self._bounded)

    def _stamp_bound(self, st, first: int) -> float:
        """A bound (m) of the depth that the stamps from ``first`` to the last posted add to any cell (:meth:`hold`)."""
        step = 1.0 + self.map.force_step
        return sum(w * self.stale_margin * st.peak_force * step / f for _, _, w, f in st.entries(first))

    def room_bound(self, ceiling: np.ndarray):
        """The :class:`~.guard.RoomBound` of ``ceiling - depth`` (built once per ``ceiling``, about 3 ms on a 1 mm map:
        a field choice builds it when it plans, before the loop runs)."""
        if self._bound is None or self._bound[0] is not ceiling:
            h = self.map.h + 1
            self._bound = (ceiling, RoomBound(ceiling, self.map.depth, max(4, h // 4), 2 * h + 1))
        return self._bound[1]

    def room_lower(self, ceiling: np.ndarray, x, y, step: int = 1, peak: float | None = None):
        """A lower bound of the guard's room ``ceiling - depth`` under the pad centred at ``(x, y)`` (floats, or
        arrays: then an array), read every ``step``-th cell (:func:`~.guard.least_room` with the flat pad); NaN
        where none is promised (a window the map's edge cuts, a NaN cell, a pad too small for the step). The
        bound is per block of cells (:class:`~.guard.RoomBound`), built at the first call with a ``ceiling`` and
        kept up to date by every :meth:`add` (after the tick's command: the next tick reads it; with a stamp worker,
        by :meth:`hold` once the worker has made the stamp, and an outstanding stamp's bound taken off).

        ``peak``: the guard's contact footprint's peak, for :func:`~.guard.least_room` weighed by that footprint (a
        curved part): the room of each cell it presses is divided by the footprint there, at most ``peak`` and more
        than ``1e-6 peak``, so a bound ``L`` of the room becomes ``L / peak`` where ``L >= 0`` and ``L / (1e-6
        peak)`` where it is negative."""
        g, h = self.grid, self.map.h + 1
        bound = self.room_bound(ceiling)
        if self.R < step * g.dx:
            return np.full(np.shape(x), np.nan) if np.ndim(x) else math.nan
        if not np.ndim(x):  # the windows of RemovalMap.window, whole ones only
            i, j = int(round((x - g.x0) / g.dx)), int(round((y - g.y0) / g.dx))
            if i - h < 0 or i + h + 1 > g.nx or j - h < 0 or j + h + 1 > g.ny:
                return math.nan
            out = float(bound.lower(j - h, i - h))
        else:
            i = np.rint((np.asarray(x, dtype=float) - g.x0) / g.dx)  # round half to even, as round()
            j = np.rint((np.asarray(y, dtype=float) - g.y0) / g.dx)
            inside = (i - h >= 0) & (i + h + 1 <= g.nx) & (j - h >= 0) & (j + h + 1 <= g.ny)
            out = np.full(i.shape, np.nan)
            out[inside] = bound.lower(j[inside].astype(np.int64) - h, i[inside].astype(np.int64) - h)
        if self._bound_extra:
            out = out - self._bound_extra
        if peak is not None:  # (NaN stays NaN)
            if not np.ndim(x):
                return out / peak if out >= 0 else out / (1e-6 * peak)
            neg = out < 0
            w = out / peak
            if neg.any():
                w[neg] = out[neg] / (1e-6 * peak)
            return w
        return out

    # a pad this far (in cells) from a cell's edge has its window's cells on the footprint's cells at their plain
    # offsets (least_room's rounding of each cell's offset cannot go the other way: its round-off is ~1e-13 cells)
    _edge_margin = 1e-6

    def _layout(self, ceiling: np.ndarray, step: int, weight: np.ndarray, peak: float):
        """``((ceiling's offsets, the depth buffer's offsets), the footprint there)`` of the cells the footprint presses
        in a whole window at every ``step``-th cell, from the window's first cell, for a pad at least
        :attr:`_edge_margin` from a cell's edge (:func:`~.guard.pressed_offsets`); None: no such gather here (no
        cell pressed, a ceiling not C-contiguous or not the map's shape)."""
        if not (ceiling.flags.c_contiguous and ceiling.shape == self.grid.shape):
            return None
        h, hk = self.map.h + 1, weight.shape[0] // 2
        a = np.arange(0, 2 * h + 1, step) - h + hk  # each window cell's offset on the footprint's cells
        return pressed_offsets(weight, a, a, (a.size, a.size), step, peak, (self.grid.nx, self.map._buf.shape[1]))

    def rooms(self, ceiling: np.ndarray, x, y, step: int, weight: np.ndarray, peak: float) -> np.ndarray:
        """:func:`~.guard.least_room` under the contact footprint ``weight`` (peak ``peak``) at many pad positions
        (arrays) in one gather, the same numbers; NaN where it does not say (a window the map's edge cuts, a pad within
        :attr:`_edge_margin` of a cell's edge, no cell pressed, a NaN room): look those up one by one.

        The pressed cells are read by their offsets in the arrays' memory (:meth:`_layout`, kept per footprint):
        two ``take`` of those cells only, each cell's room the same subtraction and division as least_room's."""
        g, h = self.grid, self.map.h + 1
        u = (np.asarray(x, dtype=float) - g.x0) / g.dx
        v = (np.asarray(y, dtype=float) - g.y0) / g.dx
        out = np.full(u.shape, np.nan)
        i, j = np.rint(u), np.rint(v)
        m = 0.5 - self._edge_margin
        ok = np.flatnonzero((np.abs(u - i) < m) & (np.abs(v - j) < m) & (i >= h) & (i <= g.nx - h - 1)
                            & (j >= h) & (j <= g.ny - h - 1))
        got = self._layout(ceiling, step, weight, peak) if ok.size else None
        if got is None:
            return out
        (oc, od), W = got
        c0, r0 = i[ok].astype(np.int64) - h, j[ok].astype(np.int64) - h
        buf, p = self.map._buf, self.map._pad
        d = buf.reshape(-1).take(((r0 + p) * buf.shape[1] + c0 + p)[:, None] + od)
        if self._held is not None:
            d += self._held.extra
        room = ceiling.reshape(-1).take((r0 * g.nx + c0)[:, None] + oc)
        room -= d
        out[ok] = np.min(np.divide(room, W, out=room), axis=1)
        return out

    @property
    def depth(self) -> np.ndarray:
        return self.map.depth if self._held is None else self._held

    def window(self, x: float, y: float):
        return self.map.window(x, y)

    def rho(self, omega: float, v_l: float) -> float:
        """Depth rate per newton under the pad (Eqs. 3.1, 3.9; Eq. 3.8's speed, or 3.17's), m/(N s)."""
        v = mean_velocity(omega, v_l, self.E) if self.exact else mean_velocity_simple(omega, self.E)
        return float(removal_rate(self.k_p, self._inv_area, v))

    def add(self, s: LawInput, force: float, omega: float) -> float:
        """Stamp the tick ``s`` began, at the delivered force and orbit speed; returns its depth (m)."""
        w = tick_depth(force, omega, s.v_l, s.dt, self.k_p, self.R, self.E, exact=self.exact)
        if self.surface is None:
            self.map.add(s.x, s.y, w)
        elif self._stamper is not None:  # real time: the worker stamps it
            if w and force > 0:
                self._stamper.post(s.x, s.y, w, force)
                self.map.total_weight += w
            if self._bound is not None:  # the stamps the worker has made (the last tick's, mostly)
                self._update_bound(self._stamper, self._stamper.made)
            return w
        else:  # the contact footprint at the delivered force, stamped now (the guard reads it next tick)
            self.map.add(s.x, s.y, w, force)
            self.map.flush()
        if self._bound is not None and w:
            self._bound[1].update(*self.map.window(s.x, s.y))
        return w


class _Raised:
    """A depth map read ``extra`` (m) deeper everywhere, window by window (the guard reads windows: no copy of the
    whole map)."""

    def __init__(self, depth: np.ndarray, extra: float):
        self.base, self.extra = depth, float(extra)
        self.shape = depth.shape

    def __getitem__(self, key):
        return self.base[key] + self.extra

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.base + self.extra, dtype=dtype)
