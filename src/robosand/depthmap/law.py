"""The map-aware force law: sand toward a target depth map, one tick at a time.

Constant MRR (Eq. 3.19) keeps the depth *per pass* even, assuming every point is crossed by
the pad's whole diameter; within a pad radius of a stroke end that is false and the ends are
under-sanded (7.1). The job, though, is a depth *map*: bring the part down to its contour and no
further. :class:`MapAwareLaw` (a :class:`~robosand.control.laws.ForceLaw`, name ``"map-aware"``)
is three parts:

* the removal estimate (:class:`~.removed.RemovalEstimate`): the removal ``D`` so far, stamped with the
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
memory (:class:`~.replan.ProcessStamp`; :meth:`~.removed.RemovalEstimate.hold` says what the guard reads meanwhile).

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
from .maps import TargetMap
from .removed import RemovalEstimate

__all__ = ["MapAwareLaw", "RemovalEstimate", "make_choice", "REPLAN_PERIOD"]

REPLAN_PERIOD = 0.01  # s: the field's re-plan every 10 ms of loop time (every tick at 100 Hz)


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
        self.own_pages = None  # the pages copied after the last run's forks (process.own_pages)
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
        round-off only, 1e-13 N in the reference) and, in real time, the field's re-plan in a worker process, or the
        footprint choice's compiled pass loaded (:meth:`~.footprint.FootprintChoice.warm`).
        An unplanned field is planned first then, at orbit speed ``omega`` (rad/s; :meth:`plan` before the loop
        starts is better: 0.1-0.5 s); without ``omega`` it stays on the tick. Once a worker is forked the law's
        process takes its own copy of the pages the fork shares (:func:`~.process.own_pages`, :attr:`own_pages`), so
        the ticks do not copy them one write at a time."""
        from .process import blas_single_thread, own_pages

        if self._blas is None:
            self._blas = blas_single_thread().__enter__()
        if not realtime:
            return
        if hasattr(self.choice, "warm"):  # the footprint choice's compiled pass, loaded before the clock starts
            self.choice.warm()
        stamper = self.estimate._stamper
        self.estimate.start_stamps()
        replan = self.replan
        self._start_replan(omega)
        if self.estimate._stamper is not stamper or self.replan is not replan:
            self.own_pages = own_pages()  # a fork's shared pages copied now, not on the tick's first writes

    def _start_replan(self, omega: float | None) -> None:
        from .replan import ProcessReplan

        if self.replan is not None or not self._scheduled or not self.choice.tick_iterations:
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

