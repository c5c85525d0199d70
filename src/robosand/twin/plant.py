"""The twin's series-elastic arm: push depth d (m) -> normal force f (N) (thesis 5.1), and its data.

The plant is ``G(s) = k / ((tau_1 s + 1)(tau_2 s + 1)(tau_3 s + 1))`` (config section
``plant``; the values are illustrative, the thesis shows G only through plots). Pushing the
goal location deeper changes the preload of the series elastic actuators; the slow pole is
that preload building up, the fast ones the joint servos.

:meth:`SeaPlant.discrete` samples it as a :class:`~robosand.lti.DiscretePlant` (modal form, a few
multiply-adds a step) and :meth:`SeaPlant.contact` wraps that in the one-sided series-elastic
contact (:class:`~robosand.lti.SeriesElasticContact`) that the twin backend, the closed-loop
simulation and the map-aware law's loop model step at the control rate.

:class:`TwinArm` is the whole push path of the twin, outside the models' class: the gantry's z
position servo (fast, first order, with the Coulomb friction of its bearing as a stick band), a
transport delay, the series-elastic arm (G: the motors building the springs' preload, slow) and
the pad's own compliance (the twin's Winkler modulus, :mod:`robosand.contact`), all in series and
one-sided. The motors build the springs' preload slowly (G), but the springs extend only over
their stroke (``[twin.plant] sea_travel``): the pad's face can trail the commanded face by at most
that much, and the pad carries no more than its compression's force there. Within the controller's
push range the stroke never runs out (the thesis's slow plant); a lift beyond it (the retract:
gantry z up by more than the stroke) unloads the part as fast as the z servo moves, whatever the
slow pole is doing. The same physics feeds the twin backend and the frequency sweep.

Data generators (``robosand twin sweep | rpm-log | normalization``):
:func:`sweep_data` (Fig. 5.1), :func:`rpm_log_data` (Fig. 5.3), :func:`normalization_data`
(Fig. 6.9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..lti import DiscretePlant, SeriesElasticContact


def plant_coefficients(cfg: Config, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the twin's plant G(s), highest power first, times ``scale``."""
    from ..lti import series_elastic_tf

    p = cfg.twin.plant
    return series_elastic_tf(scale * p.stiffness, (p.tau_1, p.tau_2, p.tau_3))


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
        """G sampled with a zero-order hold at ``dt``."""
        return DiscretePlant(self.num, self.den, dt)

    def contact(self, dt: float) -> SeriesElasticContact:
        """The arm pressing on a part at ``dt``: G driven by the penetration, one-sided."""
        return SeriesElasticContact(self.discrete(dt))


class TwinArm:
    """Gantry z servo + transport delay + series-elastic arm + pad, in series, one-sided (see the module).

    :meth:`step` takes the commanded penetration along the normal (m: how far the commanded pad face
    lies inside the part) and returns the contact force (N) at the step's start; :attr:`lag` is the
    gantry's position error (m, along the normal, positive when the axis trails a push), which the
    twin backend adds to the pad's actual place.
    """

    def __init__(self, cfg: Config, dt: float, scale: float = 1.0):
        from ..contact.pad import flat_approach

        p, s = cfg.twin.plant, cfg.twin.sander
        self.dt = float(dt)
        self.contact = SeaPlant(cfg, scale).contact(dt)  # the SEA preload: G (5.1), one-sided
        self.plant = self.contact.plant
        self.n_delay = max(int(round(float(p.delay) / self.dt)), 0)
        self._buf = [0.0] * self.n_delay
        self._i = 0
        self.a_servo = math.exp(-self.dt / float(p.gantry_tau)) if p.gantry_tau > 0 else 0.0
        self.stick = float(p.z_friction) / float(p.z_servo_stiffness)  # the bearing's stick band (m)
        # the pad's stiffness in full contact on a flat part: F = k pi R^2 delta (robosand.contact)
        self.k_pad = 1.0 / flat_approach(1.0, float(s.pad_stiffness), float(cfg.sander.pad_radius))
        self.travel = float(p.sea_travel)
        self.lag = 0.0
        self.force = 0.0
        self.pen = -1.0

    def reset(self, force: float = 0.0, penetration: float | None = None) -> None:
        """At rest pressing with ``force`` (N), the axis settled; or off the part."""
        self.contact.reset(force)
        f = self.contact.force
        pen = f / self.plant.dc_gain if penetration is None else float(penetration)
        self._buf = [pen] * self.n_delay
        self.lag = 0.0
        self.force = f
        self.pen = pen

    def step(self, pen_cmd: float) -> float:
        """One step with the commanded penetration ``pen_cmd`` (m); the force (N, >= 0) at its start."""
        # the z servo: the axis follows the command with its time constant, except inside the stick band
        # of its bearing's Coulomb friction, where it stays put
        lag = self.lag
        if lag > self.stick or lag < -self.stick:
            lag = self.a_servo * lag + (1.0 - self.a_servo) * (self.stick if lag > 0.0 else -self.stick)
            self.lag = lag
        pen = pen_cmd - lag  # what the pad's face really lies inside the part
        self.pen = pen
        # the transport delay from the joint command to the motors' preload
        if self.n_delay:
            u = self._buf[self._i]
            self._buf[self._i] = pen
            self._i = (self._i + 1) % self.n_delay
        else:
            u = pen
        f_sea = self.contact.step(u)
        reach = pen + self.travel  # how deep the pad's face can be, the springs fully extended
        cap = self.k_pad * reach if reach > 0.0 else 0.0
        if f_sea > cap:
            # the springs are at the end of their stroke: the pad carries its compression's force only
            f = cap
            self.contact.reset(cap)
        else:
            f = f_sea
        self.force = f
        return f

    def command_moved(self, dz: float) -> None:
        """The commanded pad face moved ``dz`` (m) along the normal, outwards positive: the axis trails it."""
        self.lag -= dz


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
    arm = TwinArm(cfg, 1.0 / fs, scale)
    arm.reset(penetration=p.sweep_offset, force=p.sweep_offset * arm.plant.dc_gain)
    f = np.empty(n)
    prev = p.sweep_offset
    for k in range(n):
        arm.command_moved(prev - float(d[k]))  # a deeper push moves the commanded face inwards
        prev = float(d[k])
        f[k] = arm.step(prev)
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
    """Angle offsets that re-normalize the sander at a range of forces (6.3): the ones that undo the
    arm's deflection there (:class:`robosand.twin.tilt.PadDeflection`), plus the operator's scatter."""
    from .tilt import PadDeflection

    ident = cfg.identification
    n = ident.norm_points if points is None else points
    sigma = cfg.twin.normalization.scatter if noise is None else noise
    f = np.linspace(ident.norm_force_min, ident.norm_force_max, n)
    ax, ay = PadDeflection(cfg).offsets(f)
    ax = ax + sigma * rng.standard_normal(n)
    ay = ay + sigma * rng.standard_normal(n)
    return NormalizationData(f, ax, ay)
