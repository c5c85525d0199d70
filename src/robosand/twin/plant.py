"""The twin's series-elastic arm: push depth d (m) -> normal force f (N) (thesis 5.1), and its data.

The plant is ``G(s) = k / ((tau_1 s + 1)(tau_2 s + 1)(tau_3 s + 1))`` (config section
``plant``; the values are illustrative, the thesis shows G only through plots). Pushing the
goal location deeper changes the preload of the series elastic actuators; the slow pole is
that preload building up, the fast ones the joint servos.

:class:`DiscretePlant` is any strictly proper continuous transfer function sampled with a
zero-order hold and written in modal (diagonal) form, so one step is a few multiply-adds on
Python floats: the closed-loop simulation and the runtime twin step it at the control rate.

Data generators (``robosand twin sweep | rpm-log | normalization``):
:func:`sweep_data` (Fig. 5.1), :func:`rpm_log_data` (Fig. 5.3), :func:`normalization_data`
(Fig. 6.9).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from ..config import Config


def plant_coefficients(cfg: Config, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the twin's plant G(s), highest power first, times ``scale``."""
    p = cfg.plant
    taus = (p.tau_1, p.tau_2, p.tau_3)
    den = np.poly([-1.0 / t for t in taus])  # monic
    num = np.array([scale * p.stiffness * float(np.prod([1.0 / t for t in taus]))])
    return num, den


class DiscretePlant:
    """A continuous SISO plant ``num/den`` sampled with a zero-order hold at ``dt``, in modal form.

    ``x_i[k+1] = a_i x_i[k] + b_i u[k]``, ``y[k] = sum_i x_i[k] + D u[k]``. Poles must be
    distinct (complex poles are carried in complex arithmetic; the output is real).

    Parameters
    ----------
    num, den : array_like
        Continuous transfer function, highest power first (proper).
    dt : float
        Sample time (s).
    """

    def __init__(self, num, den, dt: float):
        from scipy import signal

        num = np.atleast_1d(np.asarray(num, dtype=float))
        den = np.atleast_1d(np.asarray(den, dtype=float))
        if not dt > 0:
            raise ValueError("dt must be positive")
        self.dt = float(dt)
        self.num, self.den = num, den
        r, p, k = signal.residue(num, den)  # G = sum r_i / (s - p_i) + k
        if len(np.unique(np.round(p, 9))) != len(p):
            raise ValueError("DiscretePlant needs distinct poles")
        self._a = [complex(cmath.exp(pi * dt)) for pi in p]
        # ZOH of r/(s - p): b = r (e^{p dt} - 1) / p (r dt at p = 0)
        self._b = [complex(ri * (ai - 1.0) / pi) if abs(pi) > 1e-12 else complex(ri * dt)
                   for ri, pi, ai in zip(r, p, self._a)]
        self._d = float(k[0]) if len(k) else 0.0
        self.reset()

    def reset(self, y0: float = 0.0, u0: float | None = None) -> None:
        """Zero state, or the steady state for a constant input ``u0``."""
        if u0 is None:
            self._x = [0j] * len(self._a)
        else:
            self._x = [b * u0 / (1.0 - a) if abs(1.0 - a) > 1e-15 else 0j for a, b in zip(self._a, self._b)]

    def output(self, u: float = 0.0) -> float:
        """y[k] for the current state (and input, if the plant has a direct term)."""
        return sum(self._x).real + self._d * u

    def update(self, u: float) -> None:
        """Advance one sample with input ``u`` held over it."""
        self._x = [a * x + b * u for a, b, x in zip(self._a, self._b, self._x)]

    def modal(self) -> tuple[list[complex], list[complex], float]:
        """(a_i, b_i, D): the modal coefficients, for loops that inline the step."""
        return list(self._a), list(self._b), self._d

    def simulate(self, u) -> np.ndarray:
        """Response to a whole input sequence from the current state (vectorized; keeps the state)."""
        from scipy import signal

        u = np.asarray(u, dtype=float)
        y = np.full(u.shape, self._d) * u
        xs = []
        for i, (a, b) in enumerate(zip(self._a, self._b)):
            # x[k] = a x[k-1] + b u[k-1]: an IIR filter with one sample of delay; zi is x[0]
            xi = signal.lfilter([0.0, b], [1.0, -a], u.astype(complex), zi=np.array([self._x[i]]))[0]
            y = y + xi.real
            xs.append(a * xi[-1] + b * u[-1] if u.size else self._x[i])
        if u.size:
            self._x = [complex(x) for x in xs]
        return y


class SeaPlant:
    """The twin's arm: the true plant G of config section ``plant`` (scaled by ``scale``)."""

    def __init__(self, cfg: Config, scale: float = 1.0):
        self.cfg = cfg
        self.num, self.den = plant_coefficients(cfg, scale)

    @property
    def dcgain(self) -> float:
        """Force per push depth at steady state (N/m)."""
        return float(self.num[-1] / self.den[-1])

    def tf(self):
        """The plant as a python-control transfer function."""
        import control

        return control.tf(self.num.tolist(), self.den.tolist())

    def discrete(self, dt: float) -> DiscretePlant:
        return DiscretePlant(self.num, self.den, dt)


@dataclass
class SweepData:
    """A frequency sweep (Fig. 5.1): times, push-depth command, measured force."""

    t: np.ndarray
    d: np.ndarray
    force: np.ndarray


def sweep_data(cfg: Config, rng: np.random.Generator, *, duration: float | None = None,
               rate: float | None = None, noise: float | None = None, f0: float | None = None,
               f1: float | None = None, scale: float = 1.0) -> SweepData:
    """A logarithmic sinusoidal sweep of push depth and the F/T sensor's force (thesis 5.1).

    The sweep starts at ``f0`` (below the slow pole, so the DC gain is seen) and ends at
    ``f1``; the arm starts at rest at the mean depth (preloaded).
    """
    p = cfg.plant
    T = p.sweep_duration if duration is None else duration
    fs = p.sweep_rate if rate is None else rate
    sigma = p.ft_noise if noise is None else noise
    fa, fb = (p.sweep_f0 if f0 is None else f0), (p.sweep_f1 if f1 is None else f1)
    n = int(round(T * fs)) + 1
    t = np.arange(n) / fs
    # log chirp: phase = 2 pi f0 T/ln(f1/f0) (exp(t ln(f1/f0)/T) - 1)
    k = math.log(fb / fa) / T
    phase = 2.0 * math.pi * fa * (np.exp(k * t) - 1.0) / k
    d = p.sweep_offset + p.sweep_amplitude * np.sin(phase)
    plant = SeaPlant(cfg, scale).discrete(1.0 / fs)
    plant.reset(u0=p.sweep_offset)
    f = plant.simulate(d)
    return SweepData(t, d, f + sigma * rng.standard_normal(n))


@dataclass
class RpmLogData:
    """A force and rpm log (Fig. 5.3)."""

    t: np.ndarray
    force: np.ndarray
    rpm: np.ndarray
    true_force: np.ndarray


def rpm_log_data(cfg: Config, rng: np.random.Generator, *, duration: float | None = None,
                 rate: float | None = None, noise: float | None = None) -> RpmLogData:
    """Sanding with a slowly varying force; the tachometer of :class:`~robosand.twin.sander.SanderTwin`."""
    from scipy import signal

    from .sander import SanderTwin

    c, p = cfg.controller, cfg.plant
    T = c.rpm_log_duration if duration is None else duration
    fs = c.rpm_log_rate if rate is None else rate
    sigma = p.sanding_force_noise if noise is None else noise
    n = max(int(round(T * fs)), 2)
    t = np.arange(n) / fs
    # a slowly wandering operator force between the normalization range's ends
    lo, hi = p.norm_force_min, p.norm_force_max
    w = rng.standard_normal(n)
    b, a = signal.butter(2, min(0.3 / (fs / 2), 0.99))
    s = signal.filtfilt(b, a, w) if n > 9 else w
    s = (s - s.min()) / (np.ptp(s) or 1.0)
    f_true = lo + (hi - lo) * s
    rpm = SanderTwin(cfg, rng).measure_rpm(f_true)
    return RpmLogData(t, f_true + sigma * rng.standard_normal(n), rpm, f_true)


@dataclass
class NormalizationData:
    """Manual normalization angle offsets against force (Fig. 6.9)."""

    force: np.ndarray
    angle_x: np.ndarray
    angle_y: np.ndarray


def normalization_data(cfg: Config, rng: np.random.Generator, *, points: int | None = None,
                       noise: float | None = None) -> NormalizationData:
    """Angle offsets that re-normalize the sander at a range of forces: linear plus scatter (6.3)."""
    p = cfg.plant
    n = p.norm_points if points is None else points
    sigma = p.norm_scatter if noise is None else noise
    f = np.linspace(p.norm_force_min, p.norm_force_max, n)
    ax = p.norm_intercept_x + p.norm_slope_x * f + sigma * rng.standard_normal(n)
    ay = p.norm_intercept_y + p.norm_slope_y * f + sigma * rng.standard_normal(n)
    return NormalizationData(f, ax, ay)
