"""The target modes run over a scenario (:mod:`.scenarios`) through the tick loop.

Every mode runs through the same tick loop at the cell's rate: each tick the force
law (a :class:`~robosand.control.laws.ForceLaw`, built before the loop) picks a reference from
the pad's state, the :class:`~.forceloop.ForceLoop`
turns it into an actual force and orbit speed, and the removal of that tick is
what the actual force did. The same actuator limits (``max_force``, ``force_rate``)
apply to every mode. The final map of every mode is the batch
:func:`~robosand.removal.removal_map` of the actual forces (the map-aware law's own
incremental map equals it to round-off).

How the constant laws are set, as a sensible operator would: both are planned on
the ideal loop, where the map is linear in the setting, so a unit run scales
exactly. *Constant force*: the least force that takes the peak off, i.e. whose
removal reaches the target's maximum over the target's peak (the cells within 2 %
of its maximum). *Constant MRR* (:class:`~robosand.control.laws.ConstantMrrLaw`, the operator loop's
law: Eq. 3.19 x pad area at the orbit speed the rpm model gives at that force, 5.2): the depth
per pass whose removal after all the passes reaches the target's maximum over the same cells.

On a curved part (``surface``, ``pad_stiffness``: the stack's knowledge of the part's shape and of its
pad) the laws plan with contact footprints (:mod:`robosand.contact`): the constant settings from
contact maps (a fixed point, the map being non-linear in the force in partial contact), the map-aware
law's estimate and field from the footprints, the optimums from footprints linearized around their
planned force. The cell removes with ``removal_surface`` and ``removal_pad_stiffness`` (its truth;
default the stack's), and the optimums, which know the truth, plan with those.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..errors import InputError, option_name, require_positive
from ..control.laws import MODES as LAW_MODES, ConstantForceLaw, ConstantMrrLaw, ForceLaw, LawInput
from ..removal import Grid, removal_map
from .forceloop import ForceLoop, IdealForceLoop, measure_response
from .law import MapAwareLaw
from .optimum import optimum_forces, slew_limited_optimum
from .maps import TargetMap
from .paths import Path
from .scenarios import TargetScenario, plan_forecast, swept_cells

__all__ = ["MODES", "IDEAL_MODES", "make_law", "TargetResult", "run_mode", "run_modes", "target_metrics", "make_loop",
           "path_metrics", "mean_contact_area"]

MODES = LAW_MODES + ("optimum", "optimum-loop")  # the force laws, then the two yardsticks
IDEAL_MODES = MODES[:4]  # "all" with --ideal (where optimum-loop is the optimum)
PEAK_FRACTION = 0.98  # "the peak": cells within 2 % of the target's maximum



@dataclass
class TargetResult:
    """One mode on one scenario: the map, the forces and the metrics."""

    mode: str
    ideal: bool
    depth: np.ndarray
    force: np.ndarray
    force_ref: np.ndarray
    omega: np.ndarray
    metrics: dict
    elapsed_s: float
    info: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"mode": self.mode, "ideal": self.ideal, "metrics": self.metrics, "elapsed_s": self.elapsed_s,
                "info": self.info}


def path_metrics(cfg: Config, grid: Grid, target: np.ndarray, depth: np.ndarray, t, xy, force, *,
                 optimum: bool = False, max_force: float | None = None, exact: bool = True) -> dict:
    """The target metrics of a run (e.g. the live loop's) over the cells its path swept.

    ``t``, ``xy``: the pad centre while in contact, one contiguous span; ``force``: the force over
    it (for ``max_force_n``). With ``optimum``, also the non-causal optimum on that same path
    (:func:`~.optimum.optimum_forces`, seconds of work) and ``rms_over_optimum``.
    """
    path = Path(np.asarray(t, dtype=float), np.asarray(xy, dtype=float), "run")
    swept = swept_cells(grid, path.t, path.xy, cfg)
    m = target_metrics(depth, target, swept, force)
    if optimum and path.t.size > 1:
        sc = TargetScenario("run", grid, path, TargetMap(grid, np.asarray(target, dtype=float)), swept)
        ref = run_mode(cfg, sc, "optimum", max_force=max_force, exact=exact).metrics["rms_error_m"]
        m["optimum_rms_error_m"] = ref
        m["rms_over_optimum"] = m["rms_error_m"] / ref if ref > 0 else math.nan
    return m


def target_metrics(depth: np.ndarray, target: np.ndarray, swept: np.ndarray, force) -> dict:
    """RMS error, target left, over-sand (over the swept cells) and the largest force."""
    e = (depth - target)[swept]
    return {"rms_error_m": float(np.sqrt(np.mean(e * e))) if e.size else 0.0,
            "residual_max_m": float(max(-e.min(), 0.0)) if e.size else 0.0,
            "oversand_max_m": float(max(e.max(), 0.0)) if e.size else 0.0,
            "max_force_n": float(np.max(force)) if np.size(force) else 0.0}


def make_loop(cfg: Config, ideal: bool, dt: float, know=None) -> ForceLoop:
    """The ideal loop (``--ideal``) or the stack's model of its closed force loop (Fig. 6.6), from its
    knowledge ``know`` (default the thesis's values); a caller simulating a cell passes that cell's loop."""
    if ideal:
        return IdealForceLoop(cfg.sander.orbit_speed)
    from .forceloop import ClosedForceLoop

    return ClosedForceLoop.from_knowledge(cfg, know, dt)


def _peak_scale(sc: TargetScenario, unit_depth: np.ndarray) -> float:
    """The setting (per unit) whose map reaches the target's maximum over the target's peak."""
    T = sc.target.depth
    peak = T >= PEAK_FRACTION * T.max()
    reach = float(unit_depth[peak].max())
    return T.max() / reach if reach > 0 else 0.0


def _plan(cfg: Config, sc: TargetScenario, mode: str, mrr, exact: bool, k_p: float, surface=None,
          pad_stiffness=None) -> float:
    """The constant law's setting (force N, or depth per pass m) that takes the peak off on the ideal loop,
    planned with the stack's ``k_p`` (and its ``surface``: contact maps, then a fixed point for both laws)."""
    sd = cfg.sander
    p = sc.path

    def unit_map(setting, flat: bool = False):
        if mode == "constant-force":
            f = setting
        elif hasattr(mrr, "force_at"):  # on a curved part: C.1 inverted where the pad is and along its motion
            vel = np.vstack([p.velocity, np.zeros((1, 2))])
            f = (mrr.flat.force(setting, np.hypot(*vel.T)) if flat else
                 mrr.force_at(setting, np.hypot(*vel.T), p.xy[:, 0], p.xy[:, 1], vel[:, 0], vel[:, 1]))
        else:  # the MRR law's forces along the path (Eq. 3.19 x area at the rpm model's orbit speed)
            f = mrr.force(setting, np.append(np.hypot(*p.velocity.T), 0.0))
        if surface is None or flat:
            return removal_map(sc.grid, p.t, p.xy, f, sd.orbit_speed, k_p, sd.pad_radius, sd.eccentricity,
                               exact=exact)
        return removal_map(sc.grid, p.t, p.xy, f, sd.orbit_speed, k_p, sd.pad_radius, sd.eccentricity, exact=exact,
                           surface=surface, pad_stiffness=pad_stiffness)

    def fixed_point(x: float, tol: float) -> float:
        # scale the setting until the map's maximum is the target's peak; on a curved part the reach is taken as
        # a power of the setting, its exponent from the last two maps (a secant in logs: partial contact's is
        # about 3/4; 1 where the last two reached alike, as where the force bound holds the peak)
        prev, alpha = None, 1.0
        for _ in range(8):
            k = _peak_scale(sc, unit_map(x))
            if surface is not None and prev is not None and k > 0 and x != prev[0]:
                a = -math.log(k / prev[1]) / math.log(x / prev[0])  # d log(reach) / d log(setting)
                alpha = a if 0.25 <= a <= 4.0 else 1.0
            prev = (x, k)
            x *= k if k == 0.0 else k ** (1.0 / alpha)
            if abs(k - 1.0) < tol or k == 0.0:
                break
        return x

    if mode == "constant-force" and surface is None:  # the map is linear in the force: one unit run scales exactly
        return _peak_scale(sc, unit_map(1.0))
    if mode == "constant-force":  # in partial contact it is not: the same fixed point as the MRR law's
        return fixed_point(_peak_scale(sc, unit_map(1.0)), 1e-6)
    # the MRR law's force is c / (a + b f) (5.2): nearly linear in the depth; a few fixed-point steps
    # of the scaling reach the target's maximum over its peak (to 1e-9); on a curved part from the flat pad's
    # setting (its maps are quick)
    x0 = 1e-6 if surface is None else 1e-6 * _peak_scale(sc, unit_map(1e-6, flat=True))
    return fixed_point(x0, 1e-9)


def make_law(cfg: Config, sc: TargetScenario, mode: str, loop: ForceLoop, *, max_force: float, dt: float,
             share: float | None = None, tolerance: float | None = None, exact: bool = True,
             law_kw: dict | None = None, know=None, model_loop: ForceLoop | None = None, surface=None,
             pad_stiffness: float | None = None) -> tuple[ForceLaw, dict]:
    """The force law of ``mode`` for a scenario (:mod:`robosand.control.laws`), and what was set for it.

    The laws plan with the stack's knowledge ``know`` (its k_p and rpm model; default the thesis's
    values); the map-aware law measures ``model_loop`` (the stack's model of its loop; default ``loop``).

    Constant force and constant MRR are set to take the target's peak off on the ideal loop
    (module docstring); the map-aware law gets the scenario's forecast and what ``loop`` can follow.
    """
    from ..control import MrrLaw
    from ..profile import knowledge

    tc, sd = cfg.target, cfg.sander
    know = knowledge(None, cfg) if know is None else know
    if mode == "map-aware":
        resp = measure_response(loop if model_loop is None else model_loop, max_force, dt)  # what the loop can follow: lag, rise and fall rates
        handed = _handed_law(cfg, sc, resp, max_force=max_force, tolerance=tolerance, share=share, exact=exact,
                             law_kw=law_kw, k_p=know.k_p, surface=surface)
        if handed is not None:  # the law plan_coverages planned for the chosen count: the same law, planned once
            return handed, {"tau_s": resp.lag, "slew_limited": resp.limited}
        forecast = sc.forecast
        if sc.path.kind == "raster" and forecast is not None:  # the plan's time on its lanes, where the field is read
            forecast = plan_forecast(sc.grid, sc.path.info, moves=surface is None)
        law = MapAwareLaw.from_config(cfg, sc.target, forecast=forecast, response=resp, plan_speed=sc.plan_speed,
                                      max_force=max_force, tolerance=tolerance, share=share, exact=exact,
                                      k_p=know.k_p, surface=surface, pad_stiffness=pad_stiffness, **(law_kw or {}))
        return law, {"tau_s": resp.lag, "slew_limited": resp.limited}
    if mode == "constant-force":
        setting = _plan(cfg, sc, mode, None, exact, know.k_p, surface, pad_stiffness)
        return ConstantForceLaw(setting, max_force=max_force, force_rate=tc.force_rate), {"force_n": setting}
    if surface is None:
        mrr = MrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, f_max=max_force)
    else:  # the contact-aware depth per pass (C.1) over the stack's surface, where the path runs
        from ..contact.mrr import SurfaceMrrLaw

        xy = sc.path.xy
        mrr = SurfaceMrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, pad_stiffness, surface,
                            tuple(float(v) for v in (xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max())),
                            max_force)
    setting = _plan(cfg, sc, mode, mrr, exact, know.k_p, surface, pad_stiffness)
    return (ConstantMrrLaw(mrr, setting, max_force=max_force, force_rate=tc.force_rate),
            {"depth_per_pass_m": setting})


def _effective_response(r):
    """What a :class:`~.law.MapAwareLaw` keeps of a loop response: the slew limits (None when not limited), the lag."""
    return (None, 0.0) if r is None else (r if r.limited else None, float(r.lag))


def _handed_law(cfg: Config, sc: TargetScenario, resp, *, max_force: float, tolerance, share, exact: bool, law_kw,
                k_p: float, surface) -> ForceLaw | None:
    """The map-aware law :func:`.scenarios.plan_coverages` planned for the scenario's chosen count
    (``sc.plan_law``), where it is the law :func:`make_law` would build here (the same configuration, target,
    grid, plan, loop response, force bound, k_p and law parameters); taken once (the run spends it). None otherwise."""
    h = sc.plan_law
    if not h or h.get("law") is None or surface is not None or sc.path.kind != "raster" or law_kw:
        return None
    if h["cfg"] is not cfg or h["target"] is not sc.target or h["grid"] is not sc.grid or not exact:
        return None
    if tolerance not in (None, cfg.target.tolerance) or share not in (None, cfg.target.share):
        return None
    i, p = sc.path.info, h["plan"]
    if (tuple(map(float, i["center"])) != tuple(map(float, p["center"])) or
            any(float(i[k]) != float(p[k]) for k in ("half", "lane", "speed")) or int(i["coverages"]) != p["coverages"]):
        return None
    if float(max_force) != float(h["max_force"]) or float(k_p) != float(h["k_p"]) or sc.plan_speed != p["speed"]:
        return None
    (a, lag_a), (b, lag_b) = _effective_response(resp), _effective_response(h["response"])
    if lag_a != lag_b or (a is None) != (b is None):
        return None
    if a is not None and not all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("levels", "rise", "fall")):
        return None
    law, h["law"] = h["law"], None
    return law


def run_mode(cfg: Config, sc: TargetScenario, mode: str, *, ideal: bool = True, loop: ForceLoop | None = None,
             max_force: float | None = None, share: float | None = None, tolerance: float | None = None,
             exact: bool = True, law_kw: dict | None = None, names=None, know=None,
             model_loop: ForceLoop | None = None, k_p_removal: float | None = None, surface=None,
             pad_stiffness: float | None = None, removal_surface=None,
             removal_pad_stiffness: float | None = None, progress=None) -> TargetResult:
    """Run one force law on a scenario through the tick loop (or solve the optimum).

    The laws plan with the stack's knowledge ``know`` (default the thesis's values) and the map-aware
    law measures ``model_loop`` (default the stack's model of its loop); the run steps ``loop`` (a
    simulated cell's, default that same model) and ``k_p_removal`` (the cell's k_p, default the
    stack's) removes. The optimum knows the truth: it plans and removes at ``k_p_removal``.

    ``surface``, ``pad_stiffness``: the part's shape and the pad's modulus the laws plan with (None: the
    flat pad); ``removal_surface``, ``removal_pad_stiffness``: what the cell removes with (default the
    same), which the optimums plan with. Each result's metrics then include ``contact_area_m2``.

    The law is built before the loop (:func:`make_law`); the loop itself is the same for every
    law: :class:`~robosand.control.laws.LawInput` -> ``command`` -> the force loop -> ``record``.
    The map-aware law gets the scenario's coverage forecast (``sc.forecast``, from its plan, never
    its path; ``None`` gives the footprint choice); ``law_kw`` passes further
    :class:`~.law.MapAwareLaw` parameters; ``names`` maps a parameter (``mode``, ``max_force``) to what
    errors call it (:func:`robosand.errors.option_name`). ``progress(done, total)``, if given, hears
    the ticks done of ``total`` (about 200 times a run), or ``(0, None)`` before an optimum's solve.
    """
    if mode not in MODES:
        raise InputError(f"{option_name(names, 'mode')}: expected one of {', '.join(MODES)}, got {mode!r}")
    from ..profile import knowledge

    know = knowledge(None, cfg) if know is None else know
    tc, sd = cfg.target, cfg.sander
    k_p = know.k_p if k_p_removal is None else k_p_removal
    R, E = sd.pad_radius, sd.eccentricity
    fmax = tc.max_force if max_force is None else max_force
    require_positive(option_name(names, "max_force"), fmax)
    p = sc.path
    t0 = time.perf_counter()
    n = p.t.size
    r_surf = surface if removal_surface is None else removal_surface
    r_k = pad_stiffness if removal_pad_stiffness is None else removal_pad_stiffness
    if surface is not None and not (pad_stiffness is not None and pad_stiffness > 0 and math.isfinite(pad_stiffness)):
        raise InputError(f"{option_name(names, 'pad_stiffness')}: must be positive (Pa/m), got {pad_stiffness!r}")
    contact = {} if r_surf is None else {"surface": r_surf, "pad_stiffness": r_k}

    def final_map(f, om):
        return removal_map(sc.grid, p.t, p.xy, f, om, k_p, R, E, exact=exact, **contact)

    def metrics(d, f):
        m = target_metrics(d, sc.target.depth, sc.swept, f)
        if r_surf is not None:
            m["contact_area_m2"] = mean_contact_area(r_surf, r_k, p.t, p.xy, f, R)
        return m
    dts = np.diff(p.t)
    dt0 = float(np.median(dts))
    if mode in ("optimum", "optimum-loop"):
        if progress is not None:
            progress(0, None)  # a solve: no fraction to tell
        if mode == "optimum":
            f, info = optimum_forces(sc.grid, sc.target.depth, sc.swept, p.t, p.xy, sd.orbit_speed, k_p, R, E, fmax,
                                     tc.segment, exact=exact, **contact)
        else:  # the best the loop can deliver: its measured slew limits as constraints
            lp = loop if loop is not None else make_loop(cfg, ideal, dt0, know)
            resp = measure_response(lp, fmax, dt0)
            f, info = slew_limited_optimum(sc.grid, sc.target.depth, sc.swept, p.t, p.xy, sd.orbit_speed, k_p, R, E,
                                           fmax, resp, tc.segment, exact=exact, **contact)
            info["loop"] = type(lp).__name__
        om = np.full(n, sd.orbit_speed)
        d = final_map(f, om)
        return TargetResult(mode, True, d, f, f.copy(), om, metrics(d, f), time.perf_counter() - t0, info)
    if progress is not None:
        progress(0, n - 1)  # the law plans first
    loop = loop if loop is not None else make_loop(cfg, ideal, dt0, know)
    if model_loop is None and not ideal:
        model_loop = make_loop(cfg, False, dt0, know)
    law, info = make_law(cfg, sc, mode, loop, max_force=fmax, dt=dt0, share=share, tolerance=tolerance, exact=exact,
                         law_kw=law_kw, know=know, model_loop=model_loop, surface=surface, pad_stiffness=pad_stiffness)
    info = {"loop": type(loop).__name__, **info}
    vel = p.velocity
    speed = np.hypot(vel[:, 0], vel[:, 1])
    t_, xy, vx, vy, sp, dl = p.t.tolist(), p.xy.tolist(), vel[:, 0].tolist(), vel[:, 1].tolist(), speed.tolist(), \
        dts.tolist()
    f_now, w_now = 0.0, float(sd.orbit_speed)
    planned = (sc.plan_law is not None and isinstance(law, MapAwareLaw) and getattr(law.choice, "planned", False)
               and law.estimate.rho(w_now, sp[0]) == sc.plan_law["rho"])
    if not planned:  # (a law plan_coverages planned, untouched since, at the first tick's rho: its plan is this run's)
        law.reset()
    loop.reset()
    f_ref = np.zeros(n)
    f_act = np.zeros(n)
    om = np.zeros(n)
    tick = np.zeros(n - 1)
    clock = time.perf_counter
    every = max(1, (n - 1) // 200) if progress is not None else n
    for i in range(n - 1):
        if i % every == 0 and progress is not None:
            progress(i, n - 1)
        a = clock()
        s = LawInput(t_[i], dl[i], xy[i][0], xy[i][1], vx[i], vy[i], sp[i], 1.0, f_now, w_now, True)
        fr = law.command(s)
        f_now, w_now = loop.step(fr)
        law.record(s, f_now, w_now)
        tick[i] = clock() - a
        f_ref[i], f_act[i], om[i] = fr, f_now, w_now
    f_ref[-1], f_act[-1], om[-1] = f_ref[-2], f_act[-2], om[-2]
    if progress is not None:
        progress(n - 1, n - 1)
    d = final_map(f_act, om)
    info["tick_mean_s"] = float(tick.mean())
    info["tick_p99_s"] = float(np.quantile(tick, 0.99))
    if isinstance(law, MapAwareLaw):
        info["incremental_vs_batch_max_m"] = float(np.max(np.abs(law.depth - d)))
        if hasattr(law.choice, "linearized_at"):  # the force its plan's footprint was linearized around
            info["linearized_at_n"] = float(law.choice.linearized_at)
    return TargetResult(mode, ideal, d, f_act, f_ref, om, metrics(d, f_act), time.perf_counter() - t0, info)


def mean_contact_area(surface, k: float, t, xy, force, R: float, samples: int = 400) -> float:
    """The pad's contact area (m^2) over a run, time-weighted over at most ``samples`` evenly spaced
    samples in contact (:func:`robosand.contact.mrr.contact_area`, one solve for them all)."""
    from ..contact.mrr import contact_area

    dt = np.diff(np.asarray(t, dtype=float))
    f = np.asarray(force, dtype=float)[:-1]
    on = np.flatnonzero((f > 0) & (dt > 0))
    if on.size == 0:
        return 0.0
    idx = on[np.unique(np.linspace(0, on.size - 1, min(samples, on.size)).round().astype(int))]
    same = not hasattr(surface, "key_rows") or type(surface).__name__ == "Curvature"  # one shape everywhere
    a = contact_area(surface, np.zeros((1, 2)) if same else np.asarray(xy, dtype=float)[idx], f[idx], k, R)
    return float(np.sum(a * dt[idx]) / np.sum(dt[idx]))


def run_modes(cfg: Config, sc: TargetScenario, modes=None, **kw) -> dict[str, TargetResult]:
    """Every mode on one scenario (default: all, without optimum-loop on the ideal loop, where it is the
    optimum); adds ``rms_over_optimum`` to each when the optimum is among them, and
    ``rms_over_loop_optimum`` when optimum-loop is. ``progress(mode, done, total)``, if given, hears
    each mode's :func:`run_mode` progress."""
    if modes is None:
        modes = IDEAL_MODES if kw.get("ideal", True) and kw.get("loop") is None else MODES
    tell = kw.pop("progress", None)
    out = {m: run_mode(cfg, sc, m, progress=None if tell is None else (lambda d, n, m=m: tell(m, d, n)), **kw)
           for m in modes}
    for ref_mode, key in (("optimum", "rms_over_optimum"), ("optimum-loop", "rms_over_loop_optimum")):
        if ref_mode in out:
            ref = out[ref_mode].metrics["rms_error_m"]
            for r in out.values():
                r.metrics[key] = r.metrics["rms_error_m"] / ref if ref > 0 else math.nan
    return out
