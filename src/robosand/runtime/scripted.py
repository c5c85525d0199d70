"""Scripted operator input for tests and demos (``--input script:stroke``, ``script:FILE.csv``).

A script is an :class:`~robosand.ports.InputDevice` whose readings
are a function of the loop's time, so a scripted run is repeatable on the twin
and on hardware alike.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import MotionConfig, StrokeConfig
from ..errors import InputError
from ..ports import TeleopInput

BUTTON_NAMES = frozenset({"a", "b", "x", "y", "start", "back", "estop", "lb", "rb", "guide"})


class ReArm:
    """The operator's re-press after a recoverable fault, for a script that holds the trigger through a job.

    The supervisor retracts on a fault and, once the measured force is off the part (below the contact force),
    goes to idle; it approaches again only on a new press with no fault present (a rising edge: a trigger held
    through a fault never restarts the robot). A real operator releases and presses again; a script does the
    same when it is told the loop's state (:meth:`follow`): once it has held the trigger ``release`` seconds
    with the loop idle (a fault retracted the pad, or a fault on the press's own tick swallowed the press), it
    lets go for ``release`` seconds, then presses. A latching fault (E-stop,
    abort force, a frozen sensor, a pad that would not unload) stops the loop, and a stopped loop is never
    re-pressed. ``resumed``: for each re-press that engaged the loop again, when the trigger was let go
    (``released_s``), when it was pressed (``t_s``: the loop approaches from that tick) and the fault before it.
    """

    release = 0.1  # s: how long the re-press lets go of the trigger (an operator's release, 10 ticks at 100 Hz)
    _state = None  # the loop's safety state, once :meth:`follow` is told it (else the trigger is as scripted)
    resumed: tuple = ()  # none before :meth:`follow` (which gives it a list of its own)

    def follow(self, state, faults=None) -> None:
        """Re-press after recoverable faults: ``state()`` gives the loop's safety state now (its value: ``"idle"``,
        ``"approach"``, ...), ``faults()`` the faults reported so far (for :attr:`resumed`); None: never re-press."""
        self._state, self._faults = state, faults
        self._held_since = None
        self._release_until = None
        self._pending = self._pressed_at = None
        self.resumed = []

    def _rearm(self, t: float, trigger: float) -> float:
        """The trigger to give at ``t`` for the script's ``trigger``: released while a re-press lets go."""
        state = self._state
        if state is None:
            return trigger
        if not trigger > 0.0:
            self._held_since = None
            return trigger
        now = state()
        pressing = now in ("approach", "sanding")
        if pressing and self._pending is not None:
            faults = self._faults() if self._faults is not None else ()
            before = [f for f in faults if f.t <= self._pending]
            self.resumed.append({"t_s": self._pressed_at, "released_s": self._pending,
                                 "after": before[-1].kind if before else None})
            self._pending = None
        if self._release_until is not None:
            if t < self._release_until:
                return 0.0
            self._release_until = None  # the press: a rising edge on this tick
            self._pressed_at = self._held_since = float(t)
            return trigger
        if self._held_since is None:
            self._held_since = float(t)
        if now == "idle" and t - self._held_since >= self.release - 1e-9:
            self._release_until = t + self.release
            if self._pending is None:  # the first release since the loop pressed (a fault still present: again)
                self._pending = float(t)
            return 0.0
        return trigger


@dataclass
class StrokeScript(ReArm):
    """The thesis's sinusoidal stroke (6.2, 7.1) as stick input.

    A lead-in first moves the pad, hovering, from the start point to ``x = -A`` along a
    smooth velocity bump (no step in speed the acceleration limit would smear). From
    ``t0`` on the stroke is ``x = -A cos(w (t - t0))`` with ``w = v_peak / A``: the
    thesis's ``A sin(w t)`` started at a turnaround, so the pad is at rest when it
    touches down. The trigger is held at ``trigger`` during ``periods`` periods, then
    released. The stick is the path velocity over the loop's max speed (the loop maps
    the stick linearly; deadbands belong to physical controllers).
    """

    amplitude: float = StrokeConfig.amplitude
    peak_speed: float = StrokeConfig.peak_speed
    max_speed: float = MotionConfig.max_speed
    trigger: float = 1.0
    periods: float = 1.0
    lead_in: float = 3.0
    settle: float = 0.3

    _period_of: tuple = field(default=(), init=False, repr=False, compare=False)  # (amplitude, peak speed, period)

    @property
    def period(self) -> float:
        A, v = self.amplitude, self.peak_speed
        kept = self._period_of
        if kept and kept[0] == A and kept[1] == v:  # polled every tick: the import and the call once
            return kept[2]
        from ..scenarios import stroke_period

        T = stroke_period(A, v)
        self._period_of = (A, v, T)
        return T

    @property
    def t0(self) -> float:
        return self.lead_in + self.settle

    @property
    def t_end(self) -> float:
        return self.t0 + self.periods * self.period

    def poll(self, t: float) -> TeleopInput:
        A, lead_in = self.amplitude, self.lead_in
        if t < lead_in:
            # displacement -A over lead_in: v = -(A / T)(1 - cos(2 pi t / T))
            v = -(A / lead_in) * (1.0 - math.cos(2.0 * math.pi * t / lead_in))
            return TeleopInput(t, v / self.max_speed, 0.0, 0.0)
        t0 = lead_in + self.settle
        if t < t0 or t >= t0 + self.periods * self.period:
            return TeleopInput(t, 0.0, 0.0, 0.0)
        w = self.peak_speed / A
        v = self.peak_speed * math.sin(w * (t - t0))
        return TeleopInput(t, v / self.max_speed, 0.0, self._rearm(t, self.trigger))

    def close(self) -> None:
        pass


class PathScript(ReArm):
    """A planned path (e.g. an operator's raster, :func:`robosand.depthmap.paths.raster_path`) as stick input.

    The stick is the path's velocity over the loop's max speed, from ``t0`` on, with the
    trigger held; ``start_xy`` is where the loop must start for the integrated position
    to follow the path. ``plan`` keeps the path's parameters (for a coverage forecast).
    """

    def __init__(self, path, max_speed: float, trigger: float = 1.0, t0: float = 0.3, plan: dict | None = None):
        self.path = path
        self._t = np.asarray(path.t, dtype=float)
        self._v = np.asarray(path.velocity, dtype=float)
        self.max_speed = float(max_speed)
        self.trigger = float(trigger)
        self.t0 = float(t0)
        self.start_xy = (float(path.xy[0, 0]), float(path.xy[0, 1]))
        self.plan = plan or {}

    @property
    def t_end(self) -> float:
        return self.t0 + float(self._t[-1])

    def poll(self, t: float) -> TeleopInput:
        s = t - self.t0
        if s < 0.0 or s >= self._t[-1]:
            return TeleopInput(t, 0.0, 0.0, 0.0)  # released before the path (a press engages) and after it
        i = min(max(int(np.searchsorted(self._t, s, side="right")) - 1, 0), len(self._v) - 1)
        vx, vy = self._v[i]
        return TeleopInput(t, vx / self.max_speed, vy / self.max_speed, self._rearm(t, self.trigger))

    def close(self) -> None:
        pass


class CsvScript:
    """Input from a CSV file with columns ``t_s, stick_x, stick_y, trigger, buttons``.

    Rows hold until the next row's time (zero-order hold). ``buttons`` lists the
    pressed buttons' names separated by spaces or ``+`` (empty: none). After the
    last row the input stays at the last row; a column ``connected`` (0/1) is
    optional and simulates unplugging the controller.
    """

    REQUIRED = ("t_s", "stick_x", "stick_y", "trigger", "buttons")

    def __init__(self, path: str | Path):
        from ..io import read_input_text

        p = Path(path)
        text = read_input_text(p, "input script")
        rows = list(csv.reader(text.splitlines()))
        if not rows:
            raise InputError(f"{p}: empty input script (expected a header {', '.join(self.REQUIRED)})")
        header = [h.strip() for h in rows[0]]
        missing = [c for c in self.REQUIRED if c not in header]
        if missing:
            raise InputError(f"{p}: row 1: missing column '{missing[0]}' (expected {', '.join(self.REQUIRED)})")
        idx = {h: i for i, h in enumerate(header)}
        t, sx, sy, tr, bt, cn = [], [], [], [], [], []
        for r, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) < len(header):
                raise InputError(f"{p}: row {r}: expected {len(header)} columns, got {len(row)}")
            vals = {}
            for col, lo, hi in (("t_s", None, None), ("stick_x", -1, 1), ("stick_y", -1, 1), ("trigger", 0, 1)):
                cell = row[idx[col]].strip()
                try:
                    v = float(cell)
                except ValueError:
                    raise InputError(f"{p}: row {r}, column '{col}': not a number: {cell!r}") from None
                if not math.isfinite(v) or (lo is not None and not lo <= v <= hi):
                    raise InputError(f"{p}: row {r}, column '{col}': {cell!r} is outside [{lo}, {hi}]"
                                     if lo is not None else f"{p}: row {r}, column '{col}': not finite: {cell!r}")
                vals[col] = v
            if t and vals["t_s"] <= t[-1]:
                raise InputError(f"{p}: row {r}, column 't_s': time must increase ({vals['t_s']} after {t[-1]})")
            names = frozenset(b for b in row[idx["buttons"]].replace("+", " ").lower().split() if b)
            bad = names - BUTTON_NAMES
            if bad:
                raise InputError(f"{p}: row {r}, column 'buttons': unknown button {sorted(bad)[0]!r} "
                                 f"(known: {', '.join(sorted(BUTTON_NAMES))})")
            conn = True
            if "connected" in idx:
                c = row[idx["connected"]].strip()
                if c not in ("0", "1", ""):
                    raise InputError(f"{p}: row {r}, column 'connected': expected 0 or 1, got {c!r}")
                conn = c != "0"
            t.append(vals["t_s"]); sx.append(vals["stick_x"]); sy.append(vals["stick_y"])
            tr.append(vals["trigger"]); bt.append(names); cn.append(conn)
        if not t:
            raise InputError(f"{p}: no data rows")
        self.path = p
        self._t = np.asarray(t)
        self._rows = list(zip(sx, sy, tr, bt, cn))

    @property
    def t_end(self) -> float:
        return float(self._t[-1])

    def poll(self, t: float) -> TeleopInput:
        i = int(np.searchsorted(self._t, t, side="right")) - 1
        if i < 0:
            return TeleopInput(t)
        sx, sy, tr, bt, cn = self._rows[i]
        return TeleopInput(t, sx, sy, tr, bt, cn)

    def close(self) -> None:
        pass
