"""The operator loop's per-run settings (:class:`LoopSettings`) and what its stages pass to one another within
a tick and carry to the next (:class:`LoopState`); :mod:`robosand.runtime.loop` runs the stages."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import ControllerConfig, MotionConfig, TeleopConfig
from ..control.laws import LawInput
from .safety import Observation

__all__ = ["LoopSettings", "LoopState"]

_TELEOP, _MOTION, _CONTROLLER = TeleopConfig(), MotionConfig(), ControllerConfig()


@dataclass
class LoopSettings:
    """Per-run settings of the loop (from config sections ``teleop``, ``motion``, ``controller`` and the
    CLI); the defaults are the config's."""

    rate: float = _TELEOP.rate
    mode: str = "constant-mrr"
    max_speed: float = _MOTION.max_speed
    max_accel: float = _TELEOP.max_acceleration
    engage_threshold: float = _TELEOP.engage_threshold
    hover_gap: float = _TELEOP.hover_gap
    approach_speed: float = _TELEOP.approach_speed
    max_push_depth: float = _CONTROLLER.d_max
    depth_log_rate: float = _TELEOP.depth_log_rate
    depth_log_factor: int = 4  # the live depth preview's block size (cells)
    busy_wait: bool = _TELEOP.busy_wait
    spin_us: float = _TELEOP.spin_us  # real time: the spin before each deadline after the sleep (µs)
    require_start: bool = False  # a physical controller: nothing sands until the operator presses Start


@dataclass(slots=True)
class LoopState:
    """What the stages pass to one another within a tick and carry to the next (SI; rpm in rpm)."""

    t: float = 0.0
    dt: float = 0.01
    period: float = 0.01
    overrun: float = 0.0  # s: this tick's lateness past the scheduler's jitter, 0 if on time
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    px: float = 0.0
    py: float = 0.0
    pz: float = 0.0
    nx: float = 0.0
    ny: float = 0.0
    nz: float = 1.0
    v_l: float = 0.0
    inp: object = None  # TeleopInput
    wrench: object = None  # Wrench
    f_meas: float = 0.0
    rpm: float = math.nan
    mode: str = "constant-mrr"
    prev_buttons: frozenset = frozenset()
    armed: bool = True
    stopping: bool = False
    engage: bool = False
    f_req: float = 0.0
    dec: object = None  # safety.Decision
    d_cmd: float = 0.0
    offsets: tuple = (0.0, 0.0)
    q: np.ndarray = None
    ik_ok: bool = True
    in_ws: bool = True
    compute: float = 0.0
    next_depth_log: float = 0.0
    law: LawInput = field(default_factory=LawInput)  # one per run, refilled every tick
    obs: Observation = field(default_factory=lambda: Observation(t=0.0))
