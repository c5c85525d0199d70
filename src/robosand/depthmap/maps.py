"""Target depth maps: what is left to remove to bring a scanned part back to its contour.

A repair (a Bondo bump) stands proud of the panel's original surface. The depth to
remove is ``T(x, y) = max(scanned height - nominal height, 0)``. The nominal surface
is a given CAD height field or, without one, a smooth fit that ignores the repair:
a low-order 2-D polynomial fitted by iteratively reweighted least squares with
Tukey's bisquare weights (:class:`RobustPolySurface`). Tukey's weights fall to zero
for residuals beyond ``c`` robust standard deviations, so once the fit is near the
panel the bump gets no say in it; a plain least-squares quadratic would instead bend
up under the bump and take part of the excess for the contour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, option_name
from ..removal import Grid, bin_points

__all__ = ["TargetMap", "RobustPolySurface", "target_from_heights", "uniform_target", "heights_on_grid"]


@dataclass
class TargetMap:
    """Depth to remove (m, >= 0) on every cell of ``grid``; shape ``(ny, nx)``.

    ``nominal`` is the contour it was measured against (``None`` for a target
    given directly); ``region`` marks the cells a target was specified on.
    """

    grid: Grid
    depth: np.ndarray
    nominal: np.ndarray | None = None
    region: np.ndarray | None = None

    @property
    def max(self) -> float:
        return float(self.depth.max()) if self.depth.size else 0.0


def _design(x: np.ndarray, y: np.ndarray, order: int, center: tuple, scale: float) -> np.ndarray:
    """Columns x^i y^j (i + j <= order) of coordinates normalized to about [-1, 1]."""
    u = (x - center[0]) / scale
    v = (y - center[1]) / scale
    cols = [u ** i * v ** (k - i) for k in range(order + 1) for i in range(k, -1, -1)]
    return np.column_stack(cols)


class RobustPolySurface:
    """Robust fit of a 2-D polynomial surface ``z = sum c_ij x^i y^j`` (i + j <= order).

    Iteratively reweighted least squares with Tukey's bisquare weights
    ``w = (1 - (r / (c s))^2)^2`` for ``|r| < c s`` else 0, where ``s`` is the
    residuals' robust scale (1.4826 x median absolute deviation, floored at
    ``scale_floor`` so a noise-free scan does not divide by zero).

    Parameters
    ----------
    order : int
        Total degree of the polynomial (2: a quadratic, enough for a gently curved panel).
    c : float
        Tukey's tuning constant (4.685: 95 % efficiency on Gaussian noise).
    max_iter, tol : int, float
        Iteration limit and the change of the fitted surface (m) that stops it.
    scale_floor : float
        Smallest robust scale (m).
    """

    def __init__(self, order: int = 2, c: float = 4.685, max_iter: int = 50, tol: float = 1e-10,
                 scale_floor: float = 1e-8):
        self.order = order
        self.c = c
        self.max_iter = max_iter
        self.tol = tol
        self.scale_floor = scale_floor

    def fit(self, x, y, z, sample_weight=None) -> "RobustPolySurface":
        x, y, z = (np.asarray(a, dtype=float).ravel() for a in (x, y, z))
        if not (x.size == y.size == z.size):
            raise InputError("fit: x, y and z must have the same size")
        if not isinstance(self.order, (int, np.integer)) or self.order < 0:
            raise InputError(f"order: expected a whole number >= 0, got {self.order!r}")
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
        if sample_weight is not None:
            ok &= np.asarray(sample_weight, dtype=bool).ravel()
        n_terms = (self.order + 1) * (self.order + 2) // 2
        if ok.sum() < n_terms:
            raise InputError(f"fit: {int(ok.sum())} valid heights cannot fix a surface of order {self.order}")
        x, y, z = x[ok], y[ok], z[ok]
        self.center_ = (float(x.mean()), float(y.mean()))
        self.scale_ = float(max(np.ptp(x), np.ptp(y), 1e-12) / 2)
        X = _design(x, y, self.order, self.center_, self.scale_)
        w = np.ones_like(z)
        fit = None
        for it in range(self.max_iter):
            sw = np.sqrt(w)
            coef, *_ = np.linalg.lstsq(X * sw[:, None], z * sw, rcond=None)
            new = X @ coef
            r = z - new
            s = max(1.4826 * float(np.median(np.abs(r - np.median(r)))), self.scale_floor)
            u = r / (self.c * s)
            w = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
            if w.sum() < n_terms:  # degenerate (all outliers): keep the last fit
                break
            done = fit is not None and float(np.max(np.abs(new - fit))) < self.tol
            fit = new
            if done:
                break
        self.coef_ = coef
        self.n_iter_ = it + 1
        self.scale_resid_ = s
        self.weights_ = w
        return self

    def predict(self, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast(x, y).shape
        xb, yb = np.broadcast_arrays(x, y)
        return (_design(xb.ravel(), yb.ravel(), self.order, self.center_, self.scale_) @ self.coef_).reshape(shape)


def target_from_heights(grid: Grid, measured_heights, nominal=None, order: int = 2, smooth: float = 0.0) -> TargetMap:
    """The excess to remove, ``T = max(measured - nominal, 0)``, from a scan before sanding.

    Parameters
    ----------
    grid : Grid
    measured_heights : (ny, nx) array
        Scanned heights (m); NaN where the scan has no return (ignored by the fit, T = 0).
    nominal : (ny, nx) array, optional
        The contour (a CAD height field). Without it a :class:`RobustPolySurface` of
        ``order`` fitted to the scan is used.
    order : int
        Order of the fitted nominal surface.
    smooth : float
        Gaussian sigma (m) applied to the excess ``measured - nominal`` before it is clipped at
        zero (normalized over the cells the scan covers): a scan's noise would otherwise reach the
        target, half of it as material to remove everywhere, and the law's guard reads the least
        room under the pad, i.e. the noise's deepest dips. 0: none.
    """
    h = np.asarray(measured_heights, dtype=float)
    if h.shape != grid.shape:
        raise InputError(f"heights: expected shape {grid.shape} for the grid, got {h.shape}")
    if nominal is None:
        X, Y = np.meshgrid(grid.x, grid.y)
        surf = RobustPolySurface(order=order).fit(X, Y, h)
        nom = surf.predict(X, Y)
    else:
        nom = np.asarray(nominal, dtype=float)
        if nom.shape != grid.shape:
            raise InputError(f"nominal: expected shape {grid.shape} for the grid, got {nom.shape}")
    ok = np.isfinite(h) & np.isfinite(nom)
    r = np.where(ok, h - nom, 0.0)
    if smooth > 0:
        from scipy.ndimage import gaussian_filter

        sg = float(smooth) / grid.dx
        w = gaussian_filter(ok.astype(float), sg, mode="constant")
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(ok, gaussian_filter(r, sg, mode="constant") / w, 0.0)
    T = np.where(ok, np.maximum(r, 0.0), 0.0)
    return TargetMap(grid, T, nom, None)


def uniform_target(grid: Grid, depth: float, mask, *, names=None) -> TargetMap:
    """A uniform depth ``depth`` (m) over the cells where ``mask`` is true; ``names`` maps ``depth`` to
    what its error calls it (:func:`robosand.errors.option_name`)."""
    if not (np.isfinite(depth) and depth >= 0):
        raise InputError(f"{option_name(names, 'depth')}: must be a depth >= 0, got {depth!r}")
    m = np.asarray(mask, dtype=bool)
    if m.shape != grid.shape:
        raise InputError(f"mask: expected shape {grid.shape} for the grid, got {m.shape}")
    return TargetMap(grid, np.where(m, float(depth), 0.0), None, m)


def heights_on_grid(grid: Grid, points) -> np.ndarray:
    """A scan's heights on ``grid``: the mean ``z`` of the points in each cell (m), NaN where none fall.

    ``points`` is ``(N, 3)`` (x, y, z in the part's frame, z up); non-finite points are skipped.
    Averaging the points of a cell beats the scanner's noise down by their number's square root.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.isfinite(P).all(axis=1)]
    n, (zsum,) = bin_points(grid, P[:, :2], P[:, 2][None])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, zsum / np.maximum(n, 1), np.nan)
