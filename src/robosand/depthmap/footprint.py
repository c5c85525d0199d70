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

__all__ = ["footprint_force", "compiled_footprint_force", "FootprintChoice"]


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



_KERNEL = None


def _kernel():
    """:func:`footprint_force`'s per-cell steps in one compiled pass over the window (numba, built on first use and
    cached on disk; about 1-3 s to import and load, so only real-time runs use it, set up before the clock starts)."""
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        # typed: compiled (or loaded from the cache) here, not on a tick's first call; any array layout (the maps'
        # windows are views)
        @njit("UniTuple(float64, 3)(float64[:], float64[:], float64[:, :], float64[:, :], float64, float64, float64, "
              "float64, float64, float64, float64, float64, float64, float64, boolean)", cache=True, nogil=True,
              error_model="numpy")
        def sums(X, Y, T, D, ux, uy, v_l, RR, horizon, tau, rho, f0, share, tol, crossing):  # pragma: no cover
            # per cell, the same operations in the same order as footprint_force's arrays, but for a product by
            # 1 / v_l where it divides by v_l; a capped cell's phi (tc = H) is the one value every such cell computes;
            # each row's cells from just outside its chord (X ascends), the cell test itself unchanged; the least cap
            # found by comparing N A' < N' A (A, A' > 0) and divided once. Returns sum Af^2, sum Af aim and the least
            # cap over the cells with A > 0 (NaN if none)
            moving = v_l > 1e-9
            inv_v = 1.0 / v_l if moving else 0.0
            rf = rho * f0
            ntau = -tau
            phi_h = tau * (1.0 - math.exp(horizon / ntau)) if tau > 0 else 0.0
            dx = (X[-1] - X[0]) / (X.size - 1) if X.size > 1 else 1.0
            AA = 0.0
            AM = 0.0
            cn = math.inf  # the least cap's numerator and denominator
            cd = 1.0
            for j in range(Y.size):
                y2 = Y[j] * Y[j]
                if not y2 <= RR:
                    continue
                yu = Y[j] * uy
                lo, hi = 0, X.size
                if dx > 0:  # the chord's half length h: the cells from -h to h, a cell either side more
                    h = math.sqrt(RR - y2)
                    lo = max(int(math.floor((-h - X[0]) / dx)) - 1, 0)
                    hi = min(int(math.ceil((h - X[0]) / dx)) + 2, X.size)
                for i in range(lo, hi):
                    d2 = y2 + X[i] * X[i]
                    if not d2 <= RR:
                        continue
                    s = yu + X[i] * ux
                    a = math.sqrt(max(RR - d2 + s * s, 0.0))
                    tc = min((s + a) * inv_v, horizon) if moving else horizon
                    if tau > 0:
                        phi = phi_h if tc == horizon else tau * (1.0 - math.exp(tc / ntau))
                        A = (tc - phi) * rho
                        B = rf * phi
                    else:
                        A = tc * rho
                        B = rf * 0.0
                    r = T[j, i] - D[j, i]
                    aim = max(r, 0.0) * share
                    if crossing:
                        Af = (min(a * 2.0 * inv_v, horizon) if moving else horizon) * rho
                    else:
                        Af = A
                        aim = aim - B
                    AA += Af * Af
                    AM += Af * aim
                    if A > 0:
                        n = r + tol - B
                        if n * cd < cn * A:
                            cn = n
                            cd = A
            return AA, AM, cn / cd if cn < math.inf else math.nan

        _KERNEL = sums
    return _KERNEL


def compiled_footprint_force(X: np.ndarray, Y: np.ndarray, target: np.ndarray, depth: np.ndarray, vx: float,
                             vy: float, force: float, rho: float, *, R: float, tau: float, horizon: float,
                             share: float, tolerance: float, visit: str = "rest") -> float:
    """:func:`footprint_force` in one compiled pass, the remaining ``target - depth`` read cell by cell from the
    window's two maps. The same operations per cell, except ``exp`` (the C library's, within an ulp of numpy's), a
    product by ``1 / v_l`` for a quotient, and the sums' order (cell by cell): the reference within the sums'
    round-off, n eps times their scale, and the over-sand cap within its cells' round-off."""
    v_l = float(np.hypot(vx, vy))
    if v_l > 1e-9:
        ux, uy = vx / v_l, vy / v_l
    else:
        ux, uy = 1.0, 0.0
    AA, AM, cap = _kernel()(np.asarray(X, dtype=float), np.asarray(Y, dtype=float), target, depth, ux, uy, v_l,
                             R * R, float(horizon), float(tau), float(rho), max(float(force), 0.0), float(share),
                             float(tolerance), visit == "crossing")
    f = AM / AA if AA > 0 else 0.0
    return f if math.isnan(cap) else min(f, cap)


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
        self.compiled = False  # real time: compiled_footprint_force (use_compiled)

    def use_compiled(self, on: bool) -> None:
        """The compiled pass (:func:`compiled_footprint_force`) from now on, or numpy's arrays (simulated time: its
        results are the reference's to the bit); compiled and loaded here, before a real-time run's clock starts."""
        if on:  # loaded, and called once (the dispatcher's first call resolves its types: 0.3 ms)
            cells, X = np.zeros((3, 3)), np.arange(3.0)
            compiled_footprint_force(X, X, cells, cells, 0.0, 0.0, 0.0, 1.0, R=self.R, tau=self.tau,
                                     horizon=self.horizon, share=self.share, tolerance=self.tolerance, visit=self.visit)
        self.compiled = bool(on)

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
        if self.compiled:
            return compiled_footprint_force(X, Y, estimate.target[sy, sx], estimate.depth[sy, sx], s.vx, s.vy, s.force,
                                            rho, R=self.R, tau=self.tau, horizon=self.horizon, share=self.share,
                                            tolerance=self.tolerance, visit=self.visit)
        return footprint_force(X, Y, estimate.target[sy, sx] - estimate.depth[sy, sx], s.vx, s.vy, s.force, rho,
                               R=self.R, tau=self.tau, horizon=self.horizon, share=self.share,
                               tolerance=self.tolerance, visit=self.visit)

    def spend(self, s, w: float, force: float | None = None) -> None:
        return None
