"""The planned force field: :class:`ForceField` (the package's docstring gives its problem and method).

Its footprints at force nodes are in :mod:`.nodes`, its slew penalty in :mod:`.slew`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft as _fft

from ...removal import Grid, RemovalMap, pad_kernel
from ..forecast import as_forecast
from .nodes import forward_nodes, hat_weights
from .slew import _oblique, slew_grad, slew_sets

__all__ = ["ForceField"]


class _Conv:
    """Same-size 2-D convolution with a fixed symmetric kernel, by cached real FFTs."""

    def __init__(self, shape, K):
        self.h = K.shape[0] // 2
        ny, nx = shape
        self.shape = shape
        self.fshape = (ny + 2 * self.h, nx + 2 * self.h)
        self.FK = _fft.rfft2(K, self.fshape)

    def __call__(self, a):
        out = _fft.irfft2(_fft.rfft2(a, self.fshape) * self.FK, self.fshape)
        h = self.h
        return out[h:h + self.shape[0], h:h + self.shape[1]]



class ForceField:
    """The force field ``g`` (N per coarse cell) for the rest of the job (see the module docstring).

    Parameters
    ----------
    grid : Grid
        The coarse grid.
    forecast : Forecast or ndarray
        Expected pad-centre time per coarse cell over the whole job (s); a :class:`Forecast`
        splits it by the direction of motion, and the field then has one layer per
        direction (``g[l]``, read while the pad moves along ``directions[l]``), all of them
        adding to the one removal.
    R, max_force : float
        Pad radius (m) and the force bound (N).
    smooth : float
        Weight of ``||grad g||^2`` relative to ``||Phi||^2``.
    used_radius : float, optional
        Radius (m) of the disk over which the share of the forecast already used is measured
        (default ``R``; :class:`~robosand.depthmap.law.MapAwareLaw` passes its plan cell). Layers
        along the same axis share it (a raster's +x and -x lanes alternate).
    slew_step : callable, optional
        For a force loop that slews: ``slew_step(level)`` is the largest fall of the field (N)
        from one cell to the next along the motion at force ``level`` (the loop's fall rate
        there times the time the pad takes across a cell); between two cells the lesser of
        their two steps holds. Steps beyond it are penalised,
        ``slew_weight * ||Phi||^2 * sum(excess^2) / 2``: for a layer with a direction, along
        that direction only (rising against ``rise_step``, falling against ``slew_step``); for
        an any-direction layer, along both axes either way against ``slew_step``. So the
        planned force is one the loop can follow.
    rise_step : callable, optional
        The largest rise (N) from one cell to the next at force ``level``; default ``slew_step``.
    slew_weight : float
        Weight of that penalty relative to ``||Phi||^2``.
    kernel : ndarray, optional
        The pad's footprint on ``grid`` (default the flat disk, :func:`~robosand.removal.pad_kernel`; on a
        curved part a contact footprint, same normalization).
    along_lanes : bool
        The forecast's time lies on a raster's lanes (:func:`~.forecast.raster_forecast` with ``lanes``): the pad
        reads each layer only along its lanes, so the field's interpolation is taken along the layer's direction
        alone (the mass stencil on that axis). Across the lanes, the stencil would credit a lane with the field of
        the rows beside it, which the pad never reads (docs/target.md, "Bumps").

    The error counts on the cells the forecast's footprint reaches.
    """

    def __init__(self, grid: Grid, forecast, *, R: float, max_force: float, smooth: float = 0.0,
                 used_radius: float | None = None, slew_step=None, slew_weight: float = 0.0, rise_step=None,
                 kernel=None, kernels=None, along_lanes: bool = False):
        self.grid = grid
        self.K = pad_kernel(R, grid.dx) if kernel is None else np.asarray(kernel, dtype=float)
        self.conv = _Conv(grid.shape, self.K)
        # footprints that change with the force: (force nodes ascending, one convolution per node)
        self._nodes = None if kernels is None else np.array([float(f) for f, _ in kernels])
        self._convs = None if kernels is None else [_Conv(grid.shape, np.asarray(K, dtype=float)) for _, K in kernels]
        ur = R if used_radius is None else float(used_radius)
        uconv = self.conv if ur == R else _Conv(grid.shape, pad_kernel(ur, grid.dx))
        fc = as_forecast(forecast)
        if fc.time.shape[1:] != grid.shape:
            raise ValueError(f"forecast: expected layers of shape {grid.shape}, got {fc.time.shape[1:]}")
        self.directions = tuple(None if d is None else (float(d[0]), float(d[1])) for d in fc.directions)
        self.tau_tot = np.asarray(fc.time, dtype=float)
        # layers along one axis measure their used share together
        # (a layer off both axes, a raster's move between coverages, measures its own)
        key = ["any%d" % i if d is None else "d%d" % i if _oblique(d) else ("x" if abs(d[0]) >= abs(d[1]) else "y")
               for i, d in enumerate(self.directions)]
        self._groups = [[i for i, k in enumerate(key) if k == kk] for kk in dict.fromkeys(key)]
        self._uexp_tot = [uconv(self.tau_tot[g].sum(axis=0)) for g in self._groups]
        self._group_of = {i: gi for gi, grp in enumerate(self._groups) for i in grp}
        # the time spent per group (tau_past), convolved with the used-share disk, kept up to date stamp by
        # stamp (the convolution is linear)
        self._upast = [RemovalMap(grid, ur) for _ in self._groups]
        total = self.tau_tot.sum(axis=0)
        self._exp_tot = self.conv(total)
        self.reach = self._exp_tot > 1e-9 * max(float(self._exp_tot.max()), 1e-300)
        self.max_force = float(max_force)
        self.g = np.zeros(self.tau_tot.shape)
        self._y = self.g.copy()
        self._t = 1.0
        self._lip = None
        self.smooth = float(smooth)
        self._lam = 0.0
        self.slew_step = slew_step
        self.rise_step = rise_step if rise_step is not None else slew_step
        self.slew_weight = float(slew_weight) if slew_step is not None else 0.0
        self._mu = 0.0
        self._sets = None
        self._layer = 0
        self._Sy, self._SxT = self._stencil(grid.ny), self._stencil(grid.nx).T
        # a forecast on its lanes (time on the lanes' rows): the field is read along each lane only, so a layer with a
        # direction is interpolated along it and not across (the mass stencil on its axis alone)
        self._axes = None
        if along_lanes:
            ax = ["xy" if d is None or _oblique(d) else ("x" if abs(d[0]) >= abs(d[1]) else "y") for d in self.directions]
            self._axes = [[i for i, a in enumerate(ax) if a == k] for k in ("x", "y", "xy")]

    @staticmethod
    def _stencil(n: int) -> np.ndarray:
        """The bilinear elements' mass stencil ``[1, 4, 1] / 6`` on ``n`` cells (edges reflected), as a matrix."""
        S = np.diag(np.full(n, 4.0)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
        S[0, 0] += 1.0
        S[-1, -1] += 1.0
        return S / 6.0

    def _smooth(self, a: np.ndarray) -> np.ndarray:
        """The mass stencil along each axis of every layer ``a[l]`` (two small matrix products); with ``along_lanes``
        along each layer's own axis (``a`` then has one entry per layer, or one for them all)."""
        if self._axes is None:
            return self._Sy @ a @ self._SxT
        if a.shape[0] != len(self.directions):
            a = np.broadcast_to(a, (len(self.directions),) + a.shape[1:])
        out = np.empty(a.shape)
        for lay, op in zip(self._axes, (lambda b: b @ self._SxT, lambda b: self._Sy @ b,
                                        lambda b: self._Sy @ b @ self._SxT)):
            if lay:
                out[lay] = op(a[lay])
        return out

    def _mass(self, tau: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``sum_l M(tau_l) g_l`` (m per cell before the footprint): the time-weighted mass matrix of the field's
        interpolation, ``(tau S g + S (tau g)) / 2`` (symmetric)."""
        if self._axes is None:  # one stencil for every layer: the second half smoothed once
            return 0.5 * ((tau * self._smooth(g)).sum(axis=0) + self._smooth((tau * g).sum(axis=0)[None])[0])
        return 0.5 * (tau * self._smooth(g) + self._smooth(tau * g)).sum(axis=0)

    def _forward(self, tau: np.ndarray, g: np.ndarray, rho: float) -> np.ndarray:
        """Depth (m per cell) the layers ``g`` deposit over the times ``tau``: ``rho K * sum_l M(tau_l) g_l``."""
        # M(tau) g = (tau S g + S (tau g)) / 2, S the mass stencil: the time-weighted mass matrix of bilinear
        # interpolation (symmetric), what a path spending tau per cell deposits when the force is the field
        # read bilinearly at each position; summed over the layers, the second half needs one smoothing
        if self._nodes is not None:
            return forward_nodes(tau, g, rho, self._nodes, self._convs, self._mass, self.grid.shape)
        return rho * self.conv(self._mass(tau, g))

    def _adjoint(self, tau: np.ndarray, e: np.ndarray, rho: float) -> np.ndarray:
        """The forward's transpose applied to a depth error ``e`` (m per cell): one gradient per layer."""
        if self._nodes is not None:
            w = hat_weights(self._nodes, self._y if getattr(self, "_y", None) is not None
                            and self._y.shape == tau.shape else np.zeros(tau.shape))
            out = np.zeros(tau.shape)
            for b, conv in enumerate(self._convs):
                if not w[b].any():
                    continue
                c = conv(e)[None]
                out += w[b] * (0.5 * (tau * self._smooth(c) + self._smooth(tau * c)))
            return rho * out
        c = self.conv(e)[None]
        return rho * 0.5 * (tau * self._smooth(c) + self._smooth(tau * c))

    def layer_for(self, vx: float, vy: float) -> int:
        """The layer read while moving at ``(vx, vy)``: the direction nearest the motion (the last one at rest)."""
        if len(self.directions) == 1:
            return 0
        if vx * vx + vy * vy > 1e-12:
            best, bi = -math.inf, self._layer
            for i, d in enumerate(self.directions):
                c = 0.0 if d is None else d[0] * vx + d[1] * vy
                if c > best:
                    best, bi = c, i
            self._layer = bi
        return self._layer

    def planned(self, vx: float, vy: float, cos_min: float = math.cos(math.radians(30.0))) -> bool:
        """Whether the motion ``(vx, vy)`` is one the forecast planned for: any motion when a layer takes any
        direction; otherwise within 30 degrees of a layer's direction (at rest: yes)."""
        v = math.hypot(vx, vy)
        if v <= 1e-6 or any(d is None for d in self.directions):
            return True
        return max(d[0] * vx + d[1] * vy for d in self.directions) >= cos_min * v

    def spend(self, x: float, y: float, dt: float, vx: float = 0.0, vy: float = 0.0) -> None:
        """The pad centre spent ``dt`` at ``(x, y)`` moving at ``(vx, vy)``: booked out of the forecast of the layer
        it moves along. A motion the forecast has no layer for (:meth:`planned`: a raster's diagonal move between
        coverages) takes no forecast time: booked to the nearest layer it would use up the time a later coverage along
        that axis still has (docs/target.md, "Bumps")."""
        if self.planned(vx, vy):
            self._upast[self._group_of[self.layer_for(vx, vy)]].add(x, y, dt)

    def predicted(self, rho: float) -> np.ndarray:
        """Depth the rest of the job adds at the current field (m per plan cell)."""
        return self._forward(self.tau_rem(), self.g, rho)

    def tau_rem(self) -> np.ndarray:
        # the forecast holds over a neighbourhood, not cell by cell (the path's lanes are finer than the
        # forecast's uniform density): the share of each cell's forecast time the path has used so far is
        # measured over a disk of used_radius, and that share of its forecast time is gone. The law uses one
        # plan cell (R/4), not the pad: the time a raster's lane-end stops and border steps add along the
        # forecast's edge (36 % of the job) would, over the pad's footprint, read as used coverage up to R
        # into the flanks, whose planned time then runs out before the path is through with them
        if not any(u.total_weight for u in self._upast):
            return self.tau_tot
        out = np.empty_like(self.tau_tot)
        for grp, exp, past in zip(self._groups, self._uexp_tot, self._upast):
            used = past.depth / np.maximum(exp, 1e-300)
            out[grp] = self.tau_tot[grp] * np.clip(1.0 - used, 0.0, 1.0)
        return out

    def _lipschitz(self, tau: np.ndarray, rho: float) -> float:
        if self._nodes is not None:  # the largest of the nodes' (the hat weights sum to one)
            nodes, convs, conv = self._nodes, self._convs, self.conv
            try:
                self._nodes = None
                lips = []
                for c in convs:
                    self.conv = c
                    lips.append(self._lipschitz(tau, rho))
            finally:
                self._nodes, self._convs, self.conv = nodes, convs, conv
            return max(lips)
        # ||Phi||^2 by power iteration (Phi^T Phi is symmetric positive semidefinite)
        v = np.ones(self.g.shape)
        lam = 0.0
        for _ in range(30):
            w = self._adjoint(tau, self.reach * self._forward(tau, v, rho), rho)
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
            e = self.reach * (self._forward(tau, self._y, rho) - r)
            grad = self._adjoint(tau, e, rho)
            if self._lam:  # the gradient of ||grad g||^2 / 2: the graph Laplacian of the grid (free edges)
                yv = self._y
                lap = np.zeros_like(yv)
                dy_ = yv[:, 1:] - yv[:, :-1]
                lap[:, 1:] += dy_
                lap[:, :-1] -= dy_
                dx_ = yv[:, :, 1:] - yv[:, :, :-1]
                lap[:, :, 1:] += dx_
                lap[:, :, :-1] -= dx_
                grad += self._lam * lap
            if self._mu:
                if self._sets is None:
                    self._sets = slew_sets(self.directions)
                grad += self._mu * slew_grad(self._y, self._sets, self.slew_step, self.rise_step)
            g_new = np.clip(self._y - step * grad, 0.0, self.max_force)
            t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * self._t * self._t))
            self._y = g_new + ((self._t - 1.0) / t_new) * (g_new - self.g)
            self.g, self._t = g_new, t_new
        return self.g

    def spent(self):
        """The time spent so far, as :meth:`spend` accumulates it: ``(buffers, totals)`` (the buffers are the
        field's own: copy them to keep them), for a re-plan that iterates elsewhere (:mod:`.replan`)."""
        return [u._buf for u in self._upast], [u.total_weight for u in self._upast]

    def load_spent(self, buffers, totals) -> None:
        """Set the time spent so far from a :meth:`spent` of the same field (copied in)."""
        for u, b, w in zip(self._upast, buffers, totals):
            u._buf[...] = b
            u.total_weight = float(w)

    def at(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> float:
        """The field at a point (bilinear; 0 off the grid), in the layer of the motion ``(vx, vy)``."""
        g = self.grid
        gl = self.g[self.layer_for(vx, vy)]  # ``g`` read once: a field swapped in meanwhile is seen whole or not
        fx, fy = (x - g.x0) / g.dx, (y - g.y0) / g.dx
        ix, iy = math.floor(fx), math.floor(fy)
        ax, ay = fx - ix, fy - iy
        s = 0.0
        for dx_, dy_, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
            i, j = ix + dx_, iy + dy_
            if 0 <= i < g.nx and 0 <= j < g.ny and ww:
                s += ww * gl[j, i]
        return s

    def at_many(self, xs, ys, vx: float = 0.0, vy: float = 0.0) -> np.ndarray:
        """:meth:`at` at many points (arrays) in the one layer of the motion ``(vx, vy)``."""
        g = self.grid
        gl = self.g[self.layer_for(vx, vy)]
        fx, fy = (np.asarray(xs, dtype=float) - g.x0) / g.dx, (np.asarray(ys, dtype=float) - g.y0) / g.dx
        ix, iy = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        ax, ay = fx - ix, fy - iy
        if ix.size and ix.min() >= 0 and ix.max() < g.nx - 1 and iy.min() >= 0 and iy.max() < g.ny - 1:
            # every point's four cells on the grid: the same sums, in the same order, from the layer's flat cells
            f, k, bx, by = gl.reshape(-1), iy * g.nx + ix, 1 - ax, 1 - ay
            s = 0.0 + bx * by * f.take(k)
            s += ax * by * f.take(k + 1)
            s += bx * ay * f.take(k + g.nx)
            return s + ax * ay * f.take(k + g.nx + 1)
        s = np.zeros(fx.shape)
        for dx_, dy_, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
            i, j = ix + dx_, iy + dy_
            ok = (i >= 0) & (i < g.nx) & (j >= 0) & (j < g.ny)
            s[ok] += ww[ok] * gl[j[ok], i[ok]]
        return s
