"""Joint targets -> a 1 kHz command stream inside the FR3's velocity, acceleration and jerk limits.

The loop hands the arm a joint target whenever its IK has one (at the loop's rate, 500 Hz or
1 kHz, with steps of any size). libfranka's joint position interface wants a position every
millisecond whose first three differences stay within the joint limits, or the robot stops
with a ``joint_motion_generator_*_discontinuity`` / ``*_limits_violation`` reflex. The filter
is a per-joint tracking law, evaluated once per robot cycle ``dt``:

* the velocity wanted is ``v* = sign(e) min(v_max, k_p |e|, sqrt(2 a_b |e|))`` for the error
  ``e = target - q`` (the square root is the braking curve at ``a_b = 0.8 a_max``, so a large
  step stops on the target instead of overshooting it);
* the acceleration wanted is ``k_v (v* - v)`` (``k_v = 4 k_p``: the linear region is
  critically damped), clamped to ``a_max`` and moved by at most ``j_max dt`` from the last one;
* then ``v += a dt`` and ``q += v dt``.

Point-to-point moves (:data:`MOVE_ACCELERATION_FRACTION`: home, the hover pose) run at a tenth
of the FR3's acceleration (1 rad/s^2) because of what a server may do with an answer that arrives
late after a stall: franka-sim, having published a burst of states, takes the late command as the
real one and differences the next across the whole ``n``-cycle gap, which makes a conforming
stream's third difference about ``n a / (2 dt)`` and its second ``(n + 1) a / 2``. At 1 rad/s^2
both stay within the FR3's limits for gaps up to 10 cycles; at 3 rad/s^2 a 6-cycle stall of the
server aborted ``arm home`` and the hover move with a discontinuity reflex. Streaming (the
operator loop's targets) keeps the full fraction: its accelerations are small anyway.

After cycles the client missed (the robot extrapolated them at constant acceleration), the
stream first :meth:`~JointTargetFilter.coast` runs through them the same way.

By construction the commanded positions' differences are ``v``, ``a`` and ``(a - a_prev)/dt``,
so the stream's velocity, acceleration and jerk are within the limits on every cycle. The
limits are fractions of the FR3's (:data:`~robosand.devices.franka.model.FR3`); targets are
clipped into the position limits less a margin.
"""

from __future__ import annotations

import numpy as np

from .model import FR3, FR3Limits


#: Acceleration fraction of point-to-point moves (``move_to``); see the module docstring.
MOVE_ACCELERATION_FRACTION = 0.1


class JointTargetFilter:
    """Per-joint jerk-limited tracking of a joint target (see the module docstring)."""

    def __init__(self, q0, *, limits: FR3Limits = FR3, velocity_fraction: float = 0.3,
                 acceleration_fraction: float = 0.3, jerk_fraction: float = 0.2,
                 bandwidth: float = 40.0, position_margin: float = 0.05):
        self.q = np.array(q0, dtype=float)
        self.v = np.zeros_like(self.q)
        self.a = np.zeros_like(self.q)
        self.v_max = velocity_fraction * np.asarray(limits.dq_max, dtype=float)
        self._ddq_max = np.asarray(limits.ddq_max, dtype=float)
        self.acceleration_fraction = float(acceleration_fraction)
        self.a_max = acceleration_fraction * self._ddq_max
        self.j_max = jerk_fraction * np.asarray(limits.dddq_max, dtype=float)
        self.q_lo = np.asarray(limits.q_min, dtype=float) + position_margin
        self.q_hi = np.asarray(limits.q_max, dtype=float) - position_margin
        self.kp = float(bandwidth)
        self.kv = 4.0 * self.kp
        self._a_brake = 0.8 * self.a_max

    def set_acceleration_fraction(self, fraction: float | None) -> None:
        """Limit the acceleration to ``fraction`` of the robot's (None: the filter's own); the
        current acceleration ramps into the new bound at the jerk limit."""
        f = self.acceleration_fraction if fraction is None else min(float(fraction), self.acceleration_fraction)
        self.a_max = f * self._ddq_max
        self._a_brake = 0.8 * self.a_max

    def clip_target(self, target) -> np.ndarray:
        return np.clip(np.asarray(target, dtype=float), self.q_lo, self.q_hi)

    def step(self, target, dt: float) -> np.ndarray:
        """Advance one cycle of ``dt`` seconds toward ``target``; returns the new commanded q."""
        e = self.clip_target(target) - self.q
        mag = np.minimum(np.minimum(self.v_max, self.kp * np.abs(e)), np.sqrt(2.0 * self._a_brake * np.abs(e)))
        v_star = np.sign(e) * mag
        a_star = np.clip(self.kv * (v_star - self.v), -self.a_max, self.a_max)
        dj = self.j_max * dt
        self.a = np.clip(a_star, self.a - dj, self.a + dj)
        self.v = self.v + self.a * dt
        self.q = self.q + self.v * dt
        return self.q

    def coast(self, dt: float) -> np.ndarray:
        """One cycle at the current acceleration (``v += a dt``, then ``q += v dt``).

        What the robot does with a cycle whose command never came (libfranka: "the robot takes
        the previous waypoints and performs a linear extrapolation (keep acceleration constant
        and integrate)"): after missed cycles the stream coasts through them the same way, so
        its next command differs from the robot's extrapolated reference by one filter step,
        not by the jerk the filter would have added over the gap."""
        self.v = self.v + self.a * dt
        self.q = self.q + self.v * dt
        return self.q

    def advance(self, target, cycles: int, dt: float) -> np.ndarray:
        """The command for a robot state ``cycles`` robot cycles after the last one answered:
        coast through the ``cycles - 1`` the robot extrapolated, then one :meth:`step`."""
        for _ in range(int(cycles) - 1):
            self.coast(dt)
        return self.step(target, dt)

    def at_rest(self, target, tol: float = 1e-4) -> bool:
        """Whether the stream has arrived at ``target`` and stopped (``tol`` rad, rad/s)."""
        return bool(np.all(np.abs(self.clip_target(target) - self.q) < tol) and np.all(np.abs(self.v) < tol)
                    and np.all(np.abs(self.a) < 100 * tol))
