"""The thesis's system (Sec. 3.5): two identical 3-DOF planar arms and a bar-shaped payload.

This module holds the thesis's numbers in one place: Table 3.1 (the payload), Table 3.2 (the arm, described *from
physics* as links and joints in its one source, the shipped ``data/thesis_arm.toml``, read by :func:`thesis_arm`
and under the thesis's symbols in :data:`ARM`), the bases and grasps, the desired trajectory (4.26) and the
disturbance (3.16)-(3.17); and — kept apart, in plain numpy — the matrices and kinematics exactly *as printed*,
so the audit (:mod:`coopsym.thesis.audit`) can compare the two.

The arm (Table 3.2, the matrices after it)
------------------------------------------
* Generalized coordinates: q1, q2 absolute link angles (q2 is driven from the base through the transmission
  column, so the relative elbow angle is q2 - q1), q3 the wrist angle relative to link 2.
* Link 1: rotates about the base axis; I1 is about that axis. Its mass m1* never enters the dynamics (the
  link's frame origin is fixed), and Table 3.2 gives no centre of mass for it: we place it on the axis.
* Link 2: joint 2 at l1 along link 1; centre of mass at r2; I2 about its centre of mass (the printed ``c``
  contains m2* r2^2 beside I2).
* Link 3: a point-like body of mass m3* and inertia I3 at the end of link 2 (distance l2), the wrist.
* The transmission column of joint 2 (I_col) spins with q2.
* Viscous VV_j and Coulomb VS_j friction on each coordinate; no gravity (horizontal plane).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..symbolic.bodies import ArmDescription, Origin
from ..symbolic.closed_chain import Disturbance
from ..symbolic.cooperative import CooperativeDescription
from ..symbolic.payload import Grasp, PayloadDescription
from .files import load_arm

# Table 3.1 — the payload.
PAYLOAD = {"m": 11.2, "d": 0.24, "k_c": 300.0}
PAYLOAD["I_c"] = PAYLOAD["m"] * PAYLOAD["d"] ** 2 / 12.0

# Table 3.2 — each arm: its one source is the shipped arm file (models/data/thesis_arm.toml, arm 1); ARM holds its
# numbers under the thesis's symbols, for the printed matrices below.
ARM_FILE = Path(__file__).resolve().parent / "data" / "thesis_arm.toml"
_ARM1 = load_arm(ARM_FILE)


def _table_3_2(arm: ArmDescription) -> dict[str, float]:
    """Table 3.2's symbols, read from the arm description (viscous and Coulomb friction: the same on each joint)."""
    link = {k.name: k for k in arm.links}
    return {
        "I1": link["link1"].inertia.izz, "I2": link["link2"].inertia.izz, "I3": link["link3"].inertia.izz,
        "m1*": link["link1"].mass, "m2*": link["link2"].mass, "m3*": link["link3"].mass,
        "I_col": arm.rotors[0].inertia,
        "l1": link["link2"].joint.origin.xyz[0], "l2": link["link3"].joint.origin.xyz[0],
        "r2": link["link2"].com[0],
        "VV": arm.coordinates[0].viscous, "VS": arm.coordinates[0].coulomb,
    }


ARM = _table_3_2(_ARM1)

BASES = ((0.0, 0.0), (1.0, 0.0))  # (X_i(base), Y_i(base)), Sec. 3.5

# The thesis's symbols for the parameters of the derived model (physical parameterization).
PARAMETER_NAMES = {
    "I1": "link1.izz", "I2": "link2.izz", "I3": "link3.izz",
    "m1*": "link1.mass", "m2*": "link2.mass", "m3*": "link3.mass",
    "I_col": "column.inertia",
    "l1": "j2.origin_x", "l2": "j3.origin_x", "r2": "link2.com_x",
    "VV1": "q1.viscous", "VV2": "q2.viscous", "VV3": "q3.viscous",
    "VS1": "q1.coulomb", "VS2": "q2.coulomb", "VS3": "q3.coulomb",
}

# theta (relative joint angles) = JOINT_MAP @ q (absolute q1, q2; relative wrist q3).
JOINT_MAP = _ARM1.joint_map


def thesis_arm(index: int = 1, *, name: str | None = None) -> ArmDescription:
    """Arm ``index`` (1 or 2) of Sec. 3.5: the arm file's description (Table 3.2's physical parameters) at the
    arm's base."""
    if index not in (1, 2):
        raise ModelError(f"the thesis has arms 1 and 2, got {index}", context="thesis model")
    bx, by = BASES[index - 1]
    return dataclasses.replace(_ARM1, name=name or f"thesis_arm{index}", base=Origin((bx, by, 0.0)))


# ------------------------------------------------------------------------- what the thesis printed (numpy)
# The Table 3.2 symbols that appear in the printed M_i, Q_i, W_i (through a, b, c).
PRINTED_SYMBOLS = frozenset({"I1", "I2", "I3", "m2*", "m3*", "I_col", "l1", "l2", "r2", "VV", "VS"})


def _abc(p=ARM) -> tuple[float, float, float]:
    a = p["I1"] + p["m2*"] * p["l1"] ** 2 + p["m3*"] * p["l1"] ** 2
    b = p["m2*"] * p["l1"] * p["r2"] + p["m3*"] * p["l1"] * p["l2"]
    c = p["I_col"] + p["I2"] + p["I3"] + p["m2*"] * p["r2"] ** 2 + p["m3*"] * p["l2"] ** 2
    return a, b, c


def printed_M(q: np.ndarray) -> np.ndarray:
    """M_i(q_i) as printed after Table 3.2."""
    a, b, c = _abc()
    i3 = ARM["I3"]
    cb = b * math.cos(q[1] - q[0])
    return np.array([[a, cb, 0.0], [cb, c, i3], [0.0, i3, i3]])


def printed_Q(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Q_i(q_i, qd_i) as printed: the velocity terms with viscous friction on the diagonal."""
    _, b, _ = _abc()
    sb = b * math.sin(q[1] - q[0])
    vv = ARM["VV"]
    return np.array([[vv, -sb * qd[1], 0.0], [sb * qd[0], vv, 0.0], [0.0, 0.0, vv]])


def printed_W(qd: np.ndarray) -> np.ndarray:
    """W_i(qd_i) as printed: Coulomb friction VS_j sign(qd_j)."""
    return ARM["VS"] * np.sign(np.asarray(qd, float))


def printed_fk(q: np.ndarray, index: int = 1) -> np.ndarray:
    """End-effector pose (x, y, psi) as printed, including its psi = q1 + q2."""
    bx, by = BASES[index - 1]
    l1, l2 = ARM["l1"], ARM["l2"]
    return np.array([l1 * math.cos(q[0]) + l2 * math.cos(q[1]) + bx,
                     l1 * math.sin(q[0]) + l2 * math.sin(q[1]) + by, q[0] + q[1]])


def printed_ik(pose: np.ndarray, index: int = 1, elbow: int = 1) -> np.ndarray:
    """The printed inverse kinematics of arm ``index`` (mirror elbows); raises when the pose is out of reach.
    ``elbow = -1``: the other branch of the same equations (the elbow flipped, same end-effector pose)."""
    x, y, psi = (float(v) for v in pose)
    l1, l2 = ARM["l1"], ARM["l2"]
    bx, by = BASES[index - 1]
    dx = x - bx if index == 1 else bx - x
    dy = y - by
    r2 = dx * dx + dy * dy
    r = math.sqrt(r2)
    cos_shoulder = (r2 + l1 * l1 - l2 * l2) / (2 * l1 * r) if r > 0 else math.inf
    cos_elbow = (r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if not (-1.0 <= cos_shoulder <= 1.0 and -1.0 <= cos_elbow <= 1.0):
        raise ModelError(
            f"arm {index}: end-effector position ({x:.4g}, {y:.4g}) is out of reach: its distance {r:.4g} m "
            f"from the base ({bx}, {by}) must lie in [{abs(l1 - l2):.4g}, {l1 + l2:.4g}] m",
            context="inverse kinematics",
        )
    if elbow not in (1, -1):
        raise ModelError(f"arm {index}: elbow must be 1 (the printed branch) or -1, got {elbow!r}",
                         context="inverse kinematics")
    a, b = elbow * math.acos(cos_shoulder), elbow * math.acos(cos_elbow)
    if index == 1:
        q1 = math.atan2(dy, dx) + a
        q2 = q1 - b
    else:
        q1 = math.pi - math.atan2(dy, dx) - a
        q2 = q1 + b
    return np.array([q1, q2, psi - q2])


# ------------------------------------------------------------------------------------- grasp and poses
# Which end each arm holds is left open by the thesis (THESIS.md §6). Our choice: arm 1 (base at the origin)
# holds the end at -d/2 along the payload's axis, arm 2 the end at +d/2; each end effector points at the
# payload's centre, i.e. its orientation is psi (arm 1) and psi + pi (arm 2).
GRASP_OFFSETS = ((-PAYLOAD["d"] / 2, 0.0, 0.0), (PAYLOAD["d"] / 2, 0.0, math.pi))
INITIAL_PAYLOAD_POSE = np.array([0.6, 0.6 / math.sqrt(3) - 0.2, math.pi / 3 - 0.1])


# (4.26): the desired payload pose, each coordinate a + b e^(-t/tau_b) + c e^(-t/tau_c); rows (a, b, tau_b, c,
# tau_c) for x_d [m], y_d [m], psi_d [rad] (the form ``control.reference.ExponentialTrajectory`` reads).
_S3 = math.sqrt(3.0)
TRAJECTORY = (
    (0.4, -0.2, 6.6, 0.5, 6.8),
    (0.4 / _S3 - 0.2, -0.2 / _S3, 6.6, 0.5 / _S3, 6.8),
    (math.pi / 3, 0.0, 1.0, 0.0, 1.0),
)

# (3.16)-(3.17): tau_d_i = alpha * signs[i] * (F_r qd_i + rho sin(omega t) + lambda), per joint.
DISTURBANCE = Disturbance(friction=(0.15, 0.06, 0.015), rho=(0.1, 0.1, 0.05), omega=10.0, lam=(0.2, 0.1, 0.1),
                          signs=(1.0, -1.0))


def desired_payload_pose(t: float) -> np.ndarray:
    """The desired payload pose (x_d, y_d, psi_d) of Sec. 3.5 at time t [s] (:data:`TRAJECTORY`)."""
    return np.array([a + b * math.exp(-t / tb) + c * math.exp(-t / tc) for a, b, tb, c, tc in TRAJECTORY])


def end_effector_pose(payload_pose: np.ndarray, index: int, offsets=GRASP_OFFSETS) -> np.ndarray:
    """Pose of arm ``index``'s end effector when it holds the payload at ``payload_pose`` (rigid grasp) with the
    grasps ``offsets`` (default: :data:`GRASP_OFFSETS`; reversed: the other assignment of the ends)."""
    x, y, psi = (float(v) for v in payload_pose)
    ox, oy, opsi = offsets[index - 1]
    c, s = math.cos(psi), math.sin(psi)
    return np.array([x + c * ox - s * oy, y + s * ox + c * oy, psi + opsi])


LOAD_DISTRIBUTION = ((0.5, 0.5, 0.5), (0.5, 0.5, 0.5))  # c_i = 0.5 I (Sec. 3.5)


def thesis_payload() -> PayloadDescription:
    """Table 3.1's payload: m = 11.2 kg, I_c = m d^2 / 12, in the horizontal plane."""
    return PayloadDescription(mass=PAYLOAD["m"], inertia=PAYLOAD["I_c"], gravity=(0.0, 0.0, 0.0))


def thesis_system() -> CooperativeDescription:
    """The two arms of Sec. 3.5 holding the payload, with the grasps of :data:`GRASP_OFFSETS`."""
    grasps = tuple(Grasp(ox, oy, angle) for ox, oy, angle in GRASP_OFFSETS)
    return CooperativeDescription((thesis_arm(1), thesis_arm(2)), grasps, thesis_payload(), LOAD_DISTRIBUTION)


# Beyond the thesis: three arms of the thesis's type holding one payload (m = 3). The third base sits above the
# workspace; the grasp points are 120 degrees apart on a circle of radius d/2 around the payload's centre, each
# end effector pointing at the centre, so the radial squeezes f_d cancel (sum_i f_d_i = 0) and c_i = I/3.
THREE_ARM_BASES = ((0.0, 0.0), (1.0, 0.0), (0.55, 0.75))
THREE_ARM_GRASP_ANGLES = (math.radians(160.0), math.radians(40.0), math.radians(-80.0))
THREE_ARM_IK_GUESS = ((1.0, 0.0, 0.0), (1.5, 3.5, 0.0), (-1.0, -2.5, 0.0))  # elbow branches of the numeric IK


def three_arm_system() -> CooperativeDescription:
    """Three thesis arms (Table 3.2) around the thesis's payload, grasped 120 degrees apart."""
    r = PAYLOAD["d"] / 2
    arms, grasps = [], []
    for k, ((bx, by), theta) in enumerate(zip(THREE_ARM_BASES, THREE_ARM_GRASP_ANGLES)):
        base = thesis_arm(1, name=f"three_arm{k + 1}")
        arms.append(dataclasses.replace(base, base=Origin((bx, by, 0.0))))
        grasps.append(Grasp(r * math.cos(theta), r * math.sin(theta), theta + math.pi))
    c = ((1 / 3,) * 3,) * 3
    return CooperativeDescription(tuple(arms), tuple(grasps), thesis_payload(), c)
