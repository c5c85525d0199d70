"""The part's shape under the pad: what the contact model needs to know of a surface.

A surface answers one question: for pad centres ``c`` (n, 2) and points of the pad at offsets
``o`` (m, 2) from its centre, the part's distance from the pad's backing plane, ``gap`` (n, m), in
metres, positive where the part falls away from the pad, ``inf`` where nothing supports the pad
(off the part). Coordinates are the removal grid's (the table's x, y); slopes are taken small,
so heights are measured along z.

* :class:`Curvature` ``(kx, ky)``: the pad sees the same paraboloid everywhere,
  ``gap = kx x^2 / 2 + ky y^2 / 2`` (curvature in 1/m, positive on a convex part, negative on a
  concave one, one of each on a saddle), as in mr_sim's ``ConstantCurvature``.
* :class:`HeightField` ``(x0, y0, dx, z)``: a sampled height map (a scan's surface map or a part's
  top surface), NaN where there is no part. The backing plane is the least-squares plane of the
  part under the pad's disk (the normal a local fit of a scan gives; on a paraboloid it is the
  tangent plane at the centre), and the gap is that plane minus the bilinearly interpolated heights.

``key(c)`` groups pad centres that see the same shape (to a tolerance), so that a removal map
solves the contact once per group instead of once per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Curvature", "HeightField", "parse_curvature"]


@dataclass(frozen=True)
class Curvature:
    """A part of constant curvatures ``kx``, ``ky`` (1/m) under the pad, wherever it is."""

    kx: float
    ky: float

    def __post_init__(self):
        if not (math.isfinite(self.kx) and math.isfinite(self.ky)):
            raise InputError(f"--surface: curvatures must be finite, got {self.kx!r}, {self.ky!r}")

    def gap(self, centres, offsets) -> np.ndarray:
        o = np.asarray(offsets, dtype=float).reshape(-1, 2)
        g = 0.5 * (self.kx * o[:, 0] ** 2 + self.ky * o[:, 1] ** 2)
        n = np.asarray(centres, dtype=float).reshape(-1, 2).shape[0]
        return np.broadcast_to(g, (n, g.size))

    def key_rows(self, centres, R: float) -> np.ndarray:
        """One shape everywhere: every centre gets the same row."""
        return np.zeros((np.asarray(centres).reshape(-1, 2).shape[0], 1), dtype=np.int64)

    def key(self, centres, R: float) -> np.ndarray:
        """One group: the shape is the same everywhere."""
        return np.zeros(np.asarray(centres).reshape(-1, 2).shape[0], dtype=np.int64)

    def describe(self) -> str:
        return f"curvature:{self.kx:g},{self.ky:g}"


def parse_curvature(text: str, option: str = "--surface") -> Curvature:
    """``"KX,KY"`` (1/m) -> :class:`Curvature`; a malformed value names ``option``."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        kx, ky = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"{option}: expected curvature:KX,KY in 1/m (e.g. curvature:8,8), got {text!r}") from None
    if not (math.isfinite(kx) and math.isfinite(ky)):
        raise InputError(f"{option}: curvatures must be finite, got {text!r}")
    return Curvature(kx, ky)


def _stencil(R: float, n: int = 9, rim: int = 16) -> np.ndarray:
    """Coarse points of the pad's disk for grouping: an n x n lattice inside it and a ring on its rim."""
    s = np.linspace(-R, R, n)
    X, Y = np.meshgrid(s, s)
    inside = X ** 2 + Y ** 2 <= R * R * (1 + 1e-9)
    a = 2 * np.pi * np.arange(rim) / rim
    ring = 0.999 * R * np.column_stack([np.cos(a), np.sin(a)])
    return np.vstack([np.column_stack([X[inside], Y[inside]]), ring])


class HeightField:
    """A height map ``z[j, i]`` at ``(x0 + i dx, y0 + j dx)`` (m), NaN where there is no part.

    ``shape_tol`` (m) is the gap difference below which two pad positions count as the same shape
    when grouping; ``edge_step`` (m) the step at which a pad overhanging the part's edge is resolved.
    """

    def __init__(self, x0: float, y0: float, dx: float, z, *, name: str = "height field",
                 shape_tol: float = 2e-6, edge_step: float = 1e-3):
        z = np.asarray(z, dtype=float)
        if z.ndim != 2 or min(z.shape) < 2:
            raise InputError(f"{name}: height field must be a 2-D array of at least 2 x 2, got shape {z.shape}")
        if not (dx > 0 and math.isfinite(dx)):
            raise InputError(f"{name}: cell size must be positive, got {dx!r}")
        if np.any(np.isinf(z)):
            raise InputError(f"{name}: heights must be finite or NaN (no part)")
        self.x0, self.y0, self.dx, self.z = float(x0), float(y0), float(dx), z
        self.name = name
        self.shape_tol, self.edge_step = float(shape_tol), float(edge_step)

    @classmethod
    def from_function(cls, fn, xmin, xmax, ymin, ymax, dx, **kw) -> "HeightField":
        """Sample ``fn(x, y) -> z`` (NaN off the part) on a lattice of step ``dx`` covering the rectangle."""
        x = np.arange(xmin, xmax + 0.5 * dx, dx)
        y = np.arange(ymin, ymax + 0.5 * dx, dx)
        X, Y = np.meshgrid(x, y)
        return cls(float(x[0]), float(y[0]), dx, fn(X, Y), **kw)

    def heights(self, x, y) -> np.ndarray:
        """Bilinear heights at points (NaN off the map or next to a cell without part)."""
        from scipy.ndimage import map_coordinates

        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        fx = (x - self.x0) / self.dx
        fy = (y - self.y0) / self.dx
        return map_coordinates(self.z, [fy.ravel(), fx.ravel()], order=1, mode="constant",
                               cval=np.nan).reshape(x.shape)


    def gap(self, centres, offsets, area=None) -> np.ndarray:
        c = np.asarray(centres, dtype=float).reshape(-1, 2)
        o = np.asarray(offsets, dtype=float).reshape(-1, 2)
        H = self.heights(c[:, :1] + o[None, :, 0], c[:, 1:] + o[None, :, 1])  # (n, m)
        sup = np.isfinite(H)
        w = np.ones(o.shape[0]) if area is None else np.broadcast_to(np.asarray(area, float), (o.shape[0],))
        B = np.column_stack([np.ones(o.shape[0]), o[:, 0], o[:, 1]])
        # least-squares plane z = a + b x + c y over the supported points, weighted by area:
        # one fixed linear map where the whole pad is supported, a 3 x 3 solve per row elsewhere
        full = sup.all(1)
        coef = np.zeros((c.shape[0], 3))
        if np.any(full):
            Pw = np.linalg.solve((B.T * w) @ B, B.T * w)  # (3, m)
            coef[full] = H[full] @ Pw.T
        part = np.flatnonzero(~full)
        if part.size:
            Wp = np.where(sup[part], w, 0.0)
            Hp = np.where(sup[part], H[part], 0.0)
            M = np.einsum("nm,mi,mj->nij", Wp, B, B)
            rhs = np.einsum("nm,mi->ni", Wp * Hp, B)
            s1 = Wp.sum(1)
            good = (s1 > 0) & (np.linalg.cond(M + (s1 <= 0)[:, None, None] * np.eye(3)) < 1e10)
            M = np.where(good[:, None, None], M, np.eye(3))
            cp = np.linalg.solve(M, rhs[..., None])[..., 0]
            mean = (Wp * Hp).sum(1) / np.maximum(s1, 1e-300)
            coef[part] = np.where(good[:, None], cp, np.column_stack([mean, 0 * mean, 0 * mean]))
        plane = coef @ B.T
        return np.where(sup, plane - H, np.inf)

    def key(self, centres, R: float) -> np.ndarray:
        """Group ids (0..G-1) of :meth:`key_rows`."""
        rows = self.key_rows(centres, R)
        mult = np.random.default_rng(0x5eed).integers(1, 2 ** 62, rows.shape[1], dtype=np.int64) | 1
        with np.errstate(over="ignore"):
            hsh = (rows * mult).sum(1)  # a 64-bit hash of each row (wrapping); collisions ~ N^2 / 2^64
        _, inv = np.unique(hsh, return_inverse=True)
        return inv.ravel().astype(np.int64)

    def key_rows(self, centres, R: float) -> np.ndarray:
        """Integer rows equal for pad positions whose gaps on a coarse stencil agree within
        ``shape_tol`` and, where the pad overhangs the part, whose positions agree within ``edge_step``."""
        c = np.asarray(centres, dtype=float).reshape(-1, 2)
        st = _stencil(R)
        rows = []
        for i0 in range(0, c.shape[0], 20000):
            g = self.gap(c[i0:i0 + 20000], st)
            off = ~np.isfinite(g)
            q = np.where(off, -(2 ** 40), np.round(np.where(off, 0.0, g) / self.shape_tol)).astype(np.int64)
            over = off.any(1)
            pos = np.where(over[:, None], np.floor(c[i0:i0 + 20000] / self.edge_step), 0).astype(np.int64)
            rows.append(np.column_stack([q, pos]))
        return np.vstack(rows) if rows else np.zeros((0, _stencil(R).shape[0] + 2), dtype=np.int64)

    def describe(self) -> str:
        return self.name
