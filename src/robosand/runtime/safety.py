"""The safety supervisor: one pure-Python ``update(obs) -> Decision`` per loop tick.

States and transitions (the loop moves the robot; the supervisor decides)::

    IDLE ──engage pressed (rising edge), no fault present──▶ APPROACH
    APPROACH ──measured force >= contact_force──▶ SANDING
    APPROACH/SANDING ──engage released──▶ RETRACT            (normal end, no fault)
    APPROACH/SANDING ──any fault──▶ RETRACT                   (action "retract" on the same tick)
    RETRACT ──measured force below contact_force──▶ IDLE, or STOPPED if a latching fault occurred
    RETRACT ──still loaded after retract_time──▶ STOPPED              (fault "unload", latching)
    IDLE ──measured force above contact_force, not engaging──▶ RETRACT, then STOPPED (fault "unload")
    IDLE ──latching fault (estop, ft-spike, ft-stuck)──▶ STOPPED   (action "stop")
    STOPPED ──reset() by the operator──▶ IDLE

Retract means: lift the pad off the part (the loop raises the gantry's z axis and backs the arm off
along the normal, past the controller's full pull-away), force reference 0; it ends on the measured
force, not on a timer: only once the F/T sensor reads less than ``contact_force`` is the part
unloaded. A pad still loaded ``retract_time`` after the retract began, or a measured force above
``contact_force`` while idle, is the fault ``unload`` (latching: something holds the pad on the
part, and the operator must look). Every fault
in APPROACH or SANDING retracts on the tick it is observed (so the robot is moving away
within 2 ticks). Latching faults (``estop``, ``ft-spike`` -- the abort force was exceeded,
``ft-stuck`` -- the sensor is broken) end in STOPPED and need :meth:`SafetySupervisor.reset`;
an E-stop also retracts first (a controlled stop: lift the spinning pad off the part, then
stop). Recoverable faults (``ft-dropout``, ``ft-nan``, ``rpm-pin``, ``input-disconnect``,
``loop-stall``, ``ik-fail``, ``workspace``) end in IDLE; sanding resumes only when the
condition has cleared and the operator presses engage again (a rising edge: holding the
trigger through a fault never restarts the robot by itself).

Faults are reported once, on the tick their condition appears (``Decision.faults``); a
condition that persists blocks engaging but is not re-reported.

Checks (limits in config section ``safety``, :class:`robosand.config.SafetyConfig`):

- force-reference clamp to ``[0, max_force]`` (NaN -> 0); 0 outside APPROACH/SANDING;
- ``ft-spike``: ``|measured force| > abort_force``;
- ``ft-dropout``: no fresh F/T sample for more than ``ft_timeout``;
- ``ft-nan``: a fresh sample that is NaN/inf;
- ``ft-stuck``: identical readings for more than ``ft_stuck_time`` while sanding or approaching
  (a live sensor on a running sander never repeats a reading that long: its noise and the
  sander's vibration see to it), or, at rest, while the commanded force moved by more than
  ``ft_stuck_delta``;
- ``rpm-pin``: a reading pinned at 6e7 (thesis 4.3) while APPROACH/SANDING, or outside
  ``[orbit_speed_min, orbit_speed_max]`` while SANDING, for at least ``rpm_fault_time``
  (isolated spikes are normal, thesis 5.2, and are not faults);
- ``input-disconnect``; ``estop``; ``ik-fail`` and ``workspace`` (APPROACH/SANDING);
- ``loop-stall``: one tick late by more than ``stall_time``, or more than ``max_overruns``
  consecutive late ticks that together fell more than ``stall_time`` behind. The rule is in time, so
  it means the same at every rate: at 100 Hz a tick counts as late only past 2.5 ms (a quarter
  period), so any 6 late ticks in a row are more than 15 ms behind (the count alone, as before);
  at 1 kHz 6 late ticks can be 3 ms, a slow patch in which the loop still ticks and commands
  (the arm's command stream holds the last target meanwhile, and the watchdog lifts the pad after
  ``stall_time`` without a tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from ..config import Config, SafetyConfig
from ..units import RPM


class State(str, Enum):
    IDLE = "idle"
    APPROACH = "approach"
    SANDING = "sanding"
    RETRACT = "retract"
    STOPPED = "stopped"


class Action(str, Enum):
    NONE = "none"
    RETRACT = "retract"
    STOP = "stop"


FAULT_KINDS = ("ft-dropout", "ft-nan", "ft-spike", "ft-stuck", "rpm-pin", "input-disconnect",
               "loop-stall", "ik-fail", "estop", "workspace")
LATCHING = frozenset({"estop", "ft-spike", "ft-stuck", "unload"})
#: faults the supervisor finds on the force itself (not injectable: they follow from the physics)
SUPERVISOR_KINDS = ("unload",)
_EPS = 1e-9  # s: keeps a sample exactly one period old from reading as "more than" the period


@dataclass(slots=True)
class Observation:
    """What the loop knows on one tick (SI; rpm in rpm, as the tachometer reports it).

    Mutable so that a loop can reuse one instance per tick.
    """

    t: float
    force: float = math.nan  # measured normal force (N, compression positive), NaN if none
    ft_fresh: bool = True  # a new F/T sample arrived since the last tick
    ft_age: float = 0.0  # age of that sample (s)
    rpm: float = math.nan
    input_connected: bool = True
    estop: bool = False
    engage: bool = False  # the operator's trigger / engage request
    ik_ok: bool = True
    in_workspace: bool = True
    overrun: float = 0.0  # by how much this tick's period was exceeded (s), 0 if on time
    f_ref: float = 0.0  # force reference requested by the MRR law (N)


@dataclass(frozen=True, slots=True)
class Fault:
    kind: str
    t: float
    detail: str = ""


@dataclass(frozen=True, slots=True)
class Decision:
    """The supervisor's answer for one tick: never NaN.

    ``f_ref`` is the force reference to use (clamped; 0 unless approaching or sanding),
    ``action`` what the loop must do now, ``faults`` the faults that appeared on this tick.
    """

    state: State
    f_ref: float
    action: Action
    faults: tuple = ()
    clamped: bool = False


_NO_FAULTS: tuple = ()


class SafetySupervisor:
    """Per-tick safety supervisor (see the module docstring for states and checks).

    Parameters
    ----------
    config : SafetyConfig, optional
        Limits; default ``SafetyConfig()``.
    rpm_pinned : float
        The tachometer's pinned value (rpm, thesis 4.3); readings at or above half of it are pins.
    """

    def __init__(self, config: SafetyConfig | None = None, *, rpm_pinned: float = 6e7):
        c = config if config is not None else SafetyConfig()
        self.config = c
        self.rpm_pinned = float(rpm_pinned)
        self._max_force = float(c.max_force)
        self._abort = float(c.abort_force)
        self._contact = float(c.contact_force)
        self._ft_timeout = float(c.ft_timeout) + _EPS
        self._stuck_time = float(c.ft_stuck_time) + _EPS
        self._stuck_delta = float(c.ft_stuck_delta)
        # rpm band, compared in rpm so the hot path needs no conversion
        self._rpm_lo = float(c.orbit_speed_min) / RPM
        self._rpm_hi = float(c.orbit_speed_max) / RPM
        self._pin_level = 0.5 * self.rpm_pinned
        self._rpm_time = float(c.rpm_fault_time) - _EPS
        self._stall = float(c.stall_time)
        self._max_overruns = int(c.max_overruns)
        self._retract_time = float(c.retract_time)
        self.faults: list[Fault] = []  # every fault reported so far
        self.reset()

    @classmethod
    def from_config(cls, cfg: Config) -> "SafetySupervisor":
        return cls(cfg.safety, rpm_pinned=cfg.trials.rpm_pinned)

    def reset(self) -> None:
        """Operator acknowledgement: clear latched faults, go to IDLE (history is kept)."""
        self.state = State.IDLE
        self.latched: set[str] = set()
        self.present: frozenset = frozenset()
        self._last_fresh: float | None = None
        self._stuck_val = math.nan
        self._stuck_t0 = 0.0
        self._ref_lo = self._ref_hi = 0.0
        self._rpm_bad_t0: float | None = None
        self._overruns = 0
        self._behind = 0.0  # s: how far the consecutive late ticks have together fallen behind
        self._engage_prev = True  # an engage held across a reset is not a new press
        self._retract_t0 = 0.0

    # ------------------------------------------------------------------------------------
    def update(self, obs: Observation) -> Decision:
        """Check one tick's observation; return the decision for this tick."""
        t = obs.t
        st = self.state
        active = st is State.APPROACH or st is State.SANDING

        # force-reference clamp (NaN or negative -> 0)
        req = obs.f_ref
        if req > self._max_force:
            ref, clamped = self._max_force, True
        elif req >= 0.0:
            ref, clamped = req, False
        else:  # negative or NaN
            ref, clamped = 0.0, True

        found = None  # list of (kind, detail), allocated only when something is wrong
        f = obs.force
        finite = f - f == 0.0  # fast isfinite for floats

        # --- F/T sensor -----------------------------------------------------------------
        if obs.ft_fresh:
            age = obs.ft_age
            self._last_fresh = t - age if age >= 0.0 else t
            if not finite:
                found = [("ft-nan", "fresh F/T sample is not finite")]
        elif self._last_fresh is None:
            self._last_fresh = t
        gap = t - self._last_fresh
        if gap > self._ft_timeout:
            found = found or []
            found.append(("ft-dropout", f"no fresh F/T sample for {gap * 1e3:.1f} ms"))
        if finite:
            if f > self._abort or -f > self._abort:
                found = found or []
                found.append(("ft-spike", f"measured force {f:.1f} N beyond the abort force {self._abort:.0f} N"))
            if obs.ft_fresh:
                if f == self._stuck_val:
                    if ref < self._ref_lo:
                        self._ref_lo = ref
                    elif ref > self._ref_hi:
                        self._ref_hi = ref
                    if t - self._stuck_t0 > self._stuck_time and (
                            active or self._ref_hi - self._ref_lo > self._stuck_delta):
                        found = found or []
                        found.append(("ft-stuck", f"F/T reading frozen at {f:.3f} N for "
                                                  f"{(t - self._stuck_t0) * 1e3:.0f} ms"))
                else:
                    self._stuck_val = f
                    self._stuck_t0 = t
                    self._ref_lo = self._ref_hi = ref

        # --- sander tachometer ------------------------------------------------------------
        rpm = obs.rpm
        bad_rpm = False
        if active and rpm >= self._pin_level:
            bad_rpm = True
        elif st is State.SANDING and not (self._rpm_lo <= rpm <= self._rpm_hi):
            bad_rpm = True
        if bad_rpm:
            if self._rpm_bad_t0 is None:
                self._rpm_bad_t0 = t
            if t - self._rpm_bad_t0 >= self._rpm_time:
                found = found or []
                found.append(("rpm-pin", f"rpm reading {rpm:.0f} pinned or implausible"))
        else:
            self._rpm_bad_t0 = None

        # --- operator, IK, workspace, loop timing ----------------------------------------------
        if not obs.input_connected:
            found = found or []
            found.append(("input-disconnect", "operator input disconnected"))
        if obs.estop:
            found = found or []
            found.append(("estop", "E-stop pressed"))
        if active:
            if not obs.ik_ok:
                found = found or []
                found.append(("ik-fail", "inverse kinematics did not reach the goal pose"))
            if not obs.in_workspace:
                found = found or []
                found.append(("workspace", "goal outside the workspace"))
        ov = obs.overrun
        if ov > 0.0:
            self._overruns += 1
            self._behind += ov
        else:
            self._overruns = 0
            self._behind = 0.0
        if not ov <= self._stall:  # also NaN
            found = found or []
            found.append(("loop-stall", f"tick late by {ov * 1e3:.1f} ms"))
        elif self._overruns > self._max_overruns and self._behind > self._stall:
            found = found or []
            found.append(("loop-stall", f"{self._overruns} consecutive late ticks, {self._behind * 1e3:.1f} ms "
                                        f"behind"))

        # --- the part unloaded? (a load that should not be there) -----------------------------
        # unloaded: a fresh, finite measurement within +-contact_force (a large pull is no unload either)
        unloaded = finite and obs.ft_fresh and -self._contact < f < self._contact
        if st is State.IDLE and not obs.engage and finite and obs.ft_fresh and not f < self._contact:
            found = found or []
            found.append(("unload", f"measured force {f:.1f} N above the contact force {self._contact:.1f} N "
                                    f"while idle"))
        elif st is State.RETRACT and not unloaded and t - self._retract_t0 > self._retract_time:
            found = found or []
            what = f"measured force {f:.1f} N" if finite and obs.ft_fresh else "no valid force measurement"
            found.append(("unload", f"{what} {(t - self._retract_t0) * 1e3:.0f} ms into the retract "
                                    f"(contact force {self._contact:.1f} N)"))

        # --- faults: report new ones, latch, transition -----------------------------------
        new = _NO_FAULTS
        if found is None:
            if self.present:
                self.present = frozenset()
        else:
            kinds = frozenset(k for k, _ in found)
            fresh = [Fault(k, t, d) for k, d in found if k not in self.present]
            self.present = kinds
            if fresh:
                new = tuple(fresh)
                self.faults.extend(fresh)
            for k in kinds:
                if k in LATCHING:
                    self.latched.add(k)

        engage = obs.engage
        pressed = engage and not self._engage_prev
        self._engage_prev = engage

        if active:
            if found is not None or not engage:
                st = self._start_retract(t)
            elif st is State.APPROACH and finite and obs.ft_fresh and f >= self._contact:
                st = State.SANDING
        elif st is State.RETRACT:
            if unloaded and t > self._retract_t0:
                st = State.STOPPED if self.latched else State.IDLE
            elif "unload" in self.latched:
                st = State.STOPPED  # still loaded after the bound: stop there (the lift is held)
        elif st is State.IDLE:
            if "unload" in self.latched:
                st = self._start_retract(t)
            elif self.latched:
                st = State.STOPPED
            elif pressed and found is None:
                st = State.APPROACH
        self.state = st

        if st is State.APPROACH or st is State.SANDING:
            return Decision(st, ref, Action.NONE, new, clamped)
        if st is State.RETRACT:
            return Decision(st, 0.0, Action.RETRACT, new, clamped)
        if st is State.STOPPED:
            return Decision(st, 0.0, Action.STOP, new, clamped)
        return Decision(st, 0.0, Action.NONE, new, clamped)

    def _start_retract(self, t: float) -> State:
        self._retract_t0 = t
        return State.RETRACT
