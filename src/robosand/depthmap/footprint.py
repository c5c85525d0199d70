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


_KERNEL = None


def _kernel():
    """The footprint law's per-cell steps (module docstring) in one compiled pass over the window (numba, built on
    first use and cached on disk: 0.3-1 s to import and load, 4-5 s the first time, when it is compiled; a real-time
    run loads it before the clock starts, :meth:`FootprintChoice.warm`)."""
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        # typed: compiled (or loaded from the cache) here, not on a tick's first call; any array layout (the maps'
        # windows are views)
        @njit("UniTuple(float64, 3)(float64[:], float64[:], float64[:, :], float64[:, :], float64, float64, float64, "
              "float64, float64, float64, float64, float64, float64, float64, boolean)", cache=True, nogil=True,
              error_model="numpy")
        def sums(X, Y, T, D, ux, uy, v_l, RR, horizon, tau, rho, f0, share, tol, crossing):  # pragma: no cover
            # per cell, the module docstring's expressions (a product by 1 / v_l for the quotient by v_l); a capped
            # cell's phi (tc = H) is the one value every such cell computes; each row's cells from just outside its
            # chord (X ascends), the cell test itself on every one; the least cap found by comparing N A' < N' A
            # (A, A' > 0) and divided once. Returns sum Af^2, sum Af aim and the least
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


def footprint_force(X: np.ndarray, Y: np.ndarray, target: np.ndarray, depth: np.ndarray, vx: float, vy: float,
                    force: float, rho: float, *, R: float, tau: float, horizon: float, share: float, tolerance: float,
                    visit: str = "rest") -> float:
    """The reference (N, before the force limits) for the cells under the pad, in one compiled pass.

    ``X``, ``Y``: the window's cell coordinates relative to the pad centre (m, 1-D along x and y); ``target``,
    ``depth``: the target and the removal so far on that window (m; the remaining ``target - depth`` is read cell by
    cell); ``vx``, ``vy``: the pad's velocity; ``force``: the actual force now; ``rho``: the depth rate per newton
    (m/(N s)); ``visit``: aim over the rest of this visit (``"rest"``) or over a whole crossing (``"crossing"``).
    """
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

    def warm(self) -> None:
        """The compiled pass loaded, and called once (the dispatcher's first call resolves its types: 0.3 ms): a
        real-time run does this before its clock starts."""
        cells, X = np.zeros((3, 3)), np.arange(3.0)
        footprint_force(X, X, cells, cells, 0.0, 0.0, 0.0, 1.0, R=self.R, tau=self.tau, horizon=self.horizon,
                        share=self.share, tolerance=self.tolerance, visit=self.visit)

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
        return footprint_force(X, Y, estimate.target[sy, sx], estimate.depth[sy, sx], s.vx, s.vy, s.force, rho,
                               R=self.R, tau=self.tau, horizon=self.horizon, share=self.share,
                               tolerance=self.tolerance, visit=self.visit)

    def spend(self, s, w: float, force: float | None = None) -> None:
        return None
