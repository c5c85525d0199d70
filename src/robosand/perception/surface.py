"""The surface lookup of the operator loop (thesis 2.2.2: "using the commanded location the normal
vector is retrieved from the point cloud").

:class:`SurfaceMap` resamples the processed cloud (the part's points and normals)
onto a regular xy grid: each cell holds the height at its centre (the plane
through the mean of its points, along their mean normal) and the mean normal.
Small holes (dropouts) are closed and filled from the nearest cell; lookups
interpolate bilinearly. Off the part a lookup answers ``on_part = False`` with
the nearest point of the part (the commanded location clamped onto it).

:meth:`SurfaceMap.query` is vectorized; :meth:`SurfaceMap.query1` is the scalar
fast path for the loop's every tick (plain Python floats on ``array`` buffers,
a few microseconds per call).
"""

from __future__ import annotations

import math
from array import array

import numpy as np

from ..errors import InputError
from ..removal import Grid, bin_points


def _buf(code: str, a: np.ndarray) -> array:
    """A flat ``array`` copy of ``a`` (no per-element Python objects on the way)."""
    out = array(code)
    out.frombytes(np.ascontiguousarray(a, dtype=np.float64 if code == "d" else np.int64).ravel().tobytes())
    return out


class SurfaceMap:
    """Heights and normals of the part on a regular xy grid (cell centres ``x0 + i cell``, ``y0 + j cell``).

    Build it with :meth:`from_cloud`. ``z`` is (ny, nx), ``n`` is (ny, nx, 3), ``on`` (ny, nx) marks cells
    on the part.
    """

    def __init__(self, x0: float, y0: float, cell: float, z: np.ndarray, n: np.ndarray, on: np.ndarray):
        from scipy import ndimage

        self.x0, self.y0, self.cell = float(x0), float(y0), float(cell)
        self.ny, self.nx = z.shape
        if self.nx < 2 or self.ny < 2 or not on.any():
            raise InputError("surface map: needs at least 2 x 2 cells and one cell on the part")
        # Every cell gets the value of its nearest on-part cell where it has none (continuity for bilinear
        # lookups), and remembers which on-part cell is nearest (the clamp).
        _, (jj, ii) = ndimage.distance_transform_edt(~on, return_indices=True)
        self.near = (jj * self.nx + ii).astype(np.int64)
        have = np.isfinite(z)
        if not have.all():
            # Fill from the nearest cell with data, along that cell's tangent plane (first order).
            _, (fj, fi) = ndimage.distance_transform_edt(~have, return_indices=True)
            jj0, ii0 = np.indices(z.shape)
            n = n[fj, fi]
            dx = (ii0 - fi) * self.cell
            dy = (jj0 - fj) * self.cell
            nz = np.maximum(n[..., 2], 0.2)
            z = z[fj, fi] - (n[..., 0] * dx + n[..., 1] * dy) / nz
        self.z = z
        self.n = n
        self.on = on
        # Flat buffers for the scalar path (indexing array('d') yields Python floats without numpy overhead).
        self._z = _buf("d", z)
        self._nx = _buf("d", n[..., 0])
        self._ny = _buf("d", n[..., 1])
        self._nz = _buf("d", n[..., 2])
        self._on = bytes(on.ravel().astype(np.uint8))
        self._near = _buf("q", self.near)
        xs = self.x0 + self.cell * np.arange(self.nx)
        ys = self.y0 + self.cell * np.arange(self.ny)
        jo, io = np.nonzero(on)
        h = 0.5 * self.cell
        self.bounds = (float(xs[io].min() - h), float(xs[io].max() + h), float(ys[jo].min() - h),
                       float(ys[jo].max() + h))

    # ---------------------------------------------------------------------------------- build
    @classmethod
    def from_cloud(cls, points: np.ndarray, normals: np.ndarray, cell: float = 2e-3,
                   close_holes: int = 2) -> "SurfaceMap":
        """Resample the part's points and normals onto a regular grid.

        Parameters
        ----------
        points, normals : (N, 3) arrays
            The processed cloud (table removed), normals pointing up.
        cell : float
            Grid cell (m).
        close_holes : int
            Empty cells enclosed within this many cells of the part are filled (dropouts).
        """
        from scipy import ndimage

        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if len(P) != len(N):
            raise InputError("surface map: points and normals differ in length")
        ok = np.isfinite(P).all(1) & np.isfinite(N).all(1)
        P, N = P[ok], N[ok]
        if len(P) < 3:
            raise InputError("surface map: fewer than 3 points with normals")
        if not (cell > 0 and np.isfinite(cell)):
            raise InputError(f"surface map: cell must be positive, got {cell}")
        lo = P[:, :2].min(axis=0)
        hi = P[:, :2].max(axis=0)
        nx = max(int(np.floor((hi[0] - lo[0]) / cell)) + 1, 2)
        ny = max(int(np.floor((hi[1] - lo[1]) / cell)) + 1, 2)
        if nx * ny > 1e7:
            raise InputError(f"surface map: {nx} x {ny} cells of {cell * 1e3:g} mm is too many; use a larger cell")
        x0 = lo[0] + 0.5 * cell
        y0 = lo[1] + 0.5 * cell
        M = nx * ny
        cnt, sums = bin_points(Grid(x0, y0, cell, nx, ny), P[:, :2], np.concatenate([P.T, N.T]), clamp=True)
        cnt = cnt.ravel().astype(np.float64)
        sums = sums.reshape(6, M)
        on = (cnt > 0).reshape(ny, nx)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = (sums[:3] / cnt).T
            nn = sums[3:].T.copy()
            nn /= np.linalg.norm(nn, axis=-1, keepdims=True)
        cx = (x0 + cell * (np.arange(M) % nx))
        cy = (y0 + cell * (np.arange(M) // nx))
        # Height at the cell centre: the plane through the cell's mean point along its mean normal.
        with np.errstate(invalid="ignore", divide="ignore"):
            nz = np.where(np.abs(nn[:, 2]) > 0.1, nn[:, 2], np.nan)
            zc = m[:, 2] - (nn[:, 0] * (cx - m[:, 0]) + nn[:, 1] * (cy - m[:, 1])) / nz
        zc = np.where(np.isfinite(zc), zc, m[:, 2])
        z = zc.reshape(ny, nx)
        n = nn.reshape(ny, nx, 3)
        if close_holes > 0:
            pad = np.pad(on, close_holes + 1)
            closed = ndimage.binary_closing(pad, np.ones((3, 3), bool), iterations=close_holes)
            on = closed[close_holes + 1:-close_holes - 1, close_holes + 1:-close_holes - 1] | on
        z = np.where(on, z, np.nan)
        n = np.where(on[..., None] & np.isfinite(n), n, np.nan)
        return cls(x0, y0, cell, z, n, on)

    # ---------------------------------------------------------------------------------- vectorized
    def _cells(self, x, y):
        fx = (x - self.x0) / self.cell
        fy = (y - self.y0) / self.cell
        ri = np.clip(np.rint(fx), 0, self.nx - 1).astype(np.int64)
        rj = np.clip(np.rint(fy), 0, self.ny - 1).astype(np.int64)
        return fx, fy, ri, rj

    def clamp(self, x, y):
        """Keep a commanded location on the part: (x, y) itself on the part, else the nearest point of it.

        Floats in give floats out; arrays give arrays.
        """
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            px, py, *_ = self.query1(float(x), float(y))
            return px, py
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        _, _, ri, rj = self._cells(x, y)
        inside = (np.abs(x - (self.x0 + ri * self.cell)) <= 0.5 * self.cell + 1e-12) & \
                 (np.abs(y - (self.y0 + rj * self.cell)) <= 0.5 * self.cell + 1e-12)
        on = self.on[rj, ri] & inside
        k = self.near[rj, ri]
        cx = self.x0 + (k % self.nx) * self.cell
        cy = self.y0 + (k // self.nx) * self.cell
        h = 0.5 * self.cell
        xc = np.where(on, x, np.clip(x, cx - h, cx + h))
        yc = np.where(on, y, np.clip(y, cy - h, cy + h))
        return xc, yc, on

    def query(self, x, y):
        """Surface point, unit normal and ``on_part`` at (x, y), bilinear, vectorized.

        Returns
        -------
        point : (..., 3) array
            On the part: (x, y, z(x, y)); off it: the nearest point of the part.
        normal : (..., 3) array
        on_part : (...) bool array
        """
        xc, yc, on = self.clamp(x, y)
        fx = (xc - self.x0) / self.cell
        fy = (yc - self.y0) / self.cell
        i0 = np.clip(np.floor(fx), 0, self.nx - 2).astype(np.int64)
        j0 = np.clip(np.floor(fy), 0, self.ny - 2).astype(np.int64)
        tx = np.clip(fx - i0, 0.0, 1.0)
        ty = np.clip(fy - j0, 0.0, 1.0)
        w00 = (1 - tx) * (1 - ty)
        w10 = tx * (1 - ty)
        w01 = (1 - tx) * ty
        w11 = tx * ty

        def bil(a):
            return (a[j0, i0] * w00[..., None] + a[j0, i0 + 1] * w10[..., None] + a[j0 + 1, i0] * w01[..., None]
                    + a[j0 + 1, i0 + 1] * w11[..., None])

        z = bil(self.z[..., None])[..., 0]
        n = bil(self.n)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return np.stack([xc, yc, z], axis=-1), n, on

    # ---------------------------------------------------------------------------------- scalar fast path
    def query1(self, x: float, y: float):
        """Scalar :meth:`query` for the loop: ``(px, py, pz, nx, ny, nz, on_part)`` as Python floats/bool."""
        cell = self.cell
        nxc = self.nx
        fx = (x - self.x0) / cell
        fy = (y - self.y0) / cell
        ri = int(fx + 0.5) if fx > -0.5 else 0
        rj = int(fy + 0.5) if fy > -0.5 else 0
        if ri > nxc - 1:
            ri = nxc - 1
        if rj > self.ny - 1:
            rj = self.ny - 1
        k = rj * nxc + ri
        on = bool(self._on[k]) and abs(fx - ri) <= 0.5 + 1e-9 and abs(fy - rj) <= 0.5 + 1e-9
        if not on:
            k = self._near[k]
            ci = k % nxc
            cj = k // nxc
            fx = min(max(fx, ci - 0.5), ci + 0.5)
            fy = min(max(fy, cj - 0.5), cj + 0.5)
            x = self.x0 + fx * cell
            y = self.y0 + fy * cell
        i0 = int(fx) if fx > 0 else 0
        j0 = int(fy) if fy > 0 else 0
        if i0 > nxc - 2:
            i0 = nxc - 2
        if j0 > self.ny - 2:
            j0 = self.ny - 2
        tx = fx - i0
        ty = fy - j0
        tx = 0.0 if tx < 0 else (1.0 if tx > 1 else tx)
        ty = 0.0 if ty < 0 else (1.0 if ty > 1 else ty)
        a = j0 * nxc + i0
        b = a + 1
        c = a + nxc
        d = c + 1
        w00 = (1 - tx) * (1 - ty)
        w10 = tx * (1 - ty)
        w01 = (1 - tx) * ty
        w11 = tx * ty
        Z, NX, NY, NZ = self._z, self._nx, self._ny, self._nz
        pz = Z[a] * w00 + Z[b] * w10 + Z[c] * w01 + Z[d] * w11
        gx = NX[a] * w00 + NX[b] * w10 + NX[c] * w01 + NX[d] * w11
        gy = NY[a] * w00 + NY[b] * w10 + NY[c] * w01 + NY[d] * w11
        gz = NZ[a] * w00 + NZ[b] * w10 + NZ[c] * w01 + NZ[d] * w11
        s = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
        return x, y, pz, gx * s, gy * s, gz * s, on

    def __repr__(self) -> str:
        b = self.bounds
        return (f"SurfaceMap({self.nx} x {self.ny} cells of {self.cell * 1e3:g} mm, part x [{b[0]:.3f}, {b[1]:.3f}], "
                f"y [{b[2]:.3f}, {b[3]:.3f}] m)")
