"""The operator loop of thesis Fig. 2.1, at a fixed rate, as named stages on the ports.

Each tick (:meth:`OperatorLoop.tick`) runs the stages in order, each a small method on a
:class:`LoopState` that the stages fill and read::

    sense      input, F/T sample, rpm, the buttons (mode, arm, stop), engage; the tick's lateness
    path       commanded path velocity (max speed, max acceleration) -> location on the surface
               (clamped to the part) -> surface point + normal (SurfaceMap) -> linear speed v_l
    reference  the active force law (robosand.control.laws.ForceLaw, by mode name) -> f_ref
    supervise  the safety supervisor (clamp, faults, states); first contact restarts the laws' reference
    control    ForceController (FF + PI) -> push depth d along the normal (+ normalization offsets, 6.3)
    actuate    goal pose -> IK -> joint command; kick the watchdog
    advance    the world moves (twin only); the laws book the force the tick delivered
    publish    the record row, the run log / live view

The same loop drives the twin and the hardware: only the devices behind the ports
(:mod:`robosand.ports`) differ, and the application layer wires them. Faults are injected by
wrapping the devices (:mod:`robosand.runtime.faults`); the loop checks for none. ``realtime=True``
paces on monotonic deadlines; ``realtime=False`` (``--fast``) runs the twin on simulated time.
"""

from __future__ import annotations

import gc
import math
import sys
import time

import numpy as np

from ..control.laws import MODES, mode_for_buttons
from ..errors import InputError, option_name
from ..kinematics import rotation_quaternion
from .command import limit_acceleration, stick_velocity, surface_speed
from .record import LoopRecord
from .safety import Action, State
from .state import LoopSettings, LoopState


class OperatorLoop:
    """Fig. 2.1 as a loop object. Construct with its blocks, then :meth:`run`.

    ``laws`` maps mode names (:data:`robosand.control.laws.MODES`) to force laws; the operator's
    buttons switch between them. ``omega`` is the stack's rpm model (force N -> orbit speed rad/s)
    that the laws see. ``world`` is a :class:`robosand.ports.World` (the twin) or None (hardware);
    ``stall(t0, t1)`` the seconds the loop must stall on the tick covering ``[t0, t1)`` (the
    loop-stall fault); ``clocked`` the devices that read the loop's clock; ``devices`` the devices
    :meth:`run` closes at its end (default: input, force sensor, sander and manipulator, each once).
    ``names`` maps a setting (``mode``) to what errors call it, e.g. the caller's option
    (:func:`robosand.errors.option_name`).
    """

    def __init__(self, *, settings: LoopSettings, surface, robot, controller, supervisor, input_device,
                 manipulator, force_sensor, sander, laws: dict, omega, normalization=None, world=None,
                 stall=None, fault_specs=(), clocked=(), devices=None, logger=None, start_xy=(0.0, 0.0),
                 injector=None, names=None):
        self.s = settings
        self.surface, self.robot, self.controller = surface, robot, controller
        self.supervisor, self.input = supervisor, input_device
        self.manipulator, self.force_sensor, self.sander = manipulator, force_sensor, sander
        self.laws, self.omega, self.normalization, self.world = dict(laws), omega, normalization, world
        self._laws = tuple(self.laws.values())
        self.stall, self.fault_specs, self.clocked = stall, tuple(fault_specs), tuple(clocked)
        self.injector = injector  # the FaultInjector: when each injected fault fired, for its outcome
        if injector is not None:
            self.fault_specs = tuple(injector.specs)
            if stall is None and injector:
                self.stall = injector.stall_due
        self.logger, self.start_xy = logger, start_xy
        if devices is None:
            devices = (input_device, force_sensor, sander, manipulator)
        self.devices = tuple(d for i, d in enumerate(devices) if not any(d is e for e in devices[:i]))
        opt = option_name(names, "mode")
        if settings.mode not in MODES:
            raise InputError(f"{opt}: expected one of {', '.join(MODES)}, got {settings.mode!r}")
        if not settings.spin_us >= 0.0:
            raise InputError(f"{option_name(names, 'teleop.spin_us')}: must be 0 or more (µs), got {settings.spin_us!r}")
        if settings.mode not in self.laws:
            raise InputError(f"{opt} {settings.mode}: needs a target (no {settings.mode} law was given)")
        self.record = LoopRecord()
        self.fault_events: list[dict] = []
        self._detections: list[dict] = []  # every fault the supervisor or the watchdog saw, in order
        self.mode_changes: list[dict] = []
        self.overruns = 0
        self._q_push = 0.0  # push depth (m) of the last joints the IK solved
        self._lifted = 0.0  # how far (m) the last joints commanded hold the pad's face out of the part
        self.watchdog = self._watchdog()

    def _watchdog(self):
        from .watchdog import Watchdog

        return Watchdog(self.supervisor.config.stall_time, self._retract_joints)

    def new_state(self, dt: float) -> LoopState:
        """The state at the start of a run: over ``start_xy``, hovering, at the manipulator's joints."""
        s = self.s
        x, y = self.start_xy
        return LoopState(dt=dt, period=dt, x=x, y=y, mode=s.mode, armed=not s.require_start, d_cmd=-s.hover_gap,
                         q=np.array(self.manipulator.joints(), dtype=float))

    # ---- the run ----
    def run(self, duration: float, realtime: bool = True) -> dict:
        """Tick for ``duration`` seconds (or until the operator stops); returns the summary.

        Whatever happens (a device raising, a driver's timeout), the watchdog stops, the
        interpreter's switch interval is restored and every device is closed once.
        """
        from .pacing import Pacer

        s = self.s
        pacer = Pacer(s.rate, realtime=realtime, spin_s=(1.0 / s.rate) if s.busy_wait else s.spin_us * 1e-6)
        dt = pacer.period
        st = self.new_state(dt)
        self.watchdog = wd = self._watchdog()
        switch = sys.getswitchinterval()
        try:
            if realtime:
                # what exists now (modules, the scan, the maps) is out of the collector's reach for the
                # run, so a full collection walks only what the run made: one over the whole heap
                # stopped the loop 16.6 ms in a 10 s run at 500 Hz here, 31 ms under load (a loop stall)
                gc.collect()
                gc.freeze()
            for dev in self.clocked:  # before the clock starts: a device's set-up (a worker's fork) delays no tick
                dev.use_clock(pacer.now)
            pacer.start()
            if realtime:
                # the watchdog thread must get the GIL soon even while this thread computes or spins
                sys.setswitchinterval(5e-4)
                wd.start(pacer.now)
            if self.injector is not None:
                self.injector.reset()
            self._detections = []
            for k in range(int(round(duration * s.rate))):
                if k:
                    st.t, st.period = pacer.wait()
                if self.stall is not None and self._stall(st, pacer, realtime, duration):
                    break  # stalled past the end of the run
                if not self.tick(st):
                    break
            else:
                self._end_off_the_part(st, pacer)
            # the ticks are over: the full map may wait for the world's stamps still being made (the twin's
            # stamp worker), which is no loop stall
            wd.stop()
            if self.logger is not None and self.world is not None:
                self.logger.log_depth(st.t, *self.world.depth_map())
        finally:
            wd.stop()
            pacer.stop()
            sys.setswitchinterval(switch)
            if realtime:
                gc.unfreeze()
            for dev in self.clocked:
                dev.use_clock(None)
            self._close()
        for tw in wd.fired_at:
            self.fault_events.append({"kind": "loop-stall", "t_s": tw, "action": "retract",
                                      "detail": "watchdog: no tick for the stall time; the gantry lifted the pad"})
            self._detections.append({"kind": "loop-stall", "t_s": tw, "action": "retract"})
        self._detections.sort(key=lambda ev: ev["t_s"])
        first: dict = {}
        for ev in sorted(self.fault_events, key=lambda ev: ev["t_s"]):
            first.setdefault(ev["kind"], ev)  # the first detection of each kind (watchdog or supervisor)
        self.fault_events = list(first.values())
        self.overruns = pacer.overruns
        return self.summary(realtime)

    def tick(self, st: LoopState) -> bool:
        """One tick of the stages; False when the operator's stop has ended the run."""
        c0 = time.perf_counter()
        self.sense(st)
        self.path(st)
        self.reference(st)
        self.supervise(st)
        self.control(st)
        self.actuate(st)
        st.compute = time.perf_counter() - c0
        if st.stopping and st.dec.state is State.IDLE:
            self.publish(st)  # the last row, off the part, in the record and the log alike
            return False
        self.advance(st)
        self.publish(st)
        return True

    # ---- the stages ----
    def sense(self, st: LoopState) -> None:
        """Operator input, F/T sample and rpm; the buttons; whether the operator asks to sand."""
        s = self.s
        # a tick counts as late (an overrun for the supervisor) past the scheduler's normal jitter:
        # a quarter period, at least 0.5 ms; smaller delays are jitter, not overruns
        late = st.period - st.dt
        st.overrun = late if late > max(0.25 * st.dt, 5e-4) else 0.0
        inp = st.inp = self.input.poll(st.t)
        w = st.wrench = self.force_sensor.read()
        st.f_meas = float(w.force[2])
        st.rpm = float(self.sander.rpm())
        # the operator's buttons (2.2.2: the Xbox controller): X / Y / A pick the force law, Start arms the
        # loop (physical controllers only), Back / Stop ends the run after a retract, B is the E-stop
        pressed = inp.buttons - st.prev_buttons
        st.prev_buttons = inp.buttons
        if pressed:
            mode = mode_for_buttons(pressed, st.mode, self.laws)
            if mode != st.mode:
                st.mode = mode
                self.mode_changes.append({"t_s": st.t, "mode": mode})
            st.armed = st.armed or "start" in pressed
            st.stopping = st.stopping or "stop" in pressed or "back" in pressed
        st.engage = st.armed and not st.stopping and inp.connected and inp.trigger > s.engage_threshold

    def path(self, st: LoopState) -> None:
        """Commanded path velocity and location, clamped to the part; the surface there; v_l."""
        s, dt, inp = self.s, st.dt, st.inp
        vxd, vyd = stick_velocity(inp.stick_x, inp.stick_y, s.max_speed) if inp.connected else (0.0, 0.0)
        vx, vy = limit_acceleration(st.vx, st.vy, vxd, vyd, s.max_accel, dt)
        nxp, nyp = st.x + vx * dt, st.y + vy * dt
        # off the part: the nearest point of it, i.e. clamped (and the velocity across the edge stops)
        px, py, pz, nx, ny, nz, _ = self.surface.query1(nxp, nyp)
        if px != nxp:
            vx = 0.0
        if py != nyp:
            vy = 0.0
        st.vx, st.vy, st.x, st.y = vx, vy, px, py
        st.px, st.py, st.pz, st.nx, st.ny, st.nz = px, py, pz, nx, ny, nz
        st.v_l = surface_speed(vx, vy, nx, ny, nz)

    def reference(self, st: LoopState) -> None:
        """The active law's force reference while engaged (0 otherwise), from this tick's LawInput."""
        f = st.f_meas
        li = st.law
        li.t, li.dt, li.x, li.y, li.vx, li.vy, li.v_l = st.t, st.dt, st.x, st.y, st.vx, st.vy, st.v_l
        li.trigger, li.engaged = st.inp.trigger, st.engage
        li.force = f if 0.0 < f < math.inf else 0.0  # finite and >= 0 (NaN -> 0)
        li.omega = float(self.omega(li.force))
        st.f_req = self.laws[st.mode].command(li) if st.engage else 0.0

    def supervise(self, st: LoopState) -> None:
        """The safety supervisor's decision; first contact restarts the laws from the measured force."""
        inp, w, f = st.inp, st.wrench, st.f_meas
        ob = st.obs  # one Observation, refilled every tick (no allocation in the loop)
        ob.t, ob.force, ob.ft_fresh, ob.ft_age, ob.rpm = st.t, f, w.fresh, max(st.t - w.t, 0.0), st.rpm
        ob.input_connected, ob.estop = inp.connected, ("estop" in inp.buttons or "b" in inp.buttons)
        ob.engage, ob.ik_ok, ob.in_workspace, ob.overrun, ob.f_ref = (st.engage, st.ik_ok, st.in_ws, st.overrun,
                                                                      st.f_req)
        was_approaching = self.supervisor.state is State.APPROACH
        dec = st.dec = self.supervisor.update(ob)
        if was_approaching and dec.state is State.SANDING and math.isfinite(f):
            for law in self._laws:
                law.follow_from(max(f, 0.0))  # first contact: a reference that ran ahead in the air restarts
        for fault in dec.faults:
            self._detections.append({"kind": fault.kind, "t_s": fault.t, "action": dec.action.value})
            if all(ev["kind"] != fault.kind for ev in self.fault_events):
                self.fault_events.append({"kind": fault.kind, "t_s": fault.t, "action": dec.action.value,
                                          "detail": fault.detail})

    def control(self, st: LoopState) -> None:
        """Force control -> push depth along the normal (retract: hover at once); normalization offsets."""
        s, dec = self.s, st.dec
        if (dec.state is State.SANDING or dec.state is State.APPROACH) and dec.action is Action.NONE:
            f = st.f_meas
            d_goal = self.controller.step(dec.f_ref, f if math.isfinite(f) else dec.f_ref)
            if dec.state is State.APPROACH and d_goal > st.d_cmd:
                # approach: press in no faster than approach_speed (no slamming into the part)
                st.d_cmd = min(d_goal, st.d_cmd + s.approach_speed * st.dt)
            else:
                st.d_cmd = d_goal
            f_for_offsets = dec.f_ref
        else:
            self.controller.reset()
            st.d_cmd = -s.hover_gap  # retract / hover along the normal, at once
            f_for_offsets = 0.0
        if self.normalization is not None:
            st.offsets = self.normalization.offsets(f_for_offsets)

    def actuate(self, st: LoopState) -> None:
        """Goal pose -> IK -> joint command; a retract lifts the gantry's z axis on top; the watchdog sees it.

        Retracting (or stopped), the pad goes to the hover pose along the normal and the gantry's z axis
        rises by the push-depth range on top, in joint space: together past the controller's full
        pull-away. When the IK fails the lift needs none: the last good joints with the gantry raised
        by the hover gap plus the range (as the watchdog does), so a failed IK never holds a pressing pose.
        """
        rob = self.robot
        pos, axis = rob.pose_for_contact((st.px, st.py, st.pz), (st.nx, st.ny, st.nz), st.d_cmd, st.offsets)
        res = rob.ik(pos, axis, st.q)
        q = res.q
        st.ik_ok = bool(res.ok) and math.isfinite(float(q @ q))  # finite only if every joint is
        st.in_ws = bool(rob.in_workspace(pos))
        action = st.dec.action if st.dec is not None else Action.NONE
        if action is Action.RETRACT or action is Action.STOP:
            s = self.s
            if st.ik_ok:
                st.q, self._q_push = res.q, st.d_cmd
                q_cmd = rob.lift_joints(st.q, s.max_push_depth)
                self._lifted = s.max_push_depth - st.d_cmd
            else:
                q_cmd = rob.lift_joints(st.q, self._retract_lift())
                self._lifted = self._retract_lift() - self._q_push
            self.manipulator.command(q_cmd)
            self.watchdog.kick(st.t, q_cmd)
            return
        if st.ik_ok:
            st.q, self._q_push, self._lifted = res.q, st.d_cmd, -st.d_cmd
            self.manipulator.command(st.q)
        self.watchdog.kick(st.t, st.q)

    def _retract_lift(self) -> float:
        """How far to raise the gantry's z over the last good joints (pushed ``_q_push`` into the part):
        out of the push, then the hover gap and the whole push-depth range beyond it."""
        return max(self._q_push, 0.0) + self.s.hover_gap + self.s.max_push_depth

    def advance(self, st: LoopState) -> None:
        """The world moves (twin only); the laws book what the tick delivered while the pad pressed.

        Booked also while approaching: a law that asks for little force keeps the supervisor there,
        pressing lightly below the contact threshold, and the part is sanded all the same.
        """
        if self.world is not None:
            self.world.step(st.dt)
        f, state = st.f_meas, st.dec.state
        if (state is State.SANDING or state is State.APPROACH) and 0.0 < f < math.inf:
            li = st.law
            for law in self._laws:
                law.record(li, f, li.omega)

    def publish(self, st: LoopState) -> None:
        """The tick's record row; the run log or live view (a depth preview every 1 / depth_log_rate s)."""
        pos, rot = self.robot.fk(st.q)  # the pad's pose from the joints: the record and the log alike
        self._record(st, pos)
        lg = self.logger
        if lg is None:
            return
        t, dec = st.t, st.dec
        # the tick's six messages in one call (the run log packs them into one preallocated row)
        lg.log_tick(t, dec.f_ref, st.f_meas, st.d_cmd, st.rpm, pos, rotation_quaternion(rot), self.robot.joint_names,
                    st.q, st.inp, dec.state.value, tuple(f.kind for f in dec.faults) if dec.faults else ())
        if st.next_depth_log <= t:
            st.next_depth_log = t + 1.0 / self.s.depth_log_rate
            if self.world is not None:
                # a block-averaged preview while running (a full map costs milliseconds to encode: a missed
                # tick at 1 kHz); the full-resolution map is logged once at the end
                lg.log_depth(t, *self.world.depth_preview(self.s.depth_log_factor))

    # ---- helpers ----
    def _record(self, st: LoopState, pos) -> None:
        dec = st.dec
        self.record.append(st.t, st.x, st.y, dec.f_ref, st.f_meas,
                           self.world.force_true if self.world is not None else math.nan, st.rpm, st.d_cmd,
                           dec.state.value, st.compute, st.period, float(pos[0]), float(pos[1]),
                           [f.kind for f in dec.faults] if dec.faults else ())

    def samples(self):
        """The run's ticks as its log holds them (:class:`robosand.runtime.numbers.RunSamples`)."""
        from .numbers import RunSamples

        return RunSamples.from_record(self.record.arrays(), self.record.faults)

    def _end_off_the_part(self, st: LoopState, pacer) -> None:
        """The run's time is up: the operator's engage ends, the loop retracts until the part is unloaded.

        Ticks on past the duration (at most the supervisor's retract bound and a margin) until the
        supervisor reads the measured force below the contact force (idle) or has stopped."""
        st.stopping = True
        n = int(math.ceil((self.supervisor.config.retract_time + 0.1) * self.s.rate))
        for _ in range(n):
            dec = st.dec
            if dec is not None and dec.state is State.STOPPED and st.f_meas < self.supervisor.config.contact_force:
                return
            if dec is not None and dec.state is State.IDLE and st.f_meas < self.supervisor.config.contact_force:
                return
            st.t, st.period = pacer.wait()
            if not self.tick(st):
                return

    def _stall(self, st: LoopState, pacer, realtime: bool, duration: float = math.inf) -> bool:
        """A loop-stall fault due at this tick: the loop stops ticking for a while (the watchdog lifts the
        pad meanwhile). Each stall fires once, at the first tick at or after its start; one that lasts
        past the end of the run is cut there and ends the run (True)."""
        stall = self.stall(st.t - st.dt, st.t) if self.injector is None else self.stall(st.t)
        if stall > 0:
            past_end = stall >= duration - st.t
            stall = min(stall, max(duration - st.t, 0.0))
            if realtime:
                pacer.stall(stall)
                self._simulated_stall(st.t, stall, st.dt, None)  # the twin's world catches up
            else:
                self._simulated_stall(st.t, stall, st.dt, self.watchdog)
                pacer.stall(stall)
            st.t = pacer.now()
            st.period = st.dt + stall
            return past_end
        return False

    def _simulated_stall(self, t, stall, dt, watchdog):
        """Simulated time: the world goes on during a stall under the last command; the watchdog acts in it."""
        n = max(int(round(stall / dt)), 1)
        for i in range(1, n + 1):
            if watchdog is not None:
                watchdog.check(t + i * dt)
            if self.world is not None:
                self.world.step(dt)

    def _retract_joints(self, q):
        """The watchdog's retract: the last joints with the pad raised out of its push, by the hover gap and
        the push-depth range beyond (a joint-space move, no kinematics needed while the loop is stalled)."""
        s = self.s
        lift = max(s.hover_gap + s.max_push_depth - self._lifted, 0.0)
        self.manipulator.command(self.robot.lift_joints(q, lift))

    def _close(self) -> None:
        """Close every device once; the first error is raised after all were tried."""
        err = None
        for dev in self.devices:
            try:
                dev.close()
            except Exception as exc:  # noqa: BLE001 -- the others must still be closed
                err = err or exc
        if err is not None:
            raise err

    def summary(self, realtime: bool) -> dict:
        from .faults import run_faults
        from .numbers import RunSamples, excluded, fault_spans, force_tracking_rmse

        r = self.record.arrays()
        sanding = r["state"] == "sanding"
        samples = RunSamples.from_record(r, self.record.faults)
        unreliable, spans = fault_spans(samples, self.supervisor.config, self.supervisor.rpm_pinned)
        comp = r["compute_s"]
        per = r["period_s"][1:]
        jitter = np.abs(per - 1.0 / self.s.rate) if realtime and per.size else np.zeros(1)
        faults = run_faults(self.injector, self.fault_specs, self.fault_events, self._detections, r["t"],
                            r["state"], self.s.rate)
        return {
            "ticks": int(r["t"].size), "rate_hz": self.s.rate, "duration_s": float(r["t"][-1]) if r["t"].size else 0.0,
            "mode": self.s.mode, "mode_changes": self.mode_changes, "realtime": realtime,
            "tick_compute_p99_ms": float(np.percentile(comp, 99) * 1e3) if comp.size else 0.0,
            "period_jitter_p99_ms": float(np.percentile(jitter, 99) * 1e3),
            "overruns": int(self.overruns),
            "force_tracking_rmse_n": force_tracking_rmse(samples, unreliable),
            "excluded": excluded(samples, spans),
            "max_force_n": float(np.nanmax(r["f_meas"])) if r["f_meas"].size else 0.0,
            "sanding_s": float(sanding.sum() / self.s.rate),
            "faults": faults,
            "final_state": str(r["state"][-1]) if r["state"].size else "idle",
            "final_force_n": float(r["f_meas"][-1]) if r["f_meas"].size else 0.0,
        }

