"""The map-aware law's choice: follow the planned force field (:mod:`.plan`), held by the over-sand guard.

:class:`FieldChoice` plans the :class:`~.plan.ForceField` over the coverage forecast before the pad touches
the part, looks the reference up one loop time constant ahead of the pad each tick, and bounds it by the
guard (:mod:`.guard`); the law (:mod:`.law`) re-plans it on its schedule.
"""

from __future__ import annotations

import math

import numpy as np

from ..removal import RemovalMap
from .forecast import as_forecast
from .plan import ForceField, cell_footprint


class FieldChoice:
    """The map-aware law's choice with a coverage forecast: follow the planned :class:`ForceField`.

    The field is planned over the forecast on a grid of ``plan_cell`` (default ``R / 4``) before
    the pad touches the part (``plan_iterations``), then iterated once a tick (``tick_iterations``)
    with the measured remaining; the reference is the field one loop time constant ``tau`` ahead of
    the pad (lag compensation), held by the over-sand guard (:mod:`.guard`) to the target plus the
    plan's own predicted over-sand (its allowance) plus ``tolerance``. With a ``response`` that
    slews, the field's slew steps are the loop's rise and fall rates times the time the pad takes
    across a plan cell at ``plan_speed`` (m/s, or per cell of the target's grid), and the guard
    also looks ahead (:func:`.guard.brake_bound`). See docs/target.md for the measurements.
    """

    def __init__(self, target, forecast, *, R: float, max_force: float, tau: float = 0.0, tolerance: float = 0.0,
                 plan_cell: float | None = None, plan_iterations: int = 300, tick_iterations: int | None = None,
                 smooth: float = 5e-3, used_radius: float | None = None, response=None, plan_speed=None,
                 slew_weight: float = 0.3, surface=None, pad_stiffness: float | None = None,
                 plan_force: float | None = None, fine_footprint: bool = True, off_plan_zero: bool | None = None,
                 contact_slew_factor: float = 10.0, cell_force: float = 1.0 / 16.0, along_lanes: bool | None = None,
                 field_brake: bool | None = None):
        g = target.grid
        self.cell_force = float(cell_force)
        self.surface = surface
        curved = surface is not None
        self.fine_footprint = bool(fine_footprint)
        # on a curved part the plan is followed as planned (no per-tick re-solve) and sands nothing on a motion
        # it did not plan for (docs/target.md, "Curved parts"; on a flat part under a loop that slews, measured
        # worse: "Bumps")
        self.off_plan_zero = curved if off_plan_zero is None else bool(off_plan_zero)
        # on a curved part under a loop that slews, the force now no higher than the loop's fastest fall can bring down
        # to the field it meets ahead (docs/target.md, "Curved parts": the default twin's loop falls at 24-39 N/s)
        self.field_brake = curved if field_brake is None else bool(field_brake)
        self.pad_stiffness = None if pad_stiffness is None else float(pad_stiffness)
        self.plan_force = None if plan_force is None else float(plan_force)
        self.forecast = as_forecast(forecast)
        # a flat raster's plan on its lanes: each layer interpolated along its lanes only (ForceField's along_lanes)
        self.along_lanes = (not curved and self.forecast.lanes is not None) if along_lanes is None else bool(along_lanes)
        if self.forecast.time.shape[1:] != g.shape:
            raise ValueError(f"forecast: expected shape {g.shape}, got {self.forecast.time.shape[1:]}")
        self.R, self.max_force, self.tau, self.tolerance = float(R), float(max_force), float(tau), float(tolerance)
        self.target = target
        if curved:
            T = np.asarray(target.depth, dtype=float)
            gx, gy = np.meshgrid(g.x, g.y)
            wsum = float(np.nansum(T))
            self._centre = ((float(np.nansum(gx * T) / wsum), float(np.nansum(gy * T) / wsum)) if wsum > 0 else
                            (float(gx.mean()), float(gy.mean())))
        self.plan_cell = (float(plan_cell) if plan_cell is not None else
                          self._contact_cell() if curved else self.R / 4)
        if not self.plan_cell > 0:
            raise ValueError(f"plan_cell must be positive, got {plan_cell!r}")
        ti = (0 if curved else 1) if tick_iterations is None else tick_iterations
        self.plan_iterations, self.tick_iterations = int(plan_iterations), int(ti)
        self.smooth = float(smooth)
        self.slew_weight = float(slew_weight) * (float(contact_slew_factor) if curved else 1.0)
        self.used_radius = self.plan_cell if used_radius is None else float(used_radius)
        self.response = response if response is not None and response.limited else None
        if plan_speed is not None:
            plan_speed = np.asarray(plan_speed, dtype=float)
            if plan_speed.ndim and plan_speed.shape != g.shape:
                raise ValueError(f"plan_speed: expected a number or shape {g.shape}, got {plan_speed.shape}")
        if self.response is not None and not (plan_speed is not None and np.all(plan_speed > 0)):
            raise ValueError("a slew-limited loop needs plan_speed > 0")
        self.plan_speed = plan_speed
        # braked under a loop that slews, the raster's moves between coverages get layers of their own, as on a flat
        # part (docs/target.md, "Curved parts")
        self._moves = self.field_brake and self.response is not None

    def _contact_cell(self) -> float:
        """The plan cell on a curved part: ``R / 4`` scaled by the contact patch's size at ``cell_force`` times the
        force bound (default a sixteenth: a bump's planned force is mostly low, 1.5 N median and 6.6 N mean on the
        moose nose), ``sqrt(A / (pi R^2))`` (the pad's disk in full contact: ``R / 4`` as on a flat part), at least
        ``R / 8``: the plan resolves what the narrower patch removes (docs/target.md, "Curved parts")."""
        from ..contact.mrr import contact_area

        a = float(contact_area(self.surface, np.array([self._centre]), np.array([self.cell_force * self.max_force]),
                               self.pad_stiffness, self.R)[0])
        share = min(max(a / (math.pi * self.R ** 2), 0.25), 1.0)
        return self.R / 4 * math.sqrt(share)

    def reset(self, estimate) -> None:
        """A fresh field over the whole forecast (planned at the next :meth:`choose` or :meth:`plan`)."""
        from .forecast import Forecast, block_mean, coarse_of

        cg, k = coarse_of(self.target.grid, self.plan_cell)
        if self.forecast.lanes is not None:  # a raster's lanes laid on the plan's cells, each at its centroid
            from .forecast import raster_forecast

            fc = raster_forecast(cg, by_direction=True, lanes=True, **{**self.forecast.lanes, **({"moves": True} if
                                                                                               self._moves else {})})
        else:
            fc = Forecast(np.stack([np.nan_to_num(block_mean(t, k, cg.shape)) * (k * k)  # time per plan cell (s)
                                    for t in self.forecast.time]), self.forecast.directions)
        self._k = k
        self._Tc = np.nan_to_num(block_mean(np.asarray(self.target.depth, dtype=float), k, cg.shape))
        fall = rise = None
        if self.response is not None:
            # time the pad takes across one plan cell: cell x the mean of 1 / v over it
            cell_time = (cg.dx / float(self.plan_speed) if not self.plan_speed.ndim else
                         cg.dx * np.nan_to_num(block_mean(1.0 / self.plan_speed, k, cg.shape)))
            fall = lambda lo, r=self.response: r.fall_rate(lo) * cell_time  # noqa: E731
            rise = lambda hi, r=self.response: r.rise_rate(hi) * cell_time  # noqa: E731
        self._field_args = (cg, fc, dict(R=self.R, max_force=self.max_force, smooth=self.smooth,
                                          used_radius=self.used_radius, slew_step=fall, rise_step=rise,
                                          slew_weight=self.slew_weight, along_lanes=self.along_lanes))
        self._guard_K = self._guard_peak = None
        if self.surface is None:
            self.field = ForceField(cg, fc, **self._field_args[2])
            self._coarse = RemovalMap(cg, self.R)  # the removal on the plan's grid
        else:
            self._linearize(0.5 * self.max_force if self.plan_force is None else self.plan_force)
            self._coarse = RemovalMap(cg, self.R, surface=self.surface, pad_stiffness=self.pad_stiffness)
        self.allowance = None
        self._planned = False
        self._v = (0.0, 0.0)

    def _linearize(self, force: float) -> None:
        """A fresh field whose footprint (and the guard's) is the contact footprint at ``force`` (N)."""
        cg, fc, kw = self._field_args
        f = max(float(force), 1e-3 * self.max_force)
        self.linearized_at = f
        if self.plan_force is None:  # a footprint per force node: each cell's own force picks its footprint
            nodes = self.max_force * 2.0 ** -np.arange(5, -1, -1)
            Ks = self._footprint(nodes, cg.dx)
            self.field = ForceField(cg, fc, kernel=Ks[-1], kernels=list(zip(nodes, Ks)), **kw)
        else:
            self.field = ForceField(cg, fc, kernel=self._footprint(f, cg.dx), **kw)
        self._guard_K, self._guard_peak = self._guard_kernel(f)

    def _footprint(self, force, dx: float):
        """The contact footprint(s) at ``force`` on cells of ``dx`` (cell means when ``fine_footprint``)."""
        from ..removal import contact_footprint

        if self.fine_footprint:
            return cell_footprint(self.surface, self._centre, force, self.R, dx, self.pad_stiffness)
        return contact_footprint(self.surface, self._centre, force, self.R, dx, self.pad_stiffness)

    def _guard_kernel(self, force: float):
        """The guard's footprint on the target's grid at ``force`` (N) and its peak: the contact footprint at the
        nearest of the geometric force nodes ``max_force 1.1^-j`` (cached); ``(None, None)`` on a flat part."""
        if self.surface is None:
            return None, None
        return self._guard_node(int(round(math.log(self.max_force / max(float(force), 1e-3 * self.max_force))
                                          / math.log(1.1))))

    def _mean_planned_force(self) -> float:
        """The field's time-weighted mean over the cells where it sands (N)."""
        F = self.field
        on = F.g > 1e-3 * self.max_force
        wt = F.tau_tot * on
        return float((F.g * wt).sum() / wt.sum()) if wt.sum() > 0 else self.linearized_at

    def plan(self, estimate, rho: float) -> None:
        """Solve the field for the whole job, and the over-sand the plan accepts (the guard's allowance)."""
        from scipy.ndimage import maximum_filter

        F = self.field
        F.iterate(self._Tc - self._coarse.depth, rho, self.plan_iterations)
        if self.surface is not None and self.plan_force is None:  # the guard's force: the plan's own mean
            self.linearized_at = self._mean_planned_force()
            self._guard_K, self._guard_peak = self._guard_kernel(self.linearized_at)
        over = np.maximum(self._coarse.depth + F.predicted(rho) - self._Tc, 0.0)
        over = maximum_filter(over, size=3, mode="nearest")  # the plan's cells are coarse: spread by one
        k = self._k
        T = estimate.target
        big = np.repeat(np.repeat(over, k, axis=0), k, axis=1)
        self.allowance = big[:T.shape[0], :T.shape[1]]
        # the guard's bound on the depth. With a contact footprint the room of each cell is divided by the relative
        # pressure there, and so must its tolerance be (a cell at the contact's rim, barely pressed, may already be
        # over the ceiling by a fraction of the tolerance without holding the whole pad back): it is in the ceiling
        self._ceiling = T + self.allowance + (self.tolerance if self.surface is not None else 0.0)
        self._tol = 0.0 if self.surface is not None else self.tolerance
        estimate.room_bound(self._ceiling)  # the guard's room bound, built now and not on the first tick
        self._planned = True

    # the tick's re-plan (tick_iterations steps in choose()); MapAwareLaw schedules it instead (every few
    # ticks, or off the tick in a worker process: .replan) and clears this
    replan_on_tick = True

    @property
    def planned(self) -> bool:
        """Whether the field was planned for the job (:meth:`plan`)."""
        return self._planned

    def remaining(self) -> np.ndarray:
        """The remaining ``T - D`` on the plan's grid (m, a new array): what a re-plan iterates against."""
        return self._Tc - self._coarse.depth

    def _room(self, estimate, x: float, y: float, step: int = 1) -> float | None:
        from .guard import least_room

        return least_room(self._ceiling, estimate.depth, estimate.gx, estimate.gy, estimate.window(x, y), x, y,
                          self.R, step, weight=self._guard_K, peak=self._guard_peak)

    def choose(self, s, estimate, rho: float, f_prev: float) -> float:
        """The reference (N, before the force and rate limits) at the pad's state ``s`` (a LawInput)."""
        from .guard import brake_bound, memory_bound, memory_gains

        self._v = (s.vx, s.vy)  # the tick's motion, for spend()
        if not self._planned:
            self.plan(estimate, rho)
        elif self.replan_on_tick and self.tick_iterations:
            self.field.iterate(self.remaining(), rho, self.tick_iterations, momentum=False)
        x, y, vx, vy = s.x, s.y, s.vx, s.vy
        f = self.field.at(x + vx * self.tau, y + vy * self.tau, vx, vy)  # lag compensation: where the force lands
        if self.off_plan_zero and not self.field.planned(vx, vy):
            f = 0.0
        a, b = memory_gains(rho, s.force, self.tau, s.dt)
        # (a bound that cannot bind: no look-up, same f; on a curved part the guard's footprint, at the plan's mean
        # force (see _linearize), weighs the room: so does its bound)
        lb = estimate.room_lower(self._ceiling, x, y, peak=self._guard_peak)
        if not (math.isfinite(lb) and memory_bound(lb, self._tol, a, b) >= f):
            room = self._room(estimate, x, y)
            if room is None:  # off the map
                return f
            f = min(f, memory_bound(room, self._tol, a, b))
        if self.response is not None:
            from .guard import fall_times

            # the look-ahead's times, the guard's and the field brake's alike (every half plan cell)
            tj = fall_times(self.response, f_prev, math.hypot(vx, vy), s.dt, self.plan_cell / 2.0)
            stride = max(1, int(round(self.R / 16.0 / estimate.grid.dx)))
            lower = lambda px, py: estimate.room_lower(self._ceiling, px, py, stride, peak=self._guard_peak)  # noqa: E731
            rooms = (lambda px, py: estimate.rooms(self._ceiling, px, py, stride, self._guard_K, self._guard_peak)) \
                if self._guard_K is not None else None
            f = min(f, brake_bound(lambda px, py: self._room(estimate, px, py, stride), self.response, f_prev,
                                   x, y, vx, vy, a, s.dt, self._tol, self.max_force, self.plan_cell / 2.0,
                                   lower_at=lower, cap=f, rooms_at=rooms, tj=tj))
            if self.field_brake:
                f = min(f, self._field_brake(x, y, vx, vy, s.dt, f_prev, f, tj))
        return f

    def _field_brake(self, x: float, y: float, vx: float, vy: float, dt: float, f_prev: float,
                     cap: float = math.inf, tj=False) -> float:
        """The largest force now from which the loop's fastest fall meets the field ahead: the field ``g_j`` at the
        positions ``p + u t_j`` the pad reaches (constant velocity, every half plan cell) while the force could still
        be falling from ``f_prev``, ``F <= fall_level(fall_time(g_j) - t_j)`` (as :func:`.guard.brake_bound` does
        with the guard's room). Every term is at least ``fall_level(fall_time(0) - t_1)``: a ``cap`` at or below
        that returns at once (the bound cannot bring it lower). ``tj``: those times, if the caller has them."""
        from .guard import fall_cap, fall_times

        r = self.response
        if tj is False:
            tj = fall_times(r, f_prev, math.hypot(vx, vy), dt, 0.5 * self.plan_cell)
        if tj is None or cap <= float(fall_cap(r, 0.0, tj[0])):
            return math.inf
        gj = np.minimum(self.field.at_many(x + vx * tj, y + vy * tj, vx, vy), self.max_force)
        return float(np.min(fall_cap(r, gj, tj)))

    def _guard_node(self, j: int):
        """The contact footprint at the guard's force node ``max_force 1.1^-j`` on the target's grid and its peak
        (cached)."""
        cache = self.__dict__.setdefault("_guard_cache", {})
        got = cache.get(j)
        if got is None:
            K = self._footprint(self.max_force * 1.1 ** (-j), self.target.grid.dx)
            got = cache[j] = (K, float(K.max()))
        return got

    def spend(self, s, w: float, force: float | None = None) -> None:
        """Book the tick just done: its removal ``w`` (at the delivered ``force``, for a contact footprint)
        on the plan's grid, its time out of the forecast."""
        if self.surface is None:
            self._coarse.add(s.x, s.y, w)
        else:
            self._coarse.add(s.x, s.y, w, force)
        self.field.spend(s.x, s.y, s.dt, *self._v)
