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

import numpy as np

__all__ = ["footprint_force"]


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
    s = X[None, :] * ux + Y[:, None] * uy          # along the motion
    qq = -X[None, :] * uy + Y[:, None] * ux        # across it
    a2 = R * R - qq * qq
    under = (s * s + qq * qq) <= R * R
    a = np.sqrt(np.maximum(a2, 0.0))
    if v_l > 1e-9:
        tc = np.minimum((s + a) / v_l, horizon)[under]  # Eq. 3.12 from now, capped
        tfull = np.minimum(2.0 * a / v_l, horizon)[under]  # Eq. 3.13: a whole crossing
    else:
        tc = np.full(int(under.sum()), horizon)
        tfull = tc
    phi = tau * (1.0 - np.exp(-tc / tau)) if tau > 0 else 0.0
    A = rho * (tc - phi)
    B = rho * max(force, 0.0) * phi
    r = np.asarray(remaining, dtype=float)[under]
    if visit == "crossing":
        Af = rho * tfull  # aim: remove share * r over a whole crossing at this force
        aim = share * np.maximum(r, 0.0)
    else:
        Af = A
        aim = share * np.maximum(r, 0.0) - B
    AA = float(np.dot(Af, Af))
    f = float(np.dot(Af, aim)) / AA if AA > 0 else 0.0
    pos = A > 0
    if np.any(pos):
        cap = float(np.min((r[pos] + tolerance - (B[pos] if np.ndim(B) else B)) / A[pos]))
        f = min(f, cap)
    return f

