"""Design of the FF + PI force controller on a plant G (thesis 6.1), on python-control.

Procedure, as in the thesis:

1. ``K_ff = 1 / dcgain(G)`` (Eq. 6.1, ``control.dcgain``); feed-forward alone is slow (Fig. 6.1).
2. ``K_P``: the smallest gain whose theoretical closed-loop settling time is within the
   target (Fig. 6.3). The theoretical settling time treats every closed-loop pole as a
   (second-order) pole pair, ``T_s = ln(1/band) / |Re p|`` (``4 / (zeta omega_n)`` for a
   2 % band), and takes the slowest.
3. ``K_I``: the gain that minimizes the worst settling time of the full controller over the
   plant multiplied by constants (Fig. 6.5), among gains that keep every scaled loop stable.

Gains are in SI (m/N, m/(N s)); ``gain / K_ff`` is the thesis's dimensionless number. The P and
I gains are ``k_p_gain`` and ``k_i_gain`` (``k_p`` is Preston's constant, Eq. 3.1); the old
names are accepted for one release with a :class:`DeprecationWarning`.

The closed loop of Fig. 6.2, ``f / f_ref = (K_ff + C) G / (1 + C G)`` with
``C = K_P + K_I / s``, is ``control.feedback``; its step response and settling time are
``control.step_response`` and ``control.step_info``. The K_I search evaluates about a hundred
step responses: it uses an equivalent zero-order-hold recursion (:func:`fast_step_metrics`,
about 4x faster than ``control.step_response`` here), and every reported number comes from
python-control (the tests check that both agree).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .controller import gains_from_keywords

__all__ = ["Design", "closed_loop", "design_controller", "fast_step_metrics", "feedforward_gain",
           "settling_curve", "settling_overshoot", "step_metrics", "step_response", "theoretical_settling"]


def _polys(num, den) -> tuple[np.ndarray, np.ndarray]:
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if num.size == 0 or den.size == 0:
        raise ValueError("empty transfer function")
    return num, den


def _tf(num, den):
    import control

    return control.tf(*_polys(num, den))


def _coeffs(sys) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of a SISO ``control.TransferFunction``, with common roots at the origin cancelled."""
    num = np.trim_zeros(np.asarray(sys.num[0][0], dtype=float), "f")
    den = np.trim_zeros(np.asarray(sys.den[0][0], dtype=float), "f")
    while num.size > 1 and den.size > 1 and num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]  # an exact factor s in both (the PI's integrator times the loop's)
    return num, den


def slowest_time_constant(num, den) -> float:
    """``1 / min |Re p|`` over the poles of ``num/den`` (s); inf for a pole at the origin."""
    _, d = _polys(num, den)
    re = np.abs(np.roots(d).real)
    return float(1.0 / re.min()) if re.size and re.min() > 0 else float("inf")


def feedforward_gain(num, den) -> float:
    """``K_ff = 1 / dcgain(G)`` (Eq. 6.1), m/N."""
    import control

    num, den = _polys(num, den)
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore")  # a pole at the origin: python-control warns and returns inf
        g0 = float(np.real(control.dcgain(control.tf(num, den))))
    if not np.isfinite(g0) or g0 == 0:
        raise ValueError("the plant has no finite, non-zero DC gain")
    return float(1.0 / g0)


def _padd(a, b):
    n = max(a.size, b.size)
    return np.concatenate([np.zeros(n - a.size), a]) + np.concatenate([np.zeros(n - b.size), b])


def closed_loop(num, den, k_ff: float, k_p_gain: float | None = None, k_i_gain: float | None = None,
                scale: float = 1.0, *, k_p: float | None = None, k_i: float | None = None):
    """(num, den) of ``f / f_ref = (K_ff + C) G / (1 + C G)`` (Fig. 6.2) on ``scale * G``.

    Built with ``control.feedback(G, C)`` times ``K_ff + C``; the factor ``s`` that the PI adds to
    both is cancelled exactly.
    """
    import control

    k_p_gain, k_i_gain = gains_from_keywords(k_p_gain, k_i_gain, k_p, k_i, "closed_loop")
    if k_p_gain is None:
        raise TypeError("closed_loop needs k_p_gain")
    k_i_gain = 0.0 if k_i_gain is None else float(k_i_gain)
    N, D = _polys(num, den)
    G = control.tf(scale * N, D)
    C = control.tf([k_p_gain, k_i_gain], [1.0, 0.0]) if k_i_gain != 0.0 else control.tf([k_p_gain], [1.0])
    return _coeffs(control.feedback(G, C) * (k_ff + C))


def theoretical_settling(num, den, k_p_gain: float, band: float = 0.02) -> float:
    """Settling time of the P loop from its poles, ``ln(1/band) / min |Re p|`` (Fig. 6.3); inf if unstable.

    The poles are the roots of ``D + K_P N`` (what ``control.poles(feedback(G, K_P))`` gives); the
    roots are taken directly because the K_P search evaluates this several hundred times.
    """
    N, D = _polys(num, den)
    p = np.roots(_padd(D, k_p_gain * N))
    if p.size == 0:
        return 0.0
    re = -p.real
    if np.any(re <= 0):
        return math.inf
    return float(math.log(1.0 / band) / re.min())


def settling_curve(num, den, k_p_values, band: float = 0.02) -> np.ndarray:
    """Theoretical settling time for each proportional gain (Fig. 6.3)."""
    return np.array([theoretical_settling(num, den, k, band) for k in np.atleast_1d(k_p_values)])


def _horizon(den) -> float:
    p = np.roots(den)
    re = -p.real[np.abs(p) > 1e-12]
    slow = re[re > 0].min() if np.any(re > 0) else 1.0
    return float(min(max(8.0 / slow, 2.0), 200.0))


def step_response(cl_num, cl_den, t_end: float | None = None, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    """(t, y): unit step response of ``cl_num / cl_den`` (``control.step_response`` on ``n`` points)."""
    import control

    cl_num, cl_den = _polys(cl_num, cl_den)
    T = _horizon(cl_den) if t_end is None else t_end
    t = np.linspace(0.0, T, n)
    r = control.step_response(control.tf(cl_num, cl_den), T=t)
    return np.asarray(r.time, dtype=float), np.asarray(r.outputs, dtype=float).ravel()


def settling_overshoot(t, y, y_final: float, band: float) -> tuple[float, float]:
    """Settling time (last exit from the band ``band * |y_final|``) and percent overshoot of a step.

    The same definitions as ``control.step_info`` (``SettlingTimeThreshold``, ``Overshoot``), for a
    response that is only a sampled record (a simulation or a log); inf if it never settles.
    """
    out = np.flatnonzero(np.abs(y - y_final) > band * abs(y_final))
    if out.size and out[-1] == y.size - 1:
        ts = math.inf  # still outside the band at the end
    else:
        ts = float(t[out[-1] + 1]) if out.size else 0.0
    os_ = max(0.0, 100.0 * (float(np.max(y)) - y_final) / y_final) if y_final > 0 else math.nan
    return ts, os_


def step_metrics(cl_num, cl_den, band: float = 0.02, t_end: float | None = None, n: int = 4001):
    """(settling time s, overshoot %, t, y) of a closed loop's unit step (``control.step_info``); inf if unstable."""
    import control

    cl_num, cl_den = _polys(cl_num, cl_den)
    if np.any(np.roots(cl_den).real >= 0):
        return math.inf, math.inf, None, None
    t, y = step_response(cl_num, cl_den, t_end, n)
    y_final = float(np.real(control.dcgain(control.tf(cl_num, cl_den))))
    info = control.step_info(y, T=t, SettlingTimeThreshold=band, yfinal=y_final)
    ts = info["SettlingTime"]
    return (math.inf if not np.isfinite(ts) else float(ts)), float(info["Overshoot"]), t, y


def fast_step_metrics(cl_num, cl_den, band: float = 0.02, t_end: float | None = None, n: int = 4001):
    """:func:`step_metrics` by an exact zero-order-hold recursion (scipy); the K_I search's fast path."""
    from scipy import signal

    cl_num, cl_den = _polys(cl_num, cl_den)
    if np.any(np.roots(cl_den).real >= 0):
        return math.inf, math.inf, None, None
    T = _horizon(cl_den) if t_end is None else t_end
    t = np.linspace(0.0, T, n)
    numd, dend, _ = signal.cont2discrete((cl_num, cl_den), t[1] - t[0], method="zoh")
    y = signal.lfilter(np.ravel(numd), dend, np.ones(n))
    ts, os_ = settling_overshoot(t, y, float(cl_num[-1] / cl_den[-1]), band)
    return ts, os_, t, y


@dataclass
class Design:
    """A designed FF + PI controller and its predicted performance.

    ``k_p_gain`` / ``k_i_gain`` are the P and I gains (SI); ``k_p`` / ``k_i`` and
    ``k_p_normalized`` / ``k_i_normalized`` are deprecated aliases kept for one release.
    """

    k_ff: float
    k_p_gain: float
    k_i_gain: float
    band: float
    settling_time_s: float
    overshoot_percent: float
    p_settling_time_s: float
    p_overshoot_percent: float
    ff_settling_time_s: float
    robustness: list = field(default_factory=list)
    plant: dict = field(default_factory=dict)

    @property
    def k_p_gain_normalized(self) -> float:
        """The thesis's dimensionless K_P (``k_p_gain / k_ff``)."""
        return self.k_p_gain / self.k_ff

    @property
    def k_i_gain_normalized(self) -> float:
        """The thesis's K_I in units of K_ff per second (``k_i_gain / k_ff``)."""
        return self.k_i_gain / self.k_ff

    @property
    def k_p(self) -> float:
        """Deprecated alias of :attr:`k_p_gain`."""
        warnings.warn("Design.k_p is deprecated, use k_p_gain", DeprecationWarning, stacklevel=2)
        return self.k_p_gain

    @property
    def k_i(self) -> float:
        """Deprecated alias of :attr:`k_i_gain`."""
        warnings.warn("Design.k_i is deprecated, use k_i_gain", DeprecationWarning, stacklevel=2)
        return self.k_i_gain

    @property
    def k_p_normalized(self) -> float:
        """Deprecated alias of :attr:`k_p_gain_normalized`."""
        return self.k_p_gain_normalized

    @property
    def k_i_normalized(self) -> float:
        """Deprecated alias of :attr:`k_i_gain_normalized`."""
        return self.k_i_gain_normalized

    @property
    def slowest_time_constant(self) -> float:
        """Time constant (s) of the designed-on plant's slowest pole, ``1 / min |Re p|``: the
        ``tau_ff`` of :class:`~robosand.control.ForceController`'s rate feed-forward."""
        return slowest_time_constant(self.plant["num"], self.plant["den"])

    def controller(self, dt: float, **kw):
        """A :class:`~robosand.control.ForceController` with these gains."""
        from .controller import ForceController

        return ForceController(self.k_ff, self.k_p_gain, self.k_i_gain, dt, **kw)

    def to_json(self) -> dict:
        """The ``design --json`` record; ``k_p``, ``k_i``, ``k_p_normalized``, ``k_i_normalized`` are
        deprecated copies of the ``*_gain`` keys, kept for one release."""
        kp_n, ki_n = self.k_p_gain_normalized, self.k_i_gain_normalized
        return {"k_ff": self.k_ff, "k_p_gain": self.k_p_gain, "k_i_gain": self.k_i_gain,
                "k_p_gain_normalized": kp_n, "k_i_gain_normalized": ki_n,
                "k_p": self.k_p_gain, "k_i": self.k_i_gain, "k_p_normalized": kp_n, "k_i_normalized": ki_n,
                "settling_band": self.band,
                "settling_time_s": self.settling_time_s, "overshoot_percent": self.overshoot_percent,
                "p_only": {"settling_time_s": self.p_settling_time_s, "overshoot_percent": self.p_overshoot_percent},
                "ff_only": {"settling_time_s": self.ff_settling_time_s},
                "robustness": self.robustness}


def choose_k_p(num, den, k_ff: float, target: float, band: float, k_max: float = 1000.0) -> float:
    """Smallest ``K_P`` with theoretical settling within ``target`` (Fig. 6.3); else the fastest one."""
    grid = np.geomspace(0.01, k_max, 600)
    ts = settling_curve(num, den, grid * k_ff, band)
    ok = np.flatnonzero(ts <= target)
    if ok.size == 0:
        if not np.any(np.isfinite(ts)):
            raise ValueError("no proportional gain gives a stable loop")
        # the target is out of reach: the fastest gain the curve of Fig. 6.3 offers
        return float(grid[int(np.argmin(ts))] * k_ff)
    i = ok[0]
    if i == 0:
        return float(grid[0] * k_ff)
    lo, hi = grid[i - 1], grid[i]
    for _ in range(40):  # bisection on the crossing
        mid = 0.5 * (lo + hi)
        if theoretical_settling(num, den, mid * k_ff, band) <= target:
            hi = mid
        else:
            lo = mid
    return float(hi * k_ff)


def robustness(num, den, k_ff, k_p_gain, k_i_gain, scales, band, *, fast: bool = False) -> list[dict]:
    """Settling and overshoot of the FF + PI loop on ``scale * G`` for each scale (Fig. 6.5)."""
    metrics = fast_step_metrics if fast else step_metrics
    rows = []
    for a in scales:
        ts, os_, _, _ = metrics(*closed_loop(num, den, k_ff, k_p_gain, k_i_gain, a), band)
        rows.append({"scale": float(a), "settling_time_s": ts, "overshoot_percent": os_,
                     "stable": bool(np.isfinite(os_))})
    return rows


def choose_k_i(num, den, k_ff: float, k_p_gain: float, scales, band: float, k_range=(0.5, 60.0),
               n: int = 12) -> float:
    """``K_I`` minimizing the worst settling time over the scaled plants (Fig. 6.5); a coarse then a fine scan."""
    def worst(g):
        return max(r["settling_time_s"] for r in robustness(num, den, k_ff, k_p_gain, g * k_ff, scales, band,
                                                            fast=True))

    grid = np.geomspace(*k_range, n)
    w = [worst(g) for g in grid]
    i = int(np.argmin(w))
    if not np.isfinite(w[i]):
        raise ValueError("no integral gain keeps every scaled plant stable and settling")
    fine = np.geomspace(grid[max(i - 1, 0)], grid[min(i + 1, n - 1)], 9)
    wf = [worst(g) for g in fine]
    j = int(np.argmin(wf))
    g = fine[j] if wf[j] < w[i] else grid[i]
    return float(g * k_ff)


def design_controller(num, den, *, settling: float = 0.25, band: float = 0.05,
                      scales=(0.5, 0.75, 1.0, 1.5, 2.0), k_p_gain: float | None = None,
                      k_i_gain: float | None = None, k_p: float | None = None,
                      k_i: float | None = None) -> Design:
    """Design K_ff, K_P, K_I for the plant ``num/den`` (thesis 6.1); gains may be fixed instead.

    Parameters
    ----------
    num, den : array_like
        Continuous plant from push depth (m) to force (N).
    settling : float
        Target settling time of the FF + P loop (s); the thesis aims at a quarter second.
    band : float
        Settling band, a fraction of the step.
    scales : sequence of float
        Plant multipliers for the robustness check and the integral gain (Fig. 6.5).
    k_p_gain, k_i_gain : float, optional
        Use these gains (SI) instead of designing them (``k_p`` / ``k_i``: deprecated spellings).
    """
    k_p_gain, k_i_gain = gains_from_keywords(k_p_gain, k_i_gain, k_p, k_i, "design_controller")
    num, den = _polys(num, den)
    if np.any(np.roots(den).real >= 0):
        raise ValueError("the plant is not stable; this design procedure assumes a stable G")
    k_ff = feedforward_gain(num, den)
    if k_p_gain is None:
        k_p_gain = choose_k_p(num, den, k_ff, settling, band)
    if k_i_gain is None:
        k_i_gain = choose_k_i(num, den, k_ff, k_p_gain, scales, band)
    ts, os_, _, _ = step_metrics(*closed_loop(num, den, k_ff, k_p_gain, k_i_gain), band)
    pts, pos, _, _ = step_metrics(*closed_loop(num, den, k_ff, k_p_gain, 0.0), band)
    fts, _, _, _ = step_metrics(np.polymul([k_ff], num), den, band)
    rob = robustness(num, den, k_ff, k_p_gain, k_i_gain, scales, band)
    return Design(k_ff, k_p_gain, k_i_gain, band, ts, os_, pts, pos, fts, rob,
                  {"num": num.tolist(), "den": den.tolist()})
