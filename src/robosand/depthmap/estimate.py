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

A flat pad in full contact: on a curved part the contact footprint changes the numbers (8.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import depth_per_pass

__all__ = ["CoveragePlan", "raster_plan", "stroke_plan", "scenario_plan", "job_estimate", "estimate_text", "whole_coverages",
           "MATERIAL_FRACTION"]

MATERIAL_FRACTION = 0.02  # the cells that hold material: T >= 2 % of the peak (the scan's raster support)


@dataclass(frozen=True)
class CoveragePlan:
    """What the operator's plan does per coverage: ``speed`` (m/s), ``passes`` over each point,
    ``length`` (m) and ``time`` (s, with the turnarounds), ``coverages`` this run makes (None: open) and
    ``link`` (s): the move from one coverage to the next."""

    kind: str
    speed: float
    passes: float
    length: float
    time: float
    coverages: float | None = None
    link: float = 0.0


def raster_plan(half: float, lane: float, speed: float, accel: float, R: float, coverages: int | None = None,
                rate: float = 10.0) -> CoveragePlan:
    """A raster over a square of half-size ``half``, lanes ``lane`` apart at ``speed``, stopping at each lane end
    (``accel``): ``n`` lanes of ``2 half`` and ``n - 1`` step-overs per coverage; its time from the planned path
    itself (one coverage, and two for the move between them: :func:`.paths.raster_path`)."""
    from .paths import raster_path

    one = raster_path((0.0, 0.0), half, lane, speed, accel, rate, 1).duration
    two = raster_path((0.0, 0.0), half, lane, speed, accel, rate, 2).duration
    n = int(math.floor(2 * half / lane + 1e-9)) + 1
    return CoveragePlan("raster", float(speed), 2.0 * R / lane, n * 2.0 * half + (n - 1) * lane, one,
                        None if coverages is None else float(coverages), max(two - 2.0 * one, 0.0))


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
        return raster_plan(info["half"], info["lane"], info["speed"], cfg.motion.max_acceleration,
                           cfg.sander.pad_radius, info["coverages"])
    if sc.path.kind == "stroke":
        return stroke_plan(info["amplitude"], info["peak_speed"], info["periods"])
    return None


def job_estimate(target, plan: CoveragePlan | None, *, k_p: float, rpm, R: float, E: float,
                 max_force: float) -> dict:
    """The job estimate (see the module docstring) of a :class:`~.maps.TargetMap` under ``plan``.

    ``k_p``, ``rpm`` (an :class:`~robosand.rpm.RpmModel`): the stack's knowledge; ``max_force``: the bound
    the supervisor allows (N). Keys: ``volume_m3, peak_depth_m, mean_depth_m, area_m2, max_force_n``, and
    with a plan ``plan, speed_m_s, orbit_speed_rad_s, depth_per_pass_m, passes_per_coverage,
    depth_per_coverage_m, coverages_needed, coverage_length_m, coverage_time_s, turnaround_s, link_s, time_s,
    coverages_planned, reachable, left_m`` (the peak depth the planned coverages leave at the force bound).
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
    per = h * plan.passes
    need = peak / per if per > 0 else math.inf
    planned = plan.coverages
    out.update({"plan": plan.kind, "speed_m_s": plan.speed, "orbit_speed_rad_s": omega, "depth_per_pass_m": h,
                "passes_per_coverage": plan.passes, "depth_per_coverage_m": per, "coverages_needed": need,
                "coverage_length_m": plan.length, "coverage_time_s": plan.time,
                "turnaround_s": max(plan.time - plan.length / plan.speed, 0.0),
                "link_s": plan.link, "time_s": _jobtime(whole_coverages(need), plan), "coverages_planned": planned})
    if planned is not None:
        out["reachable"] = bool(need <= planned * (1.0 + 1e-9))
        out["left_m"] = max(peak - planned * per, 0.0)
    return out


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
    lines.append(f"  at {e['max_force_n']:.3g} N and {e['speed_m_s']:.3g} m/s a {e['plan']} coverage removes up to "
                 f"{_n(e['depth_per_coverage_m'] * 1e6)} um ({e['passes_per_coverage']:.3g} pass{'' if e['passes_per_coverage'] == 1 else 'es'} of "
                 f"{_n(e['depth_per_pass_m'] * 1e6)} um, Eq. 3.18): about {_count(whole_coverages(e['coverages_needed']), 'coverage')}, "
                 f"{when} ({e['coverage_length_m']:.3g} m / {e['speed_m_s']:.3g} m/s + "
                 f"{e['turnaround_s']:.3g} s of turnarounds each)")
    if e.get("reachable") is False and e["coverages_planned"] is not None:
        lines.append(f"the target needs about {whole_coverages(e['coverages_needed']):g} coverages; this run makes "
                     f"{e['coverages_planned']:g}: expect {_n(e['left_m'] * 1e6)} um left")
    return lines
