"""Design of the FF + PI force controller on a plant G (thesis 6.1), with python-control.

Procedure, as in the thesis:

1. ``K_ff = 1 / dcgain(G)`` (Eq. 6.1); feed-forward alone is slow (Fig. 6.1).
2. ``K_P``: the smallest gain whose theoretical closed-loop settling time is within the
   target (Fig. 6.3). The theoretical settling time treats every closed-loop pole as a
   (second-order) pole pair, ``T_s = ln(1/band) / |Re p|`` (``4 / (zeta omega_n)`` for a
   2 % band), and takes the slowest.
3. ``K_I``: the gain that minimizes the worst settling time of the full controller over the
   plant multiplied by constants (Fig. 6.5), among gains that keep every scaled loop stable.

Gains are in SI (m/N, m/(N s)); ``gain / K_ff`` is the thesis's dimensionless number.
Closed loops are built from polynomials: with ``G = N / D`` and ``C = K_P + K_I / s``,
``f / f_ref = (K_ff N s + (K_P s + K_I) N) / (s D + (K_P s + K_I) N)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Design", "closed_loop", "design_controller", "feedforward_gain", "settling_curve",
           "settling_overshoot", "step_metrics", "step_response", "theoretical_settling"]


def _polys(num, den) -> tuple[np.ndarray, np.ndarray]:
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if num.size == 0 or den.size == 0:
        raise ValueError("empty transfer function")
    return num, den


def slowest_time_constant(num, den) -> float:
    """``1 / min |Re p|`` over the poles of ``num/den`` (s); inf for a pole at the origin."""
    _, d = _polys(num, den)
    re = np.abs(np.roots(d).real)
    return float(1.0 / re.min()) if re.size and re.min() > 0 else float("inf")


def feedforward_gain(num, den) -> float:
    """``K_ff = 1 / dcgain(G)`` (Eq. 6.1), m/N."""
    num, den = _polys(num, den)
    g0 = num[-1] / den[-1] if den[-1] != 0 else math.inf
    if not np.isfinite(g0) or g0 == 0:
        raise ValueError("the plant has no finite, non-zero DC gain")
    return float(1.0 / g0)


def _padd(a, b):
    n = max(a.size, b.size)
    return np.concatenate([np.zeros(n - a.size), a]) + np.concatenate([np.zeros(n - b.size), b])


def closed_loop(num, den, k_ff: float, k_p: float, k_i: float = 0.0, scale: float = 1.0):
    """(num, den) of ``f / f_ref`` for the controller of Fig. 6.2 on ``scale * G``."""
    N, D = _polys(num, den)
    N = scale * N
    if k_i == 0.0:
        return np.polymul([k_ff + k_p], N), _padd(D, k_p * N)
    Ns = np.polymul(N, [1.0, 0.0])
    cl_num = _padd(k_ff * Ns, np.polymul([k_p, k_i], N))
    cl_den = _padd(np.polymul(D, [1.0, 0.0]), np.polymul([k_p, k_i], N))
    return cl_num, cl_den


def theoretical_settling(num, den, k_p: float, band: float = 0.02) -> float:
    """Settling time of the P loop from its poles, ``ln(1/band) / min |Re p|`` (Fig. 6.3); inf if unstable."""
    N, D = _polys(num, den)
    p = np.roots(_padd(D, k_p * N))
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
    """(t, y): unit step response of ``cl_num / cl_den`` (exact for a step: zero-order-hold sampling)."""
    from scipy import signal

    cl_num, cl_den = _polys(cl_num, cl_den)
    T = _horizon(cl_den) if t_end is None else t_end
    t = np.linspace(0.0, T, n)
    numd, dend, _ = signal.cont2discrete((cl_num, cl_den), t[1] - t[0], method="zoh")
    y = signal.lfilter(np.ravel(numd), dend, np.ones(n))
    return t, y


def settling_overshoot(t, y, y_final: float, band: float) -> tuple[float, float]:
    """Settling time (last exit from the band ``band * |y_final|``) and percent overshoot of a step."""
    out = np.flatnonzero(np.abs(y - y_final) > band * abs(y_final))
    if out.size and out[-1] == y.size - 1:
        ts = math.inf  # still outside the band at the end
    else:
        ts = float(t[out[-1] + 1]) if out.size else 0.0
    os_ = max(0.0, 100.0 * (float(np.max(y)) - y_final) / y_final) if y_final > 0 else math.nan
    return ts, os_


def step_metrics(cl_num, cl_den, band: float = 0.02, t_end: float | None = None, n: int = 4001):
    """(settling time s, overshoot %, t, y) of a closed loop's unit step response (inf if unstable)."""
    cl_num, cl_den = _polys(cl_num, cl_den)
    if np.any(np.roots(cl_den).real >= 0):
        return math.inf, math.inf, None, None
    t, y = step_response(cl_num, cl_den, t_end, n)
    y_final = float(cl_num[-1] / cl_den[-1])
    ts, os_ = settling_overshoot(t, y, y_final, band)
    return ts, os_, t, y


@dataclass
class Design:
    """A designed FF + PI controller and its predicted performance."""

    k_ff: float
    k_p: float
    k_i: float
    band: float
    settling_time_s: float
    overshoot_percent: float
    p_settling_time_s: float
    p_overshoot_percent: float
    ff_settling_time_s: float
    robustness: list = field(default_factory=list)
    plant: dict = field(default_factory=dict)

    @property
    def k_p_normalized(self) -> float:
        """The thesis's dimensionless K_P (``k_p / k_ff``)."""
        return self.k_p / self.k_ff

    @property
    def k_i_normalized(self) -> float:
        return self.k_i / self.k_ff

    @property
    def slowest_time_constant(self) -> float:
        """Time constant (s) of the designed-on plant's slowest pole, ``1 / min |Re p|``: the
        ``tau_ff`` of :class:`~robosand.control.ForceController`'s rate feed-forward."""
        return slowest_time_constant(self.plant["num"], self.plant["den"])

    def controller(self, dt: float, **kw):
        """A :class:`~robosand.control.ForceController` with these gains."""
        from .controller import ForceController

        return ForceController(self.k_ff, self.k_p, self.k_i, dt, **kw)

    def to_json(self) -> dict:
        return {"k_ff": self.k_ff, "k_p": self.k_p, "k_i": self.k_i,
                "k_p_normalized": self.k_p_normalized, "k_i_normalized": self.k_i_normalized,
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


def robustness(num, den, k_ff, k_p, k_i, scales, band) -> list[dict]:
    rows = []
    for a in scales:
        ts, os_, _, _ = step_metrics(*closed_loop(num, den, k_ff, k_p, k_i, a), band)
        rows.append({"scale": float(a), "settling_time_s": ts, "overshoot_percent": os_,
                     "stable": bool(np.isfinite(os_))})
    return rows


def choose_k_i(num, den, k_ff: float, k_p: float, scales, band: float, k_range=(0.5, 60.0), n: int = 12) -> float:
    """``K_I`` minimizing the worst settling time over the scaled plants (Fig. 6.5); a coarse then a fine scan."""
    def worst(g):
        return max(r["settling_time_s"] for r in robustness(num, den, k_ff, k_p, g * k_ff, scales, band))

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
                      scales=(0.5, 0.75, 1.0, 1.5, 2.0), k_i: float | None = None,
                      k_p: float | None = None) -> Design:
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
    k_p, k_i : float, optional
        Use these gains (SI) instead of designing them.
    """
    num, den = _polys(num, den)
    if np.any(np.roots(den).real >= 0):
        raise ValueError("the plant is not stable; this design procedure assumes a stable G")
    k_ff = feedforward_gain(num, den)
    if k_p is None:
        k_p = choose_k_p(num, den, k_ff, settling, band)
    if k_i is None:
        k_i = choose_k_i(num, den, k_ff, k_p, scales, band)
    ts, os_, _, _ = step_metrics(*closed_loop(num, den, k_ff, k_p, k_i), band)
    pts, pos, _, _ = step_metrics(*closed_loop(num, den, k_ff, k_p, 0.0), band)
    fts, _, _, _ = step_metrics(np.polymul([k_ff], num), den, band)
    rob = robustness(num, den, k_ff, k_p, k_i, scales, band)
    return Design(k_ff, k_p, k_i, band, ts, os_, pts, pos, fts, rob,
                  {"num": num.tolist(), "den": den.tolist()})
