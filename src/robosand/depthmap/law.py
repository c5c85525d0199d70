r"""The map-aware force law: sand toward a target depth map, one tick at a time.

Constant MRR (Eq. 3.19) keeps the depth *per pass* even, assuming every point is
crossed by the pad's whole diameter; within a pad radius of a stroke end that is
false and the ends are under-sanded (7.1). The job, though, is a depth *map*: bring
the part down to its contour and no further. This law knows, every tick, the
removal accumulated so far ``D`` (a :class:`~robosand.removal.RemovalMap` stamped
with the actual force, orbit speed and position of every tick) and the target
``T``, and chooses the force for what is still to remove.

With a coverage forecast (the default in the scenarios): a planned force field
------------------------------------------------------------------------------
A choice that sees only the pad's footprint must assume that a cell's remaining
``r = T - D`` is delivered on this visit, or at this tick's force on every later
one. On a raster each point is crossed by some ``2R / lane`` lanes per coverage,
at forces chosen elsewhere, so either the first lane over-sands the flanks or (with
a hard over-sand cap) the pad stalls as soon as any cell under it is at target, and
the peak is never finished (measured: 3.5x the optimum). Instead the law plans over
*where* the pad will still go, never *when*: a forecast ``tau_tot`` of the time the
pad centre spends over each cell in the whole job, from the operator's plan (a
raster's area, lane spacing, speed and coverages; a stroke's amplitude, speed and
periods: :mod:`~robosand.depthmap.forecast`), less the share already used (measured
over one plan cell's radius: over the pad's footprint, the extra time a raster's lane
ends and border steps spend along the forecast's edge would read as coverage used up
to ``R`` into the flanks). The rest of the job then adds ``Phi g = rho K * (M(tau_rem) g)``
for a force field ``g`` over the pad centre's positions (``K`` the pad footprint,
``M`` the time-weighted mass matrix of the bilinear interpolation the law reads
``g`` with, ``rho`` the removal per newton-second of Eqs. 3.1, 3.9 at the measured
orbit speed), and the field solves the yardstick's bounded least squares causally:

    min_g || Phi g - r ||^2 + lambda ||grad g||^2 over the reachable cells,  0 <= g <= f_max.

It is solved on a grid of ``R/4`` cells (the pad cannot shape finer detail; finer
cells make the deconvolution ill-posed and the field ripple between lanes), with a
small smoothness term (``lambda = 5e-3`` of ``||Phi||^2``, which leaves the fit
alone and removes the ripple; a smoother field is also easier for a slewing loop
to follow: swept in docs/target.md), by accelerated projected gradient: 300 iterations
before the pad touches the part, then one warm-started iteration per tick with the
measured ``r``, so the field follows the map as it comes. The reference is the field
at the point the pad reaches one force-loop time constant ahead (``p + u tau_f``,
lag compensation). Like the optimum, the plan accepts over-sanding where it pays
(the stroke's centre line, trading the band's unreachable rim); to keep forecast
errors (a raster's lane-end stops are not in the forecast) from over-sanding
elsewhere, a guard holds every cell under the pad to ``T + allowance + tol``
over the loop's memory (this tick plus ``tau_f``), the allowance being the plan's
own predicted over-sand there (spread by one plan cell).

Without a forecast: the footprint law
-------------------------------------
The first version: a choice over the pad's footprint alone, for this visit
(:func:`~robosand.depthmap.footprint.footprint_force`, derivation there).

A loop that slews
-----------------
A real force loop cannot follow any reference: the twin's push-depth command
saturates and, through the SEA's slow pole, 35 N takes about a second to unload.
Given the loop's measured :class:`~robosand.depthmap.forceloop.LoopResponse` (ramp
lag, fastest rise and fall per force level), the law (1) takes ``tau_f`` = the
ramp lag, (2) plans the field **per direction of motion** when the forecast is
split by direction (:class:`~robosand.depthmap.forecast.Forecast`: a raster's +x, -x,
+y and -y lanes), with a slew penalty on each layer along its own direction only:
moving along +x the force may rise from one plan cell to the next by the loop's
rise rate, and fall by its fall rate, times the time the pad takes across a cell at
``plan_speed`` (the twin's loop rises 65 N/s and falls 22-40 N/s, so the +x layer
climbs onto the bump steeply and tails off beyond it, the -x layer the mirror
image; one field for every direction had to fall slowly both ways: 3.2x the
optimum against 1.9x), (3) moves the reference no faster than the loop's rates at
its level, and (4) looks ahead with the guard: at the positions the pad reaches
while the force could still be falling, the guard's bound ``g_j`` there (the room
as it is now), and the force now must be one from which the fastest fall meets
every ``g_j`` in time, ``F <= fall_level(fall_time(g_j) - t_j)``. The layer read
is the one whose direction is nearest the pad's velocity. Measured in
docs/target.md ("A loop that slews").

Both end with the force and rate limits. Cost per tick (1 mm map): one coarse
gradient step (two small FFT convolutions), the guard's min over the footprint,
and the removal stamps.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from ..removal import RemovalMap
from .footprint import footprint_force
from .maps import TargetMap

__all__ = ["MapAwareLaw"]


class MapAwareLaw:
    """Per-tick force choice toward a target map (see the module docstring).

    Call :meth:`command` at the start of a tick with the pad's state, send the
    returned reference to the force loop, then call :meth:`record` with what the
    loop actually did over the tick, so the removal map stays true.

    Parameters
    ----------
    target : TargetMap
    k_p, R, E : float
        Preston's constant (m s^2/kg), pad radius and orbit eccentricity (m).
    max_force : float
        Upper force bound (N).
    force_rate : float
        Largest change of the reference per second (N/s).
    tau : float, optional
        Time constant of the force loop (s), 0 for an ideal loop; default the ``response``'s
        measured ramp lag (0 without one).
    tolerance : float
        Over-sand accepted below the target (m), beyond what the plan accepts.
    share : float
        Footprint law only: fraction of the remaining aimed for per visit (``beta``), in (0, 1].
    horizon : float
        Footprint law only: longest look-ahead (s).
    exact : bool
        Mean speed from Eq. 3.8 (default) or Eq. 3.17.
    visit : {"rest", "crossing"}
        Footprint law only: aim over the rest of this visit or over a whole crossing.
    forecast : Forecast or ndarray, optional
        Expected pad-centre time per cell of the target's grid over the whole job (s), from
        the plan (:func:`~robosand.depthmap.forecast.raster_forecast`, ``stroke_forecast``), split by
        the direction of motion (``by_direction=True``: one field layer per direction) or not.
        Without it, the footprint law.
    plan_cell : float, optional
        Cell of the force field (m); default ``R / 4``.
    plan_iterations, tick_iterations : int
        Gradient iterations before the job (300) and per tick (1).
    smooth : float
        Smoothness weight of the field, relative to ``||Phi||^2`` (5e-3).
    used_radius : float, optional
        Radius (m) over which the share of the forecast already spent is measured; default the
        plan cell (measured on the bump, 4 mm map: R 2.08x the optimum, 45 mm 1.92x, 32 mm 1.83x,
        24 mm 1.78x, R/4 1.75x, 8 mm 2.04x).
    response : LoopResponse, optional
        What the force loop can follow (:func:`~robosand.depthmap.forceloop.measure_response`).
        With finite rates the law plans and commands only what the loop can deliver (see
        "A loop that slews" in the module docstring); its ``lag`` is ``tau`` unless given.
    plan_speed : float or ndarray, optional
        The pad's speed over the part in the plan (m/s; or per cell of the target's grid, e.g.
        :func:`~robosand.depthmap.forecast.stroke_speed`), to turn the loop's force rates into the
        field's largest step between plan cells (rate x the time the pad takes across a plan
        cell, ``cell * mean(1 / v)`` over it); needed with ``response``.
    slew_weight : float
        Weight of the field's slew penalty relative to ``||Phi||^2`` (0.3).
    """

    def __init__(self, target: TargetMap, *, k_p: float, R: float, E: float, max_force: float,
                 force_rate: float = math.inf, tau: float | None = None, tolerance: float = 0.0,
                 share: float = 1.0, horizon: float = 0.5, exact: bool = True, visit: str = "rest",
                 forecast=None, plan_cell: float | None = None, plan_iterations: int = 300,
                 tick_iterations: int = 1, smooth: float = 5e-3, used_radius: float | None = None,
                 response=None, plan_speed=None, slew_weight: float = 0.3):
        if not share > 0:
            raise ValueError(f"share must be positive, got {share!r}")
        self.target = target
        self.k_p, self.R, self.E = float(k_p), float(R), float(E)
        self.max_force = float(max_force)
        self.force_rate = float(force_rate)
        self.tau = float(tau if tau is not None else (response.lag if response is not None else 0.0))
        self.tolerance = float(tolerance)
        self.share = float(share)
        self.horizon = float(horizon)
        self.exact = exact
        self.visit = visit
        g = target.grid
        self._gx = g.x
        self._gy = g.y
        self._T = np.asarray(target.depth, dtype=float)
        self._area = float(pad_area(self.R))
        self.forecast = None
        if forecast is not None:
            from .forecast import as_forecast

            self.forecast = as_forecast(forecast)
            if self.forecast.time.shape[1:] != g.shape:
                raise ValueError(f"forecast: expected shape {g.shape}, got {self.forecast.time.shape[1:]}")
        self.plan_cell = self.R / 4 if plan_cell is None else float(plan_cell)
        if not self.plan_cell > 0:
            raise ValueError(f"plan_cell must be positive, got {plan_cell!r}")
        self.plan_iterations = int(plan_iterations)
        self.tick_iterations = int(tick_iterations)
        self.smooth = float(smooth)
        self.used_radius = used_radius
        self.response = response if response is not None and response.limited else None
        if plan_speed is not None:
            plan_speed = np.asarray(plan_speed, dtype=float)
            if plan_speed.ndim and plan_speed.shape != g.shape:
                raise ValueError(f"plan_speed: expected a number or shape {g.shape}, got {plan_speed.shape}")
        if self.response is not None and not (plan_speed is not None and np.all(plan_speed > 0)):
            raise ValueError("a slew-limited loop needs plan_speed > 0")
        self.plan_speed = plan_speed
        self.slew_weight = float(slew_weight)
        self.reset()

    def reset(self) -> None:
        """Forget the removal so far (a fresh part); the field is planned again at the next tick."""
        self.removal = RemovalMap(self.target.grid, self.R)
        self.f_prev = 0.0
        self.field = None
        self.allowance = None
        self._v = (0.0, 0.0)
        if self.forecast is not None:
            from .forecast import Forecast, block_mean, coarse_of
            from .plan import ForceField

            cg, k = coarse_of(self.target.grid, self.plan_cell)
            fc = Forecast(np.stack([np.nan_to_num(block_mean(t, k, cg.shape)) * (k * k)  # time per plan cell (s)
                                    for t in self.forecast.time]), self.forecast.directions)
            self._k = k
            self._Tc = np.nan_to_num(block_mean(self._T, k, cg.shape))
            fall = rise = None
            if self.response is not None:
                # time the pad takes across one plan cell: cell x the mean of 1 / v over it
                cell_time = (cg.dx / float(self.plan_speed) if not self.plan_speed.ndim else
                             cg.dx * np.nan_to_num(block_mean(1.0 / self.plan_speed, k, cg.shape)))
                fall = lambda lo, r=self.response: r.fall_rate(lo) * cell_time  # noqa: E731
                rise = lambda hi, r=self.response: r.rise_rate(hi) * cell_time  # noqa: E731
            self.field = ForceField(cg, fc, R=self.R, max_force=self.max_force, smooth=self.smooth,
                                    used_radius=self.used_radius if self.used_radius is not None else self.plan_cell,
                                    slew_step=fall, rise_step=rise, slew_weight=self.slew_weight)
            self._coarse = RemovalMap(cg, self.R)  # the removal on the plan's grid
            self._planned = False

    @property
    def depth(self) -> np.ndarray:
        """Depth removed so far (m), shape ``(ny, nx)``."""
        return self.removal.depth

    def _speed(self, omega: float, v_l: float) -> float:
        return float(mean_velocity(omega, v_l, self.E) if self.exact else mean_velocity_simple(omega, self.E))

    def _rho(self, omega: float, v_l: float) -> float:
        """Depth rate per newton under the pad (Eqs. 3.1, 3.9), m/(N s)."""
        return float(removal_rate(self.k_p, 1.0 / self._area, self._speed(omega, v_l)))

    def command(self, x: float, y: float, vx: float, vy: float, force: float, omega: float, dt: float) -> float:
        """The force reference (N) for the coming tick.

        ``(x, y)`` and ``(vx, vy)``: the pad centre (m) and its velocity (m/s);
        ``force`` and ``omega``: the actual normal force (N) and orbit speed (rad/s)
        now; ``dt``: the tick (s).
        """
        v_l = math.hypot(vx, vy)
        self._v = (float(vx), float(vy))  # the tick's motion, for record()
        rho = self._rho(omega, v_l)
        if self.field is not None:
            f = self._field_force(x, y, vx, vy, force, rho, dt)
        else:
            sy, sx = self.removal.window(x, y)
            X = self._gx[sx] - x
            Y = self._gy[sy] - y
            f = 0.0 if X.size == 0 or Y.size == 0 else footprint_force(  # off the map: nothing to sand
                X, Y, self._T[sy, sx] - self.removal.depth[sy, sx], vx, vy, force, rho, R=self.R, tau=self.tau,
                horizon=self.horizon, share=self.share, tolerance=self.tolerance, visit=self.visit)
        f = min(max(f, 0.0), self.max_force)
        up = dn = self.force_rate * dt
        if self.response is not None:  # no faster than the loop can follow from where it is
            up = min(up, float(self.response.rise_rate(self.f_prev)) * dt)
            dn = min(dn, float(self.response.fall_rate(self.f_prev)) * dt)
        f = min(max(f, self.f_prev - dn), self.f_prev + up)
        self.f_prev = f
        return f

    def follow_from(self, force: float) -> None:
        """The loop's force is ``force`` now: the next reference moves from there at the loop's rates.

        For a reference that ran ahead of the force while the loop could not follow (the pad still
        in the air before first contact): without this it would step down from there.
        """
        self.f_prev = min(self.f_prev, max(float(force), 0.0))

    def plan(self, omega: float) -> None:
        """Plan the field for the whole job at orbit speed ``omega`` (rad/s), before the loop starts.

        Optional: the first :meth:`command` plans if this was not called (about 0.1 s on a 1 mm map).
        """
        if self.field is not None:
            self._plan(self._rho(omega, 0.0))

    def _plan(self, rho: float) -> None:
        """Solve the field for the whole job, and the over-sand the plan accepts (the guard's allowance)."""
        from scipy.ndimage import maximum_filter

        F = self.field
        F.iterate(self._Tc - self._coarse.depth, rho, self.plan_iterations)
        over = np.maximum(F.predicted(rho) - self._Tc, 0.0)
        over = maximum_filter(over, size=3, mode="nearest")  # the plan's cells are coarse: spread by one
        k = self._k
        big = np.repeat(np.repeat(over, k, axis=0), k, axis=1)
        self.allowance = big[:self._T.shape[0], :self._T.shape[1]]
        self._ceiling = self._T + self.allowance  # the guard's bound on the depth
        self._planned = True

    def _field_force(self, x, y, vx, vy, force, rho, dt) -> float:
        if not self._planned:
            self._plan(rho)
        else:
            self.field.iterate(self._Tc - self._coarse.depth, rho, self.tick_iterations, momentum=False)
        f = self.field.at(x + vx * self.tau, y + vy * self.tau, vx, vy)  # lag compensation: where the force lands
        room = self._least_room(x, y)
        if room is None:  # off the map
            return f
        # guard over the loop's memory h = dt + tau_f: delivered per newton of reference A1 = rho (h - phi),
        # plus the decaying actual force's B1 = rho f0 phi, phi = tau_f (1 - exp(-h / tau_f))
        h = dt + self.tau
        phi = self.tau * (1.0 - math.exp(-h / self.tau)) if self.tau > 0 else 0.0
        a1 = rho * (h - phi)
        b1 = rho * max(force, 0.0) * phi
        if a1 > 0:
            f = min(f, (room + self.tolerance - b1) / a1)
        if self.response is not None and a1 > 0 and math.hypot(vx, vy) > 0:
            f = min(f, self._brake_bound(x, y, vx, vy, a1, dt))
        return f

    def _least_room(self, x: float, y: float, step: int = 1) -> float | None:
        """Least room ``T + allowance - D`` (m) under the pad centred at ``(x, y)``, reading every
        ``step``-th cell; None off the map."""
        sy, sx = self.removal.window(x, y)
        X = self._gx[sx][::step] - x
        Y = self._gy[sy][::step] - y
        if X.size == 0 or Y.size == 0:
            return None
        under = (X[None, :] ** 2 + Y[:, None] ** 2) <= self.R * self.R
        room = (self._ceiling[sy, sx][::step, ::step] - self.removal.depth[sy, sx][::step, ::step])[under]
        return float(room.min()) if room.size else None

    def _brake_bound(self, x, y, vx, vy, a1, dt) -> float:
        """The largest force now from which the loop's fastest fall still meets the guard ahead.

        The guard's bound ``g_j`` at the positions ``p + u t_j`` the pad reaches while the force
        could still be falling (the room there as it is now, sampled every ~R/16), and the force
        ``F`` now must satisfy ``fall(F, t_j) <= g_j``: ``F <= fall_level(fall_time(g_j) - t_j)``.
        """
        resp = self.response
        horizon = float(resp.fall_time(0.0) - resp.fall_time(self.f_prev))
        if horizon <= 0:
            return math.inf
        step_t = max(dt, self.plan_cell / 2.0 / math.hypot(vx, vy))
        tj = np.arange(1, int(horizon / step_t) + 2) * step_t
        s = max(1, int(round(self.R / 16.0 / self.removal.grid.dx)))
        bounds = np.full(tj.size, math.inf)
        for i, t in enumerate(tj):
            room = self._least_room(x + vx * t, y + vy * t, s)
            if room is not None:
                bounds[i] = max((room + self.tolerance) / a1, 0.0)
        ok = np.isfinite(bounds)
        if not ok.any():
            return math.inf
        gb = np.minimum(bounds[ok], self.max_force)
        return float(np.min(resp.fall_level(resp.fall_time(gb) - tj[ok])))

    def record(self, x: float, y: float, v_l: float, force: float, omega: float, dt: float) -> float:
        """Stamp the tick just done (pad at ``(x, y)``, speed ``v_l``, actual force and rpm); returns its depth w.

        The direction of motion is the one given to the last :meth:`command` (the same tick).
        """
        w = self._rho(omega, v_l) * max(force, 0.0) * dt
        self.removal.add(x, y, w)
        if self.field is not None:
            self._coarse.add(x, y, w)
            self.field.spend(x, y, dt, *self._v)
        return w
