"""The FR3 behind :class:`~robosand.ports.Manipulator`, through pylibfranka (libfranka's FCI).

Command mode: **joint positions under the robot's internal joint impedance**
(``start_joint_position_control(ControllerMode.JointImpedance)``). The loop already turns the
goal pose of 2.2.2 (the surface point pushed ``d`` along the normal) into joint angles by IK,
so joint targets are what it has; the robot's joint impedance (stiffness set by
``set_joint_impedance``) is then the compliant element of thesis 8.1 in software: a push
depth ``d`` into the part becomes a force through that stiffness, as the series elastic
actuators did. Joint targets also keep the redundancy (the elbow) under robosand's IK instead
of the robot's, and the robot's own 1 kHz servo stays in charge of stability: a Python
torque law would have to meet every 1 ms deadline itself.

:class:`FrankaArm` connects (a TCP probe of the FCI port first, so an unreachable robot is
an error naming the host within ``connect_timeout``; libfranka's own handshake, which holds the
interpreter while it waits, only starts once the port answers), then runs a control thread that reads
the robot state once per robot cycle (``readOnce``, 1 kHz) and writes the next position of
:class:`~robosand.devices.franka.motion.JointTargetFilter` (``writeOnce``). ``command(q)``
only replaces the target. Any libfranka exception in the thread -- a reflex
(``ControlException``: the robot's error flags are read and named), a lost connection
(``NetworkException``) -- ends the thread: the arm stops being commanded, :attr:`fault`
names what happened, and the next ``command``/``joints`` raises
:class:`~robosand.devices.DeviceError` (CLI exit status 1).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from .. import DeviceError
from .model import FR3, HOME_Q, FR3Limits, JOINT_NAMES
from .motion import MOVE_ACCELERATION_FRACTION, JointTargetFilter

CYCLE_S = 0.001  # the FCI's control period
FCI_PORT = 1337  # libfranka's command port (TCP); the state stream is UDP

#: Joint stiffness of the internal joint impedance (N m/rad): Franka's default impedance.
DEFAULT_JOINT_STIFFNESS = (3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0)


def probe(host: str, timeout: float = 3.0) -> None:
    """Raise :class:`DeviceError` naming ``host`` unless its FCI port accepts a TCP connection."""
    try:
        with socket.create_connection((host, FCI_PORT), timeout=timeout):
            pass
    except socket.gaierror as exc:
        raise DeviceError(f"franka: robot {host}: unknown host ({exc.strerror})") from None
    except (TimeoutError, socket.timeout):
        raise DeviceError(f"franka: robot {host}: no answer on port {FCI_PORT} within {timeout:g} s") from None
    except OSError as exc:
        raise DeviceError(f"franka: robot {host}: cannot connect to port {FCI_PORT} ({exc.strerror or exc})") from None


def error_names(errors) -> list[str]:
    """The names of the flags set in a libfranka ``Errors`` (e.g. ``joint_velocity_violation``)."""
    return sorted(n for n in dir(errors) if not n.startswith("_") and getattr(errors, n) is True)


@dataclass(frozen=True)
class ArmState:
    """One robot state, as plain numbers: ``q`` (rad), ``dq`` (rad/s), ``O_T_EE`` (4x4,
    base to end effector), ``tau_ext`` (N m, the estimated external joint torques),
    ``robot_mode`` (libfranka's name) and the active ``errors``."""

    time_s: float
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    O_T_EE: np.ndarray
    tau_ext: np.ndarray
    wrench_ext: np.ndarray
    robot_mode: str
    errors: tuple


def _state(st, errors: bool = True) -> ArmState:
    """``st`` as an :class:`ArmState`. ``errors=False`` (the control loop, every robot cycle) leaves the
    error flags out: naming them walks the ``Errors`` object's 40-odd attributes (0.14 ms a call on the 2-core
    test VM under load, at the control process's real-time priority, every millisecond), and during a motion they are empty: a
    reflex ends the motion with an exception, named from ``last_motion_errors``."""
    return ArmState(time_s=float(st.time.to_sec()), q=np.array(st.q, dtype=float), dq=np.array(st.dq, dtype=float),
                    q_d=np.array(st.q_d, dtype=float),
                    O_T_EE=np.array(st.O_T_EE, dtype=float).reshape(4, 4).T,  # libfranka: column-major
                    tau_ext=np.array(st.tau_ext_hat_filtered, dtype=float),
                    wrench_ext=np.array(st.O_F_ext_hat_K, dtype=float),
                    robot_mode=str(st.robot_mode.name),
                    errors=tuple(error_names(st.current_errors)) if errors else ())


class FrankaArm:
    """An FR3 as a :class:`~robosand.ports.Manipulator` (see the module docstring).

    Use as a context manager, or call :meth:`connect`, :meth:`start`, then :meth:`close`.
    """

    joint_names = JOINT_NAMES

    def __init__(self, host: str, *, limits: FR3Limits = FR3, connect_timeout: float = 3.0,
                 joint_stiffness=DEFAULT_JOINT_STIFFNESS, filter_options: dict | None = None,
                 realtime_priority: int = 80):
        self.realtime_priority = int(realtime_priority)
        self.host = str(host)
        self.limits = limits
        self.connect_timeout = float(connect_timeout)
        self.joint_stiffness = tuple(float(k) for k in joint_stiffness)
        self.filter_options = dict(filter_options or {})
        self._pf = None
        self.robot = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._target: np.ndarray | None = None
        self._latest: ArmState | None = None
        self._stop = threading.Event()
        self._running = threading.Event()
        self.fault: str | None = None
        self.cycles = 0
        self.missed_cycles = 0  # robot cycles beyond one per readOnce (the robot extrapolated)
        self.cycles_at_bound = 0  # commands with a joint at the stream's acceleration bound
        self.max_command_step = np.zeros(3)  # max |dq|, |ddq|, |dddq| of the commanded stream
        self.model = None
        self._on_cycle = None  # called by the control thread after each robot state (see .process)

    # ---- connection ------------------------------------------------------------------------
    def connect(self) -> "FrankaArm":
        try:
            import pylibfranka as pf
        except ImportError as exc:  # pragma: no cover - a build without the extra
            raise DeviceError(f"franka: pylibfranka is not installed ({exc}); pip install 'robosand[franka]'") from None
        self._pf = pf
        probe(self.host, self.connect_timeout)
        # libfranka's Robot() puts the *calling* thread under SCHED_FIFO 99 wherever the kernel permits it,
        # kIgnore or not, and whatever that thread starts later inherits it; only the control thread runs
        # real-time here (at realtime_priority), so the caller gets its own scheduling back
        policy = _scheduling()
        try:
            self.robot = pf.Robot(self.host, pf.RealtimeConfig.kIgnore)
        except Exception as exc:  # libfranka: NetworkException, IncompatibleVersionException, ...
            raise DeviceError(f"franka: robot {self.host}: {_message(exc)}") from None
        finally:
            _restore_scheduling(policy)
        return self

    def read(self) -> ArmState:
        """One robot state (outside a motion: ``Robot.read_once``; during one: the control thread's latest)."""
        if self._running.is_set() or self.fault is not None:
            return self._check_latest()
        if self.robot is None:
            raise DeviceError(f"franka: robot {self.host}: not connected")
        try:
            return _state(self.robot.read_once())
        except Exception as exc:
            raise DeviceError(f"franka: robot {self.host}: {_message(exc)}") from None

    def load_model(self):
        """The robot's own dynamics model (pylibfranka ``Model``: mass matrix, gravity, Coriolis, Jacobian)."""
        if self.model is None:
            self.model = self.robot.load_model()
        return self.model

    # ---- motion ----------------------------------------------------------------------------
    def start(self, *, thread: bool = True) -> "FrankaArm":
        """Start joint position control and the 1 kHz control thread (holds the current pose).

        ``thread=False`` runs the control loop in the calling thread until :meth:`stop` is
        requested from elsewhere or a fault ends it (what :mod:`.process` does in its own process).
        """
        pf = self._pf
        if self.robot is None:
            self.connect()
            pf = self._pf
        try:
            self.robot.set_joint_impedance(list(self.joint_stiffness))
            ctl = self.robot.start_joint_position_control(pf.ControllerMode.JointImpedance)
            st, _ = ctl.readOnce()
        except Exception as exc:
            raise DeviceError(f"franka: robot {self.host}: cannot start joint position control: {_message(exc)}") from None
        self._latest = _state(st)
        filt = JointTargetFilter(self._latest.q_d, limits=self.limits, **self.filter_options)
        self._target = filt.q.copy()
        self._filter = filt
        self._stop.clear()
        self.fault = None
        self._running.set()
        if not thread:
            self._run(ctl, filt)
            return self
        self._thread = threading.Thread(target=self._run, args=(ctl, filt), name=f"franka-{self.host}", daemon=True)
        self._thread.start()
        return self

    def _run(self, ctl, filt: JointTargetFilter) -> None:
        pf = self._pf
        prev_a = filt.a.copy()
        peak = np.zeros(3)
        steps = 1  # robot cycles (1 ms each) since the state the next command answers
        _realtime(self.realtime_priority)
        try:
            finishing = False
            while True:
                if self._stop.is_set() and not finishing:
                    finishing = True
                    with self._lock:
                        self._target = filt.q.copy()  # hold where we are: the filter brakes to rest
                with self._lock:
                    target = self._target
                done = finishing and filt.at_rest(target, tol=1e-5)
                if not done:
                    # the command answers the robot's time now. The robot filled the cycles we
                    # missed by extrapolating at the last command's acceleration: follow the
                    # same waypoints, then take one step of the filter from where the robot is
                    filt.advance(target, steps, CYCLE_S)
                    peak = np.maximum(peak, [np.max(np.abs(filt.v)), np.max(np.abs(filt.a)),
                                             np.max(np.abs(filt.a - prev_a)) / CYCLE_S])
                    prev_a = filt.a.copy()
                    if np.any(np.abs(filt.a) >= 0.999 * filt.a_max):
                        self.cycles_at_bound += 1
                cmd = pf.JointPositions(filt.q.tolist())
                if done:
                    cmd.motion_finished = True
                ctl.writeOnce(cmd)
                self.cycles += 1
                if done:
                    break
                st, dur = ctl.readOnce()
                steps = max(1, int(round(dur.to_sec() / CYCLE_S)))
                self.missed_cycles += steps - 1
                self._latest = _state(st, errors=False)
                if self._on_cycle is not None:
                    self._on_cycle(self)
        except Exception as exc:  # a reflex, a lost connection: stop commanding, name it
            self.fault = self._name_fault(exc)
        finally:
            self.max_command_step = peak
            self._running.clear()

    def _name_fault(self, exc) -> str:
        pf = self._pf
        if isinstance(exc, pf.NetworkException):
            return f"connection lost to robot {self.host} ({_message(exc)})"
        names: list[str] = []
        try:
            names = error_names(self.robot.read_once().last_motion_errors)
        except Exception:
            pass
        kind = "reflex" if isinstance(exc, pf.ControlException) else type(exc).__name__
        detail = ", ".join(names) if names else _message(exc)
        return f"{kind} on robot {self.host}: {detail}"

    def _check_latest(self) -> ArmState:
        if self.fault is not None:
            raise DeviceError(f"franka: {self.fault}")
        return self._latest

    def command(self, q) -> None:
        """Set the joint target (rad); the control thread moves toward it within the limits."""
        if self.fault is not None or not self._running.is_set():
            raise DeviceError(f"franka: {self.fault or f'robot {self.host}: not in motion'}")
        target = np.asarray(q, dtype=float)
        if target.shape != (7,) or not np.all(np.isfinite(target)):
            raise DeviceError(f"franka: a joint target needs 7 finite angles, got {q!r}")
        with self._lock:
            self._target = target.copy()

    def joints(self) -> np.ndarray:
        """The measured joint angles (rad) of the latest robot state."""
        return self.read().q.copy()

    @property
    def running(self) -> bool:
        return self._running.is_set()

    def move_to(self, q, *, timeout: float = 30.0, tol: float = 1e-3) -> ArmState:
        """Command ``q`` and wait until the measured joints are within ``tol`` rad of it (or a fault),
        at the point-to-point acceleration (:data:`~.motion.MOVE_ACCELERATION_FRACTION`)."""
        target = self._filter.clip_target(q)
        with self._lock:
            self._filter.set_acceleration_fraction(MOVE_ACCELERATION_FRACTION)
        try:
            self.command(target)
            t_end = time.monotonic() + timeout
            while time.monotonic() < t_end:
                st = self._check_latest()
                if not self._running.is_set():
                    raise DeviceError(f"franka: {self.fault or f'robot {self.host}: motion ended'}")
                if np.max(np.abs(st.q - target)) < tol and np.max(np.abs(st.dq)) < 10 * tol:
                    return st
                time.sleep(0.01)
            raise DeviceError(f"franka: robot {self.host}: did not reach the target within {timeout:g} s")
        finally:
            with self._lock:
                self._filter.set_acceleration_fraction(None)

    def stop(self, timeout: float = 5.0) -> None:
        """Brake to rest, finish the motion and join the control thread."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout)
            self._thread = None
        if self.fault is not None and self.robot is not None:
            try:
                self.robot.stop()
            except Exception:
                pass

    def close(self) -> None:
        self.stop()
        self.robot = None

    def __enter__(self):
        return self.connect()

    def __exit__(self, *exc):
        self.close()


def home_pose() -> np.ndarray:
    return np.array(HOME_Q, dtype=float)


def _scheduling():
    """The calling thread's scheduling policy and priority (None where the platform has none)."""
    if not hasattr(os, "sched_getscheduler"):
        return None
    return os.sched_getscheduler(0), os.sched_getparam(0)


def _restore_scheduling(policy) -> None:
    if policy is None:
        return
    try:
        if (os.sched_getscheduler(0), os.sched_getparam(0)) != policy:
            os.sched_setscheduler(0, policy[0], policy[1])
    except OSError:
        pass


def _realtime(priority: int) -> bool:
    """Best effort: run the calling thread under SCHED_FIFO at ``priority`` (what libfranka's
    ``RealtimeConfig.kEnforce`` requires; ``kIgnore`` leaves it to us). False where not permitted."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        prio = min(priority, os.sched_get_priority_max(os.SCHED_FIFO))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        return True
    except (PermissionError, OSError):
        return False


def _message(exc) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
