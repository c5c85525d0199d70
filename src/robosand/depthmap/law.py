"""The map-aware force law: sand toward a target depth map, one tick at a time.

Constant MRR (Eq. 3.19) keeps the depth *per pass* even, assuming every point is crossed by
the pad's whole diameter; within a pad radius of a stroke end that is false and the ends are
under-sanded (7.1). The job, though, is a depth *map*: bring the part down to its contour and no
further. :class:`MapAwareLaw` (a :class:`~robosand.control.laws.ForceLaw`, name ``"map-aware"``)
is three parts:

* the removal estimate (:class:`RemovalEstimate`): the removal ``D`` so far, stamped with the
  delivered force, orbit speed and position of every tick (Eqs. 3.1, 3.9), and the depth rate
  per newton ``rho`` the choice plans with;
* a choice behind one ``choose(s, estimate, rho, f_prev) -> f`` interface: with a coverage
  forecast of the operator's plan, the planned force field (:class:`~.choice.FieldChoice`, held
  by the over-sand guard of :mod:`.guard`); without one, the pad's footprint alone
  (:class:`~.footprint.FootprintChoice`);
* the force and rate limits (:class:`~robosand.control.laws.RateLimiter`; with a loop that slews,
  no faster than its measured rise and fall rates at the reference's level).

The tick's schedule: the field choice's re-plan (one gradient step of the field against the measured
removal) runs every ``replan_period`` of loop time (10 ms), on the tick in simulated time (deterministic)
and, while a real-time run holds the law (:meth:`MapAwareLaw.start_run`), in a worker process whose
field the tick swaps in whole (:mod:`.replan`); the tick then only stamps, looks the field up and applies the
guard and the limits. On a curved part in real time the stamp itself, a contact footprint solved for the shape under
the pad (a new one every tick on a scan), is made by a second worker process into the estimate's map in shared
memory (:class:`~.replan.ProcessStamp`; :meth:`RemovalEstimate.hold` says what the guard reads meanwhile).

On a curved part (``surface`` and ``pad_stiffness``, :mod:`robosand.contact`) the estimate stamps
each tick's contact footprint (the pad's pressure on the local shape at the delivered force) and the
field choice plans and guards with the footprint at its planned force: in partial contact the removal
is not linear in the force, and the plan is linearized around that force (:class:`~.choice.FieldChoice`).

How each choice works and what it was measured to do: docs/target.md.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.laws import LawInput, RateLimiter
from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from ..removal import RemovalMap, tick_depth
from .maps import TargetMap

__all__ = ["MapAwareLaw", "RemovalEstimate", "make_choice", "REPLAN_PERIOD"]

REPLAN_PERIOD = 0.01  # s: the field's re-plan every 10 ms of loop time (every tick at 100 Hz)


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
        from .guard import RoomBound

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

    def rooms(self, ceiling: np.ndarray, x, y, step: int, weight: np.ndarray, peak: float) -> np.ndarray:
        """:func:`~.guard.least_room` under the contact footprint ``weight`` (peak ``peak``) at many pad positions
        (arrays) in one gather, the same numbers; NaN where it does not say (a window the map's edge cuts, a layout of
        cells unlike the first position's, no cell pressed, a NaN room): look those up one by one."""
        from .guard import pressed

        g, h = self.grid, self.map.h + 1
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        out = np.full(x.shape, np.nan)
        i = np.rint((x - g.x0) / g.dx).astype(np.int64)
        j = np.rint((y - g.y0) / g.dx).astype(np.int64)
        ok = np.flatnonzero((i - h >= 0) & (i + h + 1 <= g.nx) & (j - h >= 0) & (j + h + 1 <= g.ny))
        if not ok.size:
            return out
        n, hk = weight.shape[0], weight.shape[0] // 2
        a = np.arange(0, 2 * h + 1, step)
        c0, r0 = i[ok] - h, j[ok] - h
        # each window's cells' offsets from its pad, on the footprint's cells (as least_room rounds them)
        ix = np.rint((self.gx[c0[:, None] + a[None, :]] - x[ok, None]) / g.dx).astype(np.int64) + hk
        iy = np.rint((self.gy[r0[:, None] + a[None, :]] - y[ok, None]) / g.dx).astype(np.int64) + hk
        same = np.all(ix == ix[0], axis=1) & np.all(iy == iy[0], axis=1)
        under, W, box = pressed(weight, ix[0], iy[0], (a.size, a.size), step, peak)
        if box is None:
            return out
        pr, pc = np.nonzero(under)
        rows = r0[same, None] + step * (box[0].start + pr)[None, :]
        cols = c0[same, None] + step * (box[1].start + pc)[None, :]
        room = ceiling[rows, cols] - self.depth[rows, cols]
        out[ok[same]] = np.min(np.divide(room, W[pr, pc][None, :], out=room), axis=1)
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


def make_choice(target: TargetMap, *, R: float, max_force: float, tau: float = 0.0, tolerance: float = 0.0,
                forecast=None, share: float = 1.0, horizon: float = 0.5, visit: str = "rest", **field_kw):
    """The field choice over ``forecast`` (``field_kw``: :class:`~.choice.FieldChoice`'s plan parameters,
    ``response`` and ``plan_speed`` among them), or without a forecast the footprint choice (``share``,
    ``horizon``, ``visit``; the field's parameters have nothing to act on there)."""
    if not share > 0:
        raise ValueError(f"share must be positive, got {share!r}")
    if forecast is None:
        from .footprint import FootprintChoice

        return FootprintChoice(R=R, tau=tau, horizon=horizon, share=share, tolerance=tolerance, visit=visit)
    from .choice import FieldChoice

    return FieldChoice(target, forecast, R=R, max_force=max_force, tau=tau, tolerance=tolerance, **field_kw)


class MapAwareLaw:
    """Per-tick force choice toward a target map: a :class:`~robosand.control.laws.ForceLaw`.

    Parameters
    ----------
    target : TargetMap
    k_p, R, E : float
        Preston's constant (m s^2/kg), pad radius and orbit eccentricity (m).
    max_force, force_rate : float
        Upper force bound (N) and largest change of the reference per second (N/s).
    response : LoopResponse, optional
        What the force loop can follow (:func:`~.forceloop.measure_response`): with finite rates
        the reference moves no faster than the loop's rise and fall rates at its level, and the
        field choice plans only what the loop can deliver; its ``lag`` is ``tau`` unless given.
    tau : float, optional
        Time constant of the force loop (s), 0 for an ideal loop.
    exact : bool
        Mean speed from Eq. 3.8 (default) or Eq. 3.17.
    surface, pad_stiffness : optional
        The part's shape under the pad and the pad's Winkler modulus (Pa/m): the estimate and the
        field choice use contact footprints (module docstring); None: the flat pad.
    choice : object, optional
        A ready choice (``reset(estimate)``, ``plan(estimate, rho)``, ``choose(s, estimate, rho, f_prev)``,
        ``spend(s, w, force)``); otherwise :func:`make_choice` with ``choice_kw`` (``forecast``, ``tolerance``,
        ``share``, ``horizon``, ``visit``, ``plan_cell``, ``plan_iterations``, ``tick_iterations``,
        ``smooth``, ``used_radius``, ``plan_speed``, ``slew_weight``).
    replan_period : float
        Loop time (s) between the field choice's re-plans (module docstring): every
        ``round(replan_period / dt)`` ticks, at least every tick.
    """

    name = "map-aware"

    def __init__(self, target: TargetMap, *, k_p: float, R: float, E: float, max_force: float,
                 force_rate: float = math.inf, response=None, tau: float | None = None, exact: bool = True,
                 choice=None, surface=None, pad_stiffness: float | None = None,
                 replan_period: float = REPLAN_PERIOD, **choice_kw):
        if not (replan_period > 0 and math.isfinite(replan_period)):
            raise ValueError(f"replan_period must be positive and finite, got {replan_period!r}")
        self.replan_period = float(replan_period)
        self.replan = None  # the worker (ProcessReplan) while a real-time run holds the law; None: on the tick
        self.replan_stats = None  # what the last real-time run's worker did (ProcessReplan.stats)
        self._blas = None
        self.target = target
        self.max_force = float(max_force)
        self.response = response if response is not None and response.limited else None
        self.tau = float(tau if tau is not None else (response.lag if response is not None else 0.0))
        self.estimate = RemovalEstimate(target, k_p=k_p, R=R, E=E, exact=exact, surface=surface,
                                        pad_stiffness=pad_stiffness)
        if choice is None and surface is not None and choice_kw.get("forecast") is not None:
            choice_kw.update(surface=surface, pad_stiffness=pad_stiffness)
        self.choice = choice if choice is not None else make_choice(target, R=R, max_force=max_force, tau=self.tau,
                                                                     response=self.response, **choice_kw)
        self.limiter = RateLimiter(force_rate)
        self.reset()

    @classmethod
    def from_config(cls, cfg, target: TargetMap, *, forecast=None, response=None, plan_speed=None,
                    max_force: float | None = None, tolerance: float | None = None, share: float | None = None,
                    exact: bool = True, k_p: float | None = None, **kw) -> "MapAwareLaw":
        """The law from config sections ``material``, ``sander`` and ``target`` (``max_force`` default
        ``target.max_force``; ``plan_speed`` default ``target.raster_speed``; ``k_p`` the stack's
        knowledge, default ``material.k_p``); ``kw``: further :class:`MapAwareLaw` / choice parameters."""
        sd, tg = cfg.sander, cfg.target
        return cls(target, k_p=cfg.material.k_p if k_p is None else k_p, R=sd.pad_radius, E=sd.eccentricity,
                   max_force=tg.max_force if max_force is None else max_force, force_rate=tg.force_rate,
                   response=response, exact=exact, forecast=forecast,
                   tolerance=tg.tolerance if tolerance is None else tolerance,
                   share=tg.share if share is None else share, horizon=tg.horizon,
                   plan_speed=tg.raster_speed if plan_speed is None else plan_speed,
                   slew_weight=tg.slew_weight, **kw)

    def reset(self) -> None:
        """Forget the removal so far (a fresh part); the field is planned again at the next tick."""
        if self.replan is not None:  # a new field: the worker's is gone (back on the tick)
            self.end_run()
        self.estimate.reset()
        self.choice.reset(self.estimate)
        self.limiter.reset()
        self._ticks = 0  # commands since the first (the re-plan's schedule)
        self._post = None  # real time: the rho of a snapshot due to the worker
        self._scheduled = getattr(self.choice, "replan_on_tick", None) is not None
        if self._scheduled:  # a field choice: the law runs its re-plan on the schedule
            self.choice.replan_on_tick = False

    def start_run(self, realtime: bool = False, omega: float | None = None) -> None:
        """A loop's run holds the law until :meth:`end_run`: BLAS on one thread (:mod:`.replan`; results change by
        round-off only, 1e-13 N in the reference) and, in real time, the field's re-plan in a worker process.
        An unplanned field is planned first then, at orbit speed ``omega`` (rad/s; :meth:`plan` before the loop
        starts is better: 0.1-0.5 s); without ``omega`` it stays on the tick."""
        from .replan import ProcessReplan, blas_single_thread

        if self._blas is None:
            self._blas = blas_single_thread().__enter__()
        if realtime:
            self.estimate.start_stamps()
        if not realtime or self.replan is not None or not self._scheduled or not self.choice.tick_iterations:
            return  # (a field re-planned with no steps, on curved parts: nothing for a worker to do)
        if not self.choice.planned:
            if omega is None:
                return
            self.plan(omega)
        self.replan = ProcessReplan(self.choice)
        self.replan.start()

    def end_run(self) -> dict | None:
        """The run is over: the re-plan back on the tick, BLAS as it was; returns the worker's statistics (also
        kept as :attr:`replan_stats`), if it ran."""
        stats = None
        self._post = None
        try:
            self.estimate.end_stamps()  # (raises if its worker died: stamps were lost)
        finally:
            if self.replan is not None:
                self.replan.close()
                stats = self.replan_stats = self.replan.stats()
                self.replan = None
            if self._blas is not None:
                self._blas.__exit__(None, None, None)
                self._blas = None
        return stats

    @property
    def depth(self) -> np.ndarray:
        """Depth removed so far (m), shape ``(ny, nx)``."""
        return self.estimate.depth

    @property
    def f_prev(self) -> float:
        """The last reference (N)."""
        return self.limiter.prev

    def plan(self, omega: float) -> None:
        """Plan for the whole job at orbit speed ``omega`` (rad/s) before the loop starts (optional: the
        first :meth:`command` plans otherwise; about 0.1 s on a 1 mm map)."""
        self.choice.plan(self.estimate, self.estimate.rho(omega, 0.0))

    def command(self, s: LawInput) -> float:
        """The force reference (N) for the tick that ``s`` begins."""
        f_prev = self.limiter.prev
        rho = self.estimate.rho(s.omega, s.v_l)
        ch = self.choice
        self.estimate.hold()  # a curved part in real time: the worker's stamps made, or bounded
        if not self._scheduled:
            f = ch.choose(s, self.estimate, rho, f_prev)
        else:
            # the schedule: a re-plan on every `every`-th command after the first (which plans when the field
            # is not planned yet): on the tick, or posted to the worker, whose newest field is swapped in first
            w = self.replan
            k = self._ticks
            self._ticks = k + 1
            if w is None:
                if k and ch.tick_iterations and ch.planned and (k - 1) % self._every(s.dt) == 0:
                    ch.field.iterate(ch.remaining(), rho, ch.tick_iterations, momentum=False)
            else:
                if self._post is not None:  # a snapshot due last tick that no record() took (not pressing)
                    self._post_now()
                if k and (k - 1) % self._every(s.dt) == 0:
                    w.check()
                    self._post = rho  # posted by record(), after this tick's stamp: the worker wakes
                    # once the tick's compute is done, not in the middle of it
                w.take()
            f = ch.choose(s, self.estimate, rho, f_prev)
        f = min(max(f, 0.0), self.max_force)
        if self.response is not None:  # no faster than the loop can follow from where it is
            return self.limiter(f, s.dt, float(self.response.rise_rate(f_prev)) * s.dt,
                                float(self.response.fall_rate(f_prev)) * s.dt)
        return self.limiter(f, s.dt)

    def record(self, s: LawInput, force: float, omega: float) -> float:
        """Book the tick that ``s`` began at the force (N) and orbit speed (rad/s) the loop delivered;
        returns its depth (m)."""
        w = self.estimate.add(s, force, omega)
        self.choice.spend(s, w, force)
        if self._post is not None:
            self._post_now()
        return w

    def _post_now(self) -> None:
        self.replan.post(self._post)
        self._post = None

    def _every(self, dt: float) -> int:
        """Ticks between two re-plans at the tick ``dt`` (s)."""
        return max(1, int(round(self.replan_period / dt))) if dt > 0 else 1

    def follow_from(self, force: float) -> None:
        """The loop's force is ``force`` now: the next reference moves from there at the loop's rates
        (a reference that ran ahead in the air before first contact would step down from there)."""
        self.limiter.prev = min(self.limiter.prev, max(float(force), 0.0))

