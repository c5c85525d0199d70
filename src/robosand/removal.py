"""Removal-map simulator: the depth removed at every cell of a grid (thesis ch. 7).

The pad is a flat disk of radius ``R`` with uniform pressure ``f / (pi R^2)``;
a point under it loses material at Preston's rate (Eq. 3.1) with the mean
abrasive speed of Eq. 3.8 at the path's speed (Eq. 3.9). Sample ``i`` of a path
holds from ``t[i]`` to ``t[i+1]``, so it removes

    w_i = k_p * (f_i / (pi R^2)) * v(omega_i, v_l,i) * (t[i+1] - t[i])      (m)

under the whole pad centred at ``xy[i]``. The map is therefore a linear
superposition of pad footprints, ``depth = disk (*) sum_i w_i delta(x - xy_i)``:
the samples are deposited onto the grid (bilinear, so volume is conserved
exactly) and convolved once with the pad's disk by FFT. The cost is
O(samples) + O(cells log cells), nearly independent of the path's length,
instead of O(samples x cells) for evaluating the whole grid at every step.

:class:`RemovalMap` is the incremental form for a running loop: it stamps one
footprint per tick into the cells under the pad.

On a curved part (``surface=``, see :mod:`robosand.contact`) the pad's pressure is no longer
uniform: each sample deposits its contact pressure's footprint, the relative pressure
``p / (f / pi R^2)`` (which still integrates to ``pi R^2``, so volume is conserved). The footprint
depends only on the force and the shape under the pad, so samples are grouped by shape
(``surface.key``) and by force (geometric nodes ``f_max (1 + force_step)^-j``; a sample between two
nodes splits its weight linearly in force, exact wherever the pressure is affine in the force, as
in full contact) and each group is convolved once with its footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError
from .model import mean_velocity, mean_velocity_simple, pad_area, removal_rate

__all__ = ["Grid", "removal_map", "sample_weights", "pad_kernel", "RemovalMap", "path_speed", "bin_points",
           "contact_footprint", "contact_footprints", "DEFAULT_PAD_STIFFNESS"]

DEFAULT_PAD_STIFFNESS = 1.41e6  # Pa/m; the config's sander.pad_stiffness default (see config.SanderConfig)


@dataclass(frozen=True)
class Grid:
    """A regular grid: cell centres at ``x0 + i*dx`` (i < nx), ``y0 + j*dx`` (j < ny).

    Maps on the grid are arrays of shape ``(ny, nx)``.
    """

    x0: float
    y0: float
    dx: float
    nx: int
    ny: int

    def __post_init__(self):
        if not (self.dx > 0 and math.isfinite(self.dx)):
            raise InputError(f"grid: cell size must be positive, got {self.dx!r}")
        if self.nx < 1 or self.ny < 1:
            raise InputError(f"grid: needs at least one cell, got {self.nx} x {self.ny}")

    @classmethod
    def covering(cls, xmin: float, xmax: float, ymin: float, ymax: float, dx: float) -> "Grid":
        """The grid of cell size ``dx`` whose cells cover the rectangle, centred on it."""
        nx = max(1, int(math.ceil((xmax - xmin) / dx - 1e-9)))
        ny = max(1, int(math.ceil((ymax - ymin) / dx - 1e-9)))
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        return cls(cx - 0.5 * (nx - 1) * dx, cy - 0.5 * (ny - 1) * dx, dx, nx, ny)

    @property
    def x(self) -> np.ndarray:
        return self.x0 + self.dx * np.arange(self.nx)

    @property
    def y(self) -> np.ndarray:
        return self.y0 + self.dx * np.arange(self.ny)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the cells' edges, for ``imshow``."""
        h = 0.5 * self.dx
        return (self.x0 - h, self.x0 + (self.nx - 1) * self.dx + h,
                self.y0 - h, self.y0 + (self.ny - 1) * self.dx + h)

    def to_dict(self) -> dict:
        return {"x0": self.x0, "y0": self.y0, "dx": self.dx, "nx": self.nx, "ny": self.ny}


def bin_points(grid: Grid, xy, values, *, clamp: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per cell of ``grid``: how many of the points ``xy`` (N, 2) fall in it (nearest cell centre) and
    the sums of their ``values`` (K, N); shapes ``(ny, nx)`` and ``(K, ny, nx)``.

    Points off the grid are dropped, or with ``clamp`` put in the nearest edge cell (for a grid
    made to cover the points, where only round-off can push one out).
    """
    P = np.asarray(xy, dtype=float).reshape(-1, 2)
    V = np.asarray(values, dtype=float).reshape(-1, P.shape[0])
    ix = np.floor((P[:, 0] - (grid.x0 - 0.5 * grid.dx)) / grid.dx).astype(np.int64)  # from the cells' edges
    iy = np.floor((P[:, 1] - (grid.y0 - 0.5 * grid.dx)) / grid.dx).astype(np.int64)
    if clamp:
        ix = np.clip(ix, 0, grid.nx - 1)
        iy = np.clip(iy, 0, grid.ny - 1)
        ok = slice(None)
    else:
        ok = (ix >= 0) & (ix < grid.nx) & (iy >= 0) & (iy < grid.ny)
    k = iy[ok] * grid.nx + ix[ok]
    M = grid.nx * grid.ny
    cnt = np.bincount(k, minlength=M).reshape(grid.shape)
    sums = np.stack([np.bincount(k, v[ok], M) for v in V]).reshape((V.shape[0],) + grid.shape)
    return cnt, sums


@lru_cache(maxsize=32)
def pad_kernel(R: float, dx: float, subsamples: int = 8) -> np.ndarray:
    """The pad's footprint on the grid: each cell's area fraction inside the disk.

    Shape ``(2h+1, 2h+1)`` with ``h = ceil(R/dx + 0.5)``; cell (h, h) is the centre.
    Fractions come from ``subsamples^2`` points per cell and are scaled so that
    ``kernel.sum() * dx^2 == pi R^2`` exactly (volume conservation). Read-only.
    """
    h = int(math.ceil(R / dx + 0.5))
    s = (np.arange(subsamples) + 0.5) / subsamples - 0.5
    off = np.arange(-h, h + 1, dtype=float)
    sub = (off[:, None] + s[None, :]).ravel() * dx  # (2h+1)*subsamples coordinates
    inside = (sub[:, None] ** 2 + sub[None, :] ** 2) <= R * R
    n = 2 * h + 1
    frac = inside.reshape(n, subsamples, n, subsamples).mean(axis=(1, 3))
    total = frac.sum()
    if total > 0:
        frac *= (math.pi * R * R / (dx * dx)) / total
    frac.setflags(write=False)
    return frac


def path_speed(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Speed of each interval ``[t[i], t[i+1]]`` from the positions (N-1 values; 0 where dt = 0)."""
    dt = np.diff(t)
    step = np.hypot(*np.diff(xy, axis=0).T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(dt > 0, step / np.where(dt > 0, dt, 1.0), 0.0)


def _as_samples(name: str, v: ArrayLike, n: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise InputError(f"{name}: expected a scalar or {n} samples, got shape {a.shape}")
    return a


def sample_weights(t: ArrayLike, xy: ArrayLike, force: ArrayLike, omega_m: ArrayLike, k_p: float,
                   R: float, E: float, *, exact: bool = True) -> np.ndarray:
    """Depth ``w_i`` removed under the pad by each sample while it holds (N-1 values, m).

    ``w_i = k_p (f_i / pi R^2) v_i dt_i`` (Eqs. 3.1, 3.9) with ``v_i`` from Eq. 3.8
    at the interval's path speed (``exact=True``) or Eq. 3.17.
    """
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"t: expected at least 2 times, got shape {t.shape}")
    n = t.size
    if xy.shape != (n, 2):
        raise InputError(f"xy: expected shape ({n}, 2), got {xy.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
        raise InputError("t, xy: contain NaN or infinite values")
    dt = np.diff(t)
    if np.any(dt < 0):
        i = int(np.argmax(dt < 0))
        raise InputError(f"t: times must not decrease (t[{i + 1}] < t[{i}])")
    f = _as_samples("force", force, n)[:-1]
    w = _as_samples("omega_m", omega_m, n)[:-1]
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
        raise InputError("force, omega_m: contain NaN or infinite values")
    f = np.maximum(f, 0.0)  # a pad pulled off the surface removes nothing
    v_l = path_speed(t, xy)
    v = mean_velocity(w, v_l, E) if exact else mean_velocity_simple(w, E)
    return removal_rate(k_p, f / pad_area(R), v) * dt


def _deposit(grid: Grid, pad: int, xy: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Bilinear deposit of weights onto the grid padded by ``pad`` cells on every side."""
    ny, nx = grid.ny + 2 * pad, grid.nx + 2 * pad
    fx = (xy[:, 0] - grid.x0) / grid.dx + pad
    fy = (xy[:, 1] - grid.y0) / grid.dx + pad
    ix = np.floor(fx)
    iy = np.floor(fy)
    ax = fx - ix
    ay = fy - iy
    ix = ix.astype(np.int64)
    iy = iy.astype(np.int64)
    out = np.zeros(ny * nx)
    for ddx, ddy, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)),
                         (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
        jx = ix + ddx
        jy = iy + ddy
        ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny) & (w != 0)
        if np.any(ok):
            out += np.bincount(jy[ok] * nx + jx[ok], weights=(w * ww)[ok], minlength=ny * nx)
    return out.reshape(ny, nx)


@lru_cache(maxsize=8)
def _kernel_spectrum(R: float, dx: float, fs: tuple[int, int]) -> np.ndarray:
    import scipy.fft as sfft

    return sfft.rfft2(pad_kernel(R, dx), fs, workers=-1)


def _fft_convolve_valid(D: np.ndarray, K: np.ndarray, R: float, dx: float) -> np.ndarray:
    import scipy.fft as sfft

    s = (D.shape[0] + K.shape[0] - 1, D.shape[1] + K.shape[1] - 1)
    fs = (sfft.next_fast_len(s[0], real=True), sfft.next_fast_len(s[1], real=True))
    FD = sfft.rfft2(D, fs, workers=-1)
    FD *= _kernel_spectrum(R, dx, fs)  # the pad's spectrum, cached per grid shape
    full = sfft.irfft2(FD, fs, workers=-1)
    k0, k1 = K.shape[0] - 1, K.shape[1] - 1
    return full[k0:D.shape[0], k1:D.shape[1]]


def removal_map(grid: Grid, t: ArrayLike, xy: ArrayLike, force: ArrayLike, omega_m: ArrayLike,
                k_p: float, R: float, E: float, *, exact: bool = True, surface=None,
                pad_stiffness: float = DEFAULT_PAD_STIFFNESS, force_step: float = 0.1) -> np.ndarray:
    """Depth removed (m) in every cell of ``grid`` by a sanded path.

    Parameters
    ----------
    grid : Grid
    t : (N,) array
        Sample times (s), non-decreasing. Sample ``i`` holds from ``t[i]`` to ``t[i+1]``.
    xy : (N, 2) array
        Pad centre (m).
    force : (N,) array or scalar
        Normal force (N); negative values count as zero.
    omega_m : (N,) array or scalar
        Orbit speed (rad/s).
    k_p, R, E : float
        Preston's constant (m s^2/kg), pad radius and orbit eccentricity (m).
    exact : bool
        Mean speed from Eq. 3.8 (default) or the simplified Eq. 3.17.
    surface : None, Curvature or HeightField
        The part's shape under the pad (:mod:`robosand.contact`); None is the flat part with
        uniform pressure (the thesis's model, unchanged).
    pad_stiffness : float
        Winkler modulus of the pad's compliant layer (Pa/m), used with ``surface``.
    force_step : float
        Relative spacing of the force nodes at which footprints are solved, with ``surface``.

    Returns
    -------
    (ny, nx) array of depth (m). ``depth.sum() * dx**2`` equals
    ``sum(k_p f v dt)`` whenever the pad stays on the grid.

    Examples
    --------
    >>> import numpy as np
    >>> g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-3)
    >>> t = np.linspace(0, 1, 101); xy = np.zeros((101, 2))
    >>> d = removal_map(g, t, xy, 20.0, 600.0, 1.4e-9, 0.0635, 0.0047625)
    >>> bool(abs(d.sum() * 1e-6 / (1.4e-9 * 20 * 600 * 0.0047625) - 1) < 1e-9)
    True
    """
    w = sample_weights(t, xy, force, omega_m, k_p, R, E, exact=exact)
    xy = np.asarray(xy, dtype=float)[:-1]
    if surface is not None:
        f = np.maximum(_as_samples("force", force, xy.shape[0] + 1)[:-1], 0.0)
        return _contact_map(grid, xy, w, f, float(R), surface, float(pad_stiffness), float(force_step))
    K = pad_kernel(float(R), float(grid.dx))
    h = K.shape[0] // 2
    D = _deposit(grid, h, xy, w)
    if not np.any(D):
        return np.zeros(grid.shape)
    out = _fft_convolve_valid(D, K, float(R), float(grid.dx))
    # FFT round-off leaves ~1e-16-relative noise where nothing was sanded; keep the map non-negative.
    np.maximum(out, 0.0, out=out)
    return out


@lru_cache(maxsize=8)
def _pad_points(R: float, dx: float):
    """Offsets (m, 2) and areas (m,) of the cells of :func:`pad_kernel` the disk covers, and their mask."""
    K = pad_kernel(R, dx)
    h = K.shape[0] // 2
    off = (np.arange(K.shape[0]) - h) * dx
    X, Y = np.meshgrid(off, off)
    mask = K > 0
    return np.column_stack([X[mask], Y[mask]]), K[mask] * dx * dx, mask


def contact_footprint(surface, centre, force, R: float, dx: float, k: float) -> np.ndarray:
    """The relative pressure ``p / (f / pi R^2)`` of the pad centred at ``centre`` on ``surface``,
    on the cells of :func:`pad_kernel` (same shape, cell-area weighted); sums to ``pi R^2 / dx^2``
    wherever the part supports the pad, zeros where it does not at all. ``force`` may be an array
    (one footprint per force, stacked on a first axis: one gap, one vectorized solve)."""
    from .contact.pad import pressure, solve_approach

    offs, area, mask = _pad_points(float(R), float(dx))
    gap = surface.gap(np.asarray(centre, dtype=float).reshape(1, 2), offs)[0]
    F = np.atleast_1d(np.asarray(force, dtype=float))
    d = solve_approach(np.broadcast_to(gap, F.shape + gap.shape), area, F, k)
    p = pressure(np.broadcast_to(gap, F.shape + gap.shape), d, k) * area
    tot = p.sum(-1, keepdims=True)
    p = np.where(tot > 0, p * (math.pi * R * R / (dx * dx)) / np.where(tot > 0, tot, 1.0), 0.0)
    out = np.zeros(F.shape + mask.shape)
    out[:, mask] = p
    return out[0] if np.ndim(force) == 0 else out


def contact_footprints(surface, centres, forces, R: float, dx: float, k: float) -> np.ndarray:
    """:func:`contact_footprint` at many pad positions, one force each: ``(n, 2h+1, 2h+1)`` for
    ``centres`` (n, 2) and ``forces`` (n,) (one gap per position, one vectorized solve)."""
    from .contact.pad import pressure, solve_approach

    offs, area, mask = _pad_points(float(R), float(dx))
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    F = np.broadcast_to(np.asarray(forces, dtype=float), (c.shape[0],))
    gap = np.asarray(surface.gap(c, offs), dtype=float)
    p = pressure(gap, solve_approach(gap, area, F, k), k) * area
    tot = p.sum(-1, keepdims=True)
    p = np.where(tot > 0, p * (math.pi * R * R / (dx * dx)) / np.where(tot > 0, tot, 1.0), 0.0)
    out = np.zeros((c.shape[0],) + mask.shape)
    out[:, mask] = p
    return out


def _force_nodes(f: np.ndarray, anchor: float, step: float, fmin: float):
    """Two (node index, node force, weight factor) entries per force: linear split between the
    geometric nodes ``anchor r^-j`` around it (``r = 1 + step``; forces below ``fmin`` take its
    nodes), weights scaled by ``f_node / f`` so that they sum to 1 (volume is kept exactly)."""
    r = 1.0 + step
    fc = np.maximum(f, fmin)
    u = np.log(anchor / fc) / math.log(r)
    j = np.floor(u + 1e-12).astype(np.int64)
    f_hi = anchor * r ** (-j.astype(float))
    f_lo = f_hi / r
    a_hi = (fc - f_lo) / (f_hi - f_lo)  # 1 at f_hi, 0 at f_lo
    a_hi = np.clip(a_hi, 0.0, 1.0)
    return (j, f_hi, a_hi * f_hi / fc), (j + 1, f_lo, (1 - a_hi) * f_lo / fc)


_DIRECT = 6  # at most this many samples of one footprint are stamped directly instead of by FFT
_TILE = (128, 4096)  # cells: samples of one shape are convolved per tile of this size (a band of rows)


def _stamp_window(out: np.ndarray, K: np.ndarray, cx: int, cy: int, w: float) -> None:
    """``out[cy:cy+n, cx:cx+n] += w K``, clipped to the array."""
    if not w:
        return
    n = K.shape[0]
    H, W_ = out.shape
    x0, y0 = max(cx, 0), max(cy, 0)
    x1, y1 = min(cx + n, W_), min(cy + n, H)
    if x0 < x1 and y0 < y1:
        out[y0:y1, x0:x1] += w * K[y0 - cy:y1 - cy, x0 - cx:x1 - cx]


def _contact_map(grid: Grid, xy: np.ndarray, w: np.ndarray, f: np.ndarray, R: float, surface, k: float,
                 step: float) -> np.ndarray:
    import scipy.fft as sfft

    if not (k > 0 and math.isfinite(k)):
        raise InputError(f"--pad-stiffness: must be positive, got {k!r}")
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"force_step: must be positive, got {step!r}")
    out = np.zeros(grid.shape)
    keep = (w != 0) & (f > 0)
    if not np.any(keep):
        return out
    xy, w, f = xy[keep], w[keep], f[keep]
    dx = float(grid.dx)
    n = pad_kernel(R, dx).shape[0]
    h = n // 2
    shape_id = np.asarray(surface.key(xy, R), dtype=np.int64)
    fmax = float(f.max())
    (j1, F1, c1), (j2, F2, c2) = _force_nodes(f, fmax, step, 1e-3 * fmax)
    # two entries per sample (the force nodes around its force), grouped by shape, then tile
    sid = np.concatenate([shape_id, shape_id])
    jj = np.concatenate([j1, j2])
    ww = np.concatenate([w * c1, w * c2])
    P = np.concatenate([xy, xy])
    live = ww != 0
    sid, jj, ww, P = sid[live], jj[live], ww[live], P[live]
    fx = (P[:, 0] - grid.x0) / dx
    fy = (P[:, 1] - grid.y0) / dx
    ix = np.floor(fx).astype(np.int64)
    iy = np.floor(fy).astype(np.int64)
    ax, ay = fx - ix, fy - iy
    tile = (iy // _TILE[0]) * (grid.nx // _TILE[1] + 3) + (ix // _TILE[1] + 1)
    tile = tile - tile.min()
    key = sid * (int(tile.max()) + 1) + tile
    order = np.argsort(key, kind="stable")
    key, sid, jj, ww, ix, iy, ax, ay, P = (a_[order] for a_ in (key, sid, jj, ww, ix, iy, ax, ay, P))
    cuts = np.flatnonzero(np.diff(key)) + 1
    r = 1.0 + step
    foot: dict = {}
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, key.size]):
        s_ = int(sid[a])
        if s_ not in foot:  # all the force nodes of this shape: one gap, one vectorized solve
            sel = sid == s_
            nodes = np.unique(jj[sel])
            Ks = contact_footprint(surface, P[sel].mean(0), fmax * r ** (-nodes.astype(float)), R, dx, k)
            foot = {s_: dict(zip(nodes.tolist(), Ks))}  # shapes come in order: keep only the current one
            spectra = {}
        gx, gy = ix[a:b], iy[a:b]
        bx0, by0 = int(gx.min()), int(gy.min())
        Lx, Ly = int(gx.max()) - bx0 + 2, int(gy.max()) - by0 + 2
        fs = (sfft.next_fast_len(Ly + n - 1, real=True), sfft.next_fast_len(Lx + n - 1, real=True))
        acc = None
        js = jj[a:b]
        for j in np.unique(js):
            K = foot[s_][int(j)]
            if not K.any():
                continue  # nothing supports the pad here
            m = js == j
            lx, ly, wg = gx[m] - bx0, gy[m] - by0, ww[a:b][m]
            axm, aym = ax[a:b][m], ay[a:b][m]
            if m.sum() <= _DIRECT:  # a few samples: stamp the footprint directly
                for px, py, pw, qx, qy in zip(gx[m], gy[m], wg, axm, aym):
                    for ddx, ddy, bw in ((0, 0, (1 - qx) * (1 - qy)), (1, 0, qx * (1 - qy)),
                                         (0, 1, (1 - qx) * qy), (1, 1, qx * qy)):
                        _stamp_window(out, K, int(px) + ddx - h, int(py) + ddy - h, pw * bw)
                continue
            L = np.zeros(Ly * Lx)
            for ddx, ddy, bw in ((0, 0, (1 - axm) * (1 - aym)), (1, 0, axm * (1 - aym)),
                                 (0, 1, (1 - axm) * aym), (1, 1, axm * aym)):
                L += np.bincount((ly + ddy) * Lx + lx + ddx, weights=wg * bw, minlength=Ly * Lx)
            ks = spectra.get((s_, int(j), fs))
            if ks is None:
                ks = spectra[(s_, int(j), fs)] = sfft.rfft2(K, fs, workers=-1)
            term = sfft.rfft2(L.reshape(Ly, Lx), fs, workers=-1) * ks
            acc = term if acc is None else acc + term
        if acc is None:
            continue
        C = sfft.irfft2(acc, fs, workers=-1)[:Ly + n - 1, :Lx + n - 1]
        oy, ox = by0 - h, bx0 - h  # grid cell of C[0, 0]
        y0, x0 = max(oy, 0), max(ox, 0)
        y1, x1 = min(oy + C.shape[0], grid.ny), min(ox + C.shape[1], grid.nx)
        if y0 < y1 and x0 < x1:
            out[y0:y1, x0:x1] += C[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
    np.maximum(out, 0.0, out=out)
    return out


class RemovalMap:
    """A removal map that accumulates footprints as a loop sands (one stamp per tick).

    ``add(x, y, w)`` adds depth ``w`` (m) under the pad centred at ``(x, y)``,
    bilinearly split over the four neighbouring cells exactly as
    :func:`removal_map` deposits it, so an accumulated map equals the batch map
    of the same samples (up to round-off). The cost per call is a few
    ``(2h+1)^2`` window additions (about 16,000 cells for a 5 in pad on 1 mm).
    """

    def __init__(self, grid: Grid, R: float, *, surface=None, pad_stiffness: float = DEFAULT_PAD_STIFFNESS,
                 force_step: float = 0.1):
        self.grid = grid
        self.R = float(R)
        self.surface = surface
        if surface is not None and not (pad_stiffness > 0 and math.isfinite(pad_stiffness)):
            raise InputError(f"--pad-stiffness: must be positive, got {pad_stiffness!r}")
        self.pad_stiffness, self.force_step = float(pad_stiffness), float(force_step)
        self._footprints: dict = {}
        self.kernel = pad_kernel(self.R, float(grid.dx))
        self.h = self.kernel.shape[0] // 2
        p = self.h + 1
        self._pad = p
        self._buf = np.zeros((grid.ny + 2 * p, grid.nx + 2 * p))
        self.total_weight = 0.0

    @property
    def depth(self) -> np.ndarray:
        """The accumulated depth map, shape ``(ny, nx)`` (a view: do not modify)."""
        p = self._pad
        return self._buf[p:p + self.grid.ny, p:p + self.grid.nx]

    def add(self, x: float, y: float, w: float, force: float | None = None) -> None:
        """Add depth ``w`` under the pad centred at ``(x, y)``; off-grid parts are dropped.

        With a surface, ``force`` (N) selects the contact footprint: the pad's relative pressure
        at the two force nodes ``(1 + force_step)^-j`` N around it, split linearly, one footprint
        solved per node and shape (cached)."""
        if not w:
            return
        if self.surface is not None:
            if force is None or not force > 0:
                return
            (j1, F1, c1), (j2, F2, c2) = _force_nodes(np.array([float(force)]), 1.0, self.force_step, 1e-6)
            row = self.surface.key_rows(np.array([[x, y]]), self.R)[0].tobytes()
            for j, Fn, c in ((int(j1[0]), float(F1[0]), float(c1[0])), (int(j2[0]), float(F2[0]), float(c2[0]))):
                if c == 0.0:
                    continue
                K = self._footprints.get((row, j))
                if K is None:
                    if len(self._footprints) > 4096:
                        self._footprints.clear()
                    K = contact_footprint(self.surface, (x, y), Fn, self.R, self.grid.dx, self.pad_stiffness)
                    self._footprints[(row, j)] = K
                self.stamp(x, y, w * c, K)
            self.total_weight += w
            return
        self.stamp(x, y, w, self.kernel)
        self.total_weight += w

    def stamp(self, x: float, y: float, w: float, K: np.ndarray) -> None:
        """Add ``w`` times the footprint ``K`` (odd square, centred) under the pad at ``(x, y)``, bilinearly split
        over the four neighbouring cells; the weight is not booked (:meth:`add` books it)."""
        g = self.grid
        fx = (x - g.x0) / g.dx + self._pad
        fy = (y - g.y0) / g.dx + self._pad
        ix, iy = math.floor(fx), math.floor(fy)
        ax, ay = fx - ix, fy - iy
        n = K.shape[0]
        H, W = self._buf.shape
        for ddx, ddy, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)),
                             (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
            if ww == 0.0:
                continue
            cx, cy = ix + ddx - self.h, iy + ddy - self.h  # window corner in the buffer
            x0, y0 = max(cx, 0), max(cy, 0)
            x1, y1 = min(cx + n, W), min(cy + n, H)
            if x0 >= x1 or y0 >= y1:
                continue
            self._buf[y0:y1, x0:x1] += (w * ww) * K[y0 - cy:y1 - cy, x0 - cx:x1 - cx]

    def window(self, x: float, y: float) -> tuple[slice, slice]:
        """Slices of :attr:`depth` that the pad centred at ``(x, y)`` can touch."""
        g = self.grid
        i = int(round((x - g.x0) / g.dx))
        j = int(round((y - g.y0) / g.dx))
        h = self.h + 1
        return (slice(max(j - h, 0), max(min(j + h + 1, g.ny), 0)),
                slice(max(i - h, 0), max(min(i + h + 1, g.nx), 0)))


def tick_depth(force: float, omega_m: float, v_l: float, dt: float, k_p: float, R: float, E: float, *,
               exact: bool = True) -> float:
    """Depth (m) removed under the pad over one tick held at ``force`` (N), orbit speed ``omega_m``
    (rad/s) and path speed ``v_l`` (m/s): one sample of :func:`sample_weights` on plain floats,
    ``k_p (f / pi R^2) v dt`` (Eqs. 3.1, 3.9; ``v`` from Eq. 3.8, or Eq. 3.17 when not ``exact``)."""
    if not force > 0.0:  # a pad pulled off the surface removes nothing
        return 0.0
    v = mean_velocity(omega_m, v_l, E) if exact else mean_velocity_simple(omega_m, E)
    return float(removal_rate(k_p, force / float(pad_area(R)), v)) * dt
