"""Table removal: RANSAC for the dominant plane below the part, refined by least squares (thesis 2.2.1).

The thesis removed "the points near the plane assumed to be the table" with
PCL's RANSAC. Here RANSAC is vectorized (a batch of three-point hypotheses
scored at once on a random subsample) and strictly bounded in hypotheses and
in wall time, so a degenerate cloud (all points collinear or equal, fewer than
three points) ends with an answer instead of a hang. A hypothesis is scored by
its inliers minus a penalty for points clearly *below* it: the table is the
plane the part rests on, so a flat panel's top (with the table's points under
it) never wins over the table. The winner is refined by least squares (the
smallest principal axis of its inliers), twice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass
class TablePlane:
    """The table plane ``a x + b y + c z + d = 0`` (unit normal, c > 0) and its support.

    ``found`` is False when no plane holds ``min_fraction`` of the points (no table in view);
    then ``coef`` is None and no point is the table.
    """

    coef: np.ndarray | None
    inliers: np.ndarray
    found: bool
    iterations: int
    rms: float = float("nan")
    distances: np.ndarray | None = None   # signed distances of the fitted points (positive above)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points to the plane (positive above, on the part's side)."""
        a, b, c, d = self.coef
        return points @ np.array([a, b, c]) + d

    def __iter__(self):  # unpacks as (coef, inliers)
        return iter((self.coef, self.inliers))


def _orient(n: np.ndarray, d: np.ndarray):
    """Make c >= 0 (z up: the scanner looks down on the table)."""
    s = np.where(n[..., 2] < 0, -1.0, 1.0)
    return n * s[..., None], d * s


def _lsq_plane(p: np.ndarray):
    """Least-squares plane through points: the centroid and the smallest principal axis."""
    c = p.mean(axis=0)
    q = p - c
    w, v = np.linalg.eigh(q.T @ q)
    n = v[:, 0]
    n, d = _orient(n, -(n @ c))
    return n, float(d), float(np.sqrt(max(w[0], 0.0) / len(p)))


def fit_table_plane(points: np.ndarray, *, threshold: float = 3e-3, max_iterations: int = 512,
                    max_time: float = 0.25, min_fraction: float = 0.1, sample: int = 20_000,
                    below_penalty: float = 10.0, confidence: float = 0.999,
                    seed: int | None = 0) -> TablePlane:
    """Find the table: the dominant plane with (almost) nothing below it.

    Parameters
    ----------
    points : (N, 3) array
        Finite points (m), z up.
    threshold : float
        Inlier distance (m); points within it of the plane are the table.
    max_iterations, max_time : int, float
        Bounds on the number of hypotheses and on wall time (s).
    min_fraction : float
        A plane with fewer inliers than this fraction of the points is not a table.
    sample : int
        Points used to score hypotheses (a uniform random subsample).
    below_penalty : float
        Weight of a point more than 3 thresholds below a hypothesis against one inlier.
    confidence : float
        Stop once a hypothesis is this likely to have been drawn from the table.

    Returns
    -------
    TablePlane
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n_all = len(pts)
    none = TablePlane(None, np.zeros(n_all, bool), False, 0)
    if n_all < 3:
        return none
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    sub = pts if n_all <= sample else pts[rng.integers(0, n_all, sample)]
    centre = sub.mean(axis=0)
    sub = sub - centre
    m = len(sub)
    best_score, best = -np.inf, None
    it = 0
    need = max_iterations
    batch = 64
    while it < min(need, max_iterations) and time.perf_counter() - t0 < max_time:
        k = min(batch, max_iterations - it)
        idx = rng.integers(0, m, size=(k, 3))
        a, b, c = sub[idx[:, 0]], sub[idx[:, 1]], sub[idx[:, 2]]
        nrm = np.cross(b - a, c - a)
        ln = np.linalg.norm(nrm, axis=1)
        it += k
        ok = ln > 1e-12
        if not ok.any():
            continue
        nrm = nrm[ok] / ln[ok, None]
        dd = -np.einsum("ij,ij->i", nrm, a[ok])
        nrm, dd = _orient(nrm, dd)
        dist = sub @ nrm.T + dd                     # (m, k) signed distances
        inl = (np.abs(dist) <= threshold).sum(axis=0)
        below = (dist < -3 * threshold).sum(axis=0)
        score = inl - below_penalty * below
        j = int(np.argmax(score))
        if score[j] > best_score:
            best_score = float(score[j])
            best = (nrm[j], dd[j])
            w = max(score[j], 0.0) / m
            if w > 0:
                # Standard adaptive bound: hypotheses needed to draw an all-table triple with `confidence`.
                p_good = w ** 3
                need = int(np.ceil(np.log(1 - confidence) / np.log1p(-min(p_good, 1 - 1e-12)))) if p_good < 1 else 1
    if best is None:
        return TablePlane(None, np.zeros(n_all, bool), False, it)
    n, d = best
    # Least-squares refinement on the inliers: first on the subsample (cheap), then on the whole cloud.
    sin = np.abs(sub @ n + d) <= threshold
    if sin.sum() >= 3:
        n2, d2, _ = _lsq_plane(sub[sin])
        if np.all(np.isfinite(n2)):
            n, d = n2, d2
    d = d - n @ centre
    dist = pts @ n + d
    inl = np.abs(dist) <= threshold
    rms = float("nan")
    if inl.sum() >= 3:
        n2, d2, rms = _lsq_plane(np.take(pts, np.flatnonzero(inl), axis=0))
        if np.all(np.isfinite(n2)):
            n, d = n2, d2
            dist = pts @ n + d
            inl = np.abs(dist) <= threshold
    if inl.sum() < max(3, min_fraction * n_all):
        return TablePlane(None, np.zeros(n_all, bool), False, it)
    return TablePlane(np.array([n[0], n[1], n[2], d]), inl, True, it, rms, dist)


def remove_table(points: np.ndarray, plane: TablePlane, threshold: float = 3e-3) -> np.ndarray:
    """Mask of the points to keep: above the table by more than ``threshold`` (all, if no table)."""
    if not plane.found:
        return np.ones(len(points), bool)
    dist = plane.distances if plane.distances is not None and len(plane.distances) == len(points) \
        else plane.distance(points)
    return dist > threshold
