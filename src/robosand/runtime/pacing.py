"""Loop pacing: real time on monotonic deadlines, or simulated time for batch work.

Real-time pacing sleeps until ``spin_s`` before each deadline and spins the rest
(``teleop.spin_us``, 250 µs by default: past the wake-up's latency under SCHED_FIFO
on the 2-core VM, median 57-76 µs, p99 135-162 µs; docs/franka.md), with the thread's timer slack at
1 ns for the run (Linux's default 50 µs would let a sleep end up to that late at
normal priority), which keeps the period jitter below the scheduler's sleep
granularity without spinning away a core. A tick that finishes after its
deadline is an overrun: it is counted, and the schedule restarts from now instead
of firing a burst of late ticks to catch up.
"""

from __future__ import annotations

import time

_PR_SET_TIMERSLACK, _PR_GET_TIMERSLACK = 29, 30


def _prctl():
    """libc's ``prctl`` (Linux), or None."""
    try:
        import ctypes

        f = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    f.restype = ctypes.c_int
    f.argtypes = (ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong)
    return f


def timer_slack(ns: int | None) -> int | None:
    """Set the calling thread's timer slack (ns; how late the kernel may end its sleeps to batch wake-ups) and
    return the one it had; None where the platform has none (``ns=None``: only read it)."""
    f = _prctl()
    if f is None:
        return None
    old = f(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
    if old < 0:
        return None
    if ns is not None:
        f(_PR_SET_TIMERSLACK, max(int(ns), 1), 0, 0, 0)
    return old


class LoopClock:
    """The loop's clock as the devices get it (:data:`robosand.ports.Clock`, :class:`robosand.ports.Clocked`): a call
    gives the seconds since the run started; ``realtime`` says whether they are the wall clock's (True) or the
    simulated ticks' (False), so a device can tell a real-time run from the clock it was handed."""

    __slots__ = ("_pacer",)

    def __init__(self, pacer: "Pacer"):
        self._pacer = pacer

    def __call__(self) -> float:
        return self._pacer.time()

    @property
    def realtime(self) -> bool:
        return self._pacer.realtime


class Pacer:
    """Ticks at ``rate`` Hz. ``realtime=False`` runs on simulated time (no sleeping).

    ``now``: the loop's clock (:class:`LoopClock`; ``pacer.now()`` is the loop time, ``pacer.now.realtime`` the flag).
    """

    def __init__(self, rate: float, realtime: bool = True, spin_s: float = 5e-4):
        if not rate > 0:
            raise ValueError("rate must be positive")
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self.realtime = realtime
        self.spin_s = min(spin_s, self.period)  # spin_s >= period: busy-wait the whole period
        self.ticks = 0
        self.overruns = 0
        self.stall_s = 0.0  # extra time injected by a loop-stall fault
        self._t0 = None
        self._deadline = None
        self._last = None
        self._slack = None
        self.now = LoopClock(self)

    def start(self) -> float:
        self.ticks = 0
        self.overruns = 0
        if self.realtime:
            if self._slack is None:
                self._slack = timer_slack(1)  # the run's sleeps end when asked (restored by stop)
            self._t0 = time.perf_counter()
            self._deadline = self._t0
            self._last = self._t0
        return 0.0

    def stop(self) -> None:
        """The end of a real-time run: the thread's timer slack as it was."""
        if self._slack is not None:
            timer_slack(self._slack)
            self._slack = None

    def time(self) -> float:
        """Seconds since start: wall clock in real time, ticks x period on simulated time (``now()`` alike)."""
        if self.realtime:
            return time.perf_counter() - self._t0
        return self.ticks * self.period + self.stall_s

    def wait(self) -> tuple[float, float]:
        """Wait for the next tick; returns (loop time, the period actually elapsed)."""
        self.ticks += 1
        if not self.realtime:
            return self.time(), self.period
        self._deadline += self.period
        now = time.perf_counter()
        if now > self._deadline + self.period:
            self.overruns += 1
            self._deadline = now
        else:
            rest = self._deadline - now - self.spin_s
            if rest > 0:
                time.sleep(rest)
            while time.perf_counter() < self._deadline:
                pass
            now = time.perf_counter()
        dt = now - self._last
        self._last = now
        return now - self._t0, dt

    def stall(self, seconds: float) -> None:
        """A loop-stall fault: the loop does not tick for ``seconds``."""
        if self.realtime:
            time.sleep(seconds)
        else:
            self.stall_s += seconds
