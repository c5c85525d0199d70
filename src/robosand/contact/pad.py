"""A rigid-backed pad with a compliant (Winkler) layer pressed onto a surface (thesis 8.1).

The pad's compliant layer acts as a bed of independent springs of modulus ``k`` (Pa/m: the
layer's Young's modulus over its thickness). Pressed with force ``F`` onto a part whose distance
from the backing plane is ``gap(x, y)`` (positive where the part falls away from the pad), the
pressure over the pad's disk is

    p(x, y) = k max(0, d - gap(x, y))                                               (W.1)

and the approach ``d`` balances the force, ``integral p dA = F`` (W.2). Closed forms:

* flat part: ``d = F / (k pi R^2)``, ``p = F / (pi R^2)`` (the uniform pressure of Eq. 3.9);
* paraboloid ``gap = kx x^2 / 2 + ky y^2 / 2`` in full contact (any signs):
  ``d = F / (k pi R^2) + R^2 (kx + ky) / 8``, valid while ``d >= R^2 max(kx, ky, 0) / 2``;
* convex paraboloid (kx, ky > 0) in partial contact (the contact ellipse inside the disk):
  ``F = pi k d^2 / sqrt(kx ky)``, so ``d = sqrt(F sqrt(kx ky) / (pi k))``, valid while
  ``sqrt(2 d / min(kx, ky)) <= R``.

Everything else (a saddle, a pad in mixed contact, a scanned shape, the pad partly off the part)
is solved on the sampled gap by :func:`solve_approach`: W.2 is convex and piecewise linear in
``d``, so Newton's method started from the full-contact approach (which can only be too deep)
decreases monotonically onto the root and is exact once the contact set stops changing; points
with no support (``gap = inf``: off the part) never carry pressure, so the rest carries more.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

__all__ = ["flat_approach", "paraboloid_approach", "solve_approach", "SortedGap", "pressure", "tilted_contact",
           "torque_pressure", "contact_radius_partial", "paraboloid_force", "fit_pad_stiffness", "fit_pad_sweep"]


def _check(F, k, R):
    if not (k > 0 and math.isfinite(k)):
        raise InputError(f"pad_stiffness: must be positive, got {k!r}")
    if not (R > 0 and math.isfinite(R)):
        raise InputError(f"pad_radius: must be positive, got {R!r}")


def flat_approach(F: float, k: float, R: float) -> float:
    """Approach (m) of a pad pressed with ``F`` onto a flat part: ``F / (k pi R^2)``."""
    _check(F, k, R)
    return max(float(F), 0.0) / (k * math.pi * R * R)


def paraboloid_approach(F: float, k: float, R: float, kx: float, ky: float) -> tuple[float, str] | None:
    """Closed-form approach on ``gap = kx x^2/2 + ky y^2/2``: ``(d, "full" | "partial")``, or None
    where no closed form holds (mixed contact, a saddle or a concave part in partial contact)."""
    _check(F, k, R)
    F = max(float(F), 0.0)
    d = F / (k * math.pi * R * R) + R * R * (kx + ky) / 8.0
    if d >= R * R * max(kx, ky, 0.0) / 2.0:
        return d, "full"
    if kx > 0 and ky > 0:
        d = math.sqrt(F * math.sqrt(kx * ky) / (math.pi * k))
        if 2.0 * d / min(kx, ky) <= R * R:
            return d, "partial"
    return None


def paraboloid_force(d: float, k: float, R: float, kx: float, ky: float) -> float:
    """Force (N) at approach ``d`` on a convex paraboloid in partial contact: ``pi k d^2 / sqrt(kx ky)``."""
    return math.pi * k * d * d / math.sqrt(kx * ky)


def contact_radius_partial(F: float, k: float, kx: float, ky: float) -> tuple[float, float]:
    """Semi-axes ``(sqrt(2d/kx), sqrt(2d/ky))`` of the contact ellipse on a convex paraboloid."""
    d = math.sqrt(max(F, 0.0) * math.sqrt(kx * ky) / (math.pi * k))
    return math.sqrt(2 * d / kx), math.sqrt(2 * d / ky)


def solve_approach(gap, area, F, k: float, max_iter: int = 60) -> np.ndarray:
    """Approach ``d`` balancing W.2 on sampled gaps; vectorized over footprints.

    Parameters
    ----------
    gap : (..., m) array
        The part's distance from the backing plane at ``m`` points of the pad (m); ``inf`` (or NaN)
        where the part does not support the pad.
    area : (m,) or (..., m) array
        The pad's area at each point (m^2).
    F : (...) array
        Force (N); negative counts as zero.

    Returns ``d`` of shape ``(...)``. Where nothing supports the pad, or ``F = 0``, ``d`` is the
    smallest gap (no pressure anywhere), never NaN.
    """
    g = np.asarray(gap, dtype=float)
    a_ = np.asarray(area, dtype=float)
    if g.ndim >= 2 and g.shape[-1] > 0 and not any(g.strides[:-1]) and a_.ndim <= 1:
        # one gap for every force (a broadcast row): solved exactly from the sorted gaps
        Fb = np.broadcast_to(np.maximum(np.asarray(F, dtype=float), 0.0), g.shape[:-1])
        return _solve_sorted(g.reshape(-1, g.shape[-1])[0], np.broadcast_to(a_, g.shape[-1:]), Fb, k)
    g = np.where(np.isfinite(g), g, np.inf)
    A = np.broadcast_to(a_, g.shape)
    F = np.maximum(np.asarray(F, dtype=float), 0.0)
    sup = np.isfinite(g)
    As = np.where(sup, A, 0.0)
    gz = np.where(sup, g, 0.0)
    S = As.sum(-1)
    gmin = np.min(g, axis=-1)
    has = S > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(has, (F / k + (As * gz).sum(-1)) / np.where(has, S, 1.0), 0.0)  # full contact: too deep
    for _ in range(max_iter):
        act = sup & (g < d[..., None])
        Sa = np.where(act, As, 0.0).sum(-1)
        Fd = k * np.where(act, As * (d[..., None] - gz), 0.0).sum(-1)
        ok = Sa > 0
        step = np.where(ok, (Fd - F) / (k * np.where(ok, Sa, 1.0)), 0.0)
        d = d - step
        if not np.any(np.abs(step) > 1e-15 * np.maximum(np.abs(d), 1e-9)):
            break
    return np.where(has & (F > 0), d, np.where(np.isfinite(gmin), gmin, 0.0))


class SortedGap:
    """W.2 on one row of gaps, solved exactly for any force: ``F(d) = k sum_{g_i < d} A_i (d - g_i)`` is
    piecewise linear between the sorted gaps, so the segment that holds a force is found by bisection on
    the forces at the breakpoints and ``d = (F / k + sum A g) / sum A`` over the points in contact. The
    sort is done once; each :meth:`approach` costs a bisection."""

    def __init__(self, gap: np.ndarray, area: np.ndarray, k: float):
        gap, area = np.asarray(gap, dtype=float), np.asarray(area, dtype=float)
        sup = np.isfinite(gap) & (area > 0)
        self.k = float(k)
        self.empty = not np.any(sup)
        order = np.argsort(gap[sup], kind="stable")
        self.gs, As = gap[sup][order], area[sup][order]
        self.S = np.cumsum(As)
        self.G = np.cumsum(As * self.gs)
        self.Fb = self.k * (self.gs * self.S - self.G)  # the force when the approach reaches each gap (nondecreasing)

    def approach(self, F) -> np.ndarray:
        """The approach ``d`` (m) at force ``F`` (N, scalar or array); the smallest gap where ``F <= 0``."""
        F = np.asarray(F, dtype=float)
        if self.empty:
            return np.zeros(F.shape)
        j = np.clip(np.searchsorted(self.Fb, F, side="right") - 1, 0, self.gs.size - 1)
        d = (F / self.k + self.G[j]) / self.S[j]
        return np.where(F > 0, d, self.gs[0])


def _solve_sorted(gap: np.ndarray, area: np.ndarray, F: np.ndarray, k: float) -> np.ndarray:
    """W.2 for one gap row and many forces, exactly (:class:`SortedGap`)."""
    return SortedGap(gap, area, k).approach(F)


def pressure(gap, d, k: float) -> np.ndarray:
    """W.1: ``k max(0, d - gap)`` (Pa); zero where the gap is infinite or NaN (no support)."""
    g = np.asarray(gap, dtype=float)
    dd = np.asarray(d, dtype=float)[..., None] if np.ndim(d) else float(d)
    with np.errstate(invalid="ignore"):
        p = k * (dd - g)
    return np.where(np.isfinite(g) & (p > 0), p, 0.0)


def tilted_contact(gap, area, x, y, F: float, k: float, max_iter: int = 100):
    """A pad on a free wrist: the backing tilts until the pressure's moment about the pad's centre
    vanishes. Returns ``(d, ax, ay, p)``: pressure ``k max(0, d + ax x + ay y - gap)``.

    ``d, ax, ay`` minimize the convex energy ``k/2 sum A max(0, d + a.x - gap)^2 - F d`` whose
    stationarity is the force balance ``sum p A = F`` and the two moment balances
    ``sum p A x = sum p A y = 0``; damped Newton on the 3 unknowns.
    """
    g = np.asarray(gap, dtype=float).ravel()
    A = np.broadcast_to(np.asarray(area, dtype=float), g.shape).ravel()
    X = np.broadcast_to(np.asarray(x, dtype=float), g.shape).ravel()
    Y = np.broadcast_to(np.asarray(y, dtype=float), g.shape).ravel()
    sup = np.isfinite(g)
    g, A, X, Y = g[sup], A[sup], X[sup], Y[sup]
    F = max(float(F), 0.0)
    if g.size == 0 or F == 0:
        return 0.0, 0.0, 0.0, np.zeros(np.shape(gap))
    B = np.stack([np.ones_like(X), X, Y], axis=1)
    z = np.array([float(solve_approach(g, A, F, k)), 0.0, 0.0])

    def energy(z):
        s = np.maximum(B @ z - g, 0.0)
        return 0.5 * k * float(np.sum(A * s * s)) - F * z[0]

    for _ in range(max_iter):
        s = B @ z - g
        act = s > 0
        grad = k * (B[act] * (A[act] * s[act])[:, None]).sum(0) - np.array([F, 0.0, 0.0])
        H = k * (B[act].T * A[act]) @ B[act]
        if np.linalg.cond(H) > 1e12:
            break
        step = np.linalg.solve(H, grad)
        e0, t = energy(z), 1.0
        while energy(z - t * step) > e0 + 1e-12 * abs(e0) and t > 1e-8:
            t *= 0.5
        z = z - t * step
        if np.max(np.abs(t * step) * np.array([1.0, 0.1, 0.1])) < 1e-14:
            break
    full = np.zeros(np.shape(gap)).ravel()
    full[sup] = k * np.maximum(B @ z - g, 0.0)
    return float(z[0]), float(z[1]), float(z[2]), full.reshape(np.shape(gap))


def torque_pressure(F: float, Tx: float, Ty: float, R: float, x, y) -> np.ndarray:
    """mr_sim's pressure from the measured force and torques on a round pad:
    ``F / (pi R^2) + x Ty / I - y Tx / I`` inside the disk, ``I = pi R^4 / 4`` (a linear gradient;
    it can go negative where the torque would lift the pad: that is the measurement's statement)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    I = math.pi * R ** 4 / 4.0
    p = F / (math.pi * R * R) + x * Ty / I - y * Tx / I
    return np.where(x * x + y * y <= R * R, p, 0.0)


def fit_pad_stiffness(approach, force, R: float, kx: float = 0.0, ky: float = 0.0) -> float:
    """Winkler modulus (Pa/m) from a force-versus-approach sweep, least squares through the origin:
    on a flat part ``F = k pi R^2 delta`` (full contact); on a convex paraboloid in partial contact
    ``F = pi k delta^2 / sqrt(kx ky)``. Points with ``delta <= 0`` (not touching) are left out."""
    d = np.asarray(approach, dtype=float).ravel()
    F = np.asarray(force, dtype=float).ravel()
    if d.shape != F.shape or d.size == 0:
        raise InputError(f"pad sweep: approach and force must be the same non-empty length, got {d.size} and {F.size}")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(F))):
        raise InputError("pad sweep: approach and force contain NaN or infinite values")
    ok = d > 0
    if not np.any(ok):
        raise InputError("pad sweep: no point with a positive approach")
    if kx == 0.0 and ky == 0.0:
        x = math.pi * R * R * d[ok]
    elif kx > 0 and ky > 0:
        x = math.pi * d[ok] ** 2 / math.sqrt(kx * ky)
    else:
        raise InputError(f"pad sweep: needs a flat part or a convex paraboloid, got curvatures {kx}, {ky}")
    k = float(np.dot(x, F[ok]) / np.dot(x, x))
    if not k > 0:
        raise InputError(f"pad sweep: the fitted modulus is not positive ({k:.4g} Pa/m)")
    return k


def fit_pad_sweep(approach, force, R: float, surface=None, where: str = "pad sweep") -> dict:
    """The pad modulus from a force-versus-approach sweep (thesis 8.1), as ``identify pad`` reports it.

    Flat part: ``F = k pi R^2 delta`` (full contact). Convex paraboloid: ``F = pi k delta^2 /
    sqrt(kx ky)`` while the contact ellipse stays inside the pad (``delta <= R^2 min(kx, ky) / 2``);
    deeper points are left out of the fit.
    """
    d = np.asarray(approach, dtype=float)
    f = np.asarray(force, dtype=float)
    kx, ky = (0.0, 0.0) if surface is None else (surface.kx, surface.ky)
    use = d > 0
    if surface is not None:
        if not (kx > 0 and ky > 0):
            raise InputError(f"--surface: the pad fit needs a flat or a convex part (KX, KY > 0), got {kx:g}, {ky:g}")
        use &= d <= R * R * min(kx, ky) / 2.0
    if use.sum() < 2:
        raise InputError(f"{where}: fewer than 2 rows with a positive approach inside the fit's contact case")
    k = fit_pad_stiffness(d[use], f[use], R, kx, ky)
    model = k * math.pi * R * R * d[use] if surface is None else math.pi * k * d[use] ** 2 / math.sqrt(kx * ky)
    return {"pad_stiffness": k, "surface": "flat" if surface is None else surface.describe(),
            "contact": "full" if surface is None else "partial", "rows": int(d.size), "rows_fitted": int(use.sum()),
            "rms_residual_n": float(np.sqrt(np.mean((f[use] - model) ** 2))), "pad_radius_m": R}
