"""The sanding robot's kinematics: URDF model, FK, fast IK and the goal pose.

Thesis 2.1 describes the robot (a three-axis gantry, a four-degree-of-freedom arm of series
elastic actuators, a 6-axis F/T sensor and a 5 in random-orbit sander); 2.2.2 the loop that
turns a surface point, its normal and a push depth into a goal pose, then joint angles by
inverse kinematics, the sander's axis tilted by the normalization offsets of 6.3
(:mod:`robosand.normalization`). The thesis gives no link lengths: the shipped URDF
(``robosand/data/sander_robot.urdf``) uses illustrative, documented dimensions.

Tool frame convention (used everywhere in robosand): the ``pad`` frame sits at the centre of
the pad's face; its **z axis is the sander's spin axis pointing away from the workpiece**, so
in contact it equals the surface's outward normal and the pad presses along ``-z``. An IK
"axis" is the direction the pad's +z should point. The rotation about the axis is free (a
random-orbit sander is axisymmetric): the IK task is 5-D (3 position + 2 axis rows).

Pinocchio is imported lazily, inside :meth:`Robot.load`: importing this module stays cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from operator import le as _le
from pathlib import Path

import numpy as np

from .errors import InputError
from .normalization import tilt_axis

JOINT_NAMES = ("gantry_x", "gantry_y", "gantry_z", "arm_yaw", "arm_shoulder", "arm_wrist_pitch", "arm_wrist_roll")
TOOL_FRAME = "pad"


def default_urdf_path() -> Path:
    """Path of the URDF shipped with robosand (``robosand/data/sander_robot.urdf``)."""
    return Path(str(resources.files("robosand") / "data" / "sander_robot.urdf"))


def rotation_quaternion(R) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` of a rotation matrix (pinocchio's ``Quaternion``), for pose messages."""
    import pinocchio as pin

    return [float(c) for c in pin.Quaternion(np.asarray(R, dtype=float)).coeffs()]


def _limits(value) -> tuple[np.ndarray, list]:
    """Joint limits as a read-only array and as floats (the IK's bounds checks)."""
    a = np.array(value, dtype=float).reshape(-1)
    a.flags.writeable = False
    return a, a.tolist()


def _solve_spd5(A, b, lam2: float):
    """``x`` with ``(A + lam2 I) x = b`` for a symmetric positive definite 5 x 5 ``A`` (its upper triangle, as
    nested lists of floats) and 5 floats ``b``: Cholesky ``L L^T`` and two triangular solves, in floats (the
    IK's normal equations are 5 x 5 for any robot: a call into LAPACK costs more than the arithmetic).
    None when a pivot is not positive (not positive definite, or not finite)."""
    (a00, a01, a02, a03, a04), (_, a11, a12, a13, a14), (_, _, a22, a23, a24), (_, _, _, a33, a34), \
        (_, _, _, _, a44) = A
    d = a00 + lam2
    if not d > 0.0:
        return None
    l00 = math.sqrt(d)
    l10, l20, l30, l40 = a01 / l00, a02 / l00, a03 / l00, a04 / l00
    d = a11 + lam2 - l10 * l10
    if not d > 0.0:
        return None
    l11 = math.sqrt(d)
    l21, l31, l41 = (a12 - l20 * l10) / l11, (a13 - l30 * l10) / l11, (a14 - l40 * l10) / l11
    d = a22 + lam2 - l20 * l20 - l21 * l21
    if not d > 0.0:
        return None
    l22 = math.sqrt(d)
    l32, l42 = (a23 - l30 * l20 - l31 * l21) / l22, (a24 - l40 * l20 - l41 * l21) / l22
    d = a33 + lam2 - l30 * l30 - l31 * l31 - l32 * l32
    if not d > 0.0:
        return None
    l33 = math.sqrt(d)
    l43 = (a34 - l40 * l30 - l41 * l31 - l42 * l32) / l33
    d = a44 + lam2 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    if not d > 0.0:
        return None
    l44 = math.sqrt(d)
    b0, b1, b2, b3, b4 = b
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    y3 = (b3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    y4 = (b4 - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3) / l44
    x4 = y4 / l44
    x3 = (y3 - l43 * x4) / l33
    x2 = (y2 - l32 * x3 - l42 * x4) / l22
    x1 = (y1 - l21 * x2 - l31 * x3 - l41 * x4) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4) / l00
    return (x0, x1, x2, x3, x4)


# --------------------------------------------------------------------------------------------
# Robot
# --------------------------------------------------------------------------------------------


@dataclass(slots=True)
class IKResult:
    """Result of :meth:`Robot.ik`.

    ``q`` is always finite and within the joint limits; ``ok`` is True when both errors are
    within the tolerance; errors are the achieved pad position error (m) and the angle between
    the pad's z axis and the requested axis (rad).
    """

    q: np.ndarray
    ok: bool
    position_error_m: float
    axis_error_rad: float
    iterations: int


class Robot:
    """Kinematic model of the gantry + 4-DOF arm + F/T sensor + sander, with a fast 5-D IK.

    Build it with :meth:`Robot.load`. Joint order: ``gantry_x, gantry_y, gantry_z`` (m), then
    ``arm_yaw, arm_shoulder, arm_wrist_pitch, arm_wrist_roll`` (rad).

    Parameters
    ----------
    model : pinocchio.Model
    urdf_path : Path
    damping : float
        Damped-least-squares damping lambda (m or rad). Small: the 5-D task is well
        conditioned inside the joint limits; it only matters for unreachable targets.
    posture_gain : float
        Fraction of the way back to ``q_rest`` taken in the task's null space (the arm's 2
        redundant DOF) on the first iteration of each :meth:`ik` call, i.e. once per loop tick.
        ``q_rest`` is the arm's mid-range, so this is the limit-avoidance term; the gantry
        axes have no posture preference.

    Notes
    -----
    A ``Robot`` holds pinocchio work data: use one instance per thread.
    max_step_position, max_step_angle : float
        Per-iteration clamp on the task error (m, rad): keeps cold starts stable.
    """

    def __init__(self, model, urdf_path: Path, *, damping: float = 1e-4, posture_gain: float = 0.02,
                 max_step_position: float = 0.1, max_step_angle: float = 0.35):
        import pinocchio as pin

        self._pin = pin
        self.model = model
        self.data = model.createData()
        self.urdf_path = Path(urdf_path)
        names = tuple(model.names[i] for i in range(1, model.njoints))
        if model.nq != model.nv or any(model.joints[i].nq != 1 for i in range(1, model.njoints)):
            raise InputError(f"{urdf_path}: expected only 1-DOF joints (prismatic / revolute)")
        if not model.existFrame(TOOL_FRAME):
            raise InputError(f"{urdf_path}: no '{TOOL_FRAME}' frame (the pad centre)")
        self.joint_names: tuple[str, ...] = names
        self.nq: int = int(model.nq)
        self.lower = model.lowerPositionLimit
        self.upper = model.upperPositionLimit
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper)) and np.all(self.lower < self.upper)):
            raise InputError(f"{urdf_path}: every joint needs finite limits, lower < upper")
        self._fid = model.getFrameId(TOOL_FRAME)
        # the pad's placement in pinocchio's data, read through views that follow it (no call per read): its
        # rotation and position, and the rotation's x and y columns as rows (the axis rows of the task Jacobian)
        self._oMf = self.data.oMf[self._fid]
        self._oR, self._op = self._oMf.rotation, self._oMf.translation
        # the pad's placement (as floats) and task Jacobian at the last joints evaluated (keyed by their bytes):
        # the loop's next IK starts from the joints the last one ended on, and its record's FK reads the same joints
        self._key_H = self._key_J = None
        self._RH = self._pH = self._RJ = self._pJ = self._J5 = None
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        prismatic = np.array([model.joints[i].shortname().startswith("JointModelP") for i in range(1, model.njoints)])
        self.prismatic = prismatic
        mid = 0.5 * (self.lower + self.upper)
        # Arm at mid-range (all zero for the shipped URDF), gantry at mid-travel: the pad is then
        # upright (rotation = identity) above the middle of the table.
        self.q_home = mid.copy()
        self.q_rest = mid.copy()
        self._posture_w = np.where(prismatic, 0.0, 1.0)
        self.damping = float(damping)
        self.posture_gain = float(posture_gain)
        self.max_step_position = float(max_step_position)
        self.max_step_angle = float(max_step_angle)
        # Workspace: the box of pad positions the gantry reaches with the arm at home.
        qa = self.q_home.copy()
        qa[prismatic] = self.lower[prismatic]
        qb = self.q_home.copy()
        qb[prismatic] = self.upper[prismatic]
        pa, pb = self.fk(qa)[0], self.fk(qb)[0]
        self.workspace_lower = np.minimum(pa, pb)
        self.workspace_upper = np.maximum(pa, pb)
        self._ws = tuple(float(v) for v in (*self.workspace_lower, *self.workspace_upper))
        # work arrays for ik(): the 5 x 6 row selection S (the position rows, then the pad's x and y axes dotted
        # with the angular rows: its lower right block is refilled at each evaluation), J J^T, J z; the posture
        # term's weights times its gain (for the gain they were made with)
        self._S = np.zeros((5, 6))
        self._S[0, 0] = self._S[1, 1] = self._S[2, 2] = 1.0
        self._S_axes = self._S[3:, 3:]
        self._oRxy_T = self._oR[:, :2].T
        self._A = np.zeros((5, 5))
        self._Jz = np.zeros(5)
        # rows 0-4: the task Jacobian at the last joints evaluated, row 5: the posture term of the step being made,
        # so that one product gives J J^T and J z together
        self._JZ = np.zeros((6, self.nq))
        self._JZ5, self._Z = self._JZ[:5], self._JZ[5]
        self._G = np.zeros((6, 5))
        self._lam2 = self.damping ** 2
        self._wg = self._wg_of = None

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (read-only: assign a new array to change them)."""
        return self._lower

    @lower.setter
    def lower(self, value) -> None:
        self._lower, self._lower_l = _limits(value)

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (read-only: assign a new array to change them)."""
        return self._upper

    @upper.setter
    def upper(self, value) -> None:
        self._upper, self._upper_l = _limits(value)

    def clone(self) -> "Robot":
        """The same robot with its own pinocchio work data (for another thread)."""
        other = Robot(self.model, self.urdf_path, damping=self.damping, posture_gain=self.posture_gain,
                      max_step_position=self.max_step_position, max_step_angle=self.max_step_angle)
        other.lower, other.upper = self.lower.copy(), self.upper.copy()
        other.q_home, other.q_rest = self.q_home.copy(), self.q_rest.copy()
        return other

    # ---- construction --------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path | None = None, **kwargs) -> "Robot":
        """Load a robot from a URDF (default: the one shipped with robosand).

        Raises :class:`~robosand.errors.InputError` for a missing or malformed file.
        """
        import pinocchio as pin

        p = default_urdf_path() if path is None else Path(path)
        if not p.is_file():
            raise InputError(f"{p}: no such URDF file")
        try:
            model = pin.buildModelFromUrdf(str(p))
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"{p}: not a valid URDF ({str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__})") from None
        return cls(model, p, **kwargs)

    # ---- kinematics ----------------------------------------------------------------------
    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Pad frame pose ``(position (3,), rotation (3, 3))`` in the world frame at joints ``q``."""
        p, R = self._placement(np.asarray(q, dtype=float))
        return np.array(p), np.array(R)

    def frame(self, q, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose ``(position, rotation)`` of any URDF frame (``pad``, ``ft_sensor``, ``lidar``, ...)."""
        pin = self._pin
        if not self.model.existFrame(name):
            raise ValueError(f"unknown frame {name!r}")
        q = np.asarray(q, dtype=float)
        if name == TOOL_FRAME:
            p, R = self._placement(q)
            return np.array(p), np.array(R)
        fid = self.model.getFrameId(name)
        pin.forwardKinematics(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, fid)
        return M.translation.copy(), M.rotation.copy()

    def _placement(self, q: np.ndarray) -> tuple[list, list]:
        """The pad's position and rotation rows at ``q`` as floats (the last ones kept: the same joints are not
        solved twice)."""
        key = q.tobytes()
        if key == self._key_J:
            return self._pJ, self._RJ
        if key != self._key_H:
            pin = self._pin
            pin.forwardKinematics(self.model, self.data, q)
            pin.updateFramePlacement(self.model, self.data, self._fid)
            self._key_H, self._pH, self._RH = key, self._op.tolist(), self._oR.tolist()
        return self._pH, self._RH

    def jacobian(self, q) -> np.ndarray:
        """6 x nq Jacobian of the pad frame (linear rows, then angular), world-aligned axes."""
        return self._pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float),
                                              self._fid, self._lwa).copy()

    def in_workspace(self, position) -> bool:
        """Whether a pad position lies in the box the gantry sweeps with the arm at home."""
        x, y, z = float(position[0]), float(position[1]), float(position[2])
        lx, ly, lz, ux, uy, uz = self._ws
        return lx <= x <= ux and ly <= y <= uy and lz <= z <= uz

    def pose_for_contact(self, surface_point, normal, push_depth: float,
                         offsets: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Goal pad pose for sanding at a surface point (thesis 2.2.2, 6.3).

        The pad centre goes to the surface point pushed ``push_depth`` along ``-normal`` (into
        the workpiece: this preloads the series elastic actuators and sets the force); the
        sander's axis goes along the outward normal, tilted by the normalization offsets
        ``(angle_x, angle_y)`` about world x then world y (:func:`tilt_axis`).

        Returns ``(position (3,), axis (3,))`` for :meth:`ik`.
        """
        nx, ny, nz = float(normal[0]), float(normal[1]), float(normal[2])
        n = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not n > 1e-12 or not math.isfinite(n):
            raise ValueError(f"normal must be a finite non-zero vector, got {normal!r}")
        nx, ny, nz = nx / n, ny / n, nz / n
        d = float(push_depth)
        pos = np.array([float(surface_point[0]) - d * nx, float(surface_point[1]) - d * ny,
                        float(surface_point[2]) - d * nz])
        ax, ay = offsets
        if ax == 0.0 and ay == 0.0:
            return pos, np.array([nx, ny, nz])
        return pos, tilt_axis((nx, ny, nz), float(ax), float(ay))

    # ---- inverse kinematics --------------------------------------------------------------
    def _evaluate(self, q: np.ndarray, p_des, a_des):
        """Task error ``e`` (5 floats), the 5 x nq task Jacobian, and both errors (position m, axis rad) at ``q``.

        The Jacobian's rows: the pad's linear velocity (world axes), then its angular velocity along the pad's
        own x and y axes (the 2 axis rows; the rotation about z is free): ``S J`` with ``J`` pinocchio's frame
        Jacobian (world-aligned) and ``S`` the row selection. It is kept with the placement for the last joints
        evaluated: callers copy it before writing to it.
        """
        key = q.tobytes()
        if key == self._key_J:
            (px, py, pz), R, J5 = self._pJ, self._RJ, self._J5
        else:
            J = self._pin.computeFrameJacobian(self.model, self.data, q, self._fid, self._lwa)
            np.copyto(self._S_axes, self._oRxy_T)  # the pad's x and y axes at q, as rows
            J5 = np.matmul(self._S, J, out=self._JZ5)
            p, R = self._op.tolist(), self._oR.tolist()
            self._key_J, self._pJ, self._RJ, self._J5 = key, p, R, J5
            px, py, pz = p
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        ex, ey, ez = p_des[0] - px, p_des[1] - py, p_des[2] - pz
        ax, ay, az = a_des
        # rotation vector taking the pad's z axis (r02, r12, r22) onto the desired axis
        cx = r12 * az - r22 * ay
        cy = r22 * ax - r02 * az
        cz = r02 * ay - r12 * ax
        s = math.sqrt(cx * cx + cy * cy + cz * cz)
        c = r02 * ax + r12 * ay + r22 * az
        ang = math.atan2(s, c)
        if s > 1e-12:
            k = ang / s
            wx, wy, wz = cx * k, cy * k, cz * k
        elif c < 0.0:  # antiparallel: rotate about the pad's x axis
            wx, wy, wz = r00 * ang, r10 * ang, r20 * ang
        else:
            wx = wy = wz = 0.0
        pe = math.sqrt(ex * ex + ey * ey + ez * ez)
        # the 2 axis rows: the rotation vector in the pad's x and y (it is perpendicular to z)
        return (ex, ey, ez, r00 * wx + r10 * wy + r20 * wz, r01 * wx + r11 * wy + r21 * wz), J5, pe, ang

    def ik(self, position, axis, q0, *, tol: float = 1e-5, max_iter: int = 50) -> IKResult:
        """Damped-least-squares IK: pad centre at ``position``, pad z axis along ``axis``.

        Warm-started from ``q0`` (the previous tick's solution). Each iteration solves the
        5-D task (3 position rows, 2 axis rows; rotation about the axis free) with
        ``dq = z + J^T (J J^T + lambda^2 I)^-1 (e - J z)``, where ``z`` pulls the arm toward its
        mid-range in the task's null space, then clamps to the joint limits; a joint at a limit
        that the step pushes outward is locked and the step re-solved without it.

        Parameters
        ----------
        position : (3,) array
            Pad centre (m, world frame).
        axis : (3,) array
            Desired direction of the pad's z axis (the outward surface normal); normalized here.
        q0 : (nq,) array
            Warm start.
        tol : float
            Tolerance on both the position error (m) and the axis error (rad).
        max_iter : int
            Iteration cap; the solver also stops early when it makes no progress.

        Returns
        -------
        IKResult
            ``q`` is finite and within limits whatever the input; ``ok`` False when the target
            is not reached within ``tol`` (unreachable, or bad input).
        """
        lo, hi, lo_l, hi_l = self._lower, self._upper, self._lower_l, self._upper_l
        # the warm start as given when it is a vector of floats within the limits (copied only if returned)
        if isinstance(q0, np.ndarray) and q0.dtype == np.float64 and q0.ndim == 1:
            q = q0
        else:
            try:
                q = np.array(q0, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                q = self.q_home.copy()
        ql = q.tolist()
        if not (len(ql) == self.nq and all(map(_le, lo_l, ql)) and all(map(_le, ql, hi_l))):
            # q @ q is finite only if every entry is (cheaper than np.isfinite(...).all())
            if q.shape[0] != self.nq or not math.isfinite(float(q @ q)):
                q = self.q_home.copy()
            q = np.minimum(np.maximum(q, lo), hi)
        try:
            px, py, pz = position.tolist() if isinstance(position, np.ndarray) else map(float, position)
            ax, ay, az = axis.tolist() if isinstance(axis, np.ndarray) else map(float, axis)
            px, py, pz, ax, ay, az = float(px), float(py), float(pz), float(ax), float(ay), float(az)
        except (TypeError, ValueError):
            return IKResult(q.copy() if q is q0 else q, False, math.inf, math.inf, 0)
        na = math.sqrt(ax * ax + ay * ay + az * az)
        # a sum of floats is finite only if each is (a position past 1e308 m counts as not finite)
        if not (math.isfinite(px + py + pz) and math.isfinite(na) and na > 1e-12):
            return IKResult(q.copy() if q is q0 else q, False, math.inf, math.inf, 0)
        p_des = (px, py, pz)
        a_des = (ax / na, ay / na, az / na)

        e, J5, pe, ang = self._evaluate(q, p_des, a_des)
        it = 0
        best = pe + ang
        stall = 0
        max_p, max_a = self.max_step_position, self.max_step_angle
        while (pe > tol or ang > tol) and it < max_iter:
            it += 1
            # clamp the task error so a far target is approached in bounded steps
            if pe > max_p or ang > max_a:
                ex, ey, ez, eu, ev = e
                if pe > max_p:
                    k = max_p / pe
                    ex, ey, ez = ex * k, ey * k, ez * k
                if ang > max_a:
                    k = max_a / ang
                    eu, ev = eu * k, ev * k
                e = (ex, ey, ez, eu, ev)
            # posture (limit avoidance) in the null space on the first iteration only: it is a
            # first-order projection, so later iterations are pure task steps that converge
            # quadratically to the tolerance; across ticks it still pulls the arm to mid-range.
            z = self._posture(q) if it == 1 else None
            dq = self._step(J5, e, z)
            qn = q + dq
            qn_l = qn.tolist()
            if not (all(map(_le, lo_l, qn_l)) and all(map(_le, qn_l, hi_l))):
                out = (qn < lo) | (qn > hi)
                lock = out & (((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0)))
                if np.any(lock):
                    J5 = J5.copy()  # the kept Jacobian stays as evaluated
                    J5[:, lock] = 0.0
                    if z is not None:
                        z = np.where(lock, 0.0, z)
                    dq = self._step(J5, e, z)
                    qn = q + dq
                np.minimum(np.maximum(qn, lo, out=qn), hi, out=qn)
            q = qn
            e, J5, pe, ang = self._evaluate(q, p_des, a_des)
            err = pe + ang
            if err < best * 0.999:
                best, stall = err, 0
            else:
                stall += 1
                if stall >= 5:  # no progress: unreachable (or stuck at limits)
                    break
        if not (math.isfinite(pe) and math.isfinite(ang)):  # cannot happen for finite q; belt and braces
            q = self.q_home.copy()
            _, _, pe, ang = self._evaluate(q, p_des, a_des)
        if q is q0:  # no step taken: the result is the caller's warm start, copied
            q = q.copy()
        return IKResult(q, bool(pe <= tol and ang <= tol), pe, ang, it)

    def _posture(self, q: np.ndarray) -> np.ndarray:
        """The null-space pull ``posture_gain (q_rest - q)`` on the revolute joints (the gantry's axes: none)."""
        g = self.posture_gain
        if g != self._wg_of:
            self._wg, self._wg_of = self._posture_w * g, g
        z = np.subtract(self.q_rest, q, out=self._Z)
        z *= self._wg
        return z

    def _step(self, J5: np.ndarray, e, z) -> np.ndarray:
        """``z + J^T (J J^T + lambda^2 I)^-1 (e - J z)`` (``z`` None: no posture term), the 5 x 5 solve by
        Cholesky in floats (:func:`_solve_spd5`)."""
        if z is None:
            A, b = np.matmul(J5, J5.T, out=self._A).tolist(), e
        else:
            if J5 is self._JZ5 and z is self._Z:  # J and z are rows of one array: J J^T and J z in one product
                A = np.matmul(self._JZ, J5.T, out=self._G).tolist()
                j0, j1, j2, j3, j4 = A.pop()
            else:
                A = np.matmul(J5, J5.T, out=self._A).tolist()
                j0, j1, j2, j3, j4 = np.matmul(J5, z, out=self._Jz).tolist()
            e0, e1, e2, e3, e4 = e
            b = (e0 - j0, e1 - j1, e2 - j2, e3 - j3, e4 - j4)
        y = _solve_spd5(A, b, self._lam2)
        if y is None:  # not positive definite (cannot happen with lambda > 0): no step
            return np.zeros(self.nq)
        dq = np.dot(y, J5)
        if z is not None:
            np.add(z, dq, out=dq)
        return dq

    def __repr__(self) -> str:
        return f"Robot({self.urdf_path.name}, nq={self.nq}, joints={', '.join(self.joint_names)})"
