"""Target scenarios: the thesis's stroke over a uniform target, a Bondo bump under a raster, a scanned part.

Each is a :class:`TargetScenario`: a path, a target depth map and the cells the pad sweeps; a raster makes
the coverages the job estimate says its target needs (:func:`raster_coverages`), or on a flat part the count
whose plan predicts the least residual (:func:`plan_coverages`). :mod:`.runs` runs the force laws and the
optimums over one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..errors import InputError, option_name, require_positive
from ..removal import Grid, removal_map
from .maps import TargetMap, target_from_heights, uniform_target
from .paths import Path, raster_path, stroke_target_path
from .forecast import raster_forecast, stroke_forecast, stroke_speed

__all__ = ["TargetScenario", "swept_cells", "stroke_scenario", "bump_scenario", "scan_scenario", "raster_coverages",
           "plan_forecast", "plan_coverages", "planned_residual", "COVERAGES_ABOVE", "COVERAGE_TIE"]

COVERAGES_ABOVE = 2  # the plan's count: from the capacity's whole coverages up to this many more
COVERAGE_TIE = 0.02  # predicted residuals within 2 % of the least: the fewer coverages


@dataclass
class TargetScenario:
    """A path over a part with a target depth map, and the cells the pad sweeps."""

    name: str
    grid: Grid
    path: Path
    target: TargetMap
    swept: np.ndarray
    heights: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    forecast: object = None  # pad-centre time per cell from the plan (s), by direction: see .forecast.Forecast
    plan_speed: object = None  # the pad's speed over the part in the plan (m/s; or per cell: stroke_speed)
    # a flat raster's chosen count as planned by plan_coverages: the map-aware law planned for the whole job and what
    # it was built from (:func:`plan_coverages`' ``handoff``); runs.make_law takes it instead of planning it again
    plan_law: dict | None = field(default=None, repr=False, compare=False)

    @property
    def velocity(self) -> np.ndarray:
        return self.path.velocity


def swept_cells(grid: Grid, t, xy, cfg: Config) -> np.ndarray:
    """The cells the pad's footprint reaches along the path (``t``, ``xy``): where the metrics count."""
    d1 = removal_map(grid, t, xy, 1.0, cfg.sander.orbit_speed, cfg.material.k_p, cfg.sander.pad_radius,
                     cfg.sander.eccentricity)
    return d1 > 1e-6 * float(d1.max()) if d1.max() > 0 else np.zeros(grid.shape, bool)


def stroke_scenario(cfg: Config, *, depth: float | None = None, periods: float | None = None,
                    amplitude: float | None = None, speed: float | None = None, dx: float | None = None,
                    rate: float | None = None, names=None) -> TargetScenario:
    """The thesis's stroke (6.2, 7.1) repeated ``periods`` times; a uniform target over its band.

    ``names`` maps a parameter to what errors call it (:func:`robosand.errors.option_name`).

    The target is ``depth`` over the whole swept band: every cell within ``R`` of the
    pad centre's segment ``|x| <= A, y = 0`` (a stadium, the pad's full width and its
    end caps). Cells near its rim are barely reached by a disk, whatever the force.
    """
    tc, sc, R = cfg.target, cfg.stroke, cfg.sander.pad_radius
    A = sc.amplitude if amplitude is None else amplitude
    depth = tc.uniform_depth if depth is None else depth
    dx = sc.grid if dx is None else dx
    require_positive(option_name(names, "dx"), dx)
    path = stroke_target_path(A, sc.peak_speed if speed is None else speed, tc.periods if periods is None else periods,
                              tc.rate if rate is None else rate,
                              names={"peak_speed": option_name(names, "speed"), **(names or {})})
    grid = Grid.covering(-A - R - 0.01, A + R + 0.01, -R - 0.01, R + 0.01, dx)
    X, Y = np.meshgrid(grid.x, grid.y)
    # the swept band: cells within R of the centre's segment [-A, A] x {0}
    band = np.hypot(np.maximum(np.abs(X) - A, 0.0), Y) <= R
    target = uniform_target(grid, depth, band, names=names)
    fc = stroke_forecast(grid, A, path.info["peak_speed"], path.info["periods"], by_direction=True)
    return TargetScenario("stroke", grid, path, target, swept_cells(grid, path.t, path.xy, cfg),
                          info={"amplitude_m": A, "target_m": depth, "periods": path.info["periods"]}, forecast=fc,
                          plan_speed=stroke_speed(grid, A, path.info["peak_speed"]))


def bump_scenario(cfg: Config, *, height: float | None = None, sigma: float | None = None, at=(0.0, 0.0),
                  lane: float | None = None, speed: float | None = None, passes: int | None = None,
                  dx: float | None = None, rate: float | None = None, half: float | None = None,
                  order: int | None = None, names=None, know=None, max_force: float | None = None,
                  contact=None, ideal: bool = False) -> TargetScenario:
    """A flat panel with a Gaussian Bondo bump, swept by an operator's raster.

    The raster covers the square of half-size ``half`` (default 3 sigma) around the
    bump; the target is the bump, recovered from the bumped heights by
    :func:`target_from_heights` with a robustly fitted nominal surface. It makes ``passes``
    coverages; without them ``target.coverages``, or with the stack's knowledge ``know`` as many
    as the target needs (:func:`raster_coverages`; ``contact``: its ``surface``, ``pad_stiffness``, ``response``),
    and on a flat part the count of :func:`plan_coverages` from there (its plan on the stack's model of its loop;
    ``ideal``: on the ideal loop), its predicted residual per count in ``info["coverage_plan"]``.
    """
    tc = cfg.target
    H = tc.bump_height if height is None else height
    s = tc.bump_sigma if sigma is None else sigma
    require_positive(option_name(names, "height"), H)
    require_positive(option_name(names, "sigma"), s)
    dx = cfg.stroke.grid if dx is None else dx
    require_positive(option_name(names, "dx"), dx)
    half = 3.0 * s if half is None else half
    R = cfg.sander.pad_radius
    cx, cy = float(at[0]), float(at[1])
    path = raster_path((cx, cy), half, tc.lane if lane is None else lane, tc.raster_speed if speed is None else speed,
                       cfg.motion.max_acceleration, tc.rate if rate is None else rate,
                       tc.coverages if passes is None else passes,
                       names={"coverages": option_name(names, "passes"), **(names or {})})
    m = half + R + 0.01
    grid = Grid.covering(cx - m, cx + m, cy - m, cy + m, dx)
    X, Y = np.meshgrid(grid.x, grid.y)
    heights = H * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * s * s))  # flat panel at z = 0 plus the bump
    target = target_from_heights(grid, heights, order=tc.fit_order if order is None else order)
    by_plan, handoff = None, {}
    if passes is None and know is not None:
        path, by_plan = _with_coverages(cfg, path, target, know, max_force, rate, names, contact, grid, ideal,
                                        handoff)
    return TargetScenario("bump", grid, path, target, swept_cells(grid, path.t, path.xy, cfg), heights,
                          info={"bump_height_m": H, "bump_sigma_m": s, "bump_at_m": [cx, cy],
                                "lane_m": path.info["lane"], "speed_m_s": path.info["speed"],
                                "coverages": path.info["coverages"], "lanes": path.info["lanes"],
                                **({} if by_plan is None else {"coverage_plan": by_plan})},
                          forecast=raster_forecast(grid, (cx, cy), half, path.info["lane"], path.info["speed"],
                                                   path.info["coverages"], by_direction=True), plan_speed=path.info["speed"],
                          plan_law=handoff or None)


def scan_scenario(cfg: Config, scan, *, nominal=None, lane: float | None = None, speed: float | None = None,
                  passes: int | None = None, dx: float | None = None, rate: float | None = None,
                  order: int | None = None, smooth: float | None = None, names=None, know=None,
                  max_force: float | None = None, contact=None, ideal: bool = False) -> TargetScenario:
    """A scanned part (a point cloud file: PLY, PCD or NPY in the part's frame, z up), swept by a raster.

    The scan's heights on the grid (:func:`heights_on_grid`: the mean z per cell) less the
    nominal contour (``nominal``: a CAD surface as a point cloud file, gridded the same way;
    without it a robust fit of ``order`` to the scan) is the target. The raster covers the
    square around the target's support, the cells where it is at least 2 % of its maximum
    (seen at the plan's scale, smoothed over R/4, so no speck of the scanner's noise widens
    it): for a Gaussian bump about 2.8 sigma; its coverages as :func:`bump_scenario`'s.
    Metrics count only swept cells the scan covers.
    """
    from scipy.ndimage import gaussian_filter

    from ..perception.io import read_cloud
    from .maps import heights_on_grid

    tc = cfg.target
    dx = cfg.stroke.grid if dx is None else dx
    require_positive(option_name(names, "dx"), dx)
    order = tc.fit_order if order is None else order
    sm = tc.scan_smooth if smooth is None else float(smooth)
    pts = np.asarray(read_cloud(scan).points, dtype=float).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.shape[0] < 10:
        raise InputError(f"{option_name(names, 'scan')}: {scan}: {pts.shape[0]} finite points; a scan of the part needs many more")
    nom_pts = None
    if nominal is not None:
        nom_pts = np.asarray(read_cloud(nominal).points, dtype=float).reshape(-1, 3)
        nom_pts = nom_pts[np.isfinite(nom_pts).all(axis=1)]

    def target_on(grid):
        h = heights_on_grid(grid, pts)
        nom = heights_on_grid(grid, nom_pts) if nom_pts is not None else None
        return h, target_from_heights(grid, h, nominal=nom, order=order, smooth=sm)

    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    _, t0 = target_on(Grid.covering(lo[0], hi[0], lo[1], hi[1], dx))
    R = cfg.sander.pad_radius
    T0 = gaussian_filter(t0.depth, 0.25 * R / dx, mode="constant")
    if not T0.max() > 0:
        raise InputError(f"{option_name(names, 'scan')}: {scan}: nothing stands above the nominal surface (no target to sand)")
    jj, ii = np.nonzero(T0 >= 0.02 * T0.max())
    g0 = t0.grid
    x0, x1 = g0.x[ii.min()], g0.x[ii.max()]
    y0, y1 = g0.y[jj.min()], g0.y[jj.max()]
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    half = max(0.5 * max(x1 - x0, y1 - y0), dx)
    path = raster_path((cx, cy), half, tc.lane if lane is None else lane, tc.raster_speed if speed is None else speed,
                       cfg.motion.max_acceleration, tc.rate if rate is None else rate,
                       tc.coverages if passes is None else passes,
                       names={"coverages": option_name(names, "passes"), **(names or {})})
    m = half + R + 0.01
    grid = Grid.covering(cx - m, cx + m, cy - m, cy + m, dx)
    heights, target = target_on(grid)
    by_plan, handoff = None, {}
    if passes is None and know is not None:
        path, by_plan = _with_coverages(cfg, path, target, know, max_force, rate, names, contact, grid, ideal,
                                        handoff)
    swept = swept_cells(grid, path.t, path.xy, cfg) & np.isfinite(heights)
    return TargetScenario("scan", grid, path, target, swept, heights,
                          info={"scan": str(scan), "nominal": None if nominal is None else str(nominal),
                                "points": int(pts.shape[0]), "raster_center_m": [float(cx), float(cy)],
                                "raster_half_m": float(half), "target_max_m": target.max,
                                "lane_m": path.info["lane"], "speed_m_s": path.info["speed"],
                                "coverages": path.info["coverages"], "lanes": path.info["lanes"],
                                **({} if by_plan is None else {"coverage_plan": by_plan})},
                          forecast=raster_forecast(grid, (cx, cy), half, path.info["lane"], path.info["speed"],
                                                   path.info["coverages"], by_direction=True), plan_speed=path.info["speed"],
                          plan_law=handoff or None)


def plan_forecast(grid: Grid, plan: dict, *, moves: bool = False):
    """The map-aware law's forecast of a raster's plan (``center``, ``half``, ``lane``, ``speed``, ``coverages``):
    its time on the plan's lanes, by direction (:func:`.forecast.raster_forecast` with ``lanes``), where the
    pad centre reads the field (docs/target.md, "Bumps"; a curved part's narrow contact: "Curved parts").
    One rule for ``simulate target`` and the live operator loop. With ``moves`` (a flat part) the moves between
    coverages get layers of their own (:func:`.forecast.raster_forecast`)."""
    return raster_forecast(grid, plan["center"], plan["half"], plan["lane"], plan["speed"], plan["coverages"],
                           by_direction=True, lanes=True, moves=moves)


def raster_coverages(cfg: Config, target: TargetMap, half: float, lane: float, speed: float, *, know,
                     max_force: float | None = None, accel: float | None = None, center=(0.0, 0.0), surface=None,
                     pad_stiffness: float | None = None, response=None) -> int:
    """The coverages an operator's raster makes when none are named: ``target.coverages``, or as many whole
    coverages as the job estimate (:func:`.estimate.job_estimate`: the target's peak over what one coverage
    removes at the force bound ``max_force``, default ``target.max_force``, and the planned ``speed``, from
    the stack's knowledge ``know``) says ``target`` needs, whichever is more. A sander the rpm model stalls at
    the bound removes nothing whatever the coverages: then ``target.coverages`` (the estimate says so). On a curved
    ``surface`` the count is the contact footprint's (a slewing loop's margin, from ``response``, the estimate reports)."""
    from .estimate import job_estimate, raster_plan

    tc, R = cfg.target, cfg.sander.pad_radius
    plan = raster_plan(half, lane, speed, cfg.motion.max_acceleration if accel is None else accel, R, center=center)
    e = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=cfg.sander.eccentricity,
                     max_force=tc.max_force if max_force is None else max_force, surface=surface,
                     pad_stiffness=pad_stiffness, response=response)
    need = e["coverages"]
    return max(int(tc.coverages), int(need)) if math.isfinite(need) else int(tc.coverages)


def planned_residual(cfg: Config, target: TargetMap, grid: Grid, plan: dict, *, know, response=None,
                     max_force: float | None = None) -> float:
    """The RMS residual (m) the map-aware law's own plan predicts for a flat raster's ``plan`` (``center``,
    ``half``, ``lane``, ``speed``, ``coverages``) before the pad touches: the law as the runs build it (the plan's
    forecast with its moves, :func:`plan_forecast`; the stack's knowledge ``know``; ``response``: what the stack's
    model of its loop can follow, None for the ideal loop), its field planned for the whole job, and the target less
    what the field predicts on the plan's cells whose centres lie in the raster's square."""
    return _planned(cfg, target, grid, plan, know=know, response=response, max_force=max_force)[0]


def _planned(cfg: Config, target: TargetMap, grid: Grid, plan: dict, *, know, response=None,
             max_force: float | None = None) -> tuple[float, dict]:
    """:func:`planned_residual` and the law it planned, with what it was built from (a :attr:`TargetScenario.plan_law`)."""
    from .law import MapAwareLaw

    fmax = cfg.target.max_force if max_force is None else max_force
    law = MapAwareLaw.from_config(cfg, target, forecast=plan_forecast(grid, plan, moves=True), response=response,
                                  plan_speed=plan["speed"], max_force=fmax, k_p=know.k_p)
    rho = law.estimate.rho(cfg.sander.orbit_speed, 0.0)
    ch = law.choice
    ch.plan(law.estimate, rho)
    cg = ch._field_args[0]
    e = ch._Tc - ch._coarse.depth - ch.field.predicted(rho)
    X, Y = np.meshgrid(cg.x, cg.y)
    h = float(plan["half"]) * (1.0 + 1e-9)
    inside = (np.abs(X - plan["center"][0]) <= h) & (np.abs(Y - plan["center"][1]) <= h)
    res = float(np.sqrt(np.mean(e[inside] ** 2))) if inside.any() else 0.0
    return res, {"law": law, "cfg": cfg, "target": target, "grid": grid, "plan": dict(plan), "response": response,
                 "max_force": fmax, "k_p": know.k_p, "rho": rho}


def plan_coverages(cfg: Config, target: TargetMap, grid: Grid, plan: dict, first: int, *, know, response=None,
                   max_force: float | None = None, above: int = COVERAGES_ABOVE,
                   tie: float = COVERAGE_TIE, handoff: dict | None = None) -> tuple[int, dict]:
    """A flat raster's coverage count from its plan: of ``first`` (the capacity's whole coverages at the force
    bound, :func:`raster_coverages`) to ``first + above`` coverages, the one whose plan predicts the least RMS
    residual over the raster's square (:func:`planned_residual`); of those within ``tie`` (relative) of the least,
    the fewest. Returns the count and the predicted residual (m) per count. The cap: beyond the capacity's count
    each coverage adds a whole coverage's time to the job, and two more were enough on every bump measured
    (docs/target.md, "Bumps"). ``handoff``, a dict, receives the chosen count's planned law and what it was built from
    (a :attr:`TargetScenario.plan_law`)."""
    first = max(int(first), 1)
    res, laws = {}, {}
    for k in range(first, first + max(int(above), 0) + 1):
        res[k], laws[k] = _planned(cfg, target, grid, {**plan, "coverages": k}, know=know, response=response,
                                   max_force=max_force)
    least = min(res.values())
    n = min(k for k, v in res.items() if v <= least * (1.0 + tie))
    if handoff is not None:
        handoff.update(laws[n])
    return n, res


def model_response(cfg: Config, know, rate: float, ideal: bool = False, max_force: float | None = None,
                   dt: float | None = None):
    """What the stack's model of its loop (:meth:`.forceloop.ClosedForceLoop.from_knowledge`) can follow at the tick
    ``dt`` (default ``1 / rate``); None on the ideal loop."""
    if ideal:
        return None
    from .forceloop import ClosedForceLoop, measure_response

    dt = 1.0 / float(rate) if dt is None else float(dt)
    return measure_response(ClosedForceLoop.from_knowledge(cfg, know, dt),
                            cfg.target.max_force if max_force is None else max_force, dt)


def _with_coverages(cfg: Config, path: Path, target: TargetMap, know, max_force, rate, names, contact=None,
                    grid: Grid | None = None, ideal: bool = False,
                    handoff: dict | None = None) -> tuple[Path, dict | None]:
    """``path``, the raster of ``target.coverages``, again with :func:`raster_coverages` coverages; on a flat part
    (no ``contact`` surface, a ``grid``) with :func:`plan_coverages`' count from there (its planned law into
    ``handoff``). Also the predicted residual per count (None where the count is the capacity's)."""
    i = path.info
    n = raster_coverages(cfg, target, i["half"], i["lane"], i["speed"], know=know, max_force=max_force,
                         center=i["center"], **(contact or {}))
    by_plan = None
    if grid is not None and (contact or {}).get("surface") is None:
        r = cfg.target.rate if rate is None else rate
        n, res = plan_coverages(cfg, target, grid, {"center": tuple(i["center"]), "half": i["half"], "lane": i["lane"],
                                                    "speed": i["speed"]}, n, know=know,
                                # at the tick a run of the path steps (runs.run_mode: the median of its steps)
                                response=model_response(cfg, know, r, ideal, max_force,
                                                        dt=float(np.median(np.diff(path.t)))),
                                max_force=max_force, handoff=handoff)
        by_plan = {"coverages": n, "counts": list(res), "predicted_rms_m": list(res.values()), "tie": COVERAGE_TIE}
    if n == i["coverages"]:
        return path, by_plan
    return raster_path(tuple(i["center"]), i["half"], i["lane"], i["speed"], cfg.motion.max_acceleration,
                       cfg.target.rate if rate is None else rate, n,
                       names={"coverages": option_name(names, "passes"), **(names or {})}), by_plan
