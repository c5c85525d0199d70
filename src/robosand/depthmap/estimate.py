r"""A job estimate before the pad touches: the material, the coverages and the time a target needs.

From the stack's knowledge only (its ``k_p`` and rpm model, the sander's ``R`` and ``E``, the
force bound the supervisor allows) and the operator's plan, never from the cell's truth:

* the material: the target's volume ``sum T dx^2``, its peak and its mean depth over the cells that
  hold material (``T >= 2 %`` of the peak);
* the depth per pass at the force bound and the planned speed, Eq. 3.18
  (:func:`robosand.model.depth_per_pass` with ``v = E omega_m``, ``omega_m`` the rpm model's at that
  force), times the passes a coverage makes over each point: a raster's lanes ``lane`` apart cross a
  point ``2 R / lane`` times per coverage (so a coverage removes ``k_p F E omega / (lane v)``, the
  pad's area over the time density ``1 / (lane v)`` of :func:`.forecast.raster_forecast`); a stroke's
  coverage is one pass (half a period), at its peak speed (the slowest removal, mid-stroke);
* the coverages: the peak over the depth per coverage; the time: that many whole coverages of the plan,
  each its length over the speed plus its turnarounds (the raster's rest-to-rest lanes at the
  bounded acceleration, :func:`.paths.raster_path`; the stroke's sine slowing at its ends).

On a curved part (``surface``: a :class:`~robosand.contact.Curvature` or a height field the stack knows, with
the stack's pad modulus) the depth per coverage is the contact footprint's at the target's peak (thesis 8.1):
each lane of the plan cuts the peak by the integral of its footprint's pressure at the force bound along the
lane's line through the peak (:func:`robosand.contact.mrr.lane_integrals`, C.1 off the centreline), and the
coverage's depth is Eq. 3.18's times the ``footprint_factor``, that sum over the lanes on the part against the
same sum for the flat pad's uniform pressure (so a flat pad in full contact gives Eq. 3.18's number, to
round-off).

A loop that slews (``response``, the :class:`~.forceloop.LoopResponse` measured on the stack's model of its
loop, never the cell's truth) may not deliver the force the peak asks: with ``n`` coverages the estimate
asks, along each lane direction through the peak, the force ``F_max T(s) / (n h_cov)`` (the target over what
the bound cuts per coverage, at most the bound); the loop delivers the most of it that it can follow (its
fastest rise before each point and fall after, at the plan's speed, never above the ask), and the share it
delivers, weighted by the footprint's pressure along the lane (:func:`robosand.contact.mrr.line_pressure`), is
the ``slew_efficiency`` ``eta_n``. The loop's count, the fewest ``n`` with ``n eta_n`` at least the peak over the
depth per coverage (``coverages_loop``; an ideal loop has ``eta = 1``), is reported beside the count at the
force bound, which a raster on a curved part runs (``coverages``): measured on the twin's curved parts, the
loop's count cut the moose nose's error 1.8-3.2x, missed its target still and cost the sidewall its own
(docs/target.md, "Curved parts"). A flat raster runs, from the count at the force bound, the count its plan
predicts best (:func:`.scenarios.plan_coverages`; ``coverage_plan``: the predicted residual per count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import depth_per_pass

__all__ = ["CoveragePlan", "raster_plan", "stroke_plan", "scenario_plan", "job_estimate", "estimate_text", "whole_coverages",
           "footprint_factor", "slew_efficiency", "MATERIAL_FRACTION"]

MATERIAL_FRACTION = 0.02  # the cells that hold material: T >= 2 % of the peak (the scan's raster support)


@dataclass(frozen=True)
class CoveragePlan:
    """What the operator's plan does per coverage: ``speed`` (m/s), ``passes`` over each point,
    ``length`` (m) and ``time`` (s, with the turnarounds), ``coverages`` this run makes (None: open) and
    ``link`` (s): the move from one coverage to the next; ``center`` (m) and ``offsets`` (m): where its lanes run
    (a raster's lanes at these offsets from the centre, along x in the first coverage and along y in the
    second; the stroke's one line along x through the centre); ``by_plan``: how the count was chosen from the
    plan (``coverages``, ``counts``, ``predicted_rms_m``, ``tie``), if it was."""

    kind: str
    speed: float
    passes: float
    length: float
    time: float
    coverages: float | None = None
    link: float = 0.0
    center: tuple = (0.0, 0.0)
    offsets: tuple = (0.0,)
    by_plan: dict | None = None  # a flat raster's count from its plan (.scenarios.plan_coverages): residual per count

    def lanes(self, point) -> list[tuple[float, np.ndarray]]:
        """``(heading, centres)`` per lane direction: the pad's centre on each lane abeam of ``point``."""
        px, py = float(point[0]), float(point[1])
        cx, cy = float(self.center[0]), float(self.center[1])
        o = np.asarray(self.offsets, dtype=float)
        out = [(0.0, np.column_stack([np.full(o.size, px), cy + o]))]
        if self.kind == "raster":
            out.append((0.5 * math.pi, np.column_stack([cx + o, np.full(o.size, py)])))
        return out


def raster_plan(half: float, lane: float, speed: float, accel: float, R: float, coverages: int | None = None,
                rate: float = 10.0, center=(0.0, 0.0)) -> CoveragePlan:
    """A raster over a square of half-size ``half``, lanes ``lane`` apart at ``speed``, stopping at each lane end
    (``accel``): ``n`` lanes of ``2 half`` and ``n - 1`` step-overs per coverage; its time from the planned path
    itself (one coverage, and two for the move between them: :func:`.paths.raster_path`)."""
    from .forecast import raster_lanes
    from .paths import raster_path

    one = raster_path((0.0, 0.0), half, lane, speed, accel, rate, 1).duration
    two = raster_path((0.0, 0.0), half, lane, speed, accel, rate, 2).duration
    n = int(math.floor(2 * half / lane + 1e-9)) + 1
    return CoveragePlan("raster", float(speed), 2.0 * R / lane, n * 2.0 * half + (n - 1) * lane, one,
                        None if coverages is None else float(coverages), max(two - 2.0 * one, 0.0),
                        (float(center[0]), float(center[1])), tuple(float(o) for o in raster_lanes(half, lane)))


def stroke_plan(amplitude: float, peak_speed: float, periods: float | None = None) -> CoveragePlan:
    """The stroke ``x = A sin(2 pi t / P)``: a coverage is one pass, ``2 A`` in half a period ``pi A / v_peak``;
    ``periods`` periods make ``2 periods`` coverages."""
    from ..scenarios import stroke_period

    return CoveragePlan("stroke", float(peak_speed), 1.0, 2.0 * amplitude, 0.5 * stroke_period(amplitude, peak_speed),
                        None if periods is None else 2.0 * float(periods))


def scenario_plan(sc, cfg) -> CoveragePlan | None:
    """The plan of a :class:`~.scenarios.TargetScenario` (from its path's plan parameters, not its samples)."""
    info = sc.path.info or {}
    if sc.path.kind == "raster":
        from dataclasses import replace

        plan = raster_plan(info["half"], info["lane"], info["speed"], cfg.motion.max_acceleration,
                           cfg.sander.pad_radius, info["coverages"], center=info["center"])
        by_plan = (sc.info or {}).get("coverage_plan")
        return plan if by_plan is None else replace(plan, by_plan=dict(by_plan))
    if sc.path.kind == "stroke":
        return stroke_plan(info["amplitude"], info["peak_speed"], info["periods"])
    return None


def job_estimate(target, plan: CoveragePlan | None, *, k_p: float, rpm, R: float, E: float,
                 max_force: float, surface=None, pad_stiffness: float | None = None, response=None) -> dict:
    """The job estimate (see the module docstring) of a :class:`~.maps.TargetMap` under ``plan``.

    ``k_p``, ``rpm`` (an :class:`~robosand.rpm.RpmModel`): the stack's knowledge; ``max_force``: the bound
    the supervisor allows (N); ``surface``, ``pad_stiffness``: the part's shape the stack knows and its pad
    (None: flat); ``response``: what the stack's model of its loop can follow (None: the force as asked).
    Keys: ``volume_m3, peak_depth_m, mean_depth_m, area_m2, max_force_n``, and with a plan ``plan, speed_m_s,
    orbit_speed_rad_s, depth_per_pass_m, passes_per_coverage, footprint_factor, depth_per_coverage_m,
    coverages_needed`` (at the force bound), ``coverages`` (whole), ``coverage_length_m, coverage_time_s,
    turnaround_s, link_s, time_s, coverages_planned, reachable, left_m`` (the peak depth the planned coverages
    leave at the force bound); with a ``response`` and a raster ``slew_efficiency`` (on the coverages planned, else
    ``coverages``), ``coverages_loop, slew_efficiency_loop, time_loop_s`` (the loop's margin).
    """
    T = np.nan_to_num(np.asarray(target.depth, dtype=float))
    cell = float(target.grid.dx) ** 2
    peak = float(T.max()) if T.size else 0.0
    held = T >= MATERIAL_FRACTION * peak if peak > 0 else np.zeros(T.shape, bool)
    volume = float(T.sum() * cell)
    out = {"volume_m3": volume, "peak_depth_m": peak,
           "mean_depth_m": float(T[held].mean()) if held.any() else 0.0,
           "area_m2": float(held.sum() * cell), "max_force_n": float(max_force), "k_p": float(k_p)}
    if plan is None:
        out["plan"] = None
        return out
    omega = float(rpm.omega(max_force))
    # Eq. 3.18; an rpm model that stalls the sander at the bound removes nothing there
    h = float(depth_per_pass(max_force, plan.speed, omega, k_p, R, E, exact=False)) if omega > 0 else 0.0
    factor = footprint_factor(target, plan, surface, pad_stiffness, R, max_force) if surface is not None else 1.0
    per = h * plan.passes * factor
    need = peak / per if per > 0 else math.inf
    n = whole_coverages(need)
    planned = plan.coverages
    out.update({"plan": plan.kind, "speed_m_s": plan.speed, "orbit_speed_rad_s": omega, "depth_per_pass_m": h,
                "passes_per_coverage": plan.passes, "footprint_factor": factor, "depth_per_coverage_m": per,
                "coverages_needed": need, "coverages": n,
                "coverage_length_m": plan.length, "coverage_time_s": plan.time,
                "turnaround_s": max(plan.time - plan.length / plan.speed, 0.0),
                "link_s": plan.link, "time_s": _jobtime(n, plan), "coverages_planned": planned})
    if response is not None and plan.kind == "raster" and math.isfinite(need) and need > 0:
        run = planned if planned is not None else n
        eta = slew_efficiency(target, plan, response, run, per, max_force, surface, pad_stiffness, R)
        m, eta_m = max(n, 1.0), None
        while m <= 100:  # the fewest coverages on which the loop delivers what the peak asks
            eta_m = slew_efficiency(target, plan, response, m, per, max_force, surface, pad_stiffness, R)
            if m * eta_m >= need * (1.0 - 1e-9):
                break
            m += 1.0
        out.update({"slew_efficiency": eta, "coverages_loop": m, "slew_efficiency_loop": eta_m,
                    "time_loop_s": _jobtime(m, plan)})
    if planned is not None:
        out["reachable"] = bool(need <= planned * (1.0 + 1e-9))
        out["left_m"] = max(peak - planned * per, 0.0)
    if plan.by_plan is not None:
        out["coverage_plan"] = plan.by_plan
    return out


def _peak_point(target, center=(0.0, 0.0)) -> tuple[float, float]:
    """The target's peak: of the cells at its peak depth, the one nearest the plan's ``center``."""
    T = np.nan_to_num(np.asarray(target.depth, dtype=float))
    jj, ii = np.nonzero(T >= T.max() * (1.0 - 1e-9))
    x, y = np.asarray(target.grid.x)[ii], np.asarray(target.grid.y)[jj]
    k = int(np.argmin((x - center[0]) ** 2 + (y - center[1]) ** 2))
    return float(x[k]), float(y[k])


def footprint_factor(target, plan: CoveragePlan, surface, k: float, R: float, force: float) -> float:
    """What one coverage at ``force`` cuts at the target's peak with the contact footprint on ``surface`` (pad
    modulus ``k``), over what the flat pad's uniform pressure cuts there on the same lanes: the sum over the
    plan's lanes of :func:`robosand.contact.mrr.lane_integrals` on the part over the same on a flat part (1 on
    a flat part in full contact; the mean over the plan's lane directions)."""
    from ..contact.mrr import lane_integrals

    p = _peak_point(target, plan.center)
    on = flat = 0.0
    for heading, centres in plan.lanes(p):
        on += float(lane_integrals(surface, p, centres, force, k, R, heading).sum())
        flat += float(lane_integrals(None, p, centres, force, k, R, heading).sum())
    return on / flat if flat > 0 else 1.0


def slew_efficiency(target, plan: CoveragePlan, response, n: float, per: float, max_force: float, surface=None,
                    k: float | None = None, R: float = 0.0635) -> float:
    """The share of the force the peak asks with ``n`` coverages that the loop (``response``) delivers there (see
    the module docstring): along each lane direction through the target's peak, both ways, the ask
    ``min(F_max, F_max T / (n per))``, the most of it the loop can follow at the plan's speed (its fastest rise
    before each point, its fastest fall after), both weighted by the footprint's pressure along the lane at the
    force bound; the mean over the passes. 1 for a loop that follows any step (or nothing to ask)."""
    from scipy.ndimage import map_coordinates

    from ..contact.mrr import line_pressure

    rates = np.concatenate([np.asarray(response.rise, float), np.asarray(response.fall, float)]) if response else ()
    if not np.isfinite(rates).any() or not (n > 0 and per > 0):  # a loop that follows every step
        return 1.0
    g = target.grid
    T = np.nan_to_num(np.asarray(target.depth, dtype=float))
    p = _peak_point(target, plan.center)
    ds = float(g.dx)
    s = np.arange(-int(math.ceil(max(g.x[-1] - g.x[0], g.y[-1] - g.y[0]) / ds)), int(math.ceil(max(
        g.x[-1] - g.x[0], g.y[-1] - g.y[0]) / ds)) + 1) * ds
    dt = ds / plan.speed
    got = asked = 0.0
    for heading, _ in plan.lanes(p):
        u = (math.cos(heading), math.sin(heading))
        x, y = p[0] + s * u[0], p[1] + s * u[1]
        line = map_coordinates(T, [(y - g.y0) / g.dx, (x - g.x0) / g.dx], order=1, mode="constant", cval=0.0)
        w = line_pressure(surface, p, max_force, k if k is not None else 1.0, R, heading, -s)  # the pad at s cuts p
        for way in (1, -1):  # the lanes run both ways
            ask = np.minimum(max_force, max_force * line[::way] / (n * per))
            f = ask.copy()
            for i in range(1, f.size):  # the fastest rise into each point
                f[i] = min(f[i], f[i - 1] + float(response.rise_rate(f[i - 1])) * dt)
            for i in range(f.size - 2, -1, -1):  # and the fastest fall out of it
                f[i] = min(f[i], f[i + 1] + float(response.fall_rate(f[i + 1])) * dt)
            wi = w[::way]
            got += float(np.dot(wi, f))
            asked += float(np.dot(wi, ask))
    return got / asked if asked > 0 else 1.0


def _jobtime(n: float, plan: CoveragePlan) -> float:
    """``n`` coverages of ``plan`` and the ``n - 1`` moves between them (s)."""
    return n * plan.time + max(n - 1.0, 0.0) * plan.link if math.isfinite(n) else math.inf


def whole_coverages(need: float) -> float:
    """The whole coverages an operator runs for ``need`` (a float; inf stays inf)."""
    return float(math.ceil(need - 1e-9)) if math.isfinite(need) else math.inf


def _count(n: float, word: str) -> str:
    return f"{n:g} {word}" + ("" if n == 1 else "s")


def _n(x: float) -> str:
    return f"{x:.3g}" if x < 1000 else f"{x:,.0f}"


def estimate_text(e: dict) -> list[str]:
    """The estimate for a person: a line of material and coverages, and the up-front line when the plan
    cannot reach the target."""
    lines = [f"job estimate: {_n(e['volume_m3'] * 1e9)} mm^3 of material (peak {_n(e['peak_depth_m'] * 1e6)} um, "
             f"mean {_n(e['mean_depth_m'] * 1e6)} um over {_n(e['area_m2'] * 1e4)} cm^2)"]
    if e.get("plan") is None:
        lines.append("  no planned path: the coverages and the time depend on the operator's speed")
        return lines
    t = e["time_s"]
    if not math.isfinite(e["coverages_needed"]):
        lines.append(f"  at {e['max_force_n']:.3g} N the rpm model stalls the sander "
                     f"({e['orbit_speed_rad_s']:.3g} rad/s): no coverage removes anything")
        return lines
    when = f"{t / 60:.3g} min" if t >= 120 else f"{t:.3g} s"
    n = e.get("coverages", whole_coverages(e["coverages_needed"]))
    fp = e.get("footprint_factor", 1.0)
    contact = "" if fp == 1.0 else f", x {fp:.3f} for the contact footprint at the peak"
    lines.append(f"  at {e['max_force_n']:.3g} N and {e['speed_m_s']:.3g} m/s a {e['plan']} coverage removes up to "
                 f"{_n(e['depth_per_coverage_m'] * 1e6)} um ({e['passes_per_coverage']:.3g} pass{'' if e['passes_per_coverage'] == 1 else 'es'} of "
                 f"{_n(e['depth_per_pass_m'] * 1e6)} um, Eq. 3.18{contact}): about {_count(n, 'coverage')}, "
                 f"{when} ({e['coverage_length_m']:.3g} m / {e['speed_m_s']:.3g} m/s + "
                 f"{e['turnaround_s']:.3g} s of turnarounds each)")
    m = e.get("coverages_loop")
    run = e["coverages_planned"] if e.get("coverages_planned") is not None else n
    if m is not None and m > run:
        lines.append(f"  the force loop slews: on {_count(run, 'coverage')} it follows {100 * e['slew_efficiency']:.0f} % of "
                     f"the force the peak asks; on {m:g} it follows {100 * e['slew_efficiency_loop']:.0f} %, enough "
                     f"for the peak ({_n(e['time_loop_s'])} s)")
    cp = e.get("coverage_plan")
    if cp:
        pred = " / ".join(f"{v * 1e6:.3g}" for v in cp["predicted_rms_m"])
        counts = " / ".join(f"{c:g}" for c in cp["counts"])
        lines.append(f"  the plan predicts an RMS residual of {pred} um on {counts} coverages: this run makes "
                     f"{cp['coverages']:g} (the least predicted; within {100 * cp['tie']:g} % of it, the fewest)")
    if e.get("reachable") is False and e["coverages_planned"] is not None:
        lines.append(f"the target needs about {whole_coverages(e['coverages_needed']):g} coverages; this run makes "
                     f"{e['coverages_planned']:g}: expect {_n(e['left_m'] * 1e6)} um left")
    return lines
