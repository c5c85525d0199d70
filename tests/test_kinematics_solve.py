"""The IK's arithmetic against an independent damped-least-squares iteration written here with numpy's solve.

``Robot.ik`` solves its 5 x 5 normal equations by a Cholesky in floats and reads the pad's placement through
views of pinocchio's data; the reference below builds the same task from pinocchio's frame Jacobian on work
data of its own and solves with ``np.linalg.solve`` (LU). Their joints agree within round-off on the loop's
case, a warm start near the solution, on the gantry and on the FR3 with its sander (a robot of other
dimensions, all joints revolute).
"""

import math

import numpy as np
import pytest

from robosand.kinematics import Robot, _solve_spd5


def _reference_ik(robot, p_des, a_des, q0, tol=1e-5, max_iter=50):
    """``dq = z + J^T (J J^T + lambda^2 I)^-1 (e - J z)`` with the error clamp, the posture pull on the first
    iteration, the clamp to the limits with outward joints locked, and the stall rule of ``Robot.ik``'s docstring."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    fid = model.getFrameId("pad")
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    a_des = np.asarray(a_des, dtype=float) / np.linalg.norm(a_des)
    p_des = np.asarray(p_des, dtype=float)
    w = np.where(robot.prismatic, 0.0, 1.0)

    def evaluate(q):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        M = data.oMf[fid]
        R, p = M.rotation.copy(), M.translation.copy()
        e_p = p_des - p
        c = np.cross(R[:, 2], a_des)
        s, ang = np.linalg.norm(c), math.atan2(np.linalg.norm(c), float(R[:, 2] @ a_des))
        rv = c * (ang / s) if s > 1e-12 else (R[:, 0] * ang if R[:, 2] @ a_des < 0 else np.zeros(3))
        e = np.concatenate([e_p, R[:, :2].T @ rv])
        J5 = np.vstack([J[:3], R[:, :2].T @ J[3:]])
        return e, J5, float(np.linalg.norm(e_p)), ang

    def step(J5, e, z):
        A = J5 @ J5.T + robot.damping ** 2 * np.eye(5)
        return z + J5.T @ np.linalg.solve(A, e - J5 @ z)

    q = np.clip(np.asarray(q0, dtype=float), lo, hi)
    e, J5, pe, ang = evaluate(q)
    it, best, stall = 0, pe + ang, 0
    while (pe > tol or ang > tol) and it < max_iter:
        it += 1
        e = e.copy()
        if pe > robot.max_step_position:
            e[:3] *= robot.max_step_position / pe
        if ang > robot.max_step_angle:
            e[3:] *= robot.max_step_angle / ang
        z = robot.posture_gain * w * (robot.q_rest - q) if it == 1 else np.zeros(robot.nq)
        dq = step(J5, e, z)
        qn = q + dq
        out = (qn < lo) | (qn > hi)
        if out.any():
            lock = out & (((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0)))
            if lock.any():
                J5 = J5.copy()
                J5[:, lock] = 0.0
                dq = step(J5, e, np.where(lock, 0.0, z))
                qn = q + dq
            qn = np.clip(qn, lo, hi)
        q = qn
        e, J5, pe, ang = evaluate(q)
        if pe + ang < best * 0.999:
            best, stall = pe + ang, 0
        else:
            stall += 1
            if stall >= 5:
                break
    return q, it


@pytest.mark.parametrize("seed", range(20))
def test_spd5_solve_matches_lu(seed):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(5, 5 + seed % 4)) * rng.uniform(0.01, 3.0)
    lam2 = 10.0 ** rng.uniform(-10, -2)
    A, b = J @ J.T, rng.normal(size=5)
    x = np.array(_solve_spd5(A.tolist(), b.tolist(), lam2))
    ref = np.linalg.solve(A + lam2 * np.eye(5), b)
    assert np.allclose(x, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    assert np.allclose((A + lam2 * np.eye(5)) @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_spd5_solve_refuses_a_matrix_that_is_not_positive_definite():
    A = np.diag([1.0, 2.0, -3.0, 4.0, 5.0])
    assert _solve_spd5(A.tolist(), [1.0] * 5, 0.0) is None
    assert _solve_spd5(np.zeros((5, 5)).tolist(), [1.0] * 5, 0.0) is None  # singular without damping
    assert _solve_spd5(np.full((5, 5), np.nan).tolist(), [1.0] * 5, 1e-8) is None


def _fr3():
    from robosand.devices.franka.model import fr3_kinematics

    return fr3_kinematics()


@pytest.mark.parametrize("make", [Robot.load, lambda: Robot.load(damping=3e-3, posture_gain=0.1), _fr3],
                         ids=["gantry", "gantry-damped", "fr3"])
def test_ik_matches_an_independent_dls_iteration_from_warm_starts(make):
    robot = make()
    rng = np.random.default_rng(7)
    lo, hi = robot.lower, robot.upper
    worst, iters = 0.0, 0
    for _ in range(150):
        qt = lo + (hi - lo) * rng.uniform(0.15, 0.85, robot.nq)
        p, R = robot.fk(qt)
        q0 = np.clip(qt + rng.normal(0.0, 5e-4, robot.nq), lo, hi)  # the loop's case: last tick's joints
        res = robot.ik(p, R[:, 2], q0)
        q_ref, it_ref = _reference_ik(robot, p, R[:, 2], q0)
        worst = max(worst, float(np.max(np.abs(res.q - q_ref))))
        assert res.ok and res.iterations == it_ref
        iters += res.iterations
    assert worst < 1e-12
    assert iters >= 150  # every target took at least one step


def test_new_joint_limits_bind_the_ik_and_the_kept_limits_are_read_only():
    robot = Robot.load()
    q_home = robot.q_home
    p, R = robot.fk(q_home)
    # a target 2 cm along the gantry's x: reached with the default limits, not past a lowered upper limit
    res = robot.ik(p + np.array([0.02, 0.0, 0.0]), R[:, 2], q_home)
    assert res.ok and res.q[0] == pytest.approx(q_home[0] + 0.02, abs=1e-5)
    upper = robot.upper.copy()
    upper[0] = q_home[0] + 0.01
    robot.upper = upper
    res = robot.ik(p + np.array([0.02, 0.0, 0.0]), R[:, 2], q_home)
    assert res.q[0] == q_home[0] + 0.01 and not res.ok  # held at the new limit, the target out of reach
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    with pytest.raises(ValueError):
        robot.lower[0] = 0.0
