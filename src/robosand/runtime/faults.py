"""Fault injection for the loop: ``--fault KIND@T[:DURATION]`` specs and the functions that apply them.

A spec names a fault kind (the safety supervisor's kinds, :data:`FAULT_KINDS`), the loop time
it starts at and how long it lasts: ``ft-dropout@5`` (from 5 s to the end of the run: no
duration means until the run ends), ``ft-nan@3.2:0.5`` (from 3.2 s for 0.5 s),
``loop-stall@4:0.05`` (at 4 s the loop stalls once, for 50 ms; a stall without a duration
lasts 50 ms). Times accept units (``ft-nan@3200ms:500ms``).

Every fault fires exactly once, on the first tick at or after its start (loop times on a tick
grid carry float error: a start within :data:`EPS` of a tick is on that tick), and it stays
active for at least that tick even when its duration is shorter than the loop period. The
injector remembers when each fault fired (:meth:`FaultInjector.fired`), so a run can report
every fault's outcome, including one whose start the run never reached.

The appliers are small pure functions of one sample; the ``FaultInjector.apply_*`` helpers apply
whichever faults are active at ``t``; and :func:`robosand.runtime.faulty.inject` wraps the devices in
fault-injecting stand-ins (``FaultySensor``, ``FaultySander``, ``FaultyInput``, ``FaultyRobot``)
that read the loop's clock, so the loop itself never checks for faults (a loop-stall is the one it
asks for, :meth:`FaultInjector.stall_between`, since a stall is of the loop, not of a device):

==================  =========================================================================
kind                effect
==================  =========================================================================
ft-dropout          :func:`drop_sample`: the F/T read returns the old sample, ``fresh=False``
ft-nan              :func:`nan_sample`: force and torque NaN
ft-spike            :func:`spike_sample`: the normal (z) force pushed beyond the abort force
ft-stuck            :func:`freeze_sample`: the reading held at its value when the fault began
rpm-pin             :func:`pin_rpm`: the tachometer reads 6e7 (thesis 4.3)
input-disconnect    :func:`disconnect_input`: the operator's controller is gone
estop               :func:`press_estop`: the E-stop button is pressed
ik-fail             :func:`fail_ik`: the IK result is marked not ok
workspace           :func:`leave_workspace`: the goal is reported outside the workspace
loop-stall          :meth:`FaultInjector.stall_between`: seconds the loop must stall this tick
==================  =========================================================================
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..errors import InputError
from ..units import parse_quantity
from ..ports import TeleopInput, Wrench
from .safety import FAULT_KINDS

EPS = 1e-9  # s: a start this close to a tick is on it (tick times k * dt carry float error)
DEFAULT_STALL = 0.05  # s: a loop-stall spec without a duration stalls the loop this long (illustrative)
RPM_PINNED = 6e7  # thesis 4.3: the tachometer's pinned reading


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One injected fault: ``kind`` active for ``start <= t < start + duration``."""

    kind: str
    start: float
    duration: float = math.inf

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration

    def __str__(self) -> str:
        d = "" if math.isinf(self.duration) else f":{self.duration:g}"
        return f"{self.kind}@{self.start:g}{d}"


def parse_fault(text: str, option: str = "--fault") -> FaultSpec:
    """Parse ``KIND@T[:DURATION]``; raise :class:`InputError` naming the option on bad input."""
    if not isinstance(text, str):
        raise InputError(f"{option}: expected KIND@T[:DURATION], got {text!r}")
    s = text.strip()
    form = f"{option} {text!r}: expected KIND@T[:DURATION], e.g. ft-nan@3.2:0.5"
    if s.count("@") != 1:
        raise InputError(form)
    kind, _, when = s.partition("@")
    kind = kind.strip().lower()
    if kind not in FAULT_KINDS:
        raise InputError(f"{option} {text!r}: unknown fault kind {kind!r} (known: {', '.join(FAULT_KINDS)})")
    if when.count(":") > 1 or not when.strip():
        raise InputError(form)
    t_txt, sep, d_txt = when.partition(":")
    start = _time(t_txt, text, option, "start time")
    if start < 0:
        raise InputError(f"{option} {text!r}: start time must be >= 0, got {t_txt.strip()!r}")
    if sep:
        duration = _time(d_txt, text, option, "duration")
        if not duration > 0:
            raise InputError(f"{option} {text!r}: duration must be > 0, got {d_txt.strip()!r}")
    else:
        duration = DEFAULT_STALL if kind == "loop-stall" else math.inf
    return FaultSpec(kind, start, duration)


def _time(raw: str, text: str, option: str, what: str) -> float:
    raw = raw.strip()
    if not raw:
        raise InputError(f"{option} {text!r}: missing {what}")
    v = parse_quantity(raw, "time", name=f"{option} {text!r}: {what}")
    if not math.isfinite(v):
        raise InputError(f"{option} {text!r}: {what} must be finite, got {raw!r}")
    return v


# --------------------------------------------------------------------------------------------
# Pure appliers, one per fault kind
# --------------------------------------------------------------------------------------------


def drop_sample(w: Wrench) -> Wrench:
    """ft-dropout: no new sample -- the device returns its previous one, marked not fresh."""
    return dataclasses.replace(w, fresh=False)


def nan_sample(w: Wrench) -> Wrench:
    """ft-nan: a fresh sample whose force and torque are NaN."""
    nan3 = np.full(3, np.nan)
    return dataclasses.replace(w, force=nan3, torque=nan3.copy())


def spike_sample(w: Wrench, abort_force: float, margin: float = 1.5) -> Wrench:
    """ft-spike: add ``margin * abort_force`` to the normal force (sensor z), away from zero.

    The result's ``|f_z|`` is at least ``margin * abort_force`` (> the abort force).
    """
    f = np.array(w.force, dtype=float)
    fz = f[2] if math.isfinite(f[2]) else 0.0
    f[2] = fz + math.copysign(margin * abort_force, fz if fz != 0.0 else 1.0)
    return dataclasses.replace(w, force=f)


def freeze_sample(w: Wrench, held: Wrench) -> Wrench:
    """ft-stuck: a fresh-looking sample (``w``'s time and sequence) carrying ``held``'s values."""
    return dataclasses.replace(w, force=np.array(held.force, dtype=float),
                               torque=np.array(held.torque, dtype=float), fresh=True)


def pin_rpm(rpm: float, pinned: float = RPM_PINNED) -> float:
    """rpm-pin: the tachometer reads its pinned value (6e7, thesis 4.3)."""
    return float(pinned)


def disconnect_input(inp: TeleopInput) -> TeleopInput:
    """input-disconnect: the controller is gone; its last commands must not be used."""
    return TeleopInput(t=inp.t, connected=False)


def press_estop(inp: TeleopInput) -> TeleopInput:
    """estop: the E-stop button is pressed."""
    return dataclasses.replace(inp, buttons=frozenset(inp.buttons) | {"estop"})


def fail_ik(result):
    """ik-fail: the IK result (``robosand.kinematics.IKResult``) is marked not ok; q is kept."""
    return dataclasses.replace(result, ok=False)


def leave_workspace(inside: bool) -> bool:
    """workspace: the goal position is reported outside the workspace."""
    return False


# --------------------------------------------------------------------------------------------
# The injector
# --------------------------------------------------------------------------------------------


class FaultInjector:
    """A set of :class:`FaultSpec`; tells which faults are active at a time and applies them.

    ``FaultInjector.parse(["ft-dropout@5", "loop-stall@4:0.05"])`` or
    ``FaultInjector([FaultSpec("ft-nan", 3.2, 0.5)])``. An empty injector does nothing.
    """

    def __init__(self, specs: Iterable[FaultSpec | str] = (), option: str = "--fault"):
        self.specs: tuple[FaultSpec, ...] = tuple(s if isinstance(s, FaultSpec) else parse_fault(s, option)
                                                  for s in specs)
        self._stalls = tuple(i for i, s in enumerate(self.specs) if s.kind == "loop-stall")
        self._timed = tuple(i for i, s in enumerate(self.specs) if s.kind != "loop-stall")
        self._fired: list[float | None] = [None] * len(self.specs)

    def reset(self) -> None:
        """Forget which faults fired (a new run)."""
        self._fired = [None] * len(self.specs)

    def fired(self) -> list[tuple[FaultSpec, float | None]]:
        """Each spec with the loop time it fired at (None: the run never reached its start)."""
        return list(zip(self.specs, self._fired))

    def _on(self, i: int, t: float) -> bool:
        """Whether spec ``i`` acts at ``t``: fires on the first query at or after its start, then is
        active until its end, and at least at the time it fired."""
        sp = self.specs[i]
        if not t >= sp.start - EPS:
            return False
        f = self._fired[i]
        if f is None:
            self._fired[i] = t
            return True
        return t < sp.start + sp.duration - EPS or t == f

    @classmethod
    def parse(cls, texts: Iterable[str], option: str = "--fault") -> "FaultInjector":
        return cls(list(texts), option)

    def __bool__(self) -> bool:
        return bool(self.specs)

    def active(self, t: float) -> frozenset[str]:
        """Kinds active at time ``t`` (a loop-stall is active during its stall)."""
        return frozenset(self.specs[i].kind for i in self._timed if self._on(i, t)) | frozenset(
            self.specs[i].kind for i in self._stalls if self.specs[i].active(t))

    def is_active(self, kind: str, t: float) -> bool:
        if kind == "loop-stall":
            return any(self.specs[i].active(t) for i in self._stalls)
        return any(self.specs[i].kind == kind and self._on(i, t) for i in self._timed)

    def stall_due(self, t: float) -> float:
        """Seconds to stall before the tick at ``t``: the loop-stalls that start at or before ``t`` and
        have not fired yet (each fires once, however late the tick comes: no window, no gap)."""
        total = 0.0
        for i in self._stalls:
            if self._fired[i] is None and t >= self.specs[i].start - EPS:
                self._fired[i] = t
                total += self.specs[i].duration
        return total

    def stall_between(self, t0: float, t1: float) -> float:
        """Seconds to stall on the tick at ``t1`` (``t0``, the previous tick, is not needed: a stall
        not yet fired fires at the first tick at or after its start)."""
        return self.stall_due(t1)

    # ---- convenience: apply whatever is active at t --------------------------------------------
    def apply_wrench(self, t: float, w: Wrench, held: Wrench | None, abort_force: float) -> Wrench:
        """Apply the active F/T faults, in order dropout, nan, stuck, spike.

        The latching faults (ft-stuck, ft-spike: the sensor is broken) are applied last, so when two
        act at once the sensor shows the stricter one and the supervisor latches: ft-stuck over
        ft-nan freezes the last good sample, a spike rides on a NaN or a frozen reading.
        ``held`` is the sample to freeze at (the loop keeps the last sample from before the
        ft-stuck fault began); without it, ft-stuck holds ``w`` itself.
        """
        if not self._timed:
            return w
        if self.is_active("ft-dropout", t):
            w = drop_sample(w)
        if self.is_active("ft-nan", t):
            w = nan_sample(w)
        if self.is_active("ft-stuck", t):
            w = freeze_sample(w, held if held is not None else w)
        if self.is_active("ft-spike", t):
            w = spike_sample(w, abort_force)
        return w

    def apply_rpm(self, t: float, rpm: float) -> float:
        return pin_rpm(rpm) if self.is_active("rpm-pin", t) else rpm

    def apply_input(self, t: float, inp: TeleopInput) -> TeleopInput:
        if self.is_active("input-disconnect", t):
            inp = disconnect_input(inp)
        if self.is_active("estop", t):  # the E-stop is its own circuit: it works without the pad
            inp = press_estop(inp)
        return inp

    def apply_ik(self, t: float, result):
        return fail_ik(result) if self.is_active("ik-fail", t) else result

    def apply_workspace(self, t: float, inside: bool) -> bool:
        return leave_workspace(inside) if self.is_active("workspace", t) else inside


# --------------------------------------------------------------------------------------------
# Outcomes: what became of each injected fault
# --------------------------------------------------------------------------------------------

DETECTED = "detected"
IDLE = "not active: the loop was idle"
AFTER_RUN = "after the run"
UNDETECTED = "not detected"
_ACTIVE_STATES = frozenset({"approach", "sanding"})


def outcomes(fired, detections, t, state, end_t: float) -> list[dict]:
    """One entry per injected fault (``fired``: :meth:`FaultInjector.fired`), then one per detection no
    injected fault explains.

    ``detections``: every fault the loop saw, dicts with ``kind``, ``t_s``, ``action`` (in time
    order); ``t`` and ``state``: the run record's tick times and supervisor states; ``end_t`` the last
    tick. A fault's outcome is ``detected`` (the first detection of its kind at or after it fired),
    ``not active: the loop was idle`` (the loop never approached nor sanded while it acted, so there
    was nothing for it to disturb), ``after the run`` (the run ended before its start), ``masked by
    KIND`` (another fault was detected while it acted and the loop had already retracted) or ``not
    detected``.
    """
    t = np.asarray(t, dtype=float)
    state = np.asarray(state).astype(str)
    used: set[int] = set()
    out = []
    order = sorted(range(len(fired)), key=lambda i: (fired[i][1] is None, fired[i][1] or 0.0))
    rows: dict[int, dict] = {}
    for i in order:
        spec, f = fired[i]
        row = {"kind": spec.kind, "spec": str(spec), "injected": True, "start_s": spec.start,
               "fired_s": f, "t_s": None, "detected_after_ms": None, "action": None}
        if f is None:
            row["outcome"] = AFTER_RUN
            rows[i] = row
            continue
        end = min(spec.start + spec.duration, end_t)
        # the tick it fired on: in real time a device reads the clock a little after the tick's time,
        # so a fault can fire (f) microseconds after the time of the tick that detects it
        k = int(np.searchsorted(t, f + EPS, side="right")) - 1
        f_tick = float(t[k]) if 0 <= k < t.size else f
        hit = next((j for j, d in enumerate(detections)
                    if j not in used and d["kind"] == spec.kind and d["t_s"] >= f_tick - EPS), None)
        if hit is not None:
            used.add(hit)
            d = detections[hit]
            row.update(outcome=DETECTED, t_s=d["t_s"], detected_after_ms=1e3 * max(d["t_s"] - f, 0.0),
                       action=d["action"])
        else:
            span = (t >= f_tick - EPS) & (t <= max(end, f) + EPS)
            near = sorted((d for d in detections if d["kind"] != spec.kind and f - 1.0 <= d["t_s"] <= max(end, f) + EPS),
                          key=lambda d: (d["t_s"] < f_tick - EPS, abs(d["t_s"] - f)))
            others = [d["kind"] for d in near]  # the first seen at or after it fired, else the latest before
            if not np.isin(state[span], list(_ACTIVE_STATES)).any():
                row["outcome"] = IDLE if not others else f"masked by {others[0]}"
            else:
                row["outcome"] = f"masked by {others[0]}" if others else UNDETECTED
        rows[i] = row
    out = [rows[i] for i in range(len(fired))]
    for j, d in enumerate(detections):
        if j not in used and not any(r["kind"] == d["kind"] and r["t_s"] == d["t_s"] for r in out):
            out.append({"kind": d["kind"], "spec": None, "injected": False, "start_s": None, "fired_s": None,
                        "t_s": d["t_s"], "detected_after_ms": None, "action": d["action"], "outcome": DETECTED})
    return out


def run_faults(injector, specs, events, detections, t, state, rate: float) -> list[dict]:
    """The summary's faults of one run: with an ``injector``, one entry per injected fault and per
    detection no injected fault explains (:func:`outcomes`); otherwise the fault ``events`` the loop saw,
    each against the ``specs`` it was told of. ``t``, ``state``: the record's tick times and supervisor
    states; ``rate`` the loop's (Hz)."""
    t = np.asarray(t, dtype=float)
    if injector is not None:
        end_t = float(t[-1]) if t.size else 0.0
        stalls = [sp.duration for sp in specs if sp.kind == "loop-stall"]
        gap = min(max(stalls, default=0.0), max(end_t, 0.0)) + 2.0 / rate
        return outcomes(injector.fired(), _merge_stall_detections(detections, gap), t, state, end_t)
    faults = []
    for ev in events:
        starts = [sp.start for sp in specs if sp.kind == ev["kind"] and sp.start <= ev["t_s"] + 1e-9]
        faults.append({"kind": ev["kind"], "t_s": ev["t_s"],
                       "detected_after_ms": 1e3 * (ev["t_s"] - max(starts)) if starts else None,
                       "action": ev["action"], "injected": bool(starts)})
    return faults


def _merge_stall_detections(detections: list[dict], gap: float) -> list[dict]:
    """One loop stall seen twice (the watchdog during it, the supervisor on the late tick after it, within
    ``gap`` seconds: the longest injected stall plus two ticks) counts once."""
    out: list[dict] = []
    for d in detections:
        if d["kind"] == "loop-stall" and out and any(o["kind"] == "loop-stall" and 0.0 <= d["t_s"] - o["t_s"] <= gap
                                                     for o in out[-3:]):
            continue
        out.append(d)
    return out
