"""Numeric inverse kinematics (coopsym.symbolic.ik): the thesis arms against the printed closed form, a spatial
6-DOF arm, a redundant planar arm, and the unreachable and singular errors."""
import math

import numpy as np
import pytest

from coopsym import ArmDescription, Inertia, Joint, Link, ModelError, Origin, derive_arm
from coopsym.models.thesis import (INITIAL_PAYLOAD_POSE, desired_payload_pose, end_effector_pose, printed_ik,
                                   thesis_arm)
from coopsym.symbolic.ik import check_nonsingular, solve_ik

TIMES = np.linspace(0.0, 30.0, 7)


@pytest.fixture(scope="module")
def thesis_models():
    return {i: derive_arm(thesis_arm(i)) for i in (1, 2)}


def _fk(model, q):
    T, pose = model.function("fk")(np.asarray(q, float))
    return np.asarray(T, float), np.asarray(pose, float).ravel()


@pytest.mark.parametrize("index", [1, 2])
def test_thesis_arms_reproduce_the_printed_closed_form(thesis_models, index):
    model = thesis_models[index]
    payload_poses = [INITIAL_PAYLOAD_POSE] + [desired_payload_pose(t) for t in TIMES]
    for payload in payload_poses:
        target = end_effector_pose(payload, index)
        q_printed = printed_ik(target, index)
        q = solve_ik(model, target, q0=q_printed + 0.1, arm_label=f"arm {index}")
        np.testing.assert_allclose(q, q_printed, rtol=0, atol=1e-9)  # the same elbow branch
        np.testing.assert_allclose(_fk(model, q)[1], target, rtol=0, atol=1e-10)


def test_orientation_is_reached_modulo_full_turns(thesis_models):
    model = thesis_models[1]
    target = end_effector_pose(INITIAL_PAYLOAD_POSE, 1)
    q_printed = printed_ik(target, 1)
    shifted = target + np.array([0.0, 0.0, 2 * math.pi])
    q = solve_ik(model, shifted, q0=q_printed + 0.1)
    np.testing.assert_allclose(q, q_printed, rtol=0, atol=1e-9)  # psi - 2 pi is wrapped away, not chased


def _ur5_like() -> ArmDescription:
    """A UR5-like chain: z, y, y, y, z, y axes with shoulder, elbow and wrist offsets; full inertia tensors."""
    spec = [  # (joint axis, origin xyz in the parent frame, mass)
        ((0, 0, 1), (0.0, 0.0, 0.089), 3.7),
        ((0, 1, 0), (0.0, 0.136, 0.0), 8.4),
        ((0, 1, 0), (0.0, -0.12, 0.425), 2.3),
        ((0, 1, 0), (0.0, 0.0, 0.392), 1.2),
        ((0, 0, 1), (0.0, 0.093, 0.0), 1.2),
        ((0, 1, 0), (0.0, 0.0, 0.095), 0.2),
    ]
    links = tuple(
        Link(f"l{k}", Joint(f"j{k}", "revolute", axis, Origin(xyz)), mass=m, com=(0.0, 0.01, 0.05),
             inertia=Inertia(ixx=0.01 * m, iyy=0.012 * m, izz=0.008 * m, ixy=0.001 * m))
        for k, (axis, xyz, m) in enumerate(spec)
    )
    return ArmDescription("ur5_like", links, tool=Origin((0.0, 0.082, 0.0), (0.1, -0.2, 0.3)))


@pytest.fixture(scope="module")
def spatial_model():
    return derive_arm(_ur5_like())


def test_spatial_6dof_arm(spatial_model):
    model = spatial_model
    assert model.pose_kind == "spatial" and model.pose.shape[0] == 6
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(3):
        q_star = rng.uniform(-2.0, 2.0, 6)
        T_star, pose_star = _fk(model, q_star)
        if abs(pose_star[4]) > 1.3:  # keep away from the roll-pitch-yaw singularity at pitch = +-pi/2
            continue
        check_nonsingular(model, q_star)
        for q0 in (q_star + rng.normal(0.0, 0.3, 6), None):
            q = solve_ik(model, pose_star, q0=q0)
            T, pose = _fk(model, q)
            np.testing.assert_allclose(T[:3, 3], T_star[:3, 3], rtol=0, atol=1e-10)
            np.testing.assert_allclose(T[:3, :3], T_star[:3, :3], rtol=0, atol=1e-10)
            solved += 1
    assert solved >= 4


def _planar_4r() -> ArmDescription:
    lengths = (0.0, 0.4, 0.3, 0.25)
    links = tuple(Link(f"l{k}", Joint(f"j{k}", "revolute", (0, 0, 1), Origin((a, 0.0, 0.0))), mass=1.0,
                       com=(0.1, 0.0, 0.0), inertia=Inertia.planar_z(0.01)) for k, a in enumerate(lengths))
    return ArmDescription("planar4r", links, gravity=(0.0, 0.0, 0.0), tool=Origin((0.15, 0.0, 0.0)))


def test_redundant_planar_4r_arm():
    model = derive_arm(_planar_4r())
    assert model.pose_kind == "planar" and model.dof == 4
    for target, q0 in [((0.5, 0.4, 0.7), None), ((-0.3, 0.6, 2.5), None), ((0.2, -0.5, -1.0), (0.1, -0.3, 0.2, 0.4))]:
        q = solve_ik(model, target, q0=q0)
        assert q.shape == (4,)
        pose = _fk(model, q)[1]
        np.testing.assert_allclose(pose[:2], target[:2], rtol=0, atol=1e-10)
        assert abs(math.remainder(pose[2] - target[2], 2 * math.pi)) < 1e-10
    # Minimum-norm steps: a small change of the target moves q by J^+ d (to first order), i.e. along the row
    # space of J only, never along the self-motion (null-space) direction.
    q_on = np.array([0.2, 0.5, -0.4, 0.3])
    d = np.array([2e-5, -1e-5, 3e-5])
    J = np.asarray(model.function("jacobian")(q_on)[1], float)
    q = solve_ik(model, _fk(model, q_on)[1] + d, q0=q_on)
    np.testing.assert_allclose(q - q_on, np.linalg.pinv(J) @ d, rtol=0, atol=1e-7)  # |q - q_on|^2 ~ 4e-8
    null = np.linalg.svd(J)[2][-1]
    assert abs(null @ (q - q_on)) < 1e-3 * np.linalg.norm(q - q_on)


def test_unreachable_pose_raises(thesis_models):
    with pytest.raises(ModelError, match="(out of reach|unreachable)") as info:
        solve_ik(thesis_models[1], (3.0, 0.0, 0.0), arm_label="arm 1")
    text = str(info.value)
    assert "arm 1" in text and "inverse kinematics" in text and "best residual" in text
    assert "nan" not in text.lower()
    with pytest.raises(ModelError, match="thesis_arm2.*unreachable"):
        solve_ik(thesis_models[2], (-2.0, 1.0, 0.0))


def test_singular_configuration_raises(thesis_models):
    model = thesis_models[1]
    q_straight = np.array([0.3, 0.3, 0.2])  # q2 = q1: the elbow is straight, at full stretch
    target = _fk(model, q_straight)[1]
    with pytest.raises(ModelError, match="singular") as info:
        solve_ik(model, target, q0=q_straight + 0.1, arm_label="arm 1")
    text = str(info.value)
    assert "Assumption 4.3.1" in text and "rank J_phi = 2 < k0 = 3" in text and "arm 1" in text
    with pytest.raises(ModelError, match=r"singular.*Assumption 4\.3\.1"):
        check_nonsingular(model, q_straight, arm_label="arm 1")
    assert check_nonsingular(model, np.array([0.9, 0.2, -0.4])) is None


def test_bad_inputs_raise(thesis_models):
    model = thesis_models[1]
    with pytest.raises(ModelError, match="target pose must be 3 finite numbers"):
        solve_ik(model, (0.5, 0.2))
    with pytest.raises(ModelError, match="target pose must be 3 finite numbers"):
        solve_ik(model, (0.5, float("nan"), 0.0))
    with pytest.raises(ModelError, match="q0 must be 3 finite numbers"):
        solve_ik(model, (0.5, 0.2, 0.0), q0=(0.0, 0.0))
