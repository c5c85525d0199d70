"""The flat pad (uniform pressure, the thesis's model): its disk on the grid, the samples'
Preston weights (Eq. 3.1 with Eq. 3.8 / 3.17), their bilinear deposit and the FFT convolution with the disk."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from .grid import Grid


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
