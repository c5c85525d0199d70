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
from .control.design import Design
from .lti import DiscretePlant, SeriesElasticContact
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


@dataclass(frozen=True)
class CellModel:
    """A cell's force dynamics as a simulation steps them: the plant G (5.1) the pad presses
    through (``num``, ``den``, highest power first), the sander's rpm line (5.2), the k_p that
    removes material (4.4) and the F/T sensor's noise (N, 1 sigma).

    :func:`knowledge_cell` is the stack's model of its cell (from the profile, or the thesis's
    values); the application builds the twin's own from the twin's truth."""

    num: tuple
    den: tuple
    rpm: RpmModel
    k_p: float
    ft_noise: float

    def contact(self, dt: float, scale: float = 1.0) -> SeriesElasticContact:
        """G (times ``scale``) sampled at ``dt``, pressed on the part through the one-sided contact."""
        return SeriesElasticContact(DiscretePlant(scale * np.asarray(self.num, dtype=float),
                                                  np.asarray(self.den, dtype=float), dt))


def knowledge_cell(know, cfg: Config) -> CellModel:
    """The stack's model of its cell: the profile's (or the thesis's) plant, rpm line and k_p, and the
    F/T noise figure of the stack's own configuration (``controller.ft_noise``).

    The plant is the profile's poles and DC gain without its zeros: the series-elastic arm of 5.1 is
    all-pole, and the zeros an ARX(3,3) fit leaves are weakly excited and can lie in the right half
    plane, whose inverse response the one-sided contact would clamp (measured: a model that never
    loads the pad, 0.03 N/s)."""
    den = np.asarray(know.plant_den, dtype=float)
    num = (float(know.plant_dc_gain * den[-1]),)  # the same DC gain (Eq. 6.1's K_ff unchanged)
    return CellModel(num, tuple(den.tolist()), know.rpm, know.k_p, cfg.controller.ft_noise)


@functools.lru_cache(maxsize=32)
def _design_of(num: tuple, den: tuple, k_ff: float, k_p_gain: float, k_i_gain: float, band: float) -> Design:
    from .control.design import fast_step_metrics

    # Fig. 6.2: f / f_ref = (K_ff + C) G / (1 + C G), C = K_P + K_I / s, G = N / D (numpy: no python-control
    # import on the run's path): ((K_ff + K_P) s + K_I) N / (s D + (K_P s + K_I) N)
    N, D = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    cl_num = np.polymul([k_ff + k_p_gain, k_i_gain], N)
    sD = np.polymul([1.0, 0.0], D)
    cl_den = np.polyadd(sD, np.polymul([k_p_gain, k_i_gain], N))
    if k_i_gain == 0.0:  # the factor s cancels
        cl_num, cl_den = np.polymul([k_ff + k_p_gain], N), np.polyadd(D, k_p_gain * N)
    ts, os_ = fast_step_metrics(cl_num, cl_den, band=band)[:2]
    nan = float("nan")
    return Design(k_ff, k_p_gain, k_i_gain, band, float(ts), float(os_), nan, nan, nan,
                  plant={"num": list(num), "den": list(den)})


def knowledge_design(know, cfg: Config) -> Design:
    """The FF + PI controller the stack knows (6.1): the profile's K_ff, K_P, K_I on the profile's plant
    (or the thesis's K_P = 18, K_I = 15 on the nominal plant), with its predicted settling time."""
    return _design_of(tuple(float(x) for x in know.plant_num), tuple(float(x) for x in know.plant_den),
                      float(know.k_ff), float(know.k_p_gain), float(know.k_i_gain), cfg.controller.settling_band)


def _know(cfg: Config, know):
    from .profile import knowledge

    return knowledge(None, cfg) if know is None else know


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

    k_p: float | None = None  # the k_p that removed (the cell's)

    def depth_per_pass(self, cfg: Config, exact: bool = False) -> np.ndarray:
        """The depth per pass the loop achieves (Eq. 3.18 / 3.16), Fig. 6.8, at the cell's k_p."""
        sd = cfg.sander
        k_p = cfg.material.k_p if self.k_p is None else self.k_p
        return depth_per_pass(self.force, self.v_l, self.omega_m, k_p, sd.pad_radius, sd.eccentricity, exact=exact)


def simulate_loop(cfg: Config, t, v_l, f_ref, *, know=None, cell: CellModel | None = None,
                  design: Design | None = None, true_rpm: RpmModel | None = None, noise: float | None = None,
                  seed: int = 0, plant_scale: float = 1.0) -> LoopResult:
    """Run the force loop on a force reference sampled at times ``t``; resampled to the control rate.

    The controller is ``design`` (default: the stack's knowledge ``know``, the thesis's values
    without one, :func:`knowledge_design`); the loop closes on ``cell`` (``plant_scale`` times its
    plant; default the stack's own model of the cell, :func:`knowledge_cell`), whose sander turns
    at the actual force (``true_rpm`` overrides it) and whose F/T sensor adds ``noise``.
    """
    c = cfg.controller
    know = _know(cfg, know)
    design = knowledge_design(know, cfg) if design is None else design
    cell = knowledge_cell(know, cfg) if cell is None else cell
    dt = 1.0 / c.rate
    ctrl = design.controller(dt, d_min=c.d_min, d_max=c.d_max)
    plant = cell.contact(dt, plant_scale)
    t = np.asarray(t, dtype=float)
    tc = np.arange(0.0, t[-1] + 0.5 * dt, dt) if t.size > 1 else t
    same = tc.size == t.size and np.allclose(tc, t, atol=1e-9, rtol=0)
    fr = np.asarray(f_ref, dtype=float) if same else np.interp(tc, t, f_ref)
    vl = np.asarray(v_l, dtype=float) if same else np.interp(tc, t, v_l)
    sigma = cell.ft_noise if noise is None else noise
    nz = sigma * np.random.default_rng(seed).standard_normal(tc.size) if sigma > 0 else None
    f, fm, d = run_force_loop(ctrl, plant, fr, nz)
    true_rpm = cell.rpm if true_rpm is None else true_rpm
    omega = np.maximum(true_rpm.omega(np.maximum(f, 0.0)), 0.0)
    return LoopResult(tc, vl, fr, f, fm, d, omega, k_p=cell.k_p)


def simulate_mrr(cfg: Config, t, v_l, depth: float | None = None, *, know=None, rpm_model: RpmModel | None = None,
                 **kw) -> LoopResult:
    """Fig. 6.6: constant depth per pass along a path with speed ``v_l(t)`` (Figs. 6.7-6.8).

    The MRR law plans with the stack's knowledge (its k_p and rpm model, or ``rpm_model``); the loop
    runs as :func:`simulate_loop` (on ``cell=`` the twin's, where the caller simulates the twin)."""
    know = _know(cfg, know)
    rpm_model = know.rpm if rpm_model is None else rpm_model
    h = cfg.stroke.depth if depth is None else depth
    sd = cfg.sander
    law = MrrLaw(rpm_model, know.k_p, sd.pad_radius, sd.eccentricity, cfg.controller.f_max)
    f_ref = law.force(h, v_l)
    r = simulate_loop(cfg, t, v_l, f_ref, know=know, **kw)
    r.depth_ref = h
    return r


def stroke_closed_loop(cfg: Config, path, mode: str, f_ref_ideal, depth, *, know=None, cell=None):
    """The dynamics of :func:`simulate_stroke`: the ``closed_loop`` of :func:`robosand.scenarios.simulate_stroke`.

    Constant force: the loop tracks the constant reference. Constant MRR: the reference is
    the MRR law at the rpm model (not Eq. 3.19 at the nominal rpm). Returns
    ``(force, omega_m, f_ref)`` at the path's samples.
    """
    if mode == "constant-mrr":
        r = simulate_mrr(cfg, path.t, path.v_l, depth, know=know, cell=cell)
    else:
        r = simulate_loop(cfg, path.t, path.v_l, f_ref_ideal, know=know, cell=cell)
    if r.t.size == path.t.size:
        return r.force, r.omega_m, r.f_ref
    return (np.interp(path.t, r.t, r.force), np.interp(path.t, r.t, r.omega_m), np.interp(path.t, r.t, r.f_ref))


def simulate_stroke(cfg: Config, mode: str, *, know=None, cell: CellModel | None = None,
                    **kw) -> "scenarios.StrokeResult":
    """The thesis's stroke (:func:`robosand.scenarios.simulate_stroke`) under the closed force loop of Fig. 6.6.

    The laws plan with the stack's knowledge ``know``; the loop closes on ``cell`` and its k_p removes
    (default: the stack's own model of the cell)."""
    know = _know(cfg, know)
    cell = knowledge_cell(know, cfg) if cell is None else cell
    loop = functools.partial(stroke_closed_loop, know=know, cell=cell)
    return scenarios.simulate_stroke(cfg, mode, ideal=False, closed_loop=loop, k_p_plan=know.k_p,
                                     k_p_removal=cell.k_p, **kw)
