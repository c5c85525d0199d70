"""Surface normals by least squares over a neighbourhood (thesis 2.2.1: "a linear least squares approach").

A plane is fitted to each point's neighbourhood by principal component
analysis: the normal is the eigenvector of the smallest eigenvalue of the
neighbourhood's covariance, oriented toward the scanner (+z, up).

* An organized scan (line/beam grid) uses a k x k window of grid neighbours.
  The window sums of 1, x, y, z and their products are separable sliding
  window (running) sums along lines and beams, so the cost does not grow with k.
  Dropouts (NaN cells) simply do not count.
* An unorganized cloud uses its k nearest neighbours from a KD-tree.

The smallest eigenpair of each 3 x 3 covariance is computed in closed form
(trigonometric solution of the characteristic cubic, eigenvector from a cross
product of two rows of ``C - lambda I``), vectorized over all points.
"""

from __future__ import annotations

import os

import numpy as np


def smallest_eigvec(cxx, cxy, cxz, cyy, cyz, czz):
    """Unit eigenvector of the smallest eigenvalue of symmetric 3x3 matrices given by their 6 entries.

    Returns ``(n (..., 3), lambda_min)``; NaN where the matrix is degenerate (e.g. zero).
    """
    qm = (cxx + cyy + czz) / 3
    a = cxx - qm
    b = cyy - qm
    c = czz - qm
    p2 = a * a + b * b + c * c + 2 * (cxy * cxy + cxz * cxz + cyz * cyz)
    p = np.sqrt(p2 / 6)
    with np.errstate(invalid="ignore", divide="ignore"):
        # det(B) / 2 with B = (C - q I) / p: the cosine of three times the eigenvalues' angle.
        r = (a * (b * c - cyz * cyz) - cxy * (cxy * c - cyz * cxz) + cxz * (cxy * cyz - b * cxz)) / (p * p * p * 2)
    r = np.clip(np.nan_to_num(r, nan=-1.0), -1.0, 1.0)
    lam = qm + 2.0 * p * np.cos(np.arccos(r) / 3.0 + np.asarray(2.0 * np.pi / 3.0, dtype=r.dtype))
    # Rows of C - lam I; the eigenvector is orthogonal to them: take the largest of their cross products.
    a0 = cxx - lam
    b1 = cyy - lam
    c2 = czz - lam
    v0 = (cxy * cyz - cxz * b1, cxz * cxy - a0 * cyz, a0 * b1 - cxy * cxy)   # r0 x r1
    v1 = (cxy * c2 - cxz * cyz, cxz * cxz - a0 * c2, a0 * cyz - cxy * cxz)   # r0 x r2
    v2 = (b1 * c2 - cyz * cyz, cyz * cxz - cxy * c2, cxy * cyz - b1 * cxz)   # r1 x r2
    n0 = v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2]
    n1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
    n2 = v2[0] * v2[0] + v2[1] * v2[1] + v2[2] * v2[2]
    use1 = n1 > n0
    best = np.maximum(n0, n1)
    use2 = n2 > best
    best = np.maximum(best, n2)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(best > 0, 1 / np.sqrt(best), np.nan)
    out = np.empty(np.shape(cxx) + (3,), dtype=np.result_type(cxx, np.float32))
    for i in range(3):
        out[..., i] = np.where(use2, v2[i], np.where(use1, v1[i], v0[i])) * inv
    return out, lam


def window_sums(grid: np.ndarray, k: int):
    """Window means over k x k line/beam windows of 1, x, y, z and their products (NaN cells excluded).

    Returns ``(W (10, L, B), valid (L, B), centre (3,))``: W[0] is the fraction of valid cells times k^2 / k^2
    (the same scale as the others), coordinates relative to ``centre``. Running sums along each axis
    (separable sliding windows; zero beyond the border, so border windows are one-sided).
    """
    from scipy.ndimage import uniform_filter1d

    valid = _valid(grid)
    idx = np.flatnonzero(valid.ravel())
    # Any central point will do as the origin: the mean of a sparse subsample.
    centre = grid.reshape(-1, 3)[idx[::50]].mean(axis=0) if idx.size else np.zeros(3)
    L, B = valid.shape
    S = np.empty((10, L, B))
    S[0] = valid
    # Centre the coordinates so the window sums keep their precision; dropouts count as zero.
    for i in range(3):
        np.subtract(grid[..., i], centre[i], out=S[1 + i])
    np.nan_to_num(S[1:4], copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    x, y, z = S[1], S[2], S[3]
    np.multiply(x, x, out=S[4])
    np.multiply(x, y, out=S[5])
    np.multiply(x, z, out=S[6])
    np.multiply(y, y, out=S[7])
    np.multiply(y, z, out=S[8])
    np.multiply(z, z, out=S[9])
    W = uniform_filter1d(S, k, axis=1, mode="constant")
    uniform_filter1d(W, k, axis=2, mode="constant", output=W)
    return W, valid, centre


def normals_organized(grid: np.ndarray, k: int = 19, min_points: int = 6):
    """Normals of an organized cloud from k x k grid windows.

    Parameters
    ----------
    grid : (L, B, 3) array
        Points on the line/beam grid; NaN rows are dropouts (or removed points).
    k : int
        Window size (odd).
    min_points : int
        Fewer valid neighbours than this gives a NaN normal.

    Returns
    -------
    normals : (L, B, 3) array, NaN where the point is missing or the fit is degenerate
    count : (L, B) int array of valid points in each window
    """
    k = int(k) | 1
    L, B, _ = grid.shape
    normals = np.full(grid.shape, np.nan)
    count = np.zeros((L, B), int)
    valid = _valid(grid)
    if not valid.any():
        return normals, count
    # Work on the bounding box of the valid cells (plus the window) only: after table removal the part
    # covers a fraction of the scan.
    rows = np.flatnonzero(valid.any(axis=1))
    cols = np.flatnonzero(valid.any(axis=0))
    h = k // 2
    r0, r1 = max(rows[0] - h, 0), min(rows[-1] + h + 1, L)
    c0, c1 = max(cols[0] - h, 0), min(cols[-1] + h + 1, B)
    # Row blocks (each with h rows of context either side) bound the memory of the ten window sums, and
    # run on all cores (the sliding sums and numpy's array arithmetic release the GIL).
    nrows = r1 - r0
    threads = max(1, min(os.cpu_count() or 1, MAX_THREADS, nrows // (8 * k)))
    rows_per_block = max(4 * k, min(BLOCK_CELLS // max(c1 - c0, 1), -(-nrows // threads)))
    starts = list(range(r0, r1, rows_per_block))

    def run(b0):
        b1 = min(b0 + rows_per_block, r1)
        g0, g1 = max(b0 - h, r0), min(b1 + h, r1)
        li, be, nv, cnt = _block_normals(grid[g0:g1, c0:c1], k, b0 - g0, b1 - g0, min_points)
        normals[li + g0, be + c0] = nv     # blocks write disjoint rows
        count[li + g0, be + c0] = cnt

    if threads > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(run, starts))
    else:
        for b0 in starts:
            run(b0)
    return normals, count


MAX_THREADS = 8


BLOCK_CELLS = 1 << 21  # grid cells per block: 10 float64 window sums of 2e6 cells = 170 MB at most


def _block_normals(sub: np.ndarray, k: int, a: int, b: int, min_points: int):
    """Normals at the valid points of rows a:b of ``sub`` (rows outside a:b are the windows' context)."""
    W, v, _ = window_sums(sub, k)
    v = v.copy()
    v[:a] = False
    v[b:] = False
    flat = np.flatnonzero(v.ravel())
    li, be = np.divmod(flat, v.shape[1])
    w = np.take(W.reshape(10, -1), flat, axis=1)    # only at the points themselves
    n = w[0] * (k * k)
    inv = 1.0 / w[0]
    m = w[1:4] * inv
    C = w[4:10] * inv
    C[0] -= m[0] * m[0]
    C[1] -= m[0] * m[1]
    C[2] -= m[0] * m[2]
    C[3] -= m[1] * m[1]
    C[4] -= m[1] * m[2]
    C[5] -= m[2] * m[2]
    # Scale each covariance to unit trace (the eigenvectors do not change) so single precision suffices
    # for the closed-form eigen solution: half the memory traffic.
    tr = C[0] + C[3] + C[5]
    with np.errstate(invalid="ignore", divide="ignore"):
        C = (C / tr).astype(np.float32)
    nv, _ = smallest_eigvec(*C)
    nv = nv.astype(np.float64)
    nv /= np.linalg.norm(nv, axis=1, keepdims=True)
    nv = _up(nv)
    cnt = np.rint(n).astype(int)
    nv[cnt < min_points] = np.nan
    return li, be, nv, cnt


def normals_knn(points: np.ndarray, k: int = 50, workers: int = -1):
    """Normals of an unorganized cloud from its k nearest neighbours (scipy cKDTree)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    N = len(pts)
    if N < 3:
        return np.full((N, 3), np.nan)
    k = int(min(max(k, 3), N))
    c = pts.mean(axis=0)
    q = pts - c
    tree = cKDTree(q)
    out = np.empty((N, 3))
    step = 65_536  # bounded memory, cache-sized: (step, k, 3) neighbours at a time
    for s in range(0, N, step):
        _, idx = tree.query(q[s:s + step], k=k, workers=workers)
        nb = q[idx]
        nb -= nb.mean(axis=1, keepdims=True)
        C = np.matmul(nb.transpose(0, 2, 1), nb)  # batched 3 x 3 scatter matrices (matmul, not einsum: faster)
        v, _ = smallest_eigvec(C[:, 0, 0], C[:, 0, 1], C[:, 0, 2], C[:, 1, 1], C[:, 1, 2], C[:, 2, 2])
        out[s:s + step] = v
    return _up(out)


def _valid(grid: np.ndarray) -> np.ndarray:
    """Cells holding a finite point (a sum is non-finite if any coordinate is: faster than all(axis=-1))."""
    return np.isfinite(grid[..., 0] + grid[..., 1] + grid[..., 2])


def _up(n: np.ndarray) -> np.ndarray:
    """Orient toward the scanner: +z."""
    return np.where((n[..., 2:3] < 0), -n, n)
