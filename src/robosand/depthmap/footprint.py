r"""The footprint law: the map-aware law's choice without a coverage forecast (its first version).

Let the pad be centred at ``p`` moving at velocity ``u`` (speed ``v_l = |u|``),
assumed to keep it. A cell now under the pad, at ``s`` along ``u`` and ``q``
across, leaves the pad after ``tau_c = min((s + a) / v_l, H)`` with
``a = sqrt(R^2 - q^2)`` (Eq. 3.12's dwell from now, capped at the horizon ``H``).
With a first-order loop ``tau_f df/dt = f_ref - f`` from the actual force ``f0``,
the depth this visit still delivers is affine in the reference,
``d_c = A_c f + B_c``, ``A_c = rho (tau_c - phi_c)``, ``B_c = rho f0 phi_c``,
``phi_c = tau_f (1 - exp(-tau_c / tau_f))``, and ``f`` minimises
``sum (beta r_c^+ - d_c)^2`` subject to ``d_c <= r_c + tol`` (closed form, clipped).
It must assume a cell's remaining comes off on this visit, so on a raster it stalls
or over-sands (docs/target.md); with a forecast the law follows a planned field instead.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["footprint_force", "FootprintChoice"]


def footprint_force(X: np.ndarray, Y: np.ndarray, remaining: np.ndarray, vx: float, vy: float, force: float,
                    rho: float, *, R: float, tau: float, horizon: float, share: float, tolerance: float,
                    visit: str = "rest") -> float:
    """The reference (N, before the force limits) for the cells under the pad.

    ``X``, ``Y``: the window's cell coordinates relative to the pad centre (m, 1-D along x and y);
    ``remaining``: ``T - D`` on that window (m); ``vx``, ``vy``: the pad's velocity; ``force``: the
    actual force now; ``rho``: the depth rate per newton (m/(N s)); ``visit``: aim over the rest of
    this visit (``"rest"``) or over a whole crossing (``"crossing"``).
    """
    v_l = float(np.hypot(vx, vy))
    if v_l > 1e-9:
        ux, uy = vx / v_l, vy / v_l
    else:
        ux, uy = 1.0, 0.0
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    # the cells under the pad, once: s^2 + q^2 (along and across the motion) is the distance squared, so the
    # chord's half length a = sqrt(R^2 - q^2) = sqrt(R^2 - d^2 + s^2) needs no q. Each step below writes into an
    # array made before it (some 13,000 cells under a 63.5 mm pad on a 1 mm map): the same numbers as the
    # expressions in the comments, with fewer arrays made and walked on the tick.
    X2, Y2 = X * X, Y * Y
    d2 = np.add.outer(Y2, X2)
    under = d2 <= R * R
    d2 = d2[under]
    s = np.add.outer(Y * uy, X * ux)[under]  # along the motion
    a = R * R - d2
    a += s * s
    np.maximum(a, 0.0, out=a)
    np.sqrt(a, out=a)  # a = sqrt(max(R^2 - d^2 + s^2, 0))
    crossing = visit == "crossing"
    if v_l > 1e-9:
        tc = s
        tc += a
        tc /= v_l
        np.minimum(tc, horizon, out=tc)  # Eq. 3.12 from now, capped: min((s + a) / v_l, H)
        tfull = None
        if crossing:  # Eq. 3.13: a whole crossing, min(2 a / v_l, H)
            tfull = np.multiply(a, 2.0, out=a)
            tfull /= v_l
            np.minimum(tfull, horizon, out=tfull)
    else:
        tc = np.full(s.size, horizon)
        tfull = tc
    if tau > 0:  # phi = tau (1 - exp(-tc / tau)), A = rho (tc - phi)
        phi = np.divide(tc, -tau, out=d2)
        np.exp(phi, out=phi)
        np.subtract(1.0, phi, out=phi)
        phi *= tau
        A = np.subtract(tc, phi)
        A *= rho
    else:
        phi = 0.0
        A = tc * rho
    B = rho * max(force, 0.0) * phi
    r = np.asarray(remaining, dtype=float)[under]
    aim = np.maximum(r, 0.0)
    aim *= share
    if crossing:
        Af = np.multiply(tfull, rho, out=tfull) if tfull is not tc else tc * rho  # aim: remove share * r over a
        # whole crossing at this force
    else:
        Af = A
        aim -= B  # share * r^+ - B
    AA = float(np.dot(Af, Af))
    f = float(np.dot(Af, aim)) / AA if AA > 0 else 0.0
    pos = A > 0
    if pos.all():  # the usual case: no copies
        if A.size:
            cap = r + tolerance
            cap -= B
            cap /= A  # (r + tol - B) / A
            f = min(f, float(np.min(cap)))
    elif np.any(pos):
        cap = float(np.min((r[pos] + tolerance - (B[pos] if np.ndim(B) else B)) / A[pos]))
        f = min(f, cap)
    return f



class FootprintChoice:
    """The map-aware law's choice without a forecast: :func:`footprint_force` over the pad's footprint.

    Parameters: the loop's time constant ``tau`` (s), the look-ahead ``horizon`` (s), the ``share`` of
    the remaining aimed for per visit, the over-sand ``tolerance`` (m), the pad radius ``R`` (m) and
    ``visit`` (``"rest"`` or ``"crossing"``).
    """

    def __init__(self, *, R: float, tau: float = 0.0, horizon: float = 0.5, share: float = 1.0,
                 tolerance: float = 0.0, visit: str = "rest"):
        if not share > 0:
            raise ValueError(f"share must be positive, got {share!r}")
        if visit not in ("rest", "crossing"):
            raise ValueError(f"visit: expected 'rest' or 'crossing', got {visit!r}")
        self.R, self.tau, self.horizon = float(R), float(tau), float(horizon)
        self.share, self.tolerance, self.visit = float(share), float(tolerance), visit

    def reset(self, estimate) -> None:
        return None

    def plan(self, estimate, rho: float) -> None:
        return None

    def choose(self, s, estimate, rho: float, f_prev: float) -> float:
        """The reference (N, before the force and rate limits) at the pad's state ``s`` (a LawInput)."""
        sy, sx = estimate.window(s.x, s.y)
        X = estimate.gx[sx] - s.x
        Y = estimate.gy[sy] - s.y
        if X.size == 0 or Y.size == 0:  # off the map: nothing to sand
            return 0.0
        return footprint_force(X, Y, estimate.target[sy, sx] - estimate.depth[sy, sx], s.vx, s.vy, s.force, rho,
                               R=self.R, tau=self.tau, horizon=self.horizon, share=self.share,
                               tolerance=self.tolerance, visit=self.visit)

    def spend(self, s, w: float, force: float | None = None) -> None:
        return None
