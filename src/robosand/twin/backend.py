"""The twin backend of the operator loop: arm, sander, F/T sensor and panel in one.

It implements the loop's device protocols (:class:`~robosand.ports.Manipulator`,
``ForceSensor``, ``SanderDevice``, ``Clocked``) and the :class:`~robosand.ports.World` the loop
steps between ticks. Each tick the loop commands joint angles; the twin
puts the pad where forward kinematics says those angles put it, except where the cell's own
physics moves it (:class:`~robosand.twin.plant.TwinArm`: the gantry's z servo trails the command
and sticks in its bearing's friction; thesis 8.1: the z bearing's low torsional stiffness lets the
sanding friction twist the pad off the commanded path, up to about half an inch), measures how far
the pad is pressed into the panel along the panel's true normal, and drives the arm with that
penetration: delay, series-elastic preload (5.1) and the pad's compliance, one-sided (no pull). The
sander slows with force, not quite linearly (5.2), the F/T sensor adds noise, and the removal map
accumulates from the true force, orbit speed and path where the pad really is.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Config
from ..removal import Grid, tick_depth
from ..ports import Wrench
from .pad import pad_modulus
from .tilt import PadDeflection, TiltedRemovalMap, backing_slope


class _Noise:
    """Standard normal draws in blocks (one numpy call per 4096 ticks, not one per tick)."""

    def __init__(self, rng: np.random.Generator, block: int = 4096):
        self.rng, self.block = rng, block
        self._buf = rng.standard_normal(block).tolist()
        self._i = 0

    def __call__(self) -> float:
        if self._i >= self.block:
            self._buf = self.rng.standard_normal(self.block).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class TwinBackend:
    """The digital twin of the cell for the operator loop.

    Parameters
    ----------
    cfg : Config
    panel : robosand.twin.panels.Panel
        The true part (the loop itself only knows the scanned surface).
    robot : robosand.kinematics.Robot
    dt : float
        Tick period (s); the plant is sampled at it.
    rng : numpy.random.Generator
    grid_dx : float
        Cell size of the twin's removal map.
    """

    def __init__(self, cfg: Config, panel, robot, dt: float, rng: np.random.Generator, grid_dx: float = 1e-3,
                 plant_scale: float = 1.0):
        from .plant import TwinArm
        from .sander import SanderTwin

        self.cfg, self.panel, self.robot, self.dt = cfg, panel, robot, float(dt)
        self.arm = TwinArm(cfg, dt, plant_scale)  # z servo + delay + G (5.1) + pad, one-sided
        self.contact = self.arm.contact
        self.plant = self.contact.plant
        tp = cfg.twin.plant
        self._wander_c, self._wander_max = float(tp.wander_compliance), float(tp.wander_max)
        self.wander = (0.0, 0.0)  # the pad's offset from the commanded path (m), thesis 8.1
        self._z_cmd = None
        self.sander = SanderTwin(cfg, rng)
        self.noise = _Noise(rng)
        self.q = np.array(robot.q_home, dtype=float)
        self.t = 0.0
        self.clock = None  # the loop's clock (use_clock); None: the twin's own time
        self.seq = 0
        self.force_true = 0.0
        self.omega_true = float(self.sander.true_omega(0.0))
        self.pad = np.zeros(3)
        self.penetration = 0.0
        self._prev_xy = None
        self._prev_cmd = (0.0, 0.0)
        xmin, xmax, ymin, ymax = panel.bounds
        R = cfg.sander.pad_radius
        self.grid = Grid.covering(xmin - R, xmax + R, ymin - R, ymax + R, grid_dx)
        # the arm's deflection tilts the pad (6.3); the removal feels it through the pad's contact (8.1)
        self.deflection = PadDeflection(cfg)
        self.removal = TiltedRemovalMap(self.grid, R, pad_modulus(cfg))
        self.tilt_slope = (0.0, 0.0)  # the backing's slope across the part (m/m), robosand.twin.tilt
        self.torque_true = (0.0, 0.0)  # its pressure's moment about the pad's centre (N m, x and y)
        self.stamp_stats = None  # a real-time run's stamp worker: its numbers (TiltedRemovalMap.stop_worker)
        self._torque_noise = _Noise(rng.spawn(1)[0])  # its own stream: the force's noise stays as it was
        self._k_p, self._R, self._E = cfg.twin.material.k_p, R, cfg.sander.eccentricity  # the part's own k_p
        self._ft_sigma = cfg.twin.plant.ft_noise
        self._rpm_sigma = cfg.twin.sander.rpm_noise

    def depth_preview(self, factor: int):
        """Every ``factor``-th cell of the removal map, and its grid (for live logs at ~2 Hz).

        A strided view costs microseconds (a block mean of a 1 mm map costs milliseconds: a missed
        tick at 500 Hz); the map is smooth on the pad's 127 mm scale, so the samples show it well.
        """
        d = self.removal.depth_now  # as far as the stamps are made (a real-time run's worker may be a few behind)
        if factor <= 1:
            return self.grid, d
        o = factor // 2
        sub = d[o::factor, o::factor]
        g = self.grid
        return Grid(g.x0 + o * g.dx, g.y0 + o * g.dx, g.dx * factor, sub.shape[1], sub.shape[0]), sub

    def depth_map(self):
        """The removal map at full resolution and its grid."""
        return self.grid, self.removal.depth

    def use_clock(self, clock) -> None:
        """Stamp the F/T samples on the loop's clock (``None``: on the twin's own time). Before a real-time clock
        starts, the work a first contact would do in a tick is done: the tilted pad's partial-contact directions
        are sorted (``TiltedFootprints.warm``) and the removal map's pages written once (``touch``); and the
        removal's stamps go to a worker process for the run (``TiltedRemovalMap.start_worker``: the tick books
        them, the map is the same bit for bit). ``None`` ends the worker (every stamp made)."""
        self.clock = clock
        realtime = bool(getattr(clock, "realtime", False))
        if realtime:
            self.removal.touch()
        if self.deflection.enabled:
            self.removal.tilted.warm(realtime)
        if realtime:
            self.removal.start_worker()
        else:
            self.stamp_stats = self.removal.stop_worker() or self.stamp_stats

    def close(self) -> None:
        """The stamp worker ended (if a run left it); the twin's state stays readable after the run (maps, record)."""
        self.stamp_stats = self.removal.stop_worker() or self.stamp_stats

    # Manipulator
    def command(self, q: np.ndarray) -> None:
        self.q = np.asarray(q, dtype=float)

    def joints(self) -> np.ndarray:
        return self.q

    # ForceSensor
    def read(self) -> Wrench:
        fz = self.force_true + self._ft_sigma * self.noise()
        # stamped on the loop's clock when it runs in real time (the twin's sensor is always fresh)
        t = self.clock() if self.clock is not None else self.t
        # the moment of the pad's pressure about its centre (a tilted pad, 6.3), with the sensor's noise
        tx, ty = self.torque_true
        if tx or ty:
            s = self._ft_sigma * self._R  # the torque channels' noise: the force's at the pad's rim
            tx, ty = tx + s * self._torque_noise(), ty + s * self._torque_noise()
        else:
            tx = ty = 0.0
        ft = np.array((0.0, 0.0, fz, tx, ty, 0.0))  # one array a sample: the force and the torque are its halves
        return Wrench(t, ft[:3], ft[3:], self.seq, True, 0)

    def tare(self) -> None:
        pass

    # SanderDevice
    def rpm(self) -> float:
        return self.omega_true * 60.0 / (2.0 * math.pi) + self._rpm_sigma * self.noise()

    def step(self, dt: float | None = None) -> None:
        """Advance the world by one tick under the last joint command."""
        dt = self.dt if dt is None else dt
        pos, rot = self.robot.fk(self.q)
        arm = self.arm
        zc = float(pos[2])
        if self._z_cmd is not None:
            arm.command_moved(zc - self._z_cmd)  # the z servo trails the commanded move
        self._z_cmd = zc
        # thesis 8.1: the sanding friction (against the motion) twists the pad about the z bearing
        wx, wy = self.wander
        cx, cy = float(pos[0]), float(pos[1])
        if self._prev_xy is not None:
            vx, vy = cx - self._prev_cmd[0], cy - self._prev_cmd[1]
            vn = math.hypot(vx, vy)
            if vn > 1e-9:
                w = min(self._wander_c * self.force_true, self._wander_max)
                wx, wy = -w * vx / vn, -w * vy / vn
            elif self.force_true <= 0.0:
                wx = wy = 0.0
        self._prev_cmd = (cx, cy)
        self.wander = (wx, wy)
        x, y = cx + wx, cy + wy
        self.pad = np.array([x, y, zc + arm.lag])
        if self.panel.contains(x, y):
            h, hx, hy = self.panel.surface(x, y)  # one evaluation of the true surface: height and slopes
            hx, hy = float(hx), float(hy)
            nz = 1.0 / math.sqrt(1.0 + hx * hx + hy * hy)
            # commanded penetration along the true normal: positive when the pad face is inside the part
            pen = (float(h) - zc) * nz
        else:
            pen, hx, hy, nz = -1.0, 0.0, 0.0, 1.0
        # the arm (plant.TwinArm): z servo lag, delay, SEA preload (5.1), the pad's compliance; one-sided
        self.force_true = arm.step(pen)
        self.penetration = pen  # the commanded pad face inside the part (the arm.pen: after its z servo)
        self.omega_true = self.sander.true_omega1(self.force_true)
        # removal under the pad while it is in contact (Preston's rate x dt, as removal_map)
        if self.force_true <= 0.0:
            self.torque_true = (0.0, 0.0)
        if self._prev_xy is not None and self.force_true > 0.0:
            px, py = self._prev_xy
            v_l = math.hypot(x - px, y - py) / dt
            w = tick_depth(self.force_true, self.omega_true, v_l, dt, self._k_p, self._R, self._E)
            if self.deflection.enabled:
                # 6.3: the springs tilt the commanded axis by the deflection at this force; the backing's
                # slope against the true normal shifts the pad's pressure (robosand.twin.tilt)
                axis = self.deflection.axis(rot[:, 2], self.force_true)
                self.tilt_slope = gx, gy = backing_slope(axis, (-hx * nz, -hy * nz, nz))
                self.removal.add_tilted(x, y, w, self.force_true, gx, gy)
                self.torque_true = self.removal.tilted.moment(gx, gy, self.force_true)
            else:
                self.removal.add(x, y, w)
        self._prev_xy = (x, y)
        self.t += dt
        self.seq += 1
