"""The sanding robot's kinematics: URDF model, FK, fast IK, goal pose and normalization offsets.

Thesis 2.1 describes the robot (a three-axis gantry, a four-degree-of-freedom arm of series
elastic actuators, a 6-axis F/T sensor and a 5 in random-orbit sander); 2.2.2 the loop that
turns a surface point, its normal and a push depth into a goal pose, then joint angles by
inverse kinematics; 6.3 the normalization angle offsets, linear in force, that compensate the
actuators' deflection. The thesis gives no link lengths: the shipped URDF
(``robosand/data/sander_robot.urdf``) uses illustrative, documented dimensions.

Tool frame convention (used everywhere in robosand): the ``pad`` frame sits at the centre of
the pad's face; its **z axis is the sander's spin axis pointing away from the workpiece**, so
in contact it equals the surface's outward normal and the pad presses along ``-z``. An IK
"axis" is the direction the pad's +z should point. The rotation about the axis is free (a
random-orbit sander is axisymmetric): the IK task is 5-D (3 position + 2 axis rows).

Pinocchio is imported lazily, inside :meth:`Robot.load`: importing this module (e.g. for
:class:`NormalizationFit`) stays cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError

JOINT_NAMES = ("gantry_x", "gantry_y", "gantry_z", "arm_yaw", "arm_shoulder", "arm_wrist_pitch", "arm_wrist_roll")
TOOL_FRAME = "pad"


def default_urdf_path() -> Path:
    """Path of the URDF shipped with robosand (``robosand/data/sander_robot.urdf``)."""
    return Path(str(resources.files("robosand") / "data" / "sander_robot.urdf"))


# --------------------------------------------------------------------------------------------
# Normalization offsets (thesis 6.3)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NormalizationFit:
    """Sander normalization angle offsets, linear in the applied normal force (thesis 6.3, Fig. 6.9).

    The series elastic actuators deflect under load and tilt the sander off the surface
    normal; the thesis normalized the sander by hand at a range of forces and fitted a line to
    each angle offset. ``angle_x = slope_x * f + intercept_x`` (rotation about world x, rad)
    and likewise for y. The default is zero offsets (no correction). The one class for these
    offsets: :func:`robosand.identification.normalization.fit_normalization` returns it with the
    fits' ``r2_x`` / ``r2_y`` (NaN when the offsets were not fitted).

    Parameters
    ----------
    slope_x, slope_y : float
        rad per N.
    intercept_x, intercept_y : float
        rad.
    r2_x, r2_y : float
        Coefficients of determination of the two line fits.
    """

    slope_x: float = 0.0
    intercept_x: float = 0.0
    slope_y: float = 0.0
    intercept_y: float = 0.0
    r2_x: float = math.nan
    r2_y: float = math.nan

    def offsets(self, force):
        """Angle offsets ``(angle_x_rad, angle_y_rad)`` at normal force ``force`` (N; scalar or array)."""
        return (self.slope_x * force + self.intercept_x, self.slope_y * force + self.intercept_y)

    def to_json(self) -> dict:
        return {"x": {"slope_rad_per_n": self.slope_x, "intercept_rad": self.intercept_x, "r2": self.r2_x},
                "y": {"slope_rad_per_n": self.slope_y, "intercept_rad": self.intercept_y, "r2": self.r2_y}}


def rotation_quaternion(R) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` of a rotation matrix (pinocchio's ``Quaternion``), for pose messages."""
    import pinocchio as pin

    return [float(c) for c in pin.Quaternion(np.asarray(R, dtype=float)).coeffs()]


def tilt_axis(axis, angle_x: float, angle_y: float, *, inverse: bool = False) -> np.ndarray:
    """Rotate a direction by ``angle_x`` about world x, then by ``angle_y`` about world y.

    ``R_y(angle_y) @ R_x(angle_x) @ axis``: the normalization offsets of thesis 6.3. With ``inverse``
    the inverse rotation, ``R_x(-angle_x) @ R_y(-angle_y) @ axis`` (the deflection the offsets undo).
    """
    ax, ay, az = float(axis[0]), float(axis[1]), float(axis[2])
    cx, sx = math.cos(angle_x), math.sin(angle_x)
    cy, sy = math.cos(angle_y), math.sin(angle_y)
    if inverse:
        # R_y(-angle_y): (x cy - z sy, y, x sy + z cy)
        x1 = ax * cy - az * sy
        z1 = ax * sy + az * cy
        # R_x(-angle_x): (x, y cx + z sx, -y sx + z cx)
        return np.array([x1, ay * cx + z1 * sx, -ay * sx + z1 * cx])
    # R_x: (x, y cx - z sx, y sx + z cx)
    y1 = ay * cx - az * sx
    z1 = ay * sx + az * cx
    # R_y: (x cy + z sy, y, -x sy + z cy)
    return np.array([ax * cy + z1 * sy, y1, -ax * sy + z1 * cy])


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
        from scipy.linalg import lapack

        self._pin = pin
        self._dposv = lapack.dposv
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
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper)) and np.all(self.lower < self.upper)):
            raise InputError(f"{urdf_path}: every joint needs finite limits, lower < upper")
        self._fid = model.getFrameId(TOOL_FRAME)
        # the pad's placement and Jacobian at the last joints evaluated (keyed by their bytes): the loop's
        # next IK starts from the joints the last one ended on, and its record's FK reads the same joints
        self._key_H = self._key_J = None
        self._H = self._J = self._HJ = None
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
        # preallocated work arrays for ik()
        self._J5 = np.zeros((5, self.nq))
        self._e = np.zeros(5)
        self._A = np.zeros((5, 5))
        self._lam2I = (self.damping ** 2) * np.eye(5)
        self._zero = np.zeros(self.nq)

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
        return self.frame(q, TOOL_FRAME)

    def frame(self, q, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose ``(position, rotation)`` of any URDF frame (``pad``, ``ft_sensor``, ``lidar``, ...)."""
        pin = self._pin
        if not self.model.existFrame(name):
            raise ValueError(f"unknown frame {name!r}")
        q = np.asarray(q, dtype=float)
        if name == TOOL_FRAME:
            H = self._placement(q)
            return H[:3, 3].copy(), H[:3, :3].copy()
        fid = self.model.getFrameId(name)
        pin.forwardKinematics(self.model, self.data, q)
        M = pin.updateFramePlacement(self.model, self.data, fid)
        return M.translation.copy(), M.rotation.copy()

    def _placement(self, q: np.ndarray) -> np.ndarray:
        """The pad's homogeneous placement at ``q`` (the last one kept: the same joints are not solved twice)."""
        key = q.tobytes()
        if key == self._key_J:
            return self._HJ
        if key != self._key_H:
            pin = self._pin
            pin.forwardKinematics(self.model, self.data, q)
            self._H = pin.updateFramePlacement(self.model, self.data, self._fid).homogeneous
            self._key_H = key
        return self._H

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
        """Task error (5,) in self._e, the 5 x nq task Jacobian in self._J5, and both errors."""
        key = q.tobytes()
        if key == self._key_J:
            J, H = self._J, self._HJ
        else:
            J = self._pin.computeFrameJacobian(self.model, self.data, q, self._fid, self._lwa)
            H = self.data.oMf[self._fid].homogeneous
            self._key_J, self._J, self._HJ = key, J, H
        (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), _ = H.tolist()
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
        e = self._e
        pe = math.sqrt(ex * ex + ey * ey + ez * ez)
        e[0], e[1], e[2] = ex, ey, ez
        # the 2 axis rows: the rotation vector in the pad's x and y (it is perpendicular to z)
        e[3] = r00 * wx + r10 * wy + r20 * wz
        e[4] = r01 * wx + r11 * wy + r21 * wz
        J5 = self._J5
        J5[:3] = J[:3]
        np.matmul(H[:3, :2].T, J[3:], out=J5[3:])
        return pe, ang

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
        lo, hi = self.lower, self.upper
        try:
            q = np.array(q0, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            q = self.q_home.copy()
        # q @ q is finite only if every entry is (cheaper than np.isfinite(...).all())
        if q.shape[0] != self.nq or not math.isfinite(float(q @ q)):
            q = self.q_home.copy()
        np.minimum(np.maximum(q, lo, out=q), hi, out=q)
        try:
            px, py, pz = position.tolist() if isinstance(position, np.ndarray) else map(float, position)
            ax, ay, az = axis.tolist() if isinstance(axis, np.ndarray) else map(float, axis)
            px, py, pz, ax, ay, az = float(px), float(py), float(pz), float(ax), float(ay), float(az)
        except (TypeError, ValueError):
            return IKResult(q, False, math.inf, math.inf, 0)
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz) and math.isfinite(na) and na > 1e-12):
            return IKResult(q, False, math.inf, math.inf, 0)
        p_des = (px, py, pz)
        a_des = (ax / na, ay / na, az / na)

        pe, ang = self._evaluate(q, p_des, a_des)
        it = 0
        best = pe + ang
        stall = 0
        e, J5, A = self._e, self._J5, self._A
        w, gain = self._posture_w, self.posture_gain
        while (pe > tol or ang > tol) and it < max_iter:
            it += 1
            # clamp the task error so a far target is approached in bounded steps
            if pe > self.max_step_position:
                e[:3] *= self.max_step_position / pe
            if ang > self.max_step_angle:
                e[3:] *= self.max_step_angle / ang
            # posture (limit avoidance) in the null space on the first iteration only: it is a
            # first-order projection, so later iterations are pure task steps that converge
            # quadratically to the tolerance; across ticks it still pulls the arm to mid-range.
            if it == 1:
                z = (self.q_rest - q) * w
                z *= gain
            else:
                z = self._zero
            dq = self._step(J5, e, z, A)
            qn = q + dq
            out = (qn < lo) | (qn > hi)
            if out.any():
                lock = out & (((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0)))
                if lock.any():
                    J5[:, lock] = 0.0
                    z = np.where(lock, 0.0, z)
                    dq = self._step(J5, e, z, A)
                    qn = q + dq
                np.minimum(np.maximum(qn, lo, out=qn), hi, out=qn)
            q = qn
            pe, ang = self._evaluate(q, p_des, a_des)
            err = pe + ang
            if err < best * 0.999:
                best, stall = err, 0
            else:
                stall += 1
                if stall >= 5:  # no progress: unreachable (or stuck at limits)
                    break
        if not (math.isfinite(pe) and math.isfinite(ang)):  # cannot happen for finite q; belt and braces
            q = self.q_home.copy()
            pe, ang = self._evaluate(q, p_des, a_des)
        return IKResult(q, bool(pe <= tol and ang <= tol), pe, ang, it)

    def _step(self, J5, e, z, A) -> np.ndarray:
        """``z + J^T (J J^T + lambda^2 I)^-1 (e - J z)`` (Cholesky via LAPACK dposv)."""
        np.matmul(J5, J5.T, out=A)
        A += self._lam2I
        _, y, info = self._dposv(A, e - J5 @ z)
        if info != 0:  # not positive definite (cannot happen with lambda > 0): no step
            return np.zeros_like(z)
        return z + J5.T @ y

    def __repr__(self) -> str:
        return f"Robot({self.urdf_path.name}, nq={self.nq}, joints={', '.join(self.joint_names)})"
