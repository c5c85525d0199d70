"""Assemble an operator-loop run from a configuration: the twin cell or hardware.

:func:`build_twin_run` scans the twin's panel with the LIDAR twin, removes the table
and estimates normals (2.2.1), builds the :class:`~robosand.perception.SurfaceMap`,
takes the force controller, the rpm model, k_p and the normalization fit from the stack's
knowledge (a cell profile, or the thesis's values: never the twin's truth), builds the force
laws by mode name,
wraps the devices in the requested faults, and wires input, safety, logging and the twin
backend into one :class:`~robosand.runtime.loop.OperatorLoop`. :func:`open_input` opens the
operator's input device (a script, a gamepad, a keyboard).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..errors import InputError, require_positive


class PartFrameRobot:
    """The robot seen from the part frame (the scan's frame): a translation of the gantry's world.

    The loop works in the part frame (where the SurfaceMap and the removal map live); the
    robot's kinematics live in the gantry frame. The part lies on the table at ``origin``.
    """

    def __init__(self, robot, origin):
        self.robot = robot
        self.origin = np.asarray(origin, dtype=float)
        self.joint_names = robot.joint_names
        self.q_home = robot.q_home
        self._z = list(robot.joint_names).index("gantry_z")

    def pose_for_contact(self, point, normal, push_depth, offsets=(0.0, 0.0)):
        pos, axis = self.robot.pose_for_contact(point, normal, push_depth, offsets)
        return pos + self.origin, axis

    def ik(self, position, axis, q0):
        return self.robot.ik(position, axis, q0)

    def in_workspace(self, position) -> bool:
        return self.robot.in_workspace(position)

    def lift_joints(self, q, dz: float):
        """``q`` with the gantry's z axis raised by ``dz`` (clamped to its limit)."""
        out = np.array(q, dtype=float)
        i = self._z
        out[i] = min(out[i] + dz, float(self.robot.upper[i]))
        return out

    def fk(self, q):
        """Pad position in the part frame and orientation."""
        p, R = self.robot.fk(q)
        return p - self.origin, R


class LawOnTheClock:
    """The map-aware law on the loop's clock (a :class:`robosand.ports.Clocked`): for a run, BLAS on one
    thread and, in real time, the law's re-plan off the tick in a worker process
    (:mod:`robosand.depthmap.replan`); a run in simulated time keeps the re-plan on its fixed schedule of
    ticks (deterministic). ``omega``: the orbit speed to plan at if the field is not planned yet."""

    def __init__(self, law, omega: float | None = None):
        self.law, self.omega = law, omega

    def use_clock(self, clock) -> None:
        if clock is None:
            self.law.end_run()
            return
        # the loop's clock says whether the run is real time (runtime.pacing.LoopClock); a plain callable is not
        self.law.start_run(bool(getattr(clock, "realtime", False)), self.omega)


@dataclass
class TwinRun:
    """One wired twin run: the loop and what a caller reads after it (``script`` the input device as opened,
    before any fault wrapper; ``map_law`` the map-aware law, or None)."""

    loop: object
    backend: object
    surface: object
    panel: object
    scan_points: np.ndarray
    scan_normals: np.ndarray
    design: object
    script: object = None
    map_law: object = None
    knowledge: object = None


def open_input(spec: str, raster=None, cfg: Config | None = None, **stroke_kw):
    """``script:stroke`` | ``script:raster`` | ``script:FILE.csv`` | ``gamepad`` | ``keyboard`` -> an InputDevice.

    ``raster`` is a callable giving the :class:`~robosand.runtime.scripted.PathScript` of ``script:raster``;
    the gamepad's deadbands come from ``cfg.devices`` (default: the defaults).
    """
    from ..runtime.scripted import CsvScript, StrokeScript

    if spec.startswith("script:"):
        what = spec[len("script:"):]
        if what == "stroke":
            return StrokeScript(**stroke_kw)
        if what == "raster" and raster is not None:
            return raster()
        return CsvScript(what)
    if spec == "gamepad":
        import sys

        from ..devices.gamepad import Gamepad

        return Gamepad.for_operator(Config() if cfg is None else cfg, say=lambda m: print(m, file=sys.stderr))
    if spec == "keyboard":
        import sys

        from ..devices.keyboard import KEY_MAP, Keyboard

        kb = Keyboard()
        print(f"keyboard: {KEY_MAP}", file=sys.stderr)
        return kb
    raise InputError(f"--input: expected script:stroke, script:raster, script:FILE.csv, gamepad or keyboard, "
                     f"got {spec!r}")


def build_twin_run(cfg: Config, *, mode: str = "constant-mrr", input_spec: str = "script:stroke",
                   rate: float | None = None, faults=(), logger=None, seed: int = 0,
                   panel: str | None = None, target_depth: float | None = None, bump=None,
                   stroke_periods: float = 1.0, trigger: float | None = None,
                   rate_feedforward: bool | None = None, know=None) -> TwinRun:
    """Everything for one twin run of the operator loop (see the module docstring).

    ``know`` is the stack's knowledge (:class:`~robosand.profile.CellKnowledge`, from
    :func:`robosand.profile.knowledge`); default the thesis's values."""
    from ..closedloop import knowledge_design
    from ..profile import knowledge
    from ..control import MrrLaw
    from ..control.laws import ConstantForceLaw, ConstantMrrLaw
    from .contoured import operator_contact, operator_mrr
    from ..kinematics import Robot
    from ..normalization import NormalizationFit
    from ..perception import SurfaceMap
    from ..perception.pipeline import ProcessParams, process_cloud
    from ..twin.backend import TwinBackend
    from ..twin.lidar import LidarSpec, simulate_scan
    from ..twin.panels import get_panel
    from ..runtime.faults import FaultInjector
    from ..runtime.faulty import inject
    from ..runtime.loop import OperatorLoop
    from ..runtime.state import LoopSettings
    from ..runtime.safety import SafetySupervisor
    from ..runtime.scripted import PathScript, ReArm

    tc = cfg.teleop
    know = knowledge(None, cfg) if know is None else know
    rate = tc.rate if rate is None else rate
    require_positive("--rate", rate)
    part = get_panel(panel or tc.panel)
    if bump is not None:
        part = part.with_bump(*bump)
    # 2.2.1: scan the part, drop the table, normals, surface map
    scan = simulate_scan(part, lines=tc.scan_lines, beams=tc.scan_beams, spec=LidarSpec.from_config(cfg), seed=seed)
    proc = process_cloud(scan.to_cloud(), ProcessParams.from_config(cfg))
    pts, nrm = proc.cloud.points, proc.cloud.normals
    surface = SurfaceMap.from_cloud(pts, nrm, cell=tc.surface_cell)
    # 6.1: the controller the stack knows (the profile's, or the thesis's gains on the nominal plant)
    design = knowledge_design(know, cfg)
    dt = 1.0 / rate
    # beyond the thesis: the rate feed-forward cancels the plant's slow SEA pole (see ForceController)
    rff = tc.rate_feedforward if rate_feedforward is None else rate_feedforward
    tau_ff = design.slowest_time_constant if rff else 0.0
    controller = design.controller(dt, d_min=cfg.controller.d_min, d_max=cfg.controller.d_max, tau_ff=tau_ff)
    rpm_model = know.rpm
    sd = cfg.sander
    mrr_law = MrrLaw(rpm_model, know.k_p, sd.pad_radius, sd.eccentricity, f_max=cfg.safety.max_force)
    robot = PartFrameRobot(Robot.load(), (tc.part_origin_x, tc.part_origin_y, 0.0))
    rng = np.random.default_rng(seed)
    backend = TwinBackend(cfg, part, robot, dt, rng, grid_dx=tc.removal_cell)
    # start over the part centre, hovering
    x0, y0 = 0.5 * (surface.bounds[0] + surface.bounds[1]), 0.5 * (surface.bounds[2] + surface.bounds[3])
    px, py, pz, nx, ny, nz, _ = surface.query1(x0, y0)
    pos, axis = robot.pose_for_contact((px, py, pz), (nx, ny, nz), -tc.hover_gap)
    res = robot.ik(pos, axis, robot.q_home)
    backend.command(res.q)
    backend.step()
    sc = cfg.stroke
    if trigger is None:
        trigger = (sc.force / tc.trigger_force) if mode == "constant-force" else (
            sc.depth / tc.trigger_depth if mode == "constant-mrr" else 1.0)
    if not 0.0 <= trigger <= 1.0:
        raise InputError(f"trigger: {trigger:g} is outside [0, 1] (check teleop.trigger_force / trigger_depth)")
    target = _map_target(backend, part, target_depth) if mode == "map-aware" else None  # the raster's coverages

    def raster():
        # an operator's raster (beyond the thesis: the bump scenario) over 3 sigma around the bump
        from ..depthmap.paths import raster_path
        from ..depthmap.scenarios import raster_coverages

        tg = cfg.target
        center = (bump[2], bump[3]) if bump is not None else (x0, y0)
        half = 3.0 * (bump[1] if bump is not None else tg.bump_sigma)
        n = tg.coverages if target is None else raster_coverages(cfg, target, half, tg.lane, tg.raster_speed, know=know,
                                                                 max_force=cfg.safety.max_force, accel=tc.max_acceleration)
        path = raster_path(center, half, tg.lane, tg.raster_speed, tc.max_acceleration, rate, n)
        return PathScript(path, cfg.motion.max_speed, trigger=1.0,
                          plan={"center": center, "half": half, "lane": tg.lane, "speed": tg.raster_speed,
                                "coverages": n})

    device = open_input(input_spec, raster=raster, cfg=cfg, amplitude=sc.amplitude, peak_speed=sc.peak_speed,
                        max_speed=cfg.motion.max_speed, trigger=trigger, periods=stroke_periods)
    start = device.start_xy if isinstance(device, PathScript) else None
    if start is not None:
        x0, y0 = start
        px, py, pz, nx, ny, nz, _ = surface.query1(x0, y0)
        pos, axis = robot.pose_for_contact((px, py, pz), (nx, ny, nz), -tc.hover_gap)
        backend.command(robot.ik(pos, axis, robot.q_home).q)
        backend.step()
    map_law = None
    if mode == "map-aware":
        # on a curved panel the law plans and stamps the pad's contact footprints on the scan's surface (thesis 8.1)
        contact = None if (panel or tc.panel) == "flat" else operator_contact(cfg, know, surface)
        map_law = _map_law(cfg, backend, part, target_depth, device.plan if isinstance(device, PathScript) else None,
                           dt, rff, know, contact, target=target)
    settings = LoopSettings(rate=rate, mode=mode, max_speed=cfg.motion.max_speed, max_accel=tc.max_acceleration,
                            engage_threshold=tc.engage_threshold, hover_gap=tc.hover_gap,
                            approach_speed=tc.approach_speed, max_push_depth=cfg.controller.d_max,
                            depth_log_rate=tc.depth_log_rate, busy_wait=tc.busy_wait, spin_us=tc.spin_us,
                            require_start=input_spec in ("gamepad", "keyboard"))
    nx_, ny_ = know.normalization["x"], know.normalization["y"]
    normalization = NormalizationFit(nx_["slope_rad_per_n"], nx_["intercept_rad"], ny_["slope_rad_per_n"],
                                     ny_["intercept_rad"])
    # the force laws by mode name (the operator's buttons switch between them)
    laws = {"constant-force": ConstantForceLaw(tc.trigger_force),
            "constant-mrr": ConstantMrrLaw(mrr_law if (panel or tc.panel) == "flat" else operator_mrr(cfg, know, surface),
                                           tc.trigger_depth)}
    if map_law is not None:
        laws["map-aware"] = map_law
    injector = FaultInjector.parse(faults)
    dev = inject(injector, force_sensor=backend, sander=backend, input_device=device, robot=robot,
                 abort_force=cfg.safety.abort_force)
    loop = OperatorLoop(settings=settings, surface=surface, robot=dev.robot, controller=controller,
                        supervisor=SafetySupervisor.from_config(cfg), input_device=dev.input_device,
                        manipulator=backend, force_sensor=dev.force_sensor, sander=dev.sander, laws=laws,
                        omega=mrr_law.omega, normalization=normalization, world=backend,
                        injector=injector,
                        clocked=(backend, *dev.clocked,
                                 *((LawOnTheClock(map_law, float(mrr_law.omega(0.0))),) if map_law is not None else ())),
                        devices=(device, backend), logger=logger,
                        start_xy=(x0, y0), names={"mode": "--mode"})
    if isinstance(device, ReArm) and mode == "map-aware":
        # a scripted job toward a target: the operator re-presses after a recoverable fault, as a person does (the
        # thesis's strokes in the other modes are experiments of a fixed span, replayed as they were run)
        sup = loop.supervisor
        device.follow(lambda: sup.state.value, lambda: sup.faults)
    if logger is not None:
        logger.log_scan(0.0, pts, nrm)
    return TwinRun(loop, backend, surface, part, pts, nrm, design, script=device, map_law=map_law, knowledge=know)


def _map_target(backend, part, target_depth):
    """The map-aware law's target on the twin's removal grid: a uniform depth over the part, or its bump."""
    from ..depthmap import target_from_heights, uniform_target

    g = backend.grid
    X, Y = np.meshgrid(g.x, g.y)
    inside = part.contains(X, Y)
    if target_depth is not None:
        return uniform_target(g, target_depth, inside)
    if part.bumps:
        return target_from_heights(g, np.where(inside, part.height(X, Y), np.nan))
    raise InputError("--mode map-aware: give --target DEPTH or a bump (--bump-height ...)")


def _map_law(cfg: Config, backend, part, target_depth, plan=None, dt: float = 0.01, rate_feedforward: bool = True,
             know=None, contact=None, target=None):
    """The map-aware law (beyond the thesis) on the twin's removal grid.

    What the force loop can follow (lag, rise and fall rates) is measured on a model of it:
    the stack's controller stepping the stack's plant model (``ClosedForceLoop.from_knowledge``:
    the profile's identified plant and controller, or the thesis's values), never the twin's.

    The target is a uniform depth over the part, or the part's Bondo bump above a robust fit
    of the nominal surface (from a metrology scan of the part: the gantry LIDAR's 0.5 mm noise
    cannot resolve a 50 um repair). A scripted raster's plan gives the law its coverage
    forecast (never the path itself). The field is planned here, before the loop runs.
    ``contact``: ``(surface, pad modulus)`` the law's contact footprints use on a curved part.
    """
    from ..depthmap import MapAwareLaw
    from ..depthmap.forceloop import ClosedForceLoop, measure_response
    from ..depthmap.scenarios import plan_forecast

    g = backend.grid
    target = _map_target(backend, part, target_depth) if target is None else target
    forecast = None
    if plan:
        forecast = plan_forecast(g, plan, moves=contact is None)  # the plan's time on its lanes (and its moves
        # between coverages on a flat part), as ``simulate target``'s
    fmax = cfg.safety.max_force
    resp = measure_response(ClosedForceLoop.from_knowledge(cfg, know, dt, rate_feedforward=rate_feedforward), fmax, dt)
    speed = plan["speed"] if plan else None
    law = MapAwareLaw.from_config(cfg, target, forecast=forecast, response=resp, plan_speed=speed, max_force=fmax,
                                  k_p=None if know is None else know.k_p,
                                  **({} if contact is None else {"surface": contact[0], "pad_stiffness": contact[1]}))
    # planned now, at the orbit speed of the pad hovering (what the first tick sees), not on the loop's first
    # tick: 0.1-0.5 s there would make a real-time run's first ticks late
    from ..profile import knowledge

    law.plan(float((know if know is not None else knowledge(None, cfg)).rpm.omega(0.0)))
    from ..depthmap.process import blas_controller

    blas_controller()  # the BLAS libraries found now, not when the run starts (40-150 ms)
    return law


def run_target_metrics(run: TwinRun, cfg: Config, *, optimum: bool = False) -> dict:
    """A map-aware run's depth against its target, over the cells the pad swept while engaged.

    The pad's path from the first to the last tick it was engaged, approaching or sanding (a
    law that asks for little force keeps the supervisor approaching, pressing below the contact
    threshold, and the part is sanded all the same; one span: the optimum, with
    ``optimum``, may also press between sanding spans, so its ratio is conservative) and the
    twin's true removal; :func:`robosand.depthmap.runs.path_metrics` computes the metrics.
    """
    from ..depthmap.runs import path_metrics

    rec = run.loop.record.arrays()
    on = np.flatnonzero(np.isin(rec["state"], ("approach", "sanding")))
    if on.size < 2 or run.map_law is None or not np.any(rec["state"] == "sanding"):
        return {"reason": "no map-aware target, or the pad never sanded"}
    span = slice(int(on[0]), int(on[-1]) + 1)
    xy = np.column_stack([rec["x"][span], rec["y"][span]])
    f = np.nan_to_num(rec["f_true"][span].astype(float))
    return path_metrics(cfg, run.backend.grid, run.map_law.target.depth, run.backend.removal.depth,
                        rec["t"][span], xy, f, optimum=optimum, max_force=cfg.safety.max_force)
