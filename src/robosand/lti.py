"""Sampled linear plants and the one-sided series-elastic contact (base layer: numpy/scipy only).

:class:`DiscretePlant` is any proper continuous SISO transfer function ``num/den`` sampled
with a zero-order hold and written in modal (diagonal) form, so one step is a few
multiply-adds on Python floats. Its state ``x`` and modal coefficients ``a``, ``b``, ``d``
are public: ``x_i[k+1] = a_i x_i[k] + b_i u[k]``, ``y[k] = sum_i x_i[k] + d u[k]``.

:class:`SeriesElasticContact` is the arm pressing a pad on a part (thesis 5.1): the plant
``G`` (push depth -> force, the series elastic actuators' preload) driven by the penetration
of the commanded push into the part, with the force one-sided: the pad cannot pull. Its
one reset rule: whenever a step leaves the springs' force below zero, the pad has lifted
off and the springs are relaxed, so the state goes back to rest (zero). The digital twin's
backend, the closed-loop simulation (:func:`robosand.closedloop.run_force_loop`) and the
loop model the map-aware law measures (:class:`robosand.depthmap.forceloop.ClosedForceLoop`)
all step this one model.
"""

from __future__ import annotations

import cmath
from typing import Callable

import numpy as np

__all__ = ["DiscretePlant", "SeriesElasticContact", "series_elastic_tf"]


def series_elastic_tf(stiffness: float, taus) -> tuple[np.ndarray, np.ndarray]:
    """(num, den), highest power first, of ``G(s) = k / prod_i (tau_i s + 1)`` (thesis 5.1's arm:
    push depth -> force, DC gain ``k`` N/m, one real pole per time constant)."""
    taus = [float(t) for t in taus]
    if not (stiffness > 0 and taus and all(t > 0 for t in taus)):
        raise ValueError(f"need stiffness > 0 and time constants > 0, got {stiffness!r}, {taus!r}")
    den = np.poly([-1.0 / t for t in taus])  # monic
    num = np.array([float(stiffness) * float(np.prod([1.0 / t for t in taus]))])
    return num, den


class DiscretePlant:
    """A continuous SISO plant ``num/den`` sampled with a zero-order hold at ``dt``, in modal form.

    Poles must be distinct. Real poles are carried as floats; complex ones in complex
    arithmetic (the output is real).

    Parameters
    ----------
    num, den : array_like
        Continuous transfer function, highest power first (proper).
    dt : float
        Sample time (s).

    Attributes
    ----------
    a, b : list
        Modal poles ``exp(p_i dt)`` and input gains (floats where every pole is real).
    d : float
        Direct feedthrough.
    x : list
        The modal state (same type as ``a``).
    """

    def __init__(self, num, den, dt: float):
        from scipy import signal

        num = np.atleast_1d(np.asarray(num, dtype=float))
        den = np.atleast_1d(np.asarray(den, dtype=float))
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        if num.size > den.size:
            raise ValueError("the plant must be proper (numerator degree <= denominator degree)")
        self.dt = float(dt)
        self.num, self.den = num, den
        r, p, k = signal.residue(num, den)  # G = sum r_i / (s - p_i) + k
        if len(np.unique(np.round(p, 9))) != len(p):
            raise ValueError("DiscretePlant needs distinct poles")
        a = [complex(cmath.exp(pi * dt)) for pi in p]
        # ZOH of r/(s - p): b = r (e^{p dt} - 1) / p (r dt at p = 0)
        b = [complex(ri * (ai - 1.0) / pi) if abs(pi) > 1e-12 else complex(ri * dt) for ri, pi, ai in zip(r, p, a)]
        self.real = all(abs(v.imag) < 1e-14 for v in a + b)
        self.a = [v.real for v in a] if self.real else a
        self.b = [v.real for v in b] if self.real else b
        self.d = float(k[0]) if len(k) else 0.0
        self.reset()

    @property
    def order(self) -> int:
        return len(self.a)

    @property
    def dc_gain(self) -> float:
        """Steady-state output per unit input (the discrete modes' sum of ``b / (1 - a)``, plus ``d``)."""
        return float(sum((b / (1.0 - a) for a, b in zip(self.a, self.b) if abs(1.0 - a) > 1e-15), 0.0).real
                     ) + self.d

    def reset(self, y0: float | None = None, u0: float | None = None) -> None:
        """Rest (zero state); or the steady state for a constant input ``u0``; or the steady state whose
        output is ``y0`` (the input ``y0 / dc_gain`` held for ever)."""
        zero = 0.0 if self.real else 0j
        if u0 is None and y0 is not None:
            g = self.dc_gain
            u0 = float(y0) / g if g else 0.0
        if u0 is None:
            self.x = [zero] * len(self.a)
        else:
            self.x = [b * u0 / (1.0 - a) if abs(1.0 - a) > 1e-15 else zero for a, b in zip(self.a, self.b)]

    def output(self, u: float = 0.0) -> float:
        """``y[k]`` for the current state (and input, if the plant has a direct term)."""
        s = sum(self.x)
        return (s if self.real else s.real) + self.d * u

    def update(self, u: float) -> None:
        """Advance one sample with input ``u`` held over it."""
        self.x = [a * x + b * u for a, b, x in zip(self.a, self.b, self.x)]

    def step(self, u: float) -> float:
        """``y[k]`` at input ``u``, then advance one sample with ``u`` held over it."""
        y = self.output(u)
        self.update(u)
        return y

    def modal(self) -> tuple[list, list, float]:
        """(a_i, b_i, d): copies of the modal coefficients, for loops that inline the step."""
        return list(self.a), list(self.b), self.d

    def simulate(self, u) -> np.ndarray:
        """Response to a whole input sequence from the current state (vectorized; keeps the final state)."""
        from scipy import signal

        u = np.asarray(u, dtype=float)
        y = self.d * u
        xs = []
        for a, b, x0 in zip(self.a, self.b, self.x):
            # x[k] = a x[k-1] + b u[k-1]: an IIR filter with one sample of delay; zi is x[0]
            xi = signal.lfilter([0.0, b], [1.0, -a], u.astype(complex), zi=np.array([x0], dtype=complex))[0]
            y = y + xi.real
            xs.append(a * xi[-1] + b * u[-1] if u.size else x0)
        if u.size:
            self.x = [complex(v).real if self.real else complex(v) for v in xs]
        return y


class SeriesElasticContact:
    """The series-elastic arm pressing on a part: force = plant(penetration), one-sided (see the module).

    Parameters
    ----------
    plant : DiscretePlant
        Push depth (m) -> force (N), sampled at the contact's step.
    min_input : float
        Floor of the penetration fed to the plant (m, negative: the pad that far off the part); a
        pad lifted further relaxes no faster. Default -0.05 m.
    """

    def __init__(self, plant: DiscretePlant, min_input: float = -0.05):
        self.plant = plant
        self.min_input = float(min_input)
        self.force = 0.0  # the force now (N): after the last step

    @property
    def dt(self) -> float:
        return self.plant.dt

    def reset(self, force: float = 0.0) -> None:
        """At rest pressing with ``force`` (N; the plant's steady state there), or off the part (0)."""
        f = max(float(force), 0.0)
        if f > 0:
            self.plant.reset(y0=f)
        else:
            self.plant.reset()
        self.force = max(self.plant.output(0.0), 0.0)

    def step(self, penetration: float) -> float:
        """Press ``penetration`` (m) over one step; returns the force (N, >= 0) at the step's start."""
        p = self.plant
        u = penetration if penetration > self.min_input else self.min_input
        y = p.output(u)
        p.update(u)
        if p.output(u) < 0.0:  # the one reset rule: springs pulled below zero -> the pad is off, at rest
            p.reset()
        f = y if y > 0.0 else 0.0
        self.force = max(p.output(0.0), 0.0)
        return f

    def drive(self, command: Callable[[float, float], float], reference, noise=None) -> tuple[list, list, list]:
        """Close a loop around the contact: per sample ``u = command(reference[k], f[k] + noise[k])``.

        ``command`` is e.g. :meth:`robosand.control.ForceController.step`; the penetration it returns
        is held over the sample (the same rule as :meth:`step`, the twin's third-order real plant
        unrolled on floats). Returns lists ``(force, measured force, u)``, one value per sample.
        """
        ref = reference.tolist() if isinstance(reference, np.ndarray) else list(reference)
        n = len(ref)
        nz = [0.0] * n if noise is None else (noise.tolist() if isinstance(noise, np.ndarray) else list(noise))
        p = self.plant
        lo = self.min_input
        D = p.d
        f_out = [0.0] * n
        fm_out = [0.0] * n
        u_out = [0.0] * n
        u = 0.0
        if p.real and p.order == 3:
            a1, a2, a3 = p.a
            b1, b2, b3 = p.b
            x1, x2, x3 = p.x
            for k in range(n):
                y = x1 + x2 + x3 + D * u
                f = y if y > 0.0 else 0.0
                fm = f + nz[k]
                u = command(ref[k], fm)
                v = u if u > lo else lo
                x1 = a1 * x1 + b1 * v
                x2 = a2 * x2 + b2 * v
                x3 = a3 * x3 + b3 * v
                if x1 + x2 + x3 + D * v < 0.0:  # the one reset rule (as in step)
                    x1 = x2 = x3 = 0.0
                f_out[k] = f
                fm_out[k] = fm
                u_out[k] = u
            p.x = [x1, x2, x3]
        else:
            for k in range(n):
                y = p.output(u)
                f = y if y > 0.0 else 0.0
                fm = f + nz[k]
                u = command(ref[k], fm)
                v = u if u > lo else lo
                p.update(v)
                if p.output(v) < 0.0:
                    p.reset()
                f_out[k] = f
                fm_out[k] = fm
                u_out[k] = u
        self.force = max(p.output(u), 0.0)
        return f_out, fm_out, u_out
