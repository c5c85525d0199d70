"""The operator loop's stages, each alone on small fakes of the ports; and run()'s clean-up."""

import math
import sys
import threading

import numpy as np
import pytest

from robosand.config import SafetyConfig
from robosand.control.laws import ConstantForceLaw, LawInput
from robosand.kinematics import IKResult
from robosand.ports import TeleopInput, Wrench
from robosand.runtime.faults import FaultInjector
from robosand.runtime.faulty import inject
from robosand.runtime.loop import OperatorLoop
from robosand.runtime.state import LoopSettings
from robosand.runtime.topics import TopicSink
from robosand.runtime.safety import SafetySupervisor, State

HALF = 0.1  # m: the fake part is the square |x|, |y| <= HALF


class Plane:
    """A tilted plane z = a x over the square part; off it, the nearest point of the part."""

    def __init__(self, a=0.0):
        self.a = a
        n = np.array([-a, 0.0, 1.0])
        self.n = n / np.linalg.norm(n)

    def query1(self, x, y):
        px, py = min(max(x, -HALF), HALF), min(max(y, -HALF), HALF)
        return px, py, self.a * px, *self.n, px == x and py == y


class Robot:
    """Joints = the pad's position (a Cartesian robot); the IK always reaches its goal unless told not to."""

    joint_names = ("x", "y", "z")

    def __init__(self):
        self.ok = True

    def pose_for_contact(self, point, normal, push_depth, offsets=(0.0, 0.0)):
        return np.asarray(point) - push_depth * np.asarray(normal), -np.asarray(normal)

    def ik(self, position, axis, q0):
        return IKResult(np.array(position, dtype=float), self.ok, 0.0, 0.0, 1)

    def in_workspace(self, position):
        return True

    def fk(self, q):
        return np.asarray(q), np.eye(3)

    def lift_joints(self, q, dz):
        return np.asarray(q) + np.array([0.0, 0.0, dz])


class Device:
    """Input, F/T sensor, sander and arm in one fake; counts close()."""

    def __init__(self, fz=0.0, rpm=5900.0, trigger=0.0, stick=(0.0, 0.0), buttons=(), jitter=0.0):
        self.jitter, self.reads = jitter, 0  # jitter: N added on every other read (a live sensor never repeats)
        self.fz, self._rpm, self.trigger, self.stick, self.buttons = fz, rpm, trigger, stick, frozenset(buttons)
        self.q = np.zeros(3)
        self.commands = []
        self.closed = 0
        self.raise_at = math.inf
        self.t = 0.0

    def poll(self, t):
        if t >= self.raise_at:
            raise RuntimeError("the controller went away")
        self.t = t  # the sensor's samples are stamped at the last poll (sense polls first): always fresh
        return TeleopInput(t, *self.stick, self.trigger, self.buttons)

    def read(self):
        self.reads += 1
        return Wrench(self.t, np.array([0.0, 0.0, self.fz + self.jitter * (self.reads % 2)]), np.zeros(3))

    def tare(self):
        pass

    def rpm(self):
        return self._rpm

    def command(self, q):
        self.commands.append(np.array(q))
        self.q = np.array(q)

    def joints(self):
        return self.q

    def close(self):
        self.closed += 1


class Controller:
    """d = 1e-4 m per newton of error (a P-only stand-in); counts resets."""

    def __init__(self):
        self.resets = 0

    def step(self, f_ref, f_meas):
        return 1e-4 * (f_ref - f_meas)

    def reset(self):
        self.resets += 1


class SpyLaw:
    """A law that returns 2 N per unit trigger and remembers what it was given."""

    def __init__(self, name):
        self.name = name
        self.inputs, self.records, self.follows = [], [], []

    def command(self, s):
        self.inputs.append((s, s.x, s.y, s.v_l, s.force, s.omega))
        return 2.0 * s.trigger

    def record(self, s, force, omega):
        self.records.append((force, omega))

    def follow_from(self, force):
        self.follows.append(force)

    def reset(self):
        pass


class Normalization:
    def offsets(self, f):
        return 0.01 * f, -0.02 * f


class World:
    force_true = 7.5

    def __init__(self):
        self.steps = []

    def step(self, dt):
        self.steps.append(dt)

    def depth_preview(self, factor):
        return "grid", factor

    def depth_map(self):
        return "grid", "full"


def make_loop(dev=None, *, rate=100.0, laws=None, world=None, surface=None, robot=None, sensor=None, **kw):
    dev = dev if dev is not None else Device()
    settings = LoopSettings(rate=rate, mode=kw.pop("mode", "constant-force"))
    laws = laws if laws is not None else {"constant-force": ConstantForceLaw(30.0), "constant-mrr": SpyLaw("mrr")}
    loop = OperatorLoop(settings=settings, surface=surface or Plane(), robot=robot or Robot(), controller=Controller(),
                        supervisor=SafetySupervisor(SafetyConfig()), input_device=dev, manipulator=dev,
                        force_sensor=sensor or dev, sander=dev, laws=laws, omega=lambda f: 600.0 - 2.0 * f,
                        world=world, **kw)
    return loop, loop.new_state(1.0 / rate), dev


def release_first(loop, st, dev):
    """A tick with the trigger released: the supervisor engages on a press (a rising edge), not a held trigger.

    Released, the pad is off the part: the sensor reads no force (a force above the contact force while
    idle is the fault ``unload``)."""
    trigger, dev.trigger = dev.trigger, 0.0
    fz, dev.fz = dev.fz, 0.0
    for stage in (loop.sense, loop.reference, loop.supervise):
        stage(st)
    dev.trigger, dev.fz = trigger, fz


def test_sense_reads_the_devices_and_the_buttons():
    loop, st, dev = make_loop(Device(fz=12.5, rpm=5800.0, trigger=0.5, buttons={"y"}))
    st.period = st.dt + 0.004  # 4 ms late at 100 Hz: past a quarter period (2.5 ms), an overrun
    loop.sense(st)
    assert st.f_meas == 12.5 and st.rpm == 5800.0 and st.engage  # trigger 0.5 > the 0.05 threshold
    assert st.overrun == pytest.approx(0.004)
    assert st.mode == "constant-mrr" and loop.mode_changes == [{"t_s": 0.0, "mode": "constant-mrr"}]
    st.period = st.dt + 0.002  # 2 ms late: jitter, not an overrun
    dev.buttons = frozenset({"y", "a"})  # "a" picks the map-aware law, which this loop does not have
    loop.sense(st)
    assert st.overrun == 0.0 and st.mode == "constant-mrr" and len(loop.mode_changes) == 1
    dev.buttons = frozenset({"back"})
    loop.sense(st)
    assert st.stopping and not st.engage  # Back ends the run: nothing engages any more


def test_sense_waits_for_start_on_a_physical_controller():
    loop, st, dev = make_loop(Device(trigger=1.0))
    loop.s.require_start = True
    st = loop.new_state(st.dt)
    loop.sense(st)
    assert not st.engage
    dev.buttons = frozenset({"start"})
    loop.sense(st)
    assert st.engage


def test_path_limits_acceleration_clamps_to_the_part_and_measures_v_l():
    a = 0.5
    loop, st, dev = make_loop(Device(stick=(1.0, 0.0)), surface=Plane(a))
    loop.sense(st)
    loop.path(st)
    dv = loop.s.max_accel * st.dt  # 1 m/s^2 for 10 ms
    assert st.vx == pytest.approx(dv) and st.x == pytest.approx(dv * st.dt)
    # on z = a x the pad climbs a vx: v_l = vx sqrt(1 + a^2)
    assert st.v_l == pytest.approx(dv * math.sqrt(1 + a * a)) and st.pz == pytest.approx(a * st.x)
    st.x, st.vx = HALF - 1e-4, 0.18
    loop.path(st)
    assert st.x == HALF and st.vx == 0.0 and st.v_l == 0.0  # at the edge: clamped, stopped


def test_reference_fills_one_law_input_and_asks_the_law_only_when_engaged():
    spy = SpyLaw("constant-force")
    loop, st, dev = make_loop(Device(fz=-0.7, trigger=0.4), laws={"constant-force": spy})
    loop.sense(st)
    st.x, st.y, st.v_l = 0.03, -0.02, 0.11
    loop.reference(st)
    assert st.f_req == pytest.approx(0.8)  # 2 N x trigger 0.4
    s0, x, y, v_l, force, omega = spy.inputs[0]
    assert (x, y, v_l) == (0.03, -0.02, 0.11)
    assert force == 0.0 and omega == 600.0  # a negative reading is no force; omega of the stack's rpm model at it
    dev.fz = 5.0
    loop.sense(st)
    loop.reference(st)
    assert spy.inputs[1][0] is s0 and spy.inputs[1][4] == 5.0 and spy.inputs[1][5] == 590.0  # the same LawInput
    dev.fz = math.nan
    loop.sense(st)
    loop.reference(st)
    assert spy.inputs[2][4] == 0.0  # NaN is no force for a law
    dev.trigger = 0.01  # below the engage threshold: no reference, the law is not asked
    loop.sense(st)
    loop.reference(st)
    assert st.f_req == 0.0 and len(spy.inputs) == 3


def test_reference_constant_force_is_trigger_times_full_force():
    loop, st, _ = make_loop(Device(trigger=0.5))
    loop.sense(st)
    loop.reference(st)
    assert st.f_req == 15.0  # 0.5 x 30 N


def test_supervise_approaches_then_sands_and_restarts_the_laws_at_contact():
    mrr = SpyLaw("mrr")
    loop, st, dev = make_loop(Device(fz=0.5, trigger=1.0), laws={"constant-force": ConstantForceLaw(30.0),
                                                                 "constant-mrr": mrr})
    release_first(loop, st, dev)
    for fz, want in ((0.5, State.APPROACH), (1.9, State.APPROACH), (2.4, State.SANDING)):  # contact at 2 N
        dev.fz = fz
        loop.sense(st)
        loop.reference(st)
        loop.supervise(st)
        assert st.dec.state is want
        st.t += st.dt
    assert st.dec.f_ref == 30.0 and mrr.follows == [2.4]  # every law restarts from the force at contact
    dev.fz = math.nan
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)
    assert st.dec.state is State.RETRACT and st.dec.f_ref == 0.0
    assert [(e["kind"], e["action"]) for e in loop.fault_events] == [("ft-nan", "retract")]


def test_control_presses_in_at_the_approach_speed_and_retracts_at_once():
    loop, st, dev = make_loop(Device(fz=0.0, trigger=1.0), normalization=Normalization())
    release_first(loop, st, dev)
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)  # approach, f_ref 30 N: the controller asks 3 mm, the approach allows 0.05 m/s x 10 ms
    loop.control(st)
    assert st.d_cmd == pytest.approx(-loop.s.hover_gap + loop.s.approach_speed * st.dt)
    assert st.offsets == pytest.approx((0.3, -0.6))  # the normalization at the reference force
    dev.fz = 25.0
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)  # sanding: the controller's depth as it is
    loop.control(st)
    assert st.dec.state is State.SANDING and st.d_cmd == pytest.approx(1e-4 * (30.0 - 25.0))
    dev.trigger = 0.0
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)
    loop.control(st)
    assert st.d_cmd == -loop.s.hover_gap and loop.controller.resets == 1 and st.offsets == (0.0, 0.0)


def test_actuate_commands_the_ik_joints_and_keeps_them_when_it_fails():
    robot = Robot()
    loop, st, dev = make_loop(surface=Plane(), robot=robot)
    st.px, st.py, st.pz, st.d_cmd, st.t = 0.02, 0.01, 0.0, 1e-3, 0.25
    loop.actuate(st)
    assert np.allclose(dev.commands[-1], [0.02, 0.01, -1e-3]) and st.ik_ok and st.in_ws
    assert loop.watchdog._last == 0.25
    robot.ok = False
    st.px = 0.05
    loop.actuate(st)
    assert len(dev.commands) == 1 and not st.ik_ok and np.allclose(st.q, [0.02, 0.01, -1e-3])


def test_faulty_robot_leaves_the_workspace_and_the_supervisor_retracts():
    dev = Device(fz=3.0, trigger=1.0, jitter=1e-3)
    inj = FaultInjector.parse(["workspace@0.02:1"])
    wrapped = inject(inj, force_sensor=dev, sander=dev, input_device=dev, robot=Robot(), abort_force=50.0)
    loop, st, _ = make_loop(dev, robot=wrapped.robot)
    release_first(loop, st, dev)
    clock = [0.0]
    for c in wrapped.clocked:
        c.use_clock(lambda: clock[0])
    states = []
    for k in range(5):
        st.t = clock[0] = k * st.dt
        for stage in (loop.sense, loop.path, loop.reference, loop.supervise, loop.control, loop.actuate):
            stage(st)
        states.append(st.dec.state)
    # approach at 0, sanding at 0.01; the goal leaves the workspace at 0.02, seen on the next tick
    assert states[:4] == [State.APPROACH, State.SANDING, State.SANDING, State.RETRACT]
    assert [(e["kind"], e["t_s"]) for e in loop.fault_events] == [("workspace", pytest.approx(0.03))]


def test_advance_steps_the_world_and_books_only_pressing_ticks():
    spy = SpyLaw("constant-force")
    world = World()
    loop, st, dev = make_loop(Device(fz=4.0, trigger=1.0), laws={"constant-force": spy}, world=world)
    release_first(loop, st, dev)
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)  # approach
    loop.advance(st)
    assert world.steps == [0.01] and spy.records == [(4.0, 592.0)]  # omega of the rpm model at 4 N
    dev.fz = 0.0
    loop.sense(st)
    loop.reference(st)
    loop.supervise(st)
    loop.advance(st)
    assert len(world.steps) == 2 and len(spy.records) == 1  # no force, nothing booked


def _recorded(name):
    return lambda self, *a: self.calls.append((name, a))


class Logger(TopicSink):
    """Records the loop's calls; its ``log_tick`` is the sinks' default (the tick's six typed calls in order)."""

    def __init__(self):
        self.calls = []

    def log_tick(self, *a):
        self.calls.append(("log_tick", a))
        super().log_tick(*a)

    log_force, log_rpm, log_pose, log_joints, log_input, log_safety, log_depth = (
        _recorded(n) for n in ("log_force", "log_rpm", "log_pose", "log_joints", "log_input", "log_safety",
                               "log_depth"))


def test_publish_writes_the_record_row_and_the_log():
    lg = Logger()
    loop, st, dev = make_loop(Device(fz=3.0, rpm=5700.0, trigger=0.5), world=World(), logger=lg)
    release_first(loop, st, dev)
    loop.sense(st)
    loop.path(st)
    loop.reference(st)
    loop.supervise(st)
    loop.control(st)
    loop.publish(st)
    r = loop.record.arrays()
    assert r["f_ref"][0] == 15.0 and r["f_meas"][0] == 3.0 and r["f_true"][0] == 7.5 and r["rpm"][0] == 5700.0
    assert r["state"][0] == "approach" and r["d"][0] == st.d_cmd
    names = [c[0] for c in lg.calls]
    assert names == ["log_tick", "log_force", "log_rpm", "log_pose", "log_joints", "log_input", "log_safety",
                     "log_depth"]
    assert lg.calls[1][1] == (0.0, 15.0, 3.0, st.d_cmd) and lg.calls[-1][1] == (0.0, "grid", 4)
    assert lg.calls[2][1] == (0.0, 5700.0) and lg.calls[6][1] == (0.0, "approach", ())
    st.t = 0.01
    loop.publish(st)  # the next depth preview only 1 / depth_log_rate = 0.5 s later
    assert [c[0] for c in lg.calls].count("log_depth") == 1


def test_run_stops_the_watchdog_restores_the_switch_interval_and_closes_each_device_once():
    dev = Device(trigger=1.0)
    dev.raise_at = 0.05  # the input device fails mid-run, in real time
    other = Device()
    loop, _, _ = make_loop(dev, devices=(dev, other, dev))
    before = sys.getswitchinterval()
    with pytest.raises(RuntimeError, match="went away"):
        loop.run(1.0, realtime=True)
    assert sys.getswitchinterval() == before
    assert not any(t.name == "robosand-watchdog" and t.is_alive() for t in threading.enumerate())
    assert dev.closed == 1 and other.closed == 1


def test_run_closes_every_port_once_by_default_and_after_a_stop_button():
    dev, sensor = Device(trigger=1.0, buttons={"back"}), Device()
    loop, _, _ = make_loop(dev, sensor=sensor)  # input, sander and arm one object, the sensor another
    s = loop.run(0.2, realtime=False)
    assert s["ticks"] == 1 and s["final_state"] == "idle"  # Back on the first tick: the run ends at once
    assert dev.closed == 1 and sensor.closed == 1


def test_the_tick_allocates_no_law_input():
    """One LawInput per run (the tick refills it)."""
    spy = SpyLaw("constant-force")
    loop, st, _ = make_loop(Device(trigger=1.0), laws={"constant-force": spy})
    for k in range(5):
        st.t = k * st.dt
        assert loop.tick(st)
    assert len({id(i[0]) for i in spy.inputs}) == 1 and isinstance(spy.inputs[0][0], LawInput)


def test_settings_default_to_the_config_and_errors_name_the_callers_option():
    from robosand.config import Config
    from robosand.errors import InputError

    cfg, s = Config(), LoopSettings()
    assert (s.rate, s.max_speed, s.max_accel, s.hover_gap, s.approach_speed, s.max_push_depth, s.depth_log_rate) == (
        cfg.teleop.rate, cfg.motion.max_speed, cfg.teleop.max_acceleration, cfg.teleop.hover_gap,
        cfg.teleop.approach_speed, cfg.controller.d_max, cfg.teleop.depth_log_rate)
    with pytest.raises(InputError, match=r"^mode map-aware: needs a target"):
        make_loop(mode="map-aware")
    with pytest.raises(InputError, match=r"^--mode map-aware: needs a target"):
        make_loop(mode="map-aware", names={"mode": "--mode"})
    with pytest.raises(InputError, match=r"^--mode: expected one of constant-force, constant-mrr, map-aware, got 'x'$"):
        make_loop(mode="x", names={"mode": "--mode"})
