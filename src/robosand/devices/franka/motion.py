"""Joint targets -> a 1 kHz command stream inside the FR3's velocity, acceleration and jerk limits.

The loop hands the arm a joint target whenever its IK has one (at the loop's rate, 500 Hz or
1 kHz, with steps of any size). libfranka's joint position interface wants a position every
millisecond whose first three differences stay within the joint limits, or the robot stops
with a ``joint_motion_generator_*_discontinuity`` / ``*_limits_violation`` reflex. The filter
is a per-joint tracking law, evaluated once per robot cycle ``dt``:

* the target first passes a critically damped second-order low-pass at ``prefilter`` rad/s
  (:data:`PREFILTER_RAD_S`; ``p'' = w^2 (target - p) - 2 w p'``), so that target noise of a
  tick's size moves the stream with a small, continuous acceleration (below);
* the velocity wanted is ``v* = sign(e) min(v_max, k_p |e|, sqrt(2 a_b |e|))`` for the error
  ``e = p - q`` (the square root is the braking curve at ``a_b = 0.8 a_max``, so a large
  step stops on the target instead of overshooting it);
* the acceleration wanted is ``k_v (v* - v)`` (``k_v = 4 k_p``: the linear region is
  critically damped), clamped to ``a_max`` and moved by at most ``j_max dt`` from the last one;
* then ``v += a dt`` and ``q += v dt``.

**Why the low-pass.** In the force loop the PI's proportional path passes the F/T noise into the
push depth every tick (0.05 N rms at K_P = 2.9 mm/N on the arm's profile: 0.15 mm, 0.5-1 mrad on
joints 2 and 6). The tracker alone (a double pole at ``k_v / 2`` = 80 rad/s) answers a
white target noise ``s`` with an acceleration of about ``(80 rad/s)^2 s``: the stream sat at its
acceleration bound half of the sanding time. A server that stalls for ``n`` cycles and then
differences the stream across the gap (franka-sim does, below) sees a second difference of about
``a (n/2 + 1)`` and a third of about ``n a / (2 dt)`` for a stream at acceleration ``a``: at the
bound (3 rad/s^2) a 4-cycle stall already breaks the FR3's 5,000 rad/s^3. With the low-pass at
60 rad/s the stream's acceleration over the stroke is 0.78 rad/s^2 (median) instead of 2.1, and
above 2 rad/s^2 11 % of the time instead of 50 % (the press-in, the force law's large swings of
the push depth, the retract). The low-pass is part of the path that ``commission --backend franka``
identifies, so the design knows its lag (2 / w = 33 ms; at 40 rad/s the design on that plant
tracked the stroke's force 0.45 N worse).

Point-to-point moves (:data:`MOVE_ACCELERATION_FRACTION`: home, the hover pose) run at a tenth
of the FR3's acceleration (1 rad/s^2) because of what a server may do with an answer that arrives
late after a stall: franka-sim, having published a burst of states, takes the late command as the
real one and differences the next across the whole ``n``-cycle gap, which makes a conforming
stream's third difference about ``n a / (2 dt)`` and its second ``(n + 1) a / 2``. At 1 rad/s^2
both stay within the FR3's limits for gaps up to 10 cycles; at 3 rad/s^2 a 6-cycle stall of the
server aborted ``arm home`` and the hover move with a discontinuity reflex. Streaming (the
operator loop's targets) keeps the full fraction: the force law needs it at the press-in and the
retract.

After cycles the client missed (the robot extrapolated them at constant acceleration), the
stream first :meth:`~JointTargetFilter.coast` runs through them the same way (the low-pass
advances through them too).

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

#: Corner of the stream's target low-pass (rad/s, critically damped second order); see the module docstring.
PREFILTER_RAD_S = 60.0


class JointTargetFilter:
    """Per-joint jerk-limited tracking of a joint target (see the module docstring)."""

    def __init__(self, q0, *, limits: FR3Limits = FR3, velocity_fraction: float = 0.3,
                 acceleration_fraction: float = 0.3, jerk_fraction: float = 0.2,
                 bandwidth: float = 40.0, position_margin: float = 0.05, prefilter: float = PREFILTER_RAD_S):
        self.q = np.array(q0, dtype=float)
        self.prefilter = float(prefilter)
        self._p = self.q.copy()
        self._pv = np.zeros_like(self.q)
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

    def _smooth(self, target, dt: float) -> np.ndarray:
        """One cycle of the target's low-pass (semi-implicit Euler); the clipped target itself without one."""
        target = self.clip_target(target)
        w = self.prefilter
        if not w:
            return target
        acc = w * w * (target - self._p) - 2.0 * w * self._pv
        self._pv = self._pv + acc * dt
        self._p = self._p + self._pv * dt
        return self._p

    def step(self, target, dt: float) -> np.ndarray:
        """Advance one cycle of ``dt`` seconds toward ``target``; returns the new commanded q."""
        e = self._smooth(target, dt) - self.q
        mag = np.minimum(np.minimum(self.v_max, self.kp * np.abs(e)), np.sqrt(2.0 * self._a_brake * np.abs(e)))
        v_star = np.sign(e) * mag
        a_star = np.clip(self.kv * (v_star - self.v), -self.a_max, self.a_max)
        dj = self.j_max * dt
        a = np.clip(a_star, self.a - dj, self.a + dj)
        q = self.q + (self.v + a * dt) * dt
        # the state is the stream's own backward differences, as the robot takes them (in floating point):
        # a coast through missed cycles then extrapolates exactly what the robot does, with no rounding
        # between the two that a long gap would amplify by 1 / dt^2
        v = (q - self.q) / dt
        self.a = (v - self.v) / dt
        self.v, self.q = v, q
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
            self._smooth(target, dt)
            self.coast(dt)
        return self.step(target, dt)

    def at_rest(self, target, tol: float = 1e-4) -> bool:
        """Whether the stream has arrived at ``target`` and stopped (``tol`` rad, rad/s)."""
        return bool(np.all(np.abs(self.clip_target(target) - self.q) < tol) and np.all(np.abs(self.v) < tol)
                    and np.all(np.abs(self.a) < 100 * tol))
