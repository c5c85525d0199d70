r"""The map-aware force law: sand toward a target depth map, one tick at a time.

Constant MRR (Eq. 3.19) keeps the depth *per pass* even, assuming every point is
crossed by the pad's whole diameter; within a pad radius of a stroke end that is
false and the ends are under-sanded (7.1). The job, though, is a depth *map*: bring
the part down to its contour and no further. This law knows, every tick, the
removal accumulated so far ``D`` (a :class:`~robosand.removal.RemovalMap` stamped
with the actual force, orbit speed and position of every tick) and the target
``T``, and chooses the force for what is still to remove under the pad.

Derivation (a receding-horizon choice over the pad's footprint)
---------------------------------------------------------------
Let the pad be centred at ``p`` moving at velocity ``u`` (speed ``v_l = |u|``).
Assume, for this tick's choice only, that it keeps that velocity. A cell ``c`` now
under the pad, at ``s`` along ``u`` and ``q`` across it from ``p``, leaves the pad
when ``s - v_l tau = -a`` with ``a = sqrt(R^2 - q^2)`` (the chord of Eq. 3.11), i.e.
after

    tau_c = min((s + a) / v_l, H),

capped at the horizon ``H`` (at a turnaround ``v_l -> 0`` and the prediction stops
being useful). This is Eq. 3.12's dwell, counted from now. While under the pad the
cell loses depth at Preston's rate (Eqs. 3.1, 3.9)

    dh/dt = rho f(t),   rho = k_p v(omega_m, v_l) / (pi R^2),

with ``v`` from Eq. 3.8. If the force loop lags like ``tau_f df/dt = f_ref - f``
(its bandwidth; ``tau_f = 0`` for an ideal loop), from the actual force ``f0``
toward a held reference ``f``, then ``int_0^tau_c f(t) dt = f (tau_c - phi_c) + f0 phi_c``
with ``phi_c = tau_f (1 - exp(-tau_c / tau_f))``, so the depth this pass will still
deliver to the cell is affine in the reference:

    d_c(f) = A_c f + B_c,   A_c = rho (tau_c - phi_c),   B_c = rho f0 phi_c.

With the remaining ``r_c = T_c - D_c``, the force minimises the predicted squared
residual over the footprint

    J(f) = sum_c (beta r_c^+ - B_c - A_c f)^2
    subject to  A_c f + B_c <= r_c + tol  for every cell under the pad,
                0 <= f <= f_max,  |f - f_prev| <= rate * dt.

``J`` is a 1-D quadratic, so the unconstrained minimiser is the closed form
``f* = sum A (beta r^+ - B) / sum A^2``; every constraint is an upper bound
``f <= (r_c + tol - B_c) / A_c``, so the answer is ``f* `` clipped to the smallest
bound, then to the force and rate limits (a clipped convex 1-D quadratic is the
exact constrained optimum). Where much remains the pad presses hard; where little
does, lightly; where any cell under it is at its target (``r_c <= 0``) the bound
is ``tol / A_c`` and the pad hovers. ``beta`` (``share``) is the fraction of the
remaining aimed for on this visit: a raster passes every point several times, so
``beta < 1`` spreads the work over the expected future passes, ``beta = 1`` takes
all it can now and leaves the later passes to clean up (measured in docs/target.md:
``beta = 1`` is best, because a later pass can only add depth, never undo it).

Cost: one ``(2h+3)^2`` window (about 17,000 cells for a 5 in pad on a 1 mm map) of
a few vector operations per tick plus the removal stamp.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from ..removal import RemovalMap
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
    tau : float
        Time constant of the force loop (s), 0 for an ideal loop.
    tolerance : float
        Over-sand accepted below the target (m).
    share : float
        Fraction of the remaining aimed for per visit (``beta``), in (0, 1].
    horizon : float
        Longest look-ahead (s).
    exact : bool
        Mean speed from Eq. 3.8 (default) or Eq. 3.17.
    """

    def __init__(self, target: TargetMap, *, k_p: float, R: float, E: float, max_force: float,
                 force_rate: float = math.inf, tau: float = 0.0, tolerance: float = 0.0,
                 share: float = 1.0, horizon: float = 0.5, exact: bool = True, visit: str = "rest",
                 forecast: np.ndarray | None = None, plan_cell: float | None = None, plan_iterations: int = 300,
                 tick_iterations: int = 1, cap="tick", lead: bool = True, smooth: float = 1e-3):
        if not share > 0:
            raise ValueError(f"share must be positive, got {share!r}")
        self.target = target
        self.k_p, self.R, self.E = float(k_p), float(R), float(E)
        self.max_force = float(max_force)
        self.force_rate = float(force_rate)
        self.tau = float(tau)
        self.tolerance = float(tolerance)
        self.share = float(share)
        self.horizon = float(horizon)
        self.exact = exact
        self.visit = visit
        self.removal = RemovalMap(target.grid, self.R)
        g = target.grid
        self._gx = g.x
        self._gy = g.y
        self._T = np.asarray(target.depth, dtype=float)
        self._area = float(pad_area(self.R))
        self.forecast = None if forecast is None else np.asarray(forecast, dtype=float)
        if self.forecast is not None and self.forecast.shape != g.shape:
            raise ValueError(f"forecast: expected shape {g.shape}, got {self.forecast.shape}")
        self.plan_cell = self.R / 4 if plan_cell is None else float(plan_cell)
        self.plan_iterations = int(plan_iterations)
        self.tick_iterations = int(tick_iterations)
        self.cap = cap
        self.lead = lead
        self.smooth = smooth
        self.allow_spread = 1
        self.reset()

    def reset(self) -> None:
        """Forget the removal so far (a fresh part)."""
        self.removal = RemovalMap(self.target.grid, self.R)
        self.f_prev = 0.0
        self.field = None
        if self.forecast is not None:
            from .plan import ForceField, block_mean, coarse_of

            cg, k = coarse_of(self.target.grid, self.plan_cell)
            ny, nx = self.forecast.shape
            fc = block_mean(self.forecast, k, cg.shape) * (k * k)  # time per coarse cell (s)
            fc = np.nan_to_num(fc)
            self._Tc = np.nan_to_num(block_mean(self._T, k, cg.shape))
            field = ForceField(cg, fc, np.zeros(cg.shape, bool), self.R, self.max_force, self.smooth)
            reach = field.conv(fc) > 1e-9 * max(float(fc.max()), 1e-300)
            field.reach = reach
            self.field = field
            self._coarse = RemovalMap(cg, self.R)
            self._planned = False
            self._k = k
        self._allow = None

    @property
    def depth(self) -> np.ndarray:
        """Depth removed so far (m), shape ``(ny, nx)``."""
        return self.removal.depth

    def _speed(self, omega: float, v_l: float) -> float:
        return float(mean_velocity(omega, v_l, self.E) if self.exact else mean_velocity_simple(omega, self.E))

    def command(self, x: float, y: float, vx: float, vy: float, force: float, omega: float, dt: float) -> float:
        """The force reference (N) for the coming tick.

        ``(x, y)`` and ``(vx, vy)``: the pad centre (m) and its velocity (m/s);
        ``force`` and ``omega``: the actual normal force (N) and orbit speed (rad/s)
        now; ``dt``: the tick (s).
        """
        R = self.R
        v_l = math.hypot(vx, vy)
        if self.field is not None:
            rho0 = float(removal_rate(self.k_p, 1.0 / self._area, self._speed(omega, v_l)))
            rc = self._Tc - self._coarse.depth
            if self._planned:
                self.field.iterate(rc, rho0, self.tick_iterations, momentum=False)
            else:  # plan before the pad does anything: the field for the whole job
                F = self.field
                F.iterate(rc, rho0, self.plan_iterations)
                # the over-sand the plan accepts (where it pays, as the optimum does): the guard's allowance
                pred = rho0 * F.conv(F._mass(F.tau_tot, F.g))
                over = np.maximum(pred - self._Tc, 0.0)
                if self.allow_spread:
                    from scipy.ndimage import maximum_filter

                    over = maximum_filter(over, size=2 * self.allow_spread + 1, mode="nearest")
                k = self._k
                big = np.repeat(np.repeat(over, k, axis=0), k, axis=1)
                self._allow = big[:self._T.shape[0], :self._T.shape[1]]
            self._planned = True
            lead = self.tau if self.lead else 0.0
            ff = self.field.at(x + vx * lead, y + vy * lead)
        sy, sx = self.removal.window(x, y)
        X = self._gx[sx] - x
        Y = self._gy[sy] - y
        if X.size == 0 or Y.size == 0:  # off the map: nothing to sand here
            f = 0.0
        else:
            if v_l > 1e-9:
                ux, uy = vx / v_l, vy / v_l
            else:
                ux, uy = 1.0, 0.0
            s = X[None, :] * ux + Y[:, None] * uy          # along the motion
            qq = -X[None, :] * uy + Y[:, None] * ux        # across it
            a2 = R * R - qq * qq
            under = (s * s + qq * qq) <= R * R
            a = np.sqrt(np.maximum(a2, 0.0))
            if v_l > 1e-9:
                tc = np.minimum((s + a) / v_l, self.horizon)[under]  # Eq. 3.12 from now, capped
                tfull = np.minimum(2.0 * a / v_l, self.horizon)[under]  # Eq. 3.13: a whole crossing
            else:
                tc = np.full(int(under.sum()), self.horizon)
                tfull = tc
            rho = float(removal_rate(self.k_p, 1.0 / self._area, self._speed(omega, v_l)))
            if self.tau > 0:
                phi = self.tau * (1.0 - np.exp(-tc / self.tau))
            else:
                phi = 0.0
            A = rho * (tc - phi)
            B = rho * max(force, 0.0) * phi
            r = (self._T[sy, sx] - self.removal.depth[sy, sx])[under]
            if self.visit == "crossing":
                Af = rho * tfull  # aim: remove share * r over a whole crossing at this force
                aim = self.share * np.maximum(r, 0.0)
            else:
                Af = A
                aim = self.share * np.maximum(r, 0.0) - B
            AA = float(np.dot(Af, Af))
            f = float(np.dot(Af, aim)) / AA if AA > 0 else 0.0
            if self.field is not None:
                f = ff
            pos = A > 0
            if np.any(pos) and (self.cap is True or self.field is None):
                cap = float(np.min((r[pos] + self.tolerance - (B[pos] if np.ndim(B) else B)) / A[pos]))
                f = min(f, cap)
            elif self.cap == "tick":
                # over-sand guard on what this tick alone delivers: binds only on cells past target - tol
                a1 = rho * (1.0 - math.exp(-dt / self.tau)) * self.tau if self.tau > 0 else rho * dt
                b1 = rho * max(force, 0.0) * (dt - a1 / rho) if self.tau > 0 else 0.0
                allow = self._allow[sy, sx][under] if self._allow is not None else 0.0
                lim = (float(np.min(r + allow)) + self.tolerance - b1) / a1
                f = min(f, lim)
        f = min(max(f, 0.0), self.max_force)
        step = self.force_rate * dt
        f = min(max(f, self.f_prev - step), self.f_prev + step)
        self.f_prev = f
        return f

    def record(self, x: float, y: float, v_l: float, force: float, omega: float, dt: float) -> float:
        """Stamp the tick just done (pad at ``(x, y)``, speed ``v_l``, actual force and rpm); returns its depth w."""
        w = float(removal_rate(self.k_p, max(force, 0.0) / self._area, self._speed(omega, v_l))) * dt
        self.removal.add(x, y, w)
        if self.field is not None:
            self._coarse.add(x, y, w)
            from .plan import deposit

            deposit(self.field.grid, self.field.tau_past, x, y, dt)
        return w
