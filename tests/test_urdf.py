"""The URDF importer (coopsym.models.urdf): against Pinocchio's own URDF parser and dynamics on the UR5, the Panda
and a synthetic chain that exercises every conversion, and against hostile files.

Pinocchio reads the same file with ``pin.buildModelFromUrdf`` (kinematics and inertia only, no meshes); branches
that coopsym welds (locked joints) are locked in ``pin.buildReducedModel`` at the same values. Compared at seeded
random states, |ours - ref|max <= 1e-9 max(1, |ref|max): M, C (computeCoriolisMatrix), G, inverse dynamics (rnea,
plus the URDF damping, which Pinocchio's rnea leaves out), the tip frame's pose, the geometric Jacobian
(LOCAL_WORLD_ALIGNED) and its time derivative, and the barycentric regressor: torques Y pi against rnea and
Pinocchio's Y_pin pi_pin, and each link's ten columns against Pinocchio's columns of the joint whose body holds it
(mapped by the link's placement in that joint's frame when a welded link is merged into the joint's body).
"""
from __future__ import annotations

import dataclasses
import glob
import json
import os
import re
import sys
import sysconfig
import textwrap
from pathlib import Path

import numpy as np
import pytest

from coopsym.cli import main
from coopsym.codegen import generate_source, numeric
from coopsym.errors import ModelError
from coopsym.models.urdf import import_urdf, load_urdf
from coopsym.symbolic.lagrange import BARYCENTRIC_SUFFIXES, derive_arm
from coopsym.symbolic.regressor import regressor

RTOL = 1e-9
STATES = 3
IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
UR5 = "ur_description/urdf/ur5_robot.urdf"
PANDA = "panda_description/urdf/panda.urdf"
TALOS_LEFT_ARM = "talos_data/robots/talos_left_arm.urdf"
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def _robots_dir() -> Path | None:
    """example-robot-data's ``robots`` folder: through its Python module if it has one, else where its wheel puts
    the files (``cmeel.prefix/share/example-robot-data/robots`` in site-packages)."""
    try:  # getModelPath returns the folder that holds the subpath (the robots folder)
        import example_robot_data

        found = Path(example_robot_data.getModelPath(UR5))  # pragma: no cover - the module is not in every wheel
        for cand in (found, found / "robots"):  # pragma: no cover
            if (cand / UR5).is_file():
                return cand
    except Exception:  # noqa: BLE001 - absent, or a version without getModelPath
        pass
    roots = {sysconfig.get_paths()[k] for k in ("purelib", "platlib")} | {sys.prefix}
    for root in sorted(roots):
        for pattern in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots",
                        "lib/python*/site-packages/cmeel.prefix/share/example-robot-data/robots"):
            for hit in glob.glob(os.path.join(root, pattern)):
                if (Path(hit) / UR5).is_file():
                    return Path(hit)
    return None


ROBOTS = _robots_dir()


def robot_file(rel: str) -> str:
    if ROBOTS is None or not (ROBOTS / rel).is_file():
        pytest.skip(f"example-robot-data's {rel} not found (pip install example-robot-data)")
    return str(ROBOTS / rel)


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> str:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).strip() + "\n", encoding="utf-8")
    return str(path)


def assert_close(actual, reference, what: str, rtol: float = RTOL) -> float:
    actual, reference = np.asarray(actual, float), np.asarray(reference, float)
    assert actual.shape == reference.shape, f"{what}: shape {actual.shape} != {reference.shape}"
    res = float(np.max(np.abs(actual - reference))) if actual.size else 0.0
    tol = rtol * max(1.0, float(np.max(np.abs(reference))) if reference.size else 1.0)
    assert res <= tol, f"{what}: residual {res:.3e} > tolerance {tol:.3e}\nactual\n{actual}\nreference\n{reference}"
    return res


# ------------------------------------------------------------------------------------ Pinocchio comparison
def pinocchio_reference(path: str, lock: dict[str, float]):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(path)
    if lock:
        q_ref = pin.neutral(model)
        for name, value in lock.items():
            j = model.joints[model.getJointId(name)]
            q_ref[j.idx_q] = value
        model = pin.buildReducedModel(model, [model.getJointId(n) for n in lock], q_ref)
    return pin, model


def fixed_link_map(pin, placement) -> np.ndarray:
    """A with pi_joint = A pi_body for a body at ``placement`` in its joint's frame (linear in the parameters)."""
    base = np.array([1.0, 0.1, -0.2, 0.05, 0.3, 0.01, 0.25, -0.02, 0.03, 0.2])
    f = lambda p: placement.act(pin.Inertia.FromDynamicParameters(p)).toDynamicParameters()  # noqa: E731
    f0 = f(base)
    return np.column_stack([f(base + e) - f0 for e in np.eye(10)])


def compare_with_pinocchio(path: str, *, tip_link=None, lock=None, seed=0, q_scale=np.pi,
                            pin_path: str | None = None, method: str = "auto") -> dict[str, float]:
    """Every comparison of the module docstring at STATES random states; returns the largest residual of each.
    (``pin_path``: another file for Pinocchio, to show that a difference is caught.)"""
    lock = dict(lock or {})
    imp = import_urdf(path, tip_link=tip_link)
    desc = imp.description
    pin, pmodel = pinocchio_reference(pin_path or path, lock)
    assert pmodel.nv == desc.dof, f"Pinocchio has {pmodel.nv} velocities, coopsym {desc.dof} coordinates"
    model = derive_arm(desc, inertial="barycentric", method=method)
    fns = {n: numeric(model.function(n), backend="vm")
           for n in ("mass_matrix", "coriolis", "gravity", "inverse_dynamics", "forward_dynamics", "fk", "jacobian",
                     "jacobian_dot")}
    names = [f"{link.name}.{s}" for link in desc.links for s in BARYCENTRIC_SUFFIXES]
    reg = numeric(regressor(model, names).function(), backend="vm")
    pi = model.params.nominal[model.params.indices(names)]
    pi_pin = np.concatenate([pmodel.inertias[j].toDynamicParameters() for j in range(1, pmodel.njoints)])

    # coordinates -> Pinocchio's q and v, by joint name (a continuous joint has q = (cos, sin) there)
    urdf_joint = {ident: urdf for urdf, ident in imp.joint_names.items()}
    slots = []
    for coord in desc.coordinates:
        j = pmodel.joints[pmodel.getJointId(urdf_joint[coord.name])]
        slots.append((j.idx_q, j.nq, j.idx_v))
    n = desc.dof

    def to_pin(q, qd, qdd):
        qp, vp, ap = np.zeros(pmodel.nq), np.zeros(n), np.zeros(n)
        for k, (iq, nq, iv) in enumerate(slots):
            qp[iq: iq + nq] = [np.cos(q[k]), np.sin(q[k])] if nq == 2 else [q[k]]
            vp[iv], ap[iv] = qd[k], qdd[k]
        return qp, vp, ap

    perm = np.array([iv for _, _, iv in slots])  # ours[k] = pin[perm[k]]
    tip_frame = pmodel.getFrameId(imp.tip_link, pin.FrameType.BODY)
    # per link: (block of Pinocchio's regressor, map of its body parameters into that joint's)
    blocks = []
    for link in desc.links:
        urdf_link = next(u for u, ident in imp.link_names.items() if ident == link.name)
        frame = pmodel.frames[pmodel.getFrameId(urdf_link, pin.FrameType.BODY)]
        iv = pmodel.joints[frame.parentJoint].idx_v
        A = None if frame.placement.isIdentity() else fixed_link_map(pin, frame.placement)
        blocks.append((iv, A))
    viscous = np.array([c.viscous for c in desc.coordinates])
    coulomb = np.array([c.coulomb for c in desc.coordinates])
    data = pmodel.createData()
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rng = np.random.default_rng(seed)
    worst: dict[str, float] = {}

    def check(actual, reference, what):
        worst[what] = max(worst.get(what, 0.0), assert_close(actual, reference, f"{what} ({Path(path).name})"))

    for _ in range(STATES):
        q, qd, qdd = rng.uniform(-q_scale, q_scale, n), rng.normal(size=n), rng.normal(size=n)
        friction = viscous * qd + coulomb * np.sign(qd)  # the URDF's <dynamics>, which rnea leaves out
        qp, vp, ap = to_pin(q, qd, qdd)
        M = pin.crba(pmodel, data, qp)
        M = (np.triu(M) + np.triu(M, 1).T)[np.ix_(perm, perm)]
        C = pin.computeCoriolisMatrix(pmodel, data, qp, vp)[np.ix_(perm, perm)]
        G = pin.computeGeneralizedGravity(pmodel, data, qp)[perm]
        tau = pin.rnea(pmodel, data, qp, vp, ap)[perm]
        Y_pin = pin.computeJointTorqueRegressor(pmodel, data, qp, vp, ap)
        pin.forwardKinematics(pmodel, data, qp, vp)
        pin.updateFramePlacements(pmodel, data)
        T_tip = data.oMf[tip_frame].homogeneous.copy()
        pin.computeJointJacobians(pmodel, data, qp)
        J = pin.getFrameJacobian(pmodel, data, tip_frame, LWA)[:, perm]
        pin.computeJointJacobiansTimeVariation(pmodel, data, qp, vp)
        pin.updateFramePlacements(pmodel, data)
        J_dot = pin.getFrameJacobianTimeVariation(pmodel, data, tip_frame, LWA)[:, perm]

        check(fns["mass_matrix"](q), M, "M")
        check(fns["coriolis"](q, qd), C, "C")
        check(fns["gravity"](q), G, "G")
        check(fns["inverse_dynamics"](q, qd, qdd), tau + friction, "tau")
        check(fns["forward_dynamics"](q, qd, tau + friction), qdd, "fd")  # Pinocchio's torque back to qdd
        check(fns["fk"](q)[0], T_tip, "T_tip")
        check(fns["jacobian"](q)[0], J, "J")
        check(fns["jacobian_dot"](q, qd)[0], J_dot, "J_dot")
        Y, Y_known = reg(q, qd, qd, qdd)
        check(Y_known, friction, "Y_known")
        check(Y @ pi + Y_known, tau + friction, "Y_pi")
        check(Y_pin[perm] @ pi_pin, tau, "Y_pin_pi_pin")
        for k, (iv, A) in enumerate(blocks):
            ref = Y_pin[perm, 10 * iv: 10 * iv + 10]
            check(Y[:, 10 * k: 10 * k + 10], ref if A is None else ref @ A, "Y_columns")
    return worst


@pytest.fixture(params=("snapped", "as written"))
def snapping(request, monkeypatch):
    """The tolerance a comparison with Pinocchio (which keeps the URDF's numbers) holds to: 1e-12 with the URDF's
    rotations as written (SNAP_TOL = 0); with its quarter turns snapped (kinematics.snap_rotation: leftovers of
    ~5e-12 on the UR5 and Talos) the snapped model is that far from the file's, 1e-10 relative in G, so RTOL."""
    from coopsym.symbolic import kinematics

    if request.param == "as written":
        monkeypatch.setattr(kinematics, "SNAP_TOL", 0.0)
        return 1e-12
    return RTOL


@pytest.mark.parametrize("method", ("lagrange", "recursive"))
def test_ur5_matches_pinocchio(method, snapping):
    path = robot_file(UR5)
    imp = import_urdf(path)
    assert imp.description.dof == 6
    assert imp.chain[0] == "world" and imp.tip_link == "ee_link"
    assert imp.welded == {"base": "base_link", "tool0": "wrist_3_link"}
    assert "base_link" in imp.dropped  # fixed to the world: its 4 kg cannot move
    worst = compare_with_pinocchio(path, method=method)
    assert max(worst.values()) < snapping, worst


@pytest.mark.parametrize("method", ("lagrange", "recursive"))
@pytest.mark.parametrize("tip", ("panda_link8", "panda_hand"))
def test_panda_matches_pinocchio(tip, method):
    """The arm's 7 joints; the fingers (a branch, one of them a mimic joint) are locked at zero and welded to the
    hand, as in Pinocchio's reduced model."""
    path = robot_file(PANDA)
    imp = import_urdf(path, tip_link=tip)
    assert imp.description.dof == 7 and imp.tip_link == tip
    assert set(imp.locked) == set(PANDA_FINGERS)
    assert {"panda_leftfinger", "panda_rightfinger"} <= set(imp.welded)
    assert [c.viscous for c in imp.description.coordinates] == [0.003] * 7  # <dynamics damping>
    worst = compare_with_pinocchio(path, tip_link=tip, lock={j: 0.0 for j in PANDA_FINGERS}, seed=1, method=method)
    assert max(worst.values()) < 1e-12, worst


@pytest.mark.parametrize("method", ("lagrange", "recursive"))
def test_talos_left_arm_with_mimic_tags_on_fixed_joints_matches_pinocchio(method, snapping):
    """Talos's gripper carries <mimic> on fixed joints, which couple nothing: they are ignored (as Pinocchio
    does), so the arm imports, with the gripper joint at its tip, and agrees with Pinocchio's model."""
    path = robot_file(TALOS_LEFT_ARM)
    imp = import_urdf(path)
    assert imp.description.dof == 7 and imp.chain[0] == "arm_left_1_link"
    assert "gripper_left_joint" in imp.joint_names
    worst = compare_with_pinocchio(path, seed=3, method=method)
    assert max(worst.values()) < snapping, worst


def test_a_mimic_on_a_movable_joint_still_refuses_the_chain(tmp_path):
    """Only a fixed joint's <mimic> is ignored: the same tag on a revolute joint of the chain is refused."""
    text = Path(robot_file(TALOS_LEFT_ARM)).read_text()
    coupled = text.replace('<joint name="gripper_left_inner_double_joint" type="fixed">',
                           '<joint name="gripper_left_inner_double_joint" type="revolute">')
    assert coupled != text
    with pytest.raises(ModelError, match="gripper_left_inner_double_joint.*mimic"):
        load_urdf(write(tmp_path, coupled), tip_link="gripper_left_fingertip_1_link")


def test_panda_chain_is_chosen_automatically():
    """The finger chains cannot be modelled (the right finger mimics the left one), so the longest valid chain is
    the arm to the TCP frame."""
    imp = import_urdf(robot_file(PANDA))
    assert imp.tip_link == "panda_hand_tcp" and imp.description.dof == 7
    assert imp.description.name == "panda"
    with pytest.raises(ModelError, match="panda_finger_joint2.*mimic"):
        load_urdf(robot_file(PANDA), tip_link="panda_rightfinger")
    with pytest.raises(ModelError, match="follows the chain joint 'panda_finger_joint1'"):
        load_urdf(robot_file(PANDA), tip_link="panda_leftfinger")


SYNTHETIC = """
<?xml version="1.0"?>
<robot name="synthetic">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="pedestal"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.9"/>
  </joint>
  <link name="pedestal">
    <inertial><mass value="20"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="mount2" type="fixed">
    <parent link="pedestal"/><child link="plate"/>
    <origin xyz="0 0 0.05" rpy="1.5707963267948966 0 -0.4"/>
  </joint>
  <link name="plate"/>
  <joint name="j1" type="revolute">
    <parent link="plate"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <dynamics damping="0.7" friction="0.2"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.4 -0.7 1.1"/>
      <mass value="3.2"/>
      <inertia ixx="0.05" ixy="0.004" ixz="-0.002" iyy="0.04" iyz="0.003" izz="0.02"/>
    </inertial>
  </link>
  <joint name="j2" type="continuous">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.3" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0.6 0.8"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.2 0 0.01" rpy="0 0 0.3"/>
      <mass value="2.1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/>
    </inertial>
  </link>
  <joint name="elbow_plate" type="fixed">
    <parent link="l2"/><child link="l2b"/>
    <origin xyz="0.4 0 0" rpy="-0.3 0 0.2"/>
  </joint>
  <link name="l2b">
    <inertial>
      <origin xyz="0.02 0.01 0" rpy="0.1 0.2 0.3"/>
      <mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="l2b"/><child link="l3"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <dynamics damping="1.5"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0 0.05 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.003" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="side_j" type="revolute">
    <parent link="l3"/><child link="side_link"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <origin xyz="0 0.1 0" rpy="0 0 0.5"/>
    <axis xyz="1 0 0"/>
  </joint>
  <link name="side_link">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="side_j2" type="revolute">
    <parent link="side_link"/><child link="side_link2"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <origin xyz="0 0 0.08"/>
    <axis xyz="0 1 0"/>
    <mimic joint="side_j" multiplier="2" offset="0.3"/>
  </joint>
  <link name="side_link2">
    <inertial>
      <origin xyz="0.03 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <origin xyz="0 0 0.2" rpy="0.2 0.3 -0.1"/>
    <axis xyz="1 -1 0"/>
  </joint>
  <link name="l4"/>
  <joint name="j5" type="revolute">
    <parent link="l4"/><child link="l5"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
    <origin xyz="0.1 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="l5">
    <inertial>
      <mass value="0.8"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="l5"/><child link="tool_frame"/>
    <origin xyz="0 0 0.12" rpy="3.141592653589793 0 0.7"/>
  </joint>
  <link name="tool_frame">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
</robot>
"""


@pytest.mark.parametrize("method", ("lagrange", "recursive"))
def test_synthetic_chain_matches_pinocchio(tmp_path, method):
    """Rotated inertial frames, two fixed joints folded into the base, a continuous joint, an unnormalized axis,
    a prismatic joint with the default axis, fixed links mid-chain and at the tip, friction, and a side branch
    whose joints are locked (one of them a mimic joint, at its offset) and welded into the chain."""
    path = write(tmp_path, SYNTHETIC)
    imp = import_urdf(path)
    desc = imp.description
    assert imp.tip_link == "tool_frame" and desc.dof == 5
    assert [lk.name for lk in desc.links] == ["l1", "l2", "l2b", "l3", "l4", "l5", "tool_frame"]
    assert imp.dropped == ("world", "pedestal", "plate")
    assert imp.locked == ("side_j", "side_j2") and imp.welded == {"side_link": "l3", "side_link2": "l3"}
    assert desc.links[3].joint.axis == (1.0, 0.0, 0.0)  # URDF's default axis
    assert [(c.viscous, c.coulomb) for c in desc.coordinates] == [(0.7, 0.2), (0, 0), (1.5, 0), (0, 0), (0, 0)]
    assert desc.base.xyz != (0.0, 0.0, 0.0) and desc.base.rpy != (0.0, 0.0, 0.0)
    worst = compare_with_pinocchio(path, lock={"side_j": 0.0, "side_j2": 0.3}, seed=2, method=method)
    assert max(worst.values()) < 1e-12, worst
    # the coulomb term: Pinocchio has no friction, coopsym adds F_c sign(qd) in inverse dynamics
    model = derive_arm(desc)
    tau = numeric(model.function("inverse_dynamics"), backend="vm")
    qd = np.array([0.5, 0, 0, 0, 0])
    delta = tau(np.zeros(5), qd, np.zeros(5)) - tau(np.zeros(5), np.zeros(5), np.zeros(5))
    assert_close(delta[0], 0.7 * 0.5 + 0.2, "friction")




@pytest.mark.parametrize("change", [
    ('<origin xyz="0.01 0.02 0.15" rpy="0.4 -0.7 1.1"/>', '<origin xyz="0.01 0.02 0.15"/>'),  # inertial rpy
    ('<axis xyz="0 0.6 0.8"/>', '<axis xyz="0 0.8 0.6"/>'),
    ('rpy="1.5707963267948966 0 -0.4"', 'rpy="1.5707963267948966 0 0"'),  # the folded base
    ('offset="0.3"', 'offset="0"'),  # the locked mimic joint's value
])
def test_the_comparison_catches_a_difference(tmp_path, change):
    path = write(tmp_path, SYNTHETIC)
    changed = write(tmp_path, SYNTHETIC.replace(*change), "changed.urdf")
    assert SYNTHETIC.count(change[0]) == 1
    with pytest.raises(AssertionError, match="residual"):
        compare_with_pinocchio(changed, lock={"side_j": 0.0, "side_j2": 0.3}, seed=2, pin_path=path)


# ------------------------------------------------------------------------------------------ chain choice
BRANCHED = """
<robot name="branched">
  <link name="root"/>
  <link name="a1"/><link name="a2"/><link name="b1"/><link name="b2"/><link name="b3"/><link name="c1"/>
  <joint name="ja1" type="revolute"><parent link="root"/><child link="a1"/><axis xyz="0 0 1"/></joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/><axis xyz="0 1 0"/></joint>
  <joint name="jb1" type="revolute"><parent link="a1"/><child link="b1"/><axis xyz="0 1 0"/></joint>
  <joint name="jb2" type="fixed"><parent link="b1"/><child link="b2"/></joint>
  <joint name="jb3" type="prismatic"><parent link="b2"/><child link="b3"/><axis xyz="1 0 0"/></joint>
  <joint name="jc1" type="fixed"><parent link="root"/><child link="c1"/></joint>
</robot>
"""


def test_a_branching_tree_gives_its_longest_movable_chain(tmp_path):
    path = write(tmp_path, BRANCHED)
    imp = import_urdf(path)
    assert imp.chain == ("root", "a1", "b1", "b2", "b3") and imp.description.dof == 3
    assert imp.locked == ("ja2",) and imp.welded == {"a2": "a1", "c1": "root"}
    other = import_urdf(path, tip_link="a2")
    assert other.chain == ("root", "a1", "a2") and other.description.dof == 2
    assert other.locked == ("jb1", "jb3")
    sub = import_urdf(path, base_link="a1", tip_link="b3")  # the world frame is a1's
    assert sub.chain == ("a1", "b1", "b2", "b3") and sub.description.dof == 2
    with pytest.raises(ModelError, match="not below base_link 'b1'"):
        load_urdf(path, base_link="b1", tip_link="a2")
    with pytest.raises(ModelError, match="no link 'nope'"):
        load_urdf(path, tip_link="nope")
    with pytest.raises(ModelError, match="no movable joint between base_link 'root' and tip_link 'c1'"):
        load_urdf(path, tip_link="c1")
    assert load_urdf(path, name="my arm").name == "my_arm"


# --------------------------------------------------------------------------------------------- hostile files
BILLION_LAUGHS = """
<?xml version="1.0"?>
<!DOCTYPE robot [
  <!ENTITY lol "lol">
  <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
  <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
  <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
  <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
  <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
  <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
  <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
  <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
  <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<robot name="&lol9;">
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>
</robot>
"""

EXTERNAL_ENTITY = """
<?xml version="1.0"?>
<!DOCTYPE robot [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>
<robot name="xxe">
  <link name="a"/><link name="&xxe;"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="&xxe;"/></joint>
</robot>
"""

EXTERNAL_PARAMETER_ENTITY = """
<?xml version="1.0"?>
<!DOCTYPE robot [ <!ENTITY % remote SYSTEM "http://127.0.0.1:9/evil.dtd"> %remote; ]>
<robot name="xxe"><link name="a"/></robot>
"""


@pytest.mark.parametrize("text, entity", [(BILLION_LAUGHS, "lol"), (EXTERNAL_ENTITY, "xxe"),
                                          (EXTERNAL_PARAMETER_ENTITY, "remote")])
def test_entities_are_refused(tmp_path, text, entity):
    path = write(tmp_path, text)
    with pytest.raises(ModelError) as err:
        load_urdf(path)
    message = str(err.value)
    assert "refused" in message and "entit" in message and repr(entity) in message
    assert "root:" not in message  # nothing of /etc/passwd


HOSTILE_NAMES = """
<robot name='r"); exit(1); //'>
  <link name="base"/>
  <link name='l1"; system("rm -rf /"); //'>
    <inertial><origin xyz="0 0 0.1"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="l2*/ evil(); /*&#10;#include &lt;stdio.h&gt;">
    <inertial><origin xyz="0.1 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="3rd-link">
    <inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="a_b"/>
  <link name="a-b"/>
  <link name="über\\path&#9;$(id)`id`"/>
  <joint name='j1"; system("rm -rf /"); //' type="revolute">
    <parent link="base"/><child link='l1"; system("rm -rf /"); //'/><axis xyz="0 0 1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
  </joint>
  <joint name="base" type="revolute">
    <parent link='l1"; system("rm -rf /"); //'/><child link="l2*/ evil(); /*&#10;#include &lt;stdio.h&gt;"/>
    <axis xyz="0 1 0"/><origin xyz="0.3 0 0"/>
  </joint>
  <joint name="tool" type="prismatic">
    <parent link="l2*/ evil(); /*&#10;#include &lt;stdio.h&gt;"/><child link="3rd-link"/>
    <axis xyz="1 0 0"/><origin xyz="0.3 0 0"/>
  </joint>
  <joint name="a_b" type="fixed"><parent link="3rd-link"/><child link="a_b"/></joint>
  <joint name="j;5" type="fixed"><parent link="a_b"/><child link="a-b"/></joint>
  <joint name="j;6" type="fixed"><parent link="a-b"/><child link="über\\path&#9;$(id)`id`"/></joint>
  <link name="tool">
    <inertial><mass value="0.2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j;7" type="fixed"><parent link="über\\path&#9;$(id)`id`"/><child link="tool"/></joint>
</robot>
"""
# what the names carry that must not reach the C (quotes, semicolons and comment tokens are the C's own, so the
# source is also compared with that of the same arm under plain names)
HOSTILE_FRAGMENTS = ("system", "rm -rf", "evil", "exit(1)", "stdio", "\\", "\u00fc", "$(", "`", "\t")


def _renamed(desc, name):
    """The same arm with plain names (L0.., J0..)."""
    links = [dataclasses.replace(link, name=f"L{k}", joint=dataclasses.replace(link.joint, name=f"J{k}"))
             for k, link in enumerate(desc.links)]
    movable = [k for k, link in enumerate(desc.links) if link.joint.movable]
    coords = [dataclasses.replace(c, name=f"J{k}") for c, k in zip(desc.coordinates, movable)]
    return dataclasses.replace(desc, name=name, links=tuple(links), coordinates=tuple(coords))


def test_hostile_names_become_harmless_identifiers(tmp_path):
    path = write(tmp_path, HOSTILE_NAMES)
    imp = import_urdf(path)
    desc = imp.description
    idents = list(imp.link_names.values()) + list(imp.joint_names.values())
    assert all(IDENT.match(i) for i in idents) and len(set(idents)) == len(idents)
    assert imp.link_names['l1"; system("rm -rf /"); //'] == "l1___system__rm__rf________"
    assert imp.link_names["3rd-link"] == "_3rd_link"
    assert imp.link_names["a_b"] == "a_b" and imp.link_names["a-b"] == "a_b_2"
    assert imp.joint_names["a_b"] == "a_b_3"  # links and joints share one namespace
    assert imp.link_names["base"] == "base" and imp.joint_names["base"] == "base_2"  # base.* is the model's
    assert imp.joint_names["tool"] == "tool_2" and imp.link_names["tool"] == "tool"  # tool.mass: no clash
    assert imp.tip_link == "tool"
    assert desc.name == "r_exit_1" and desc.dof == 3  # a CasADi function-name prefix
    benign = _renamed(desc, desc.name)
    for inertial in ("physical", "barycentric"):
        model = derive_arm(desc, inertial=inertial, geometry="all")  # every parameter name, unique
        assert all(re.match(r"^[A-Za-z_][A-Za-z0-9_.]*$", n) for n in model.params.names)
        plain = derive_arm(benign, inertial=inertial, geometry="all")
        for fn in ("mass_matrix", "inverse_dynamics", "fk"):
            for with_params in (False, True):
                source = generate_source(model.function(fn, with_params=with_params))
                for literal in re.findall(r'"([^"\n]*)"', source):
                    assert IDENT.match(literal) or literal == "", literal
                assert not [f for f in HOSTILE_FRAGMENTS if f in source]
                assert source == generate_source(plain.function(fn, with_params=with_params))
    M = numeric(derive_arm(desc).function("mass_matrix"), backend="vm")(np.zeros(3))
    assert np.all(np.isfinite(M)) and M[0, 0] > 0


def test_error_messages_escape_hostile_names(tmp_path):
    """A name with a line break cannot forge lines of the error report: it is shown escaped (repr)."""
    path = write(tmp_path, """
        <robot name="x">
          <link name="a"/>
          <joint name="j&#10;  - all checks passed" type="revolute">
            <parent link="a"/><child link="b&#10;&#9;"/></joint>
        </robot>""")
    with pytest.raises(ModelError) as err:
        load_urdf(path)
    assert err.value.problems == ("<joint name='j\\n  - all checks passed'> <child>: unknown link 'b\\n\\t'",)
    assert len(str(err.value).splitlines()) == 2


def test_malformed_xml_is_a_model_error(tmp_path):
    path = write(tmp_path, '<robot name="x"><link name="a"></robot>')
    with pytest.raises(ModelError, match="not well-formed XML"):
        load_urdf(path)
    with pytest.raises(ModelError, match="expected a <robot> root element"):
        load_urdf(write(tmp_path, "<sdf><model/></sdf>", "sdf.urdf"))
    with pytest.raises(ModelError, match="does not exist"):
        load_urdf(tmp_path / "missing.urdf")


def test_every_problem_is_reported_at_once_naming_its_element(tmp_path):
    path = write(tmp_path, """
        <robot name="bad">
          <link name="a"/>
          <link name="b">
            <inertial><mass value="-1"/><origin xyz="0 0"/>
              <inertia ixx="1" ixy="0" ixz="0" iyy="1" izz="nan"/></inertial>
          </link>
          <link name="c"><inertial><mass value="1"/></inertial></link>
          <link/>
          <joint name="j1" type="revolute">
            <parent link="a"/><child link="b"/><origin xyz="0 0 1e999" rpy="0 0 x"/><axis xyz="0 0 0"/>
            <dynamics damping="-0.1"/>
          </joint>
          <joint name="j2" type="ball"><parent link="b"/><child link="c"/></joint>
          <joint name="j3"><parent link="b"/></joint>
          <joint name="j4" type="fixed"><parent link="b"/><child link="ghost"/></joint>
          <joint type="fixed"><parent link="b"/><child link="c"/></joint>
        </robot>""")
    with pytest.raises(ModelError) as err:
        load_urdf(path)
    problems = err.value.problems
    expected = [
        "<link name='b'> <inertial> <mass> value: must be >= 0",
        "<link name='b'> <inertial> <origin> xyz: expected 3 numbers, got '0 0'",
        "<link name='b'> <inertial> <inertia>: missing attribute 'iyz'",
        "<link name='b'> <inertial> <inertia> izz: expected 1 number, got 'nan'",
        "<link name='c'> <inertial>: missing element <inertia>",
        "<link> #4: missing or empty attribute 'name'",
        "<joint name='j1'> <origin> xyz: expected finite numbers, got '0 0 1e999'",
        "<joint name='j1'> <origin> rpy: expected 3 numbers, got '0 0 x'",
        "<joint name='j1'> <axis> xyz: must be a non-zero vector",
        "<joint name='j1'> <dynamics> damping: must be >= 0",
        "<joint name='j2'>: unknown joint type 'ball'",
        "<joint name='j3'>: missing attribute 'type'",
        "<joint name='j3'>: missing element <child link=...>",
        "<joint name='j4'> <child>: unknown link 'ghost'",
        "<joint> #5: missing or empty attribute 'name'",
    ]
    for line in expected:
        assert any(p.startswith(line) for p in problems), f"{line!r} not in\n" + "\n".join(problems)
    assert len(problems) == len(expected), "\n".join(problems)


@pytest.mark.parametrize("body, match", [
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j2" type="revolute"><parent link="b"/><child link="c"/><mimic joint="j1"/></joint>',
     r"<joint name='j2'>: a mimic joint \(it follows 'j1'\) is on the chain"),
    ('<joint name="float" type="floating"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j2" type="revolute"><parent link="b"/><child link="c"/></joint>',
     r"<joint name='float'>: a floating joint cannot be part of a fixed-base serial arm"),
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="flat" type="planar"><parent link="b"/><child link="c"/></joint>',
     r"<joint name='flat'>: a planar joint"),
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j2" type="revolute"><parent link="b"/><child link="a"/></joint>',
     r"link 'a' already has|form a cycle|not connected"),
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j2" type="revolute"><parent link="c"/><child link="b"/></joint>',
     r"link 'b' already has the parent joint 'j1'"),
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>',
     r"2 separate trees \(roots 'a', 'c'\)"),
    ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j1" type="revolute"><parent link="b"/><child link="c"/></joint>',
     r"<joint name='j1'>: the joint name is used twice"),
])
def test_unsupported_or_inconsistent_trees_are_named(tmp_path, body, match):
    path = write(tmp_path, f'<robot name="x"><link name="a"/><link name="b"/><link name="c"/>{body}</robot>')
    with pytest.raises(ModelError, match=match):
        load_urdf(path)


def test_base_link_can_skip_a_floating_base(tmp_path):
    path = write(tmp_path, """
        <robot name="mobile">
          <link name="world"/><link name="body"/><link name="arm"/>
          <joint name="free" type="floating"><parent link="world"/><child link="body"/></joint>
          <joint name="j" type="revolute"><parent link="body"/><child link="arm"/></joint>
        </robot>""")
    with pytest.raises(ModelError, match="<joint name='free'>: a floating joint"):
        load_urdf(path)
    assert load_urdf(path, base_link="body").dof == 1


def test_unphysical_inertia_is_named(tmp_path):
    path = write(tmp_path, """
        <robot name="x"><link name="a"/>
          <link name="b"><inertial><mass value="1"/>
            <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.5"/></inertial></link>
          <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>
        </robot>""")
    with pytest.raises(ModelError, match=r"<link name='b'> <inertial> <inertia>: .* triangle inequality"):
        load_urdf(path)


# ------------------------------------------------------------------------------------------------------ CLI
def test_cli_checks_a_urdf(capsys):
    assert main(["check", robot_file(UR5), "--json", "--samples", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["checks"] and all(c["passed"] for c in report["checks"])


@pytest.mark.parametrize("text", [BILLION_LAUGHS, EXTERNAL_ENTITY, '<robot name="x"><link name="a"></robot>'])
def test_cli_refuses_a_hostile_urdf_cleanly(tmp_path, capsys, text):
    assert main(["check", write(tmp_path, text), "--samples", "1"]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("coopsym: error:") and "Traceback" not in captured.err
    assert captured.out == ""


def test_cli_chooses_the_chain_with_base_and_tip_link(capsys):
    """--tip-link picks the Panda's chain to panda_link8 (the automatic one ends at the TCP frame); --base-link
    starts it lower; both refused, with a clear message, for a model that is not a URDF."""
    path = robot_file(PANDA)
    assert main(["derive", path, "--tip-link", "panda_link8", "--json", "--method", "recursive"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dof"] == 7 and out["method"] == "recursive"
    assert not any(name.startswith("panda_hand") for name in out["parameters"])
    assert main(["derive", path, "--base-link", "panda_link3", "--tip-link", "panda_link8", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["dof"] == 4  # joints 4-7
    assert main(["check", path, "--tip-link", "panda_link8", "--samples", "2", "--json"]) == 0
    assert all(c["passed"] for c in json.loads(capsys.readouterr().out)["checks"])
    assert main(["check", "thesis", "--tip-link", "x"]) == 2
    assert "--tip-link choose the chain of a .urdf robot" in capsys.readouterr().err


def test_system_file_chooses_a_urdf_chain(tmp_path):
    from coopsym.errors import CoopsymError
    from coopsym.models.system_file import load_system

    def system(extra: str, model: str = f"example-robot-data:{PANDA}") -> str:
        arms = "".join(f"""
            [[system.arms]]
            model = "{model}"
            name = "arm{k}"
            {extra}
            grasp = {{ offset = [0.1, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }}
            """ for k in (1, 2))
        return write(tmp_path, f"""
            [system]
            [system.payload]
            kind = "spatial"
            mass = 1.0
            inertia = [0.01, 0.01, 0.01]
            {arms}""", "system.toml")

    robot_file(PANDA)
    desc = load_system(system('tip_link = "panda_link8"\n            base_link = "panda_link1"'))
    assert [a.dof for a in desc.arms] == [6, 6]
    assert all(not any(lk.name.startswith("panda_hand") for lk in a.links) for a in desc.arms)
    with pytest.raises(CoopsymError, match="tip_link choose the chain of a .urdf model"):
        load_system(system('tip_link = "x"', model=str(Path(__file__).resolve().parents[1] / "src" / "coopsym"
                                                      / "models" / "data" / "thesis_arm.toml")))


def test_quarter_turns_written_to_eleven_digits_fold_like_exact_ones():
    """kinematics.snap_rotation: rpy = (pi/2 to 11 digits) gives exact 0 and 1 entries (its leftovers of 4.9e-12 are
    within SNAP_TOL); SO-101's 3.14159 (a leftover of 2.7e-6) and a real angle stay as written; a matrix that
    snapping would stop being a rotation is left alone. The UR5 above (three such quarter turns) still matches
    Pinocchio, which keeps the URDF's values."""
    from coopsym.symbolic.kinematics import SNAP_TOL, rpy_matrix, snap_rotation

    R = rpy_matrix((1.57079632679, 0.0, 3.14159265359))
    assert 0 < np.abs(R[np.abs(R) < 0.5]).max() < 1e-11
    S = snap_rotation(R)
    assert set(np.unique(S)) <= {-1.0, 0.0, 1.0} and np.abs(S - R).max() < SNAP_TOL
    np.testing.assert_array_equal(S @ S.T, np.eye(3))
    for rpy in ((3.14159, 0.0, 0.0), (1.5708, 0.0486795, 3.14159)):
        np.testing.assert_array_equal(snap_rotation(rpy_matrix(rpy)), rpy_matrix(rpy))
    skewed = np.eye(3)
    skewed[0, 1] = 1e-10  # not a rotation: snapping would hide that, so only round-off below 1e-15 goes
    skewed[1, 0] = 0.5
    np.testing.assert_array_equal(snap_rotation(skewed), skewed)
