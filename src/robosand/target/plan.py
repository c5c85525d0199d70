r"""Coverage forecasts and the force field the map-aware law follows.

A per-tick law that only sees the pad's footprint must assume that whatever a
cell still needs is delivered on this visit (or at this tick's force on every
later one). On a raster that is wrong twice over: each point is crossed by some
``2R / lane`` lanes per coverage, at forces chosen elsewhere. The cure is to plan
over where the pad will still go, *not when*: a **coverage forecast** ``tau_tot``,
the time the pad centre is expected to spend over each cell of the part in the
whole job (s per cell), from the operator's plan (area, lane spacing, speed,
coverages; or the stroke's amplitude, speed, periods), never from the path itself.
The law subtracts the time already spent there (measured, tick by tick) to get
the remaining coverage ``tau_rem = max(tau_tot - tau_past, 0)``.

The removal the rest of the job will add is then, at a force *field* ``g`` (N, a
function of where the pad centre is),

    Phi g = rho * (K * (tau_rem g)),

``K`` the pad's footprint (:func:`~robosand.removal.pad_kernel`), ``rho`` the
removal per newton-second (Eqs. 3.1, 3.9). The field solves the bounded least
squares

    min_g || Phi g - r ||^2 over the reachable cells,  0 <= g <= f_max,

with ``r = T - D`` the remaining now: the yardstick's problem
(:mod:`~robosand.target.optimum`), but causal (no order of visits, only the
forecast) and re-solved as the measured removal comes in. It is solved by
projected gradient with Nesterov momentum on a coarse grid (cells about R/8):
to convergence before the job (planning), then a few iterations every tick,
warm-started, so the field follows the measured map within a fixed cost.
"""

from __future__ import annotations

import math

import numpy as np

from ..removal import Grid, pad_kernel
from ..scenarios import stroke_period

__all__ = ["raster_forecast", "stroke_forecast", "ForceField", "coarse_of"]


def coarse_of(grid: Grid, cell: float) -> tuple[Grid, int]:
    """A coarse grid of cells ``k * grid.dx`` (``k = round(cell / dx) >= 1``) covering ``grid``."""
    k = max(1, int(round(cell / grid.dx)))
    nx, ny = -(-grid.nx // k), -(-grid.ny // k)
    dxc = grid.dx * k
    x0 = grid.x0 + 0.5 * (k - 1) * grid.dx
    y0 = grid.y0 + 0.5 * (k - 1) * grid.dx
    return Grid(x0, y0, dxc, nx, ny), k


def block_mean(a: np.ndarray, k: int, shape: tuple[int, int]) -> np.ndarray:
    """Mean of ``k x k`` blocks of ``a`` (edge blocks over their cells)."""
    if k == 1:
        return np.asarray(a, dtype=float).copy()
    ny, nx = shape
    p = np.full((ny * k, nx * k), np.nan)
    p[:a.shape[0], :a.shape[1]] = a
    return np.nanmean(p.reshape(ny, k, nx, k), axis=(1, 3))


def deposit(grid: Grid, buf: np.ndarray, x: float, y: float, w: float) -> None:
    """Add ``w`` at ``(x, y)`` split bilinearly over the four neighbouring cells (off-grid parts dropped)."""
    fx, fy = (x - grid.x0) / grid.dx, (y - grid.y0) / grid.dx
    ix, iy = math.floor(fx), math.floor(fy)
    ax, ay = fx - ix, fy - iy
    for dx_, dy_, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
        i, j = ix + dx_, iy + dy_
        if 0 <= i < grid.nx and 0 <= j < grid.ny and ww:
            buf[j, i] += w * ww


def raster_forecast(grid: Grid, center, half: float, lane: float, speed: float, coverages: int) -> np.ndarray:
    """Pad-centre time per cell (s) of a raster plan: ``coverages / (lane speed)`` per m^2 over the square.

    A raster of lanes ``lane`` apart at ``speed`` spends ``1 / (lane speed)`` seconds per
    square metre of the area it covers, per coverage (the turnarounds' slow-downs are
    not in the forecast: the law corrects for them from the measured map).
    """
    cx, cy = float(center[0]), float(center[1])
    d = grid.dx

    def overlap(c, lo, hi):  # length of each cell's span inside [lo, hi]
        return np.clip(np.minimum(c + d / 2, hi) - np.maximum(c - d / 2, lo), 0.0, d)

    ox = overlap(grid.x, cx - half, cx + half)
    oy = overlap(grid.y, cy - half, cy + half)
    return coverages / (lane * speed) * oy[:, None] * ox[None, :]


def stroke_forecast(grid: Grid, amplitude: float, peak_speed: float, periods: float, y: float = 0.0) -> np.ndarray:
    """Pad-centre time per cell (s) of the stroke ``x = A sin(2 pi t / P)`` repeated ``periods`` times.

    The centre spends ``(P / pi) (asin(x2 / A) - asin(x1 / A))`` per period between
    ``x1`` and ``x2`` (``P = 2 pi A / v_peak``), on the line ``y``.
    """
    A = float(amplitude)
    P = stroke_period(A, float(peak_speed))
    d = grid.dx
    lo = np.clip((grid.x - d / 2) / A, -1.0, 1.0)
    hi = np.clip((grid.x + d / 2) / A, -1.0, 1.0)
    along = periods * P / math.pi * (np.arcsin(hi) - np.arcsin(lo))
    out = np.zeros(grid.shape)
    fy = (y - grid.y0) / d
    j = math.floor(fy)
    a = fy - j
    for jj, ww in ((j, 1 - a), (j + 1, a)):
        if 0 <= jj < grid.ny:
            out[jj] += ww * along
    return out


class _Conv:
    """Same-size 2-D convolution with a fixed symmetric kernel, by cached real FFTs."""

    def __init__(self, shape, K):
        self.h = K.shape[0] // 2
        ny, nx = shape
        self.shape = shape
        self.fshape = (ny + 2 * self.h, nx + 2 * self.h)
        self.FK = np.fft.rfft2(K, self.fshape)

    def __call__(self, a):
        out = np.fft.irfft2(np.fft.rfft2(a, self.fshape) * self.FK, self.fshape)
        h = self.h
        return out[h:h + self.shape[0], h:h + self.shape[1]]


class ForceField:
    """The force field ``g`` (N per coarse cell) for the rest of the job (see the module docstring).

    Parameters
    ----------
    grid : Grid
        The coarse grid.
    forecast : ndarray
        Expected pad-centre time per coarse cell over the whole job (s).
    R, max_force : float
        Pad radius (m) and the force bound (N).
    smooth : float
        Weight of ``||grad g||^2`` relative to ``||Phi||^2``.
    used_radius : float, optional
        Radius (m) of the disk over which the share of the forecast already used is measured
        (default ``R``; :class:`~robosand.target.law.MapAwareLaw` passes its plan cell).
    slew_step : callable, optional
        For a force loop that slews: ``slew_step(level)`` is the largest change of the field
        (N) between neighbouring cells whose lower value is ``level`` (the loop's fall rate
        at that level times the time the pad takes across a cell). Steps beyond it are
        penalised, ``slew_weight * ||Phi||^2 * sum(max(|g_i - g_j| - slew_step, 0)^2) / 2``
        over the neighbours along each axis, so the planned force is one the loop can
        follow along a lane in any direction.
    slew_weight : float
        Weight of that penalty relative to ``||Phi||^2``.

    The error counts on the cells the forecast's footprint reaches.
    """

    def __init__(self, grid: Grid, forecast: np.ndarray, *, R: float, max_force: float, smooth: float = 0.0,
                 used_radius: float | None = None, slew_step=None, slew_weight: float = 0.0):
        self.grid = grid
        self.K = pad_kernel(R, grid.dx)
        self.conv = _Conv(grid.shape, self.K)
        ur = R if used_radius is None else float(used_radius)
        self.uconv = self.conv if ur == R else _Conv(grid.shape, pad_kernel(ur, grid.dx))
        self.tau_tot = np.asarray(forecast, dtype=float)
        self.tau_past = np.zeros(grid.shape)
        self._exp_tot = self.conv(self.tau_tot)
        self._uexp_tot = self.uconv(self.tau_tot)
        self.reach = self._exp_tot > 1e-9 * max(float(self._exp_tot.max()), 1e-300)
        self.max_force = float(max_force)
        self.g = np.zeros(grid.shape)
        self._y = self.g.copy()
        self._t = 1.0
        self._lip = None
        self.smooth = float(smooth)
        self._lam = 0.0
        self.slew_step = slew_step
        self.slew_weight = float(slew_weight) if slew_step is not None else 0.0
        self._mu = 0.0

    @staticmethod
    def _smooth(a: np.ndarray) -> np.ndarray:
        """The bilinear elements' mass stencil ``[1, 4, 1] / 6`` along each axis (edges reflected)."""
        p = np.pad(a, 1, mode="edge")
        b = (p[:-2] + 4.0 * p[1:-1] + p[2:]) / 6.0
        return (b[:, :-2] + 4.0 * b[:, 1:-1] + b[:, 2:]) / 6.0

    def _mass(self, tau: np.ndarray, g: np.ndarray) -> np.ndarray:
        # time-weighted mass matrix of bilinear interpolation (symmetric): what a path spending tau per
        # cell deposits when the force is the field interpolated bilinearly at each position
        return 0.5 * (tau * self._smooth(g) + self._smooth(tau * g))

    def spend(self, x: float, y: float, dt: float) -> None:
        """The pad centre spent ``dt`` at ``(x, y)``."""
        deposit(self.grid, self.tau_past, x, y, dt)

    def predicted(self, rho: float) -> np.ndarray:
        """Depth the rest of the job adds at the current field (m per plan cell)."""
        return rho * self.conv(self._mass(self.tau_rem(), self.g))

    def tau_rem(self) -> np.ndarray:
        # the forecast holds over a neighbourhood, not cell by cell (the path's lanes are finer than the
        # forecast's uniform density): the share of each cell's forecast time the path has used so far is
        # measured over a disk of used_radius, and that share of its forecast time is gone. The law uses one
        # plan cell (R/4), not the pad: the time a raster's lane-end stops and border steps add along the
        # forecast's edge (36 % of the job) would, over the pad's footprint, read as used coverage up to R
        # into the flanks, whose planned time then runs out before the path is through with them
        if not self.tau_past.any():
            return self.tau_tot
        used = self.uconv(self.tau_past) / np.maximum(self._uexp_tot, 1e-300)
        return self.tau_tot * np.clip(1.0 - used, 0.0, 1.0)

    def _lipschitz(self, tau: np.ndarray, rho: float) -> float:
        # ||Phi||^2 by power iteration (Phi^T Phi is symmetric positive semidefinite)
        v = np.ones(self.grid.shape)
        lam = 0.0
        for _ in range(30):
            w = rho * rho * self._mass(tau, self.conv(self.reach * self.conv(self._mass(tau, v))))
            lam = float(np.sqrt(np.sum(w * w)) / max(np.sqrt(np.sum(v * v)), 1e-300))
            v = w / max(np.sqrt(np.sum(w * w)), 1e-300)
        return lam

    def iterate(self, r: np.ndarray, rho: float, n: int, momentum: bool = True) -> np.ndarray:
        """``n`` projected-gradient steps (Nesterov-accelerated if ``momentum``) for the remaining ``r`` (m)."""
        if not momentum:
            self._y, self._t = self.g, 1.0
        tau = self.tau_rem()
        if self._lip is None:
            lip = self._lipschitz(self.tau_tot, rho)  # tau_rem <= tau_tot: stays a bound
            self._lam = self.smooth * lip
            self._mu = self.slew_weight * lip
            self._lip = 1.05 * lip + 8.0 * self._lam + 8.0 * self._mu
        step = 1.0 / self._lip if self._lip > 0 else 0.0
        for _ in range(n):
            e = self.reach * (rho * self.conv(self._mass(tau, self._y)) - r)
            grad = rho * self._mass(tau, self.conv(e))
            if self._lam:
                p = np.pad(self._y, 1, mode="edge")
                grad += self._lam * (4.0 * self._y - p[:-2, 1:-1] - p[2:, 1:-1] - p[1:-1, :-2] - p[1:-1, 2:])
            if self._mu and self.slew_step is not None:
                grad += self._mu * self._slew_grad(self._y)
            g_new = np.clip(self._y - step * grad, 0.0, self.max_force)
            t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * self._t * self._t))
            self._y = g_new + ((self._t - 1.0) / t_new) * (g_new - self.g)
            self.g, self._t = g_new, t_new
        return self.g

    def _slew_grad(self, g: np.ndarray) -> np.ndarray:
        """Gradient of the slew penalty (per unit weight) at ``g``: the excess steps, pushed apart."""
        out = np.zeros_like(g)
        for ax in (0, 1):
            d = np.diff(g, axis=ax)
            lo = np.minimum(g[:-1] if ax == 0 else g[:, :-1], g[1:] if ax == 0 else g[:, 1:])
            c = self.slew_step(lo)
            ex = np.sign(d) * np.maximum(np.abs(d) - c, 0.0)
            if ax == 0:
                out[1:] += ex
                out[:-1] -= ex
            else:
                out[:, 1:] += ex
                out[:, :-1] -= ex
        return out

    def at(self, x: float, y: float) -> float:
        """The field at a point (bilinear; 0 off the grid)."""
        g = self.grid
        fx, fy = (x - g.x0) / g.dx, (y - g.y0) / g.dx
        ix, iy = math.floor(fx), math.floor(fy)
        ax, ay = fx - ix, fy - iy
        s = 0.0
        for dx_, dy_, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
            i, j = ix + dx_, iy + dy_
            if 0 <= i < g.nx and 0 <= j < g.ny and ww:
                s += ww * self.g[j, i]
        return s
