"""A compliant pad on a curved part: each sample deposits its contact pressure's footprint
(:mod:`robosand.contact`), grouped by the shape under the pad and by force nodes."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..errors import InputError
from .flat import pad_kernel
from .grid import Grid

DEFAULT_PAD_STIFFNESS = 1.41e6  # Pa/m; the config's sander.pad_stiffness default (see config.SanderConfig)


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
    from ..contact.pad import pressure, solve_approach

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
    from ..contact.pad import pressure, solve_approach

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
