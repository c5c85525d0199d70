"""The operator loop of thesis Fig. 2.1, at a fixed rate.

Each tick::

    input -> commanded path velocity (max speed, max acceleration)
          -> commanded location on the surface (clamped to the part)
          -> surface point + normal (SurfaceMap) -> linear speed v_l
          -> force reference f_ref (constant-force | constant-mrr (Eq. 3.19) | map-aware)
          -> safety supervisor (clamp, faults) -> ForceController (FF + PI) -> push depth d
          -> goal pose along the normal (+ normalization offsets, 6.3) -> IK -> joint command
          -> backend -> measured force, rpm, joints -> log / live view

The same loop drives the twin and the hardware: only the backend (manipulator, force
sensor, sander) and the input device differ. ``realtime=True`` paces on monotonic
deadlines; ``realtime=False`` (``--fast``) runs the twin on simulated time.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..kinematics import rotation_quaternion
from .command import limit_acceleration, stick_velocity, surface_speed
from .safety import State

MODES = ("constant-force", "constant-mrr", "map-aware")


@dataclass
class LoopSettings:
    """Per-run settings of the loop (from config section ``teleop`` and the CLI)."""

    rate: float = 100.0
    mode: str = "constant-mrr"
    max_speed: float = 0.18
    max_accel: float = 1.0
    trigger_force: float = 30.0
    trigger_depth: float = 10e-6
    engage_threshold: float = 0.05
    hover_gap: float = 5e-3
    approach_speed: float = 0.05
    max_push_depth: float = 25e-3
    depth_log_rate: float = 2.0
    depth_log_factor: int = 4
    busy_wait: bool = False
    require_start: bool = False  # a physical controller: nothing sands until the operator presses Start


class LoopRecord:
    """What the loop remembers of each tick (for the summary and the report), column by column.

    One float64 row per tick (and the safety state as a small code) in an array that doubles when
    full: about 90 bytes a tick (an hour at 1 kHz: 0.3 GB), where Python lists of floats took about
    four times that. The run log (MCAP) is the complete record; this one feeds the summary.
    """

    COLUMNS = ("t", "x", "y", "f_ref", "f_meas", "f_true", "rpm", "d", "compute_s", "period_s")
    STATES = tuple(st.value for st in State)

    def __init__(self, capacity: int = 4096):
        self._buf = np.empty((max(int(capacity), 16), len(self.COLUMNS)))
        self._state = np.empty(self._buf.shape[0], dtype=np.uint8)
        self._code = {v: i for i, v in enumerate(self.STATES)}
        self.n = 0

    def append(self, t, x, y, f_ref, f_meas, f_true, rpm, d, state: str, compute_s, period_s) -> None:
        """One tick's row (the columns in :attr:`COLUMNS` order, the state by its name)."""
        i = self.n
        if i == self._buf.shape[0]:
            self._buf = np.concatenate([self._buf, np.empty_like(self._buf)])
            self._state = np.concatenate([self._state, np.empty_like(self._state)])
        self._buf[i] = (t, x, y, f_ref, f_meas, f_true, rpm, d, compute_s, period_s)
        self._state[i] = self._code[state]
        self.n = i + 1

    def __len__(self) -> int:
        return self.n

    def arrays(self) -> dict:
        """Every column as an array of the ticks so far (copies); ``state`` as the states' names."""
        out = {c: self._buf[:self.n, k].copy() for k, c in enumerate(self.COLUMNS)}
        out["state"] = np.asarray(self.STATES, dtype=object)[self._state[:self.n]].astype(str)
        return out


class OperatorLoop:
    """Fig. 2.1 as a loop object. Construct with its blocks, then :meth:`run`."""

    def __init__(self, *, settings: LoopSettings, surface, robot, controller, supervisor, input_device,
                 manipulator, force_sensor, sander, mrr_law, normalization=None, world=None, faults=None,
                 logger=None, viz=None, map_law=None, start_xy=(0.0, 0.0), abort_force: float = 50.0):
        self.s = settings
        self.surface, self.robot, self.controller = surface, robot, controller
        self.supervisor, self.input = supervisor, input_device
        self.manipulator, self.force_sensor, self.sander = manipulator, force_sensor, sander
        self.mrr_law, self.normalization, self.world = mrr_law, normalization, world
        self.faults, self.logger, self.viz, self.map_law = faults, logger, viz, map_law
        self.start_xy = start_xy
        self.abort_force = abort_force
        if settings.mode not in MODES:
            from ..errors import InputError

            raise InputError(f"--mode: expected one of {', '.join(MODES)}, got {settings.mode!r}")
        if settings.mode == "map-aware" and map_law is None:
            from ..errors import InputError

            raise InputError("--mode map-aware: needs a target (no map-aware law was given)")
        self.record = LoopRecord()
        self.fault_events: list[dict] = []

    # ---- the loop ----
    def run(self, duration: float, realtime: bool = True) -> dict:
        from .pacing import Pacer
        from .safety import Action, Observation, State

        s = self.s
        pacer = Pacer(s.rate, realtime=realtime, spin_s=(1.0 / s.rate) if s.busy_wait else 5e-4)
        dt = pacer.period
        x, y = self.start_xy
        vx = vy = 0.0
        q = np.array(self.manipulator.joints(), dtype=float)
        d_cmd = -s.hover_gap
        ik_ok, in_ws = True, True
        held = None
        f_meas = 0.0
        rec = self.record
        n_ticks = int(round(duration * s.rate))
        next_depth_log = 0.0
        overrun_last = 0.0
        fault_seen: set = set()
        offsets = (0.0, 0.0)
        obs = Observation(t=0.0)
        # the operator's buttons (2.2.2: the Xbox controller): X / Y / A pick the force law, Start arms the
        # loop (physical controllers only), Back / Stop ends the run after a retract, B is the E-stop
        mode = s.mode
        prev_buttons = frozenset()
        armed = not s.require_start
        stopping = False
        self.mode_changes = []
        from .watchdog import Watchdog

        watchdog = Watchdog(getattr(getattr(self.supervisor, "config", None), "stall_time", 0.02),
                            lambda q_last: self._retract_joints(q_last))
        self.watchdog = watchdog
        switch = sys.getswitchinterval()
        pacer.start()
        if realtime:
            # the watchdog thread must get the GIL soon even while this thread computes or spins
            sys.setswitchinterval(5e-4)
            watchdog.start(pacer.now)
            if hasattr(self.force_sensor, "clock"):
                self.force_sensor.clock = pacer.now
        t = 0.0
        for k in range(n_ticks):
            if k:
                t, period = pacer.wait()
            else:
                period = dt
            if self.faults is not None:
                stall = self.faults.stall_between(t - dt, t) if k else 0.0
                if stall > 0:
                    if realtime:
                        pacer.stall(stall)  # the watchdog thread lifts the pad meanwhile
                        self._simulated_stall(t, stall, dt, None)  # the twin's world catches up
                    else:
                        self._simulated_stall(t, stall, dt, watchdog)
                        pacer.stall(stall)
                    t = pacer.now()
                    period = dt + stall
            # a tick counts as late (an overrun for the supervisor) past the scheduler's normal jitter:
            # a quarter period, at least 0.5 ms; smaller delays are jitter, not overruns
            late = period - dt
            overrun_last = late if late > max(0.25 * dt, 5e-4) else 0.0
            c0 = time.perf_counter()
            # 1. operator input
            inp = self.input.poll(t)
            if self.faults is not None:
                inp = self.faults.apply_input(t, inp)
            # 2. commanded path velocity and location (clamped to the part)
            vxd, vyd = stick_velocity(inp.stick_x, inp.stick_y, s.max_speed) if inp.connected else (0.0, 0.0)
            vx, vy = limit_acceleration(vx, vy, vxd, vyd, s.max_accel, dt)
            nxp, nyp = x + vx * dt, y + vy * dt
            # 3. surface point and normal (off the part: the nearest point of it, i.e. clamped)
            px, py, pz, nx, ny, nz, on_part = self.surface.query1(nxp, nyp)
            if px != nxp:
                vx = 0.0
            if py != nyp:
                vy = 0.0
            x, y = px, py
            v_l = surface_speed(vx, vy, nx, ny, nz)
            # 4. measurements
            w = self.force_sensor.read()
            if self.faults is not None:
                w = self.faults.apply_wrench(t, w, held, self.abort_force)
            held = w
            f_meas = float(w.force[2])
            rpm = float(self.sander.rpm())
            if self.faults is not None:
                rpm = self.faults.apply_rpm(t, rpm)
            pressed = inp.buttons - prev_buttons
            prev_buttons = inp.buttons
            if pressed:
                new_mode = ("constant-force" if "x" in pressed else "constant-mrr" if "y" in pressed else
                            "map-aware" if ("a" in pressed and self.map_law is not None) else mode)
                if new_mode != mode:
                    mode = new_mode
                    self.mode_changes.append({"t_s": t, "mode": mode})
                armed = armed or "start" in pressed
                stopping = stopping or "stop" in pressed or "back" in pressed
            # 5. force reference from the mode
            engage = armed and not stopping and inp.connected and inp.trigger > s.engage_threshold
            if mode == "constant-force":
                f_req = inp.trigger * s.trigger_force
            elif mode == "constant-mrr":
                f_req = self.mrr_law(inp.trigger * s.trigger_depth, v_l)  # Eq. 3.19 at the rpm model's omega
            else:
                omega = self.mrr_law.omega(f_meas) if math.isfinite(f_meas) else 0.0
                f_req = self.map_law.command(x, y, vx, vy, max(f_meas, 0.0) if math.isfinite(f_meas) else 0.0,
                                             float(omega), dt) if engage else 0.0
            # 6. safety
            ob = obs  # one Observation, refilled every tick (no allocation in the loop)
            ob.t, ob.force, ob.ft_fresh, ob.ft_age, ob.rpm = t, f_meas, w.fresh, max(t - w.t, 0.0), rpm
            ob.input_connected, ob.estop = inp.connected, ("estop" in inp.buttons or "b" in inp.buttons)
            ob.engage, ob.ik_ok, ob.in_workspace, ob.overrun, ob.f_ref = engage, ik_ok, in_ws, overrun_last, f_req
            was_approaching = self.supervisor.state is State.APPROACH
            dec = self.supervisor.update(ob)
            if was_approaching and dec.state == State.SANDING and self.map_law is not None and math.isfinite(f_meas):
                self.map_law.follow_from(max(f_meas, 0.0))  # first contact: its reference ran ahead in the air
            for fault in dec.faults:
                if fault.kind not in fault_seen:
                    fault_seen.add(fault.kind)
                    self.fault_events.append({"kind": fault.kind, "t_s": fault.t, "action": dec.action.value,
                                              "detail": fault.detail})
            # 7. force control -> push depth along the normal
            if dec.state in (State.SANDING, State.APPROACH) and dec.action == Action.NONE:
                d_goal = self.controller.step(dec.f_ref, f_meas if math.isfinite(f_meas) else dec.f_ref)
                if dec.state == State.APPROACH and d_goal > d_cmd:
                    # approach: press in no faster than approach_speed (no slamming into the part)
                    d_cmd = min(d_goal, d_cmd + s.approach_speed * dt)
                else:
                    d_cmd = d_goal
                f_for_offsets = dec.f_ref
            else:
                self.controller.reset()
                d_cmd = -s.hover_gap  # retract / hover along the normal, at once
                f_for_offsets = 0.0
            if self.normalization is not None:
                offsets = self.normalization.offsets(f_for_offsets)
            # 8. goal pose -> IK -> joint command
            pos, axis = self.robot.pose_for_contact((px, py, pz), (nx, ny, nz), d_cmd, offsets)
            res = self.robot.ik(pos, axis, q)
            if self.faults is not None:
                res = self.faults.apply_ik(t, res)
            ik_ok = bool(res.ok)
            in_ws = bool(self.robot.in_workspace(pos))
            if ik_ok and math.isfinite(float(res.q.sum())):
                q = res.q
                self.manipulator.command(q)
            watchdog.kick(t, q)
            compute = time.perf_counter() - c0
            if stopping and dec.state == State.IDLE:
                self._log_tick(rec, t, x, y, dec, f_meas, rpm, d_cmd, compute, period)
                break
            # 9. the world moves (twin only); the map-aware law books what this tick removed
            if self.world is not None:
                self.world.step(dt)
            # (also while approaching: a law that asks for little force keeps the supervisor there, pressing
            # lightly below the contact threshold, and the part is sanded all the same)
            if (self.map_law is not None and dec.state in (State.SANDING, State.APPROACH) and math.isfinite(f_meas)
                    and f_meas > 0.0):
                self.map_law.record(x, y, v_l, f_meas, float(self.mrr_law.omega(f_meas)), dt)
            self._log_tick(rec, t, x, y, dec, f_meas, rpm, d_cmd, compute, period)
            if self.logger is not None or self.viz is not None:
                self._publish(t, dec, f_meas, d_cmd, rpm, q, inp, next_depth_log <= t)
                if next_depth_log <= t:
                    next_depth_log = t + 1.0 / s.depth_log_rate
        watchdog.stop()
        sys.setswitchinterval(switch)
        for tw in watchdog.fired_at:
            self.fault_events.append({"kind": "loop-stall", "t_s": tw, "action": "retract",
                                      "detail": "watchdog: no tick for the stall time; the gantry lifted the pad"})
        first: dict = {}
        for ev in sorted(self.fault_events, key=lambda ev: ev["t_s"]):
            first.setdefault(ev["kind"], ev)  # the first detection of each kind (watchdog or supervisor)
        self.fault_events = list(first.values())
        if self.logger is not None and self.world is not None and hasattr(self.world, "removal"):
            self.logger.log_depth(t, self.world.grid, self.world.removal.depth)
        self.overruns = pacer.overruns
        return self.summary(realtime)

    def _log_tick(self, rec, t, x, y, dec, f_meas, rpm, d_cmd, compute, period) -> None:
        rec.append(t, x, y, dec.f_ref, f_meas, getattr(self.world, "force_true", math.nan), rpm, d_cmd,
                   dec.state.value, compute, period)

    def _retract_joints(self, q):
        """The watchdog's retract: the last joints with the gantry's z axis raised by the hover gap plus the
        push-depth range (a joint-space move, no kinematics needed while the loop is stalled)."""
        lift = getattr(self.robot, "lift_joints", None)
        if lift is not None:
            self.manipulator.command(lift(q, self.s.hover_gap + self.s.max_push_depth))

    def _simulated_stall(self, t, stall, dt, watchdog):
        """Simulated time: the world goes on during a stall under the last command; the watchdog acts in it."""
        n = max(int(round(stall / dt)), 1)
        for i in range(1, n + 1):
            if watchdog is not None:
                watchdog.check(t + i * dt)
            if self.world is not None:
                self.world.step(dt)

    def _publish(self, t, dec, f_meas, d, rpm, q, inp, depth_now):
        lg = self.logger
        pos, rot = self.robot.fk(q)
        quat = rotation_quaternion(rot)
        if lg is not None:
            lg.log_force(t, dec.f_ref, f_meas, d)
            lg.log_rpm(t, rpm)
            lg.log_pose(t, pos, quat)
            lg.log_joints(t, self.robot.joint_names, q)
            lg.log_input(t, inp)
            lg.log_safety(t, dec.state.value, [f.kind for f in dec.faults])
            if depth_now and self.world is not None and hasattr(self.world, "depth_preview"):
                # a block-averaged preview while running (a full map costs milliseconds to encode: a missed
                # tick at 1 kHz); the full-resolution map is logged once at the end
                lg.log_depth(t, *self.world.depth_preview(self.s.depth_log_factor))
        if self.viz is not None:
            self.viz.publish("/sander/force", t, {"reference_n": dec.f_ref, "measured_n": f_meas, "push_depth_m": d})

    def summary(self, realtime: bool) -> dict:
        r = self.record.arrays()
        sanding = r["state"] == "sanding"
        err = (r["f_ref"] - r["f_meas"])[sanding]
        comp = r["compute_s"]
        per = r["period_s"][1:]
        jitter = np.abs(per - 1.0 / self.s.rate) if realtime and per.size else np.zeros(1)
        faults = []
        specs = self.faults.specs if self.faults is not None else ()
        for ev in self.fault_events:
            starts = [sp.start for sp in specs if sp.kind == ev["kind"] and sp.start <= ev["t_s"] + 1e-9]
            faults.append({"kind": ev["kind"], "t_s": ev["t_s"],
                           "detected_after_ms": 1e3 * (ev["t_s"] - max(starts)) if starts else None,
                           "action": ev["action"], "injected": bool(starts)})
        return {
            "ticks": int(r["t"].size), "rate_hz": self.s.rate, "duration_s": float(r["t"][-1]) if r["t"].size else 0.0,
            "mode": self.s.mode, "mode_changes": getattr(self, "mode_changes", []), "realtime": realtime,
            "tick_compute_p99_ms": float(np.percentile(comp, 99) * 1e3) if comp.size else 0.0,
            "period_jitter_p99_ms": float(np.percentile(jitter, 99) * 1e3),
            "overruns": int(getattr(self, "overruns", 0)),
            "force_tracking_rmse_n": float(np.sqrt(np.mean(err ** 2))) if err.size else None,
            "max_force_n": float(np.nanmax(r["f_meas"])) if r["f_meas"].size else 0.0,
            "sanding_s": float(sanding.sum() / self.s.rate),
            "faults": faults,
            "final_state": str(r["state"][-1]) if r["state"].size else "idle",
        }
