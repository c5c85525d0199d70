"""A watchdog that lifts the sander when the loop stops ticking.

A stalled loop cannot retract itself, so the retract of a ``loop-stall`` must come
from outside the loop: the watchdog is kicked every tick and, once no kick arrived
for ``timeout`` (the supervisor's ``stall_time``), commands the lift joint pose it
derives from the joints of the last kick (the gantry's z axis raised: a joint-space
move that needs no kinematics). In real time it runs as a thread polling at ``timeout / 4``; on
simulated time the loop calls :meth:`check` while it steps the world through a stall.
"""

from __future__ import annotations

import threading
import time


class Watchdog:
    def __init__(self, timeout: float, command):
        self.timeout = float(timeout)
        self._command = command
        self._last = None
        self._lift = None
        self.fired_at: list[float] = []
        self._fired = False
        self._thread = None
        self._stop = threading.Event()
        self._clock = None
        self.error = None  # what the retract raised in the thread (a device gone), if it did

    def kick(self, t: float, q) -> None:
        """The loop ticked at ``t`` and commanded joints ``q`` (the retract is derived from them if it stalls)."""
        self._last = t
        self._lift = q
        self._fired = False

    def check(self, now: float) -> bool:
        """Fire (once per stall) if the last kick is older than ``timeout``; True if it fired now."""
        if self._last is None or self._fired or now - self._last < self.timeout - 1e-12:
            return False
        self._fired = True
        self.fired_at.append(now)
        if self._lift is not None:
            self._command(self._lift)
        return True

    def start(self, clock) -> None:
        """Real time: poll in a daemon thread with ``clock()`` the loop's time."""
        self._clock = clock

        def run():
            period = max(self.timeout / 4.0, 1e-4)
            while not self._stop.wait(period):
                try:
                    self.check(clock())
                except Exception as exc:  # noqa: BLE001 -- a device that faulted: the loop's next command raises it
                    self.error = exc
                    return

        self._thread = threading.Thread(target=run, name="robosand-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        time.sleep(0)
