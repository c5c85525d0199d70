"""The discrete FF + PI force controller of thesis Fig. 6.2.

The proportional and integral gains are ``k_p_gain`` and ``k_i_gain``: ``k_p`` is Preston's
constant everywhere else in robosand (Eq. 3.1). The keywords ``k_p=`` / ``k_i=`` and the
attributes ``k_p`` / ``k_i`` still work for one release, with a :class:`DeprecationWarning`.
"""

from __future__ import annotations

import math
import warnings


def gains_from_keywords(k_p_gain, k_i_gain, k_p, k_i, who: str):
    """Resolve the P and I gains from the new keywords and the deprecated ``k_p`` / ``k_i`` ones."""
    for old, new, value in (("k_p", "k_p_gain", k_p), ("k_i", "k_i_gain", k_i)):
        if value is not None:
            warnings.warn(f"{who}: the keyword {old}= is deprecated, use {new}= (k_p is Preston's constant)",
                          DeprecationWarning, stacklevel=3)
    if k_p is not None:
        if k_p_gain is not None:
            raise TypeError(f"{who}: give k_p_gain or the deprecated k_p, not both")
        k_p_gain = k_p
    if k_i is not None:
        if k_i_gain is not None:
            raise TypeError(f"{who}: give k_i_gain or the deprecated k_i, not both")
        k_i_gain = k_i
    return k_p_gain, k_i_gain


class ForceController:
    """``d = K_ff f_ref + K_P e + K_I sum(e) dt``, ``e = f_ref - f`` (Fig. 6.2, Eq. 6.1).

    Parameters
    ----------
    k_ff : float
        Feed-forward gain, 1/dcgain(G) (Eq. 6.1), m/N.
    k_p_gain : float
        Proportional gain K_P, m/N (the thesis's K_P = 18 is ``k_p_gain / k_ff``).
    k_i_gain : float
        Integral gain K_I, m/(N s) (the thesis's K_I = 15 is ``k_i_gain / k_ff``).
    dt : float
        Control period (s).
    d_min, d_max : float
        Limits of the push-depth command (m).
    antiwindup : {"conditional", "backcalc"}
        Conditional integration (the integrator stops while the output is saturated
        and the error drives it further into saturation) or back-calculation with
        tracking gain ``k_aw`` (1/s).
    k_aw : float, optional
        Back-calculation tracking gain (default ``1 / dt / 10``).
    tau_ff : float
        Rate feed-forward time constant (s), beyond the thesis: the feed-forward becomes
        ``K_ff (f_ref + tau_ff d f_ref / dt)``, the inverse of the plant's slowest pole
        ``1 / (tau s + 1)`` applied to the reference. With ``tau_ff`` = that pole's time
        constant a moving reference (the MRR law's, which follows v_l) is tracked with the
        fast poles' lag instead of the slow one's, and the feedback only corrects model
        error. 0 (the default) is the thesis's controller.

    Notes
    -----
    ``step`` works on plain Python floats (no numpy) so that it is cheap enough for a
    1 kHz loop in Python.

    Examples
    --------
    >>> c = ForceController(k_ff=2.5e-4, k_p_gain=4.5e-3, k_i_gain=3.75e-3, dt=1e-3, d_min=0.0, d_max=0.03)
    >>> d = c.step(20.0, 0.0)
    """

    __slots__ = ("k_ff", "k_p_gain", "k_i_gain", "dt", "d_min", "d_max", "antiwindup", "k_aw", "integral",
                 "saturated", "tau_ff", "_f_prev")

    def __init__(self, k_ff: float, k_p_gain: float | None = None, k_i_gain: float | None = None,
                 dt: float | None = None, d_min: float = -math.inf, d_max: float = math.inf,
                 antiwindup: str = "conditional", k_aw: float | None = None, tau_ff: float = 0.0, *,
                 k_p: float | None = None, k_i: float | None = None):
        k_p_gain, k_i_gain = gains_from_keywords(k_p_gain, k_i_gain, k_p, k_i, "ForceController")
        if k_p_gain is None or k_i_gain is None or dt is None:
            raise TypeError("ForceController needs k_ff, k_p_gain, k_i_gain and dt")
        if not dt > 0:
            raise ValueError("dt must be positive")
        if not d_min < d_max:
            raise ValueError("need d_min < d_max")
        if antiwindup not in ("conditional", "backcalc"):
            raise ValueError(f"antiwindup must be 'conditional' or 'backcalc', got {antiwindup!r}")
        self.k_ff = float(k_ff)
        self.k_p_gain = float(k_p_gain)
        self.k_i_gain = float(k_i_gain)
        self.dt = float(dt)
        self.d_min = float(d_min)
        self.d_max = float(d_max)
        self.antiwindup = antiwindup
        self.k_aw = float(k_aw) if k_aw is not None else 0.1 / self.dt
        if not (tau_ff >= 0.0 and math.isfinite(tau_ff)):
            raise ValueError("tau_ff must be a finite, non-negative time constant")
        self.tau_ff = float(tau_ff)
        self.reset()

    def reset(self, integral: float = 0.0) -> None:
        """Clear the integrator (sum(e) dt, in N s) and the saturation flag."""
        self.integral = float(integral)
        self.saturated = False
        self._f_prev = None

    def step(self, f_ref: float, f_measured: float) -> float:
        """One control period: the push depth d (m) for a reference and a measured force (N)."""
        e = f_ref - f_measured
        ff = f_ref
        if self.tau_ff:
            prev = self._f_prev
            self._f_prev = f_ref
            if prev is not None:
                ff += self.tau_ff * (f_ref - prev) / self.dt
        base = self.k_ff * ff + self.k_p_gain * e
        integ = self.integral + e * self.dt  # backward Euler: the current error counts
        u = base + self.k_i_gain * integ
        lo, hi = self.d_min, self.d_max
        if u > hi:
            d = hi
        elif u < lo:
            d = lo
        else:
            self.integral = integ
            self.saturated = False
            return u
        self.saturated = True
        if self.antiwindup == "conditional":
            # integrate only if the error pulls the output back out of saturation
            if (u > hi and e < 0.0) or (u < lo and e > 0.0):
                self.integral = integ
        elif self.k_i_gain != 0.0:
            self.integral = integ + self.k_aw * (d - u) / self.k_i_gain * self.dt
        return d

    @property
    def k_p(self) -> float:
        """Deprecated alias of :attr:`k_p_gain` (one release)."""
        warnings.warn("ForceController.k_p is deprecated, use k_p_gain", DeprecationWarning, stacklevel=2)
        return self.k_p_gain

    @property
    def k_i(self) -> float:
        """Deprecated alias of :attr:`k_i_gain` (one release)."""
        warnings.warn("ForceController.k_i is deprecated, use k_i_gain", DeprecationWarning, stacklevel=2)
        return self.k_i_gain

    def __repr__(self) -> str:
        return (f"ForceController(k_ff={self.k_ff:.6g}, k_p_gain={self.k_p_gain:.6g}, k_i_gain={self.k_i_gain:.6g}, "
                f"dt={self.dt:g}, "
                f"d_min={self.d_min:g}, d_max={self.d_max:g}, antiwindup={self.antiwindup!r}, tau_ff={self.tau_ff:g})")
