"""Robot model (URDF + pinocchio), IK, contact pose and normalization offsets (thesis 2.1, 2.2.2, 6.3)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosand.errors import InputError
from robosand.kinematics import Robot
from robosand.normalization import NormalizationFit, tilt_axis


@pytest.fixture(scope="module")
def robot():
    return Robot.load()


def _axis_angle(a, b):
    a = np.asarray(a) / np.linalg.norm(a)
    b = np.asarray(b) / np.linalg.norm(b)
    return math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b))


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_model_structure(robot):
    assert robot.nq == 7
    assert robot.joint_names == ("gantry_x", "gantry_y", "gantry_z", "arm_yaw", "arm_shoulder",
                                 "arm_wrist_pitch", "arm_wrist_roll")
    # gantry travel 1.5 m x 1.0 m x 0.5 m (illustrative dimensions, documented in the URDF)
    np.testing.assert_allclose(robot.upper[:3] - robot.lower[:3], [1.5, 1.0, 0.5])
    assert np.all(robot.lower < robot.q_home) and np.all(robot.q_home < robot.upper)
    # every link's inertia is physical: positive mass, positive-definite, triangle inequality
    for inertia in list(robot.model.inertias)[1:]:
        assert inertia.mass > 0
        ev = np.linalg.eigvalsh(inertia.inertia)
        assert ev.min() > 0 and ev[0] + ev[1] >= ev[2] - 1e-12
    total = sum(i.mass for i in robot.model.inertias)
    assert total == pytest.approx(25 + 8 + 6 + 1.2 + 1.5 + 1.0 + 0.8 + 0.3 + 1.0)


def test_fk_home_matches_urdf_geometry(robot):
    # By hand from the URDF: pad x = gantry_x + 0.25 (upper arm), y = gantry_y,
    # z = 0.30 (ram end at q=0) + gantry_z - (0.10 + 0.08 + 0.05 + 0.03 + 0.12) (the stack down to the pad).
    p, R = robot.fk(robot.q_home)
    np.testing.assert_allclose(p, [0.75 + 0.25, 0.5, 0.30 + 0.25 - 0.38], atol=1e-12)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)  # pad frame aligned with the world at home
    ft, Rft = robot.frame(robot.q_home, "ft_sensor")
    np.testing.assert_allclose(ft, [1.0, 0.5, 0.17 + 0.12 + 0.03], atol=1e-12)


def test_fk_by_hand_general(robot):
    # yaw psi about z at the ram end, shoulder 0, wrist pitch th about y, wrist roll ph about x
    psi, th, ph = 0.7, -0.4, 0.3
    q = np.array([0.2, 0.3, 0.1, psi, 0.0, th, ph])
    ram = np.array([0.2, 0.3, 0.30 + 0.1])
    wrist = ram + _rz(psi) @ np.array([0.25, 0.0, -0.10])
    Rw = _rz(psi) @ _ry(th)
    roll_pt = wrist + Rw @ np.array([0, 0, -0.08])
    R = Rw @ _rx(ph)
    pad = roll_pt + R @ np.array([0, 0, -(0.05 + 0.03 + 0.12)])
    p, Rfk = robot.fk(q)
    np.testing.assert_allclose(p, pad, atol=1e-12)
    np.testing.assert_allclose(Rfk, R, atol=1e-12)


def test_ik_random_reachable_poses(robot):
    rng = np.random.default_rng(7)
    for _ in range(150):
        q_true = rng.uniform(robot.lower, robot.upper)
        p, R = robot.fk(q_true)
        q0 = np.clip(q_true + rng.normal(0.0, 0.03, robot.nq), robot.lower, robot.upper)
        res = robot.ik(p, R[:, 2], q0)
        assert res.ok
        assert np.all(np.isfinite(res.q))
        assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
        p2, R2 = robot.fk(res.q)  # check independently of the solver's own report
        assert np.linalg.norm(p2 - p) < 1e-4
        assert _axis_angle(R2[:, 2], R[:, 2]) < 1e-3
        assert res.position_error_m == pytest.approx(np.linalg.norm(p2 - p), abs=1e-12)


@pytest.mark.parametrize("tilt_deg", [30.0, 45.0, 50.0])
def test_ik_tilted_normal_any_azimuth(robot, tilt_deg):
    # The arm must point the sander along a normal tilted up to ~50 deg in any azimuth (task brief).
    tilt = math.radians(tilt_deg)
    for az in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        n = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
        pos, axis = robot.pose_for_contact([1.0, 0.5, 0.15], n, 0.002)
        res = robot.ik(pos, axis, robot.q_home)
        assert res.ok, (tilt_deg, az, res)
        p, R = robot.fk(res.q)
        assert _axis_angle(R[:, 2], n) < 1e-4


def test_ik_path_warm_start_few_iterations(robot):
    # 2 s of a sinusoidal stroke at 1 kHz (thesis 6.2's path shape), normal wobbling by up to 17 deg
    q = robot.q_home.copy()
    iters = []
    for k in range(2000):
        t = k / 1000.0
        p = np.array([1.0 + 0.2 * math.sin(2 * math.pi * t / 2.0), 0.5 + 0.05 * math.sin(3 * t), 0.12])
        n = np.array([0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t), 1.0])
        res = robot.ik(p, n, q)
        assert res.ok
        q = res.q
        iters.append(res.iterations)
    assert max(iters[5:]) <= 3
    assert np.mean(iters[5:]) <= 1.5


def test_ik_unreachable_and_bad_input(robot):
    cases = [([5.0, 5.0, 5.0], [0, 0, 1]),  # far outside the gantry
             ([1.0, 0.5, 0.1], [0, 0, -1]),  # pad facing up: beyond the wrist's limits
             ([1.0, 0.5, -1.0], [0, 0, 1])]  # below the ram's reach
    for pos, ax in cases:
        res = robot.ik(pos, ax, robot.q_home)
        assert not res.ok
        assert np.all(np.isfinite(res.q)) and math.isfinite(res.position_error_m)
        assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
        assert res.iterations <= 50
    for pos, ax, q0 in [([np.nan, 0, 0], [0, 0, 1], robot.q_home), ([1, 0.5, 0.1], [0, 0, 0], robot.q_home),
                        ([1, 0.5, 0.1], [0, 0, 1], np.full(7, np.nan)), ([1, 0.5, 0.1], [0, 0, 1], np.ones(3))]:
        res = robot.ik(pos, ax, q0)
        assert np.all(np.isfinite(res.q))
        assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
        assert not any(map(math.isnan, (res.position_error_m, res.axis_error_rad)))
    # a NaN warm start falls back to home, and a good target is then still solved
    res = robot.ik([1.0, 0.5, 0.1], [0, 0, 1], np.full(7, np.nan))
    assert res.ok


def test_pose_for_contact(robot):
    # thesis 2.2.2: the goal is the surface point pushed d into the workpiece along -normal
    n = np.array([0.0, 0.6, 0.8])
    pos, axis = robot.pose_for_contact([1.0, 0.5, 0.1], n, 0.003)
    np.testing.assert_allclose(pos, [1.0, 0.5 - 0.003 * 0.6, 0.1 - 0.003 * 0.8])
    np.testing.assert_allclose(axis, n)
    pos, axis = robot.pose_for_contact([1.0, 0.5, 0.1], 2 * n, 0.003)  # normal normalized
    np.testing.assert_allclose(axis, n)
    # 6.3 offsets: rotate about world x then world y
    ax, ay = 0.02, -0.015
    _, axis = robot.pose_for_contact([1.0, 0.5, 0.1], [0, 0, 1], 0.0, offsets=(ax, ay))
    np.testing.assert_allclose(axis, _ry(ay) @ _rx(ax) @ [0, 0, 1], atol=1e-15)
    assert _axis_angle(axis, [0, 0, 1]) == pytest.approx(math.acos(math.cos(ax) * math.cos(ay)))
    np.testing.assert_allclose(tilt_axis(n, ax, ay), _ry(ay) @ _rx(ax) @ n, atol=1e-15)
    with pytest.raises(ValueError):
        robot.pose_for_contact([0, 0, 0], [0, 0, 0], 0.0)
    # the sander's axis lands on the tilted axis after IK
    pos, axis = robot.pose_for_contact([1.0, 0.5, 0.1], n, 0.003, offsets=(ax, ay))
    res = robot.ik(pos, axis, robot.q_home)
    assert res.ok and _axis_angle(robot.fk(res.q)[1][:, 2], axis) < 1e-4


def test_normalization_fit():
    assert NormalizationFit().offsets(20.0) == (0.0, 0.0)  # default: no correction
    fit = NormalizationFit(slope_x=1e-3, intercept_x=0.01, slope_y=-2e-3, intercept_y=0.0)
    ax, ay = fit.offsets(10.0)
    assert ax == pytest.approx(0.02) and ay == pytest.approx(-0.02)  # linear in force (Fig. 6.9)
    axs, ays = fit.offsets(np.array([0.0, 10.0, 20.0]))
    np.testing.assert_allclose(np.diff(axs), [0.01, 0.01])
    np.testing.assert_allclose(np.diff(ays), [-0.02, -0.02])


def test_workspace(robot):
    lo, hi = robot.workspace_lower, robot.workspace_upper
    np.testing.assert_allclose(hi - lo, [1.5, 1.0, 0.5])  # the gantry's travel
    assert robot.in_workspace(robot.fk(robot.q_home)[0])
    assert robot.in_workspace(lo) and robot.in_workspace(hi)
    assert not robot.in_workspace(lo - [0.001, 0, 0])
    assert not robot.in_workspace(hi + [0, 0, 0.001])
    assert not robot.in_workspace([np.nan, 0.5, 0.1])


def test_load_errors(tmp_path):
    with pytest.raises(InputError, match="no such URDF"):
        Robot.load(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(InputError, match="bad.urdf"):
        Robot.load(bad)


_big = st.floats(min_value=-1e6, max_value=1e6) | st.sampled_from([math.nan, math.inf, -math.inf, 0.0])


@settings(max_examples=60, deadline=None)
@given(st.tuples(_big, _big, _big), st.tuples(_big, _big, _big), st.lists(_big, min_size=7, max_size=7))
def test_ik_never_nan_on_any_input(robot, pos, ax, q0):
    res = robot.ik(pos, ax, np.array(q0))
    assert np.all(np.isfinite(res.q))
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    assert not math.isnan(res.position_error_m) and not math.isnan(res.axis_error_rad)
    assert res.iterations <= 50


def test_rotation_quaternion_of_a_turn_about_z():
    import math

    from robosand.kinematics import rotation_quaternion

    th = 0.3
    R = np.array([[math.cos(th), -math.sin(th), 0.0], [math.sin(th), math.cos(th), 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(rotation_quaternion(R), [0.0, 0.0, math.sin(th / 2), math.cos(th / 2)])


def _fresh_fk(robot, q):
    """The pad's pose by pinocchio on work data of its own (no state shared with ``robot``)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, np.asarray(q, dtype=float))
    M = pin.updateFramePlacement(robot.model, data, robot.model.getFrameId("pad"))
    return M.translation.copy(), M.rotation.copy()


@pytest.mark.parametrize("seed", range(6))
def test_fk_and_ik_keep_no_stale_state_across_joints(robot, seed):
    """The robot keeps the pad's placement at the last joints it evaluated: FK after IK calls, FK of other
    frames and of other joints in any order is the pose pinocchio computes afresh for those joints, and a
    warm-started IK gives bit for bit what a robot with no history gives from the same start."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    qs = [lo + (hi - lo) * rng.uniform(0.2, 0.8, robot.nq) for _ in range(8)]
    fresh = robot.clone()
    for k in range(40):
        q = qs[rng.integers(len(qs))]
        what = rng.integers(4)
        if what == 0:
            p, R = robot.fk(q)
            p0, R0 = _fresh_fk(robot, q)
            assert np.array_equal(p, p0) and np.array_equal(R, R0)
        elif what == 1:
            robot.frame(q, "ft_sensor")  # another frame moves pinocchio's data, not the pad's kept placement
            p, _ = robot.fk(qs[0])
            assert np.array_equal(p, _fresh_fk(robot, qs[0])[0])
        else:
            target = _fresh_fk(robot, qs[rng.integers(len(qs))])
            res = robot.ik(target[0] + rng.normal(0, 1e-3, 3), target[1][:, 2], q)
            ref = robot.clone().ik(target[0] + 0.0, target[1][:, 2], q) if what == 3 else None
            if ref is not None:  # the same call on a robot with no history
                res2 = robot.ik(target[0] + 0.0, target[1][:, 2], q)
                assert np.array_equal(res2.q, ref.q) and res2.iterations == ref.iterations
            p, R = robot.fk(res.q)
            assert np.array_equal(p, _fresh_fk(robot, res.q)[0])
    assert np.array_equal(fresh.fk(qs[1])[0], _fresh_fk(robot, qs[1])[0])
