"""The closed MRR loop of thesis Fig. 6.6, as blocks driven by a time-varying path speed.

Blocks (each a plain object with no hidden coupling, testable alone):

* MRR law (:class:`~robosand.control.MrrLaw`): depth per pass and v_l -> f_ref, at the
  orbit speed the rpm model gives at f_ref (Eq. 3.19 x pad area, 5.2);
* force controller (:class:`~robosand.control.ForceController`): f_ref, measured f -> d;
* plant (:class:`~robosand.lti.SeriesElasticContact`): d -> f, the SEA arm (5.1) pressing on the
  part, one-sided;
* F/T sensor: f -> f + noise;
* sander: f -> omega_m (the rpm model, 5.2).

:func:`run_force_loop` steps controller and contact in one tight loop of Python floats
(:meth:`~robosand.lti.SeriesElasticContact.drive`, the plant in modal form: a few multiply-adds
per step). :func:`simulate_mrr` is Figs. 6.7-6.8;
:func:`simulate_stroke` is the thesis's stroke under these dynamics (Figs. 7.1-7.5), which
``robosand simulate stroke`` runs without ``--ideal``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .config import Config
from .control import ForceController, MrrLaw
from .control.design import Design, design_controller
from .lti import DiscretePlant, SeriesElasticContact, series_elastic_tf
from .model import depth_per_pass
from . import scenarios
from .rpm import RpmModel


def run_force_loop(controller: ForceController, plant: DiscretePlant | SeriesElasticContact, f_ref, noise=None,
                   f0: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step controller and plant once per sample of ``f_ref`` (both at ``controller.dt``).

    Parameters
    ----------
    controller : ForceController
        Its ``step`` is called once per sample (the same code as the runtime loop).
    plant : DiscretePlant or SeriesElasticContact
        Sampled at the controller's period; a bare plant is pressed on the part through the
        one-sided contact (:class:`~robosand.lti.SeriesElasticContact`). Reset here to rest
        at ``f0``.
    f_ref : array_like
        Force reference per sample (N).
    noise : array_like, optional
        F/T sensor noise per sample (N), added to the measured force.
    f0 : float, optional
        Initial force (N), the plant at rest there (default ``f_ref[0]``); the controller's
        integrator starts at zero.

    Returns
    -------
    force, force_measured, d : ndarray
    """
    contact = plant if isinstance(plant, SeriesElasticContact) else SeriesElasticContact(plant)
    f_ref = np.asarray(f_ref, dtype=float)
    if f0 is None:
        f0 = float(f_ref[0]) if f_ref.size else 0.0
    contact.reset(f0)
    controller.reset()
    f, fm, d = contact.drive(controller.step, f_ref, noise)
    return np.array(f), np.array(fm), np.array(d)


def plant_tf(cfg: Config, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the plant G of config section ``plant`` (thesis 5.1), times ``scale``."""
    p = cfg.plant
    return series_elastic_tf(scale * p.stiffness, (p.tau_1, p.tau_2, p.tau_3))


@functools.lru_cache(maxsize=16)
def _design_for(num: tuple, den: tuple, settling: float, band: float, scales: tuple) -> Design:
    return design_controller(np.array(num), np.array(den), settling=settling, band=band, scales=scales)


def twin_design(cfg: Config) -> Design:
    """The FF + PI design (6.1) on the twin's plant from ``cfg`` (cached per plant)."""
    num, den = plant_tf(cfg)
    c = cfg.controller
    return _design_for(tuple(num.tolist()), tuple(den.tolist()), c.settling_target, c.settling_band,
                       tuple(c.scales))


@dataclass
class LoopResult:
    """A closed-loop run (Fig. 6.7): all arrays at the control rate."""

    t: np.ndarray
    v_l: np.ndarray
    f_ref: np.ndarray
    force: np.ndarray
    force_measured: np.ndarray
    d: np.ndarray
    omega_m: np.ndarray
    depth_ref: float | None = None

    def depth_per_pass(self, cfg: Config, exact: bool = False) -> np.ndarray:
        """The depth per pass the loop achieves (Eq. 3.18 / 3.16), Fig. 6.8."""
        sd = cfg.sander
        return depth_per_pass(self.force, self.v_l, self.omega_m, cfg.material.k_p, sd.pad_radius, sd.eccentricity,
                              exact=exact)


def _parts(cfg: Config, design: Design | None, rpm_model: RpmModel | None, plant_scale: float):
    c = cfg.controller
    design = twin_design(cfg) if design is None else design
    rpm_model = RpmModel.from_config(cfg) if rpm_model is None else rpm_model
    dt = 1.0 / c.rate
    ctrl = design.controller(dt, d_min=c.d_min, d_max=c.d_max)
    plant = SeriesElasticContact(DiscretePlant(*plant_tf(cfg, plant_scale), dt))
    return design, rpm_model, ctrl, plant, dt


def simulate_loop(cfg: Config, t, v_l, f_ref, *, design: Design | None = None, rpm_model: RpmModel | None = None,
                  true_rpm: RpmModel | None = None, noise: float | None = None, seed: int = 0,
                  plant_scale: float = 1.0) -> LoopResult:
    """Run the force loop on a force reference sampled at times ``t``; resampled to the control rate.

    The plant is the twin's true plant (``plant_scale`` times it); the gains are ``design``
    (default: designed on the twin's plant); the orbit speed is the sander's at the true
    force (``true_rpm``, default the twin's sander).
    """
    design, rpm_model, ctrl, plant, dt = _parts(cfg, design, rpm_model, plant_scale)
    t = np.asarray(t, dtype=float)
    tc = np.arange(0.0, t[-1] + 0.5 * dt, dt) if t.size > 1 else t
    same = tc.size == t.size and np.allclose(tc, t, atol=1e-9, rtol=0)
    fr = np.asarray(f_ref, dtype=float) if same else np.interp(tc, t, f_ref)
    vl = np.asarray(v_l, dtype=float) if same else np.interp(tc, t, v_l)
    sigma = cfg.plant.ft_noise if noise is None else noise
    nz = sigma * np.random.default_rng(seed).standard_normal(tc.size) if sigma > 0 else None
    f, fm, d = run_force_loop(ctrl, plant, fr, nz)
    true_rpm = RpmModel.from_config(cfg) if true_rpm is None else true_rpm
    omega = np.maximum(true_rpm.omega(np.maximum(f, 0.0)), 0.0)
    return LoopResult(tc, vl, fr, f, fm, d, omega)


def simulate_mrr(cfg: Config, t, v_l, depth: float | None = None, *, rpm_model: RpmModel | None = None,
                 design: Design | None = None, **kw) -> LoopResult:
    """Fig. 6.6: constant depth per pass along a path with speed ``v_l(t)`` (Figs. 6.7-6.8)."""
    rpm_model = RpmModel.from_config(cfg) if rpm_model is None else rpm_model
    h = cfg.stroke.depth if depth is None else depth
    sd = cfg.sander
    law = MrrLaw(rpm_model, cfg.material.k_p, sd.pad_radius, sd.eccentricity, cfg.controller.f_max)
    f_ref = law.force(h, v_l)
    r = simulate_loop(cfg, t, v_l, f_ref, design=design, rpm_model=rpm_model, **kw)
    r.depth_ref = h
    return r


def stroke_closed_loop(cfg: Config, path, mode: str, f_ref_ideal, depth):
    """The dynamics of :func:`simulate_stroke`: the ``closed_loop`` of :func:`robosand.scenarios.simulate_stroke`.

    Constant force: the loop tracks the constant reference. Constant MRR: the reference is
    the MRR law at the rpm model (not Eq. 3.19 at the nominal rpm). Returns
    ``(force, omega_m, f_ref)`` at the path's samples.
    """
    if mode == "constant-mrr":
        r = simulate_mrr(cfg, path.t, path.v_l, depth)
    else:
        r = simulate_loop(cfg, path.t, path.v_l, f_ref_ideal)
    if r.t.size == path.t.size:
        return r.force, r.omega_m, r.f_ref
    return (np.interp(path.t, r.t, r.force), np.interp(path.t, r.t, r.omega_m), np.interp(path.t, r.t, r.f_ref))


def simulate_stroke(cfg: Config, mode: str, **kw) -> "scenarios.StrokeResult":
    """The thesis's stroke (:func:`robosand.scenarios.simulate_stroke`) under the closed force loop of Fig. 6.6."""
    return scenarios.simulate_stroke(cfg, mode, ideal=False, closed_loop=stroke_closed_loop, **kw)
