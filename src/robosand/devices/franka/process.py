"""The FR3's 1 kHz control loop in its own process, so the operator loop's thread cannot starve it.

The FCI wants an answer to every 1 ms robot state. In one Python process, the operator
loop's tick (about 0.9 ms of compute at 1 kHz) and the arm's control thread share one
interpreter lock, and the control thread then misses cycles (measured on franka-sim: 518 of
1000 cycles/s answered while the main thread computed) until the robot stops with
``communication_constraints_violation`` or a discontinuity reflex. :class:`FrankaArmProcess`
runs :class:`~robosand.devices.franka.arm.FrankaArm`'s control loop in a child process
(its own interpreter, SCHED_FIFO where permitted) and meets the operator loop through shared
memory: the joint target (written under a sequence lock: the child keeps the previous target
while a write is in progress) and the latest robot state. The parent's API is the same
``Manipulator``: ``command(q)``, ``joints()``, ``read()``, ``fault``, ``move_to``, ``stop``.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time

import numpy as np

from .. import DeviceError
from .arm import ArmState

# shared layout (doubles)
_TSEQ, _T = 0, slice(1, 8)                      # target sequence (odd while writing), target q
_Q, _DQ, _QD = slice(8, 15), slice(15, 22), slice(22, 29)
_TIME, _CYCLES, _MISSED, _RUNNING = 29, 30, 31, 32
_PEAK = slice(33, 36)
_POSE = slice(36, 52)
_SSEQ = 52                                      # state sequence (odd while writing)
_WRENCH = slice(53, 59)                         # O_F_ext_hat_K: the estimated external wrench, base frame
_AFRAC = 59                                     # acceleration fraction of a move_to (0: the filter's own)
_ATBOUND = 60                                   # commands with a joint at the stream's acceleration bound
_N = 61


def _child(host, options, shared, stop, conn):
    from .arm import FrankaArm

    arm = FrankaArm(host, **options)
    try:
        arm.connect()
    except DeviceError as exc:
        conn.send(("error", str(exc)))
        return
    buf = np.frombuffer(shared, dtype=float)
    last = [0.0]
    last_frac = [0.0]

    def sync(a):
        seq = buf[_TSEQ]
        if seq != last[0] and int(seq) % 2 == 0:
            tgt = buf[_T].copy()
            if buf[_TSEQ] == seq:
                with a._lock:
                    a._target = tgt
                last[0] = seq
        frac = float(buf[_AFRAC])
        if frac != last_frac[0]:
            with a._lock:
                a._filter.set_acceleration_fraction(frac if frac > 0 else None)
            last_frac[0] = frac
        st = a._latest
        buf[_SSEQ] += 1
        buf[_Q], buf[_DQ], buf[_QD] = st.q, st.dq, st.q_d
        buf[_POSE] = st.O_T_EE.reshape(-1)
        buf[_WRENCH] = st.wrench_ext
        buf[_TIME], buf[_CYCLES], buf[_MISSED] = st.time_s, a.cycles, a.missed_cycles
        buf[_ATBOUND] = a.cycles_at_bound
        buf[_SSEQ] += 1
        if stop.is_set():
            a._stop.set()

    arm._on_cycle = sync
    try:
        conn.send(("ready", arm.read().robot_mode))
        buf[_RUNNING] = 1.0
        arm.start(thread=False)
    except DeviceError as exc:
        arm.fault = arm.fault or str(exc)
    finally:
        buf[_RUNNING] = 0.0
        buf[_PEAK] = arm.max_command_step
        conn.send(("done", arm.fault))


class FrankaArmProcess:
    """A :class:`~robosand.devices.franka.arm.FrankaArm` whose control loop runs in a child process."""

    def __init__(self, host: str, *, connect_timeout: float = 3.0, **options):
        self.host = str(host)
        self.connect_timeout = float(connect_timeout)
        self.options = {"connect_timeout": connect_timeout, **options}
        from .model import JOINT_NAMES

        self.joint_names = JOINT_NAMES
        self._ctx = mp.get_context("spawn")
        self._shared = self._ctx.RawArray("d", _N)
        self._buf = np.frombuffer(self._shared, dtype=float)
        self._stop = self._ctx.Event()
        self._write_lock = threading.Lock()
        self._proc = None
        self._conn = None
        self.fault: str | None = None
        self._done = False
        self.max_command_step = np.zeros(3)

    def start(self, timeout: float = 15.0) -> "FrankaArmProcess":
        """Spawn the control process: it connects, starts joint position control and streams."""
        parent, child = self._ctx.Pipe(duplex=False)
        self._conn = parent
        self._proc = self._ctx.Process(target=_child, args=(self.host, self.options, self._shared, self._stop, child),
                                       name=f"franka-{self.host}", daemon=True)
        self._proc.start()
        if not parent.poll(timeout):
            self._proc.kill()
            raise DeviceError(f"franka: robot {self.host}: the control process did not start within {timeout:g} s")
        kind, msg = parent.recv()
        if kind == "error":
            self._proc.join(2)
            raise DeviceError(msg)
        t_end = time.monotonic() + timeout
        while self._buf[_CYCLES] < 1:
            self._poll()
            if self.fault is not None:
                raise DeviceError(f"franka: {self.fault}")
            if time.monotonic() > t_end:
                raise DeviceError(f"franka: robot {self.host}: no robot state within {timeout:g} s")
            time.sleep(0.002)
        with np.errstate(all="ignore"):
            self._write_target(self._buf[_QD].copy())
        return self

    def _poll(self, wait: float = 0.0) -> None:
        if self._done or self._conn is None:
            return
        while True:
            try:
                if not self._conn.poll(wait):
                    break
                kind, msg = self._conn.recv()
            except (EOFError, OSError):  # the child is gone: its state says how it ended
                kind, msg = "done", self.fault
            if kind == "done":
                self._done = True
                self.fault = msg
                self.max_command_step = self._buf[_PEAK].copy()
                break
        if not self._done and self._proc is not None and not self._proc.is_alive():
            self._done = True
            self.fault = self.fault or f"the control process for robot {self.host} ended (exit {self._proc.exitcode})"

    @property
    def running(self) -> bool:
        self._poll()
        if not self._done and self._buf[_RUNNING] != 1.0 and self._buf[_CYCLES] >= 1:
            # the child has stopped streaming: its last word (the fault, if any) is on its way
            self._poll(wait=2.0)
        return not self._done and self._buf[_RUNNING] == 1.0

    @property
    def cycles(self) -> int:
        return int(self._buf[_CYCLES])

    @property
    def missed_cycles(self) -> int:
        return int(self._buf[_MISSED])

    @property
    def cycles_at_bound(self) -> int:
        return int(self._buf[_ATBOUND])

    def _write_target(self, q) -> None:
        # one writer at a time (the loop's thread, or its watchdog's while the loop stalls): the sequence
        # lock the control process reads under only holds with a single writer
        with self._write_lock:
            b = self._buf
            b[_TSEQ] += 1
            b[_T] = q
            b[_TSEQ] += 1

    def read(self) -> ArmState:
        self._poll()
        if self.fault is not None:
            raise DeviceError(f"franka: {self.fault}")
        b = self._buf
        while True:
            s0 = b[_SSEQ]
            q, dq, qd, pose, t = b[_Q].copy(), b[_DQ].copy(), b[_QD].copy(), b[_POSE].copy(), float(b[_TIME])
            wrench = b[_WRENCH].copy()
            if s0 == b[_SSEQ] and int(s0) % 2 == 0:
                break
        return ArmState(time_s=t, q=q, dq=dq, q_d=qd, O_T_EE=pose.reshape(4, 4), tau_ext=np.zeros(7),
                        wrench_ext=wrench, robot_mode="Move", errors=())

    def command(self, q) -> None:
        if not self.running:
            raise DeviceError(f"franka: {self.fault or f'robot {self.host}: not in motion'}")
        target = np.asarray(q, dtype=float)
        if target.shape != (7,) or not np.all(np.isfinite(target)):
            raise DeviceError(f"franka: a joint target needs 7 finite angles, got {q!r}")
        self._write_target(target)

    def joints(self) -> np.ndarray:
        return self.read().q

    def move_to(self, q, *, timeout: float = 30.0, tol: float = 1e-3) -> ArmState:
        from .model import FR3

        from .motion import MOVE_ACCELERATION_FRACTION

        target = np.clip(np.asarray(q, dtype=float), np.array(FR3.q_min) + 0.05, np.array(FR3.q_max) - 0.05)
        self._buf[_AFRAC] = MOVE_ACCELERATION_FRACTION
        try:
            self.command(target)
            t_end = time.monotonic() + timeout
            while time.monotonic() < t_end:
                st = self.read()
                if np.max(np.abs(st.q - target)) < tol and np.max(np.abs(st.dq)) < 10 * tol:
                    return st
                time.sleep(0.01)
            raise DeviceError(f"franka: robot {self.host}: did not reach the target within {timeout:g} s")
        finally:
            self._buf[_AFRAC] = 0.0

    def stop(self, timeout: float = 5.0) -> None:
        if self._proc is None or self._proc.pid is None:  # never started (or its start failed)
            return
        self._stop.set()
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(2)
        self._poll()
        self.max_command_step = self._buf[_PEAK].copy()

    def close(self) -> None:
        self.stop()
