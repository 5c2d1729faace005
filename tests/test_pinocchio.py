"""Cross-validation of the symbolic derivation against Pinocchio, an independent rigid-body library.

Pinocchio computes everything here by its own recursive algorithms (RNEA, CRBA, its Coriolis-matrix algorithm,
frame Jacobians and their time variation, the joint-torque regressor, energies); coopsym derives the same
quantities from the Lagrangian. Each chain is built twice from the same numbers: as a coopsym
:class:`ArmDescription` and directly as a ``pinocchio.Model`` (placements from ``pin.rpy.rpyToMatrix``, bodies
from the inertia about the centre of mass, a welded link merged into the joint before it), so a convention error
on either side shows up as a mismatch. Tolerances are relative: |ours - ref|max <= 1e-9 max(1, |ref|max).

Covered:
* random spatial chains (4-7 joints, revolute and prismatic about random and URDF-like axes, random origins,
  base and tool, full inertia tensors about the CoM or the joint, welded links, coupled-drive joint maps, rotors,
  gravity on): M, C (Christoffel; Pinocchio's matches it), G, inverse dynamics, Mdot - 2C skew, every link
  frame, T_ee, J, Jdot, pose and analytic Jacobian (rpy), T and V, the barycentric regressor (also with
  qr_dot != qd, and per link against Pinocchio's columns), both inertial parameterizations, and every
  parameter symbol wired where its name says (``with_params=True``); each by both routes (``method=``);
* random planar chains (coopsym's planar branch: izz-only inertias, pose (x, y, psi) unwrapped);
* the thesis arm (absolute q1, q2 through ``JOINT_MAP``) against a Pinocchio chain in relative angles, the
  transmission column and the friction on their own, ``PARAMETER_NAMES`` wired to Table 3.2, and its physical
  regressor against Pinocchio's by the chain rule;
* that the comparisons can fail: perturbed Pinocchio models are caught.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from coopsym.codegen import numeric  # noqa: E402
from coopsym.models.thesis import ARM, JOINT_MAP, PARAMETER_NAMES, thesis_arm  # noqa: E402
from coopsym.symbolic.bodies import (  # noqa: E402
    ArmDescription,
    Coordinate,
    Inertia,
    Joint,
    Link,
    Origin,
    Rotor,
)
from coopsym.symbolic.lagrange import BARYCENTRIC_SUFFIXES, derive_arm  # noqa: E402
from coopsym.symbolic.regressor import regressor  # noqa: E402

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RTOL = 1e-9
METHODS = ("lagrange", "recursive")  # derive_arm's two routes, each against Pinocchio
SEEDS = tuple(range(7))
STATES_PER_CHAIN = 3
JOINT_MAP_SEEDS = (1, 5, 6)
# axes with exact zeros: a coordinate axis with a sign (axis_rotation's fast path) and Rodrigues with zeros in K
# Pinocchio's order of a body's ten dynamic parameters (Inertia.toDynamicParameters), spelled out here rather than
# imported, so that coopsym's names are checked against it: m, m c, inertia about the frame origin
PIN_PARAMETER_ORDER = ("m", "mcx", "mcy", "mcz", "Ioxx", "Ioxy", "Ioyy", "Ioxz", "Ioyz", "Iozz")
STRUCTURED_AXES = tuple(np.array(a) / np.linalg.norm(a)
                        for a in ((0.0, 0.0, -1.0), (0.0, 3.0, 4.0), (1.0, 0.0, 0.0), (1.0, -1.0, 0.0)))


def residual(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)))) if np.size(a) else 0.0


def assert_close(actual, reference, what: str, rtol: float = RTOL) -> float:
    """|actual - reference|max <= rtol * max(1, |reference|max); returns the residual."""
    actual, reference = np.asarray(actual, float), np.asarray(reference, float)
    assert actual.shape == reference.shape, f"{what}: shape {actual.shape} != {reference.shape}"
    res = residual(actual, reference)
    tol = rtol * max(1.0, float(np.max(np.abs(reference))) if reference.size else 1.0)
    assert res <= tol, f"{what}: residual {res:.3e} > tolerance {tol:.3e}\nactual\n{actual}\nreference\n{reference}"
    return res


def se3(origin: Origin) -> "pin.SE3":
    return pin.SE3(pin.rpy.rpyToMatrix(np.asarray(origin.rpy, float)), np.asarray(origin.xyz, float))


# --------------------------------------------------------------------------------------------- random chains
@dataclasses.dataclass
class Chain:
    desc: ArmDescription
    model: "pin.Model"  # in the joint variables theta = T q (Pinocchio knows no joint map)
    ee_frame: int
    T: np.ndarray  # the description's joint map
    link_frames: list  # per coopsym link: (Pinocchio joint id, placement of the link frame in that joint's frame)
    types: list  # per movable joint: 'revolute' | 'prismatic'
    bodies: list  # per coopsym link: (mass, CoM, inertia about the CoM), in the link frame
    axes: list  # per coopsym link: the unit joint axis
    armature: np.ndarray  # per joint: sum of rotor inertia * ratio^2 (identity joint map only)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def _random_origin(rng: np.random.Generator) -> Origin:
    return Origin(tuple(rng.uniform(-0.5, 0.5, 3)), tuple(rng.uniform(-np.pi, np.pi, 3)))


def random_chain(seed: int) -> Chain:
    """A random serial chain as a coopsym description and, built independently, as a Pinocchio model.

    Every seed: 4-7 joints (at least one prismatic), random base, joint origins, unit axes (given to coopsym
    scaled, since it normalizes them), tool, masses 0.5-5 kg, CoMs and physical inertia tensors (given about the
    CoM or about the joint, at random). Odd seeds weld a fixed link into the chain; JOINT_MAP_SEEDS give the
    coordinates a coupled-drive joint map theta = T q; seed 4 adds rotors (Pinocchio's armature).
    """
    rng = np.random.default_rng(seed)
    n = 4 + seed % 4  # every size from 4 to 7 joints over the seeds
    types = ["revolute"] * n
    for k in rng.choice(n, size=int(rng.integers(1, max(2, n // 2) + 1)), replace=False):
        types[k] = "prismatic"
    kinds = list(types)
    if seed % 2 == 1:  # a rigid link welded to the chain somewhere after the first joint
        kinds.insert(int(rng.integers(1, n + 1)), "fixed")
    base, tool = _random_origin(rng), _random_origin(rng)

    links, bodies = [], []
    for k, kind in enumerate(kinds):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        origin = _random_origin(rng)
        if k == seed % len(kinds):  # URDF-like values: exact zeros in the axis, right angles in the rpy
            axis = STRUCTURED_AXES[seed % len(STRUCTURED_AXES)]
            origin = Origin(origin.xyz, (np.pi / 2, 0.0, -np.pi / 2) if seed % 2 else (0.0, np.pi, np.pi / 2))
        mass = float(rng.uniform(0.5, 5.0))
        com = rng.uniform(-0.3, 0.3, 3)
        second = rng.uniform(0.002, 0.05, 3) * mass  # second moments along the principal axes: always physical
        R = _random_rotation(rng)
        i_com = R @ np.diag([second[1] + second[2], second[0] + second[2], second[0] + second[1]]) @ R.T
        about = "com" if rng.random() < 0.5 else "joint"
        tensor = i_com if about == "com" else i_com + mass * (com @ com * np.eye(3) - np.outer(com, com))
        inertia = Inertia(ixx=tensor[0, 0], iyy=tensor[1, 1], izz=tensor[2, 2], ixy=tensor[0, 1],
                          ixz=tensor[0, 2], iyz=tensor[1, 2], about=about)
        scale = float(rng.uniform(0.5, 3.0))
        joint = Joint(f"j{k}", kind, tuple(scale * axis), origin)
        links.append(Link(f"link{k}", joint, mass=mass, com=tuple(com), inertia=inertia))
        bodies.append((mass, com, i_com, axis))
    T = np.eye(n)
    if seed in JOINT_MAP_SEEDS:  # belt-like couplings: theta_k = q_k + sum of +-q_j, j < k
        T += np.tril(rng.integers(-1, 2, (n, n)), -1)
    movable = [link.joint.name for link in links if link.joint.movable]  # the coordinates' names
    rotors, armature = [], np.zeros(n)
    if seed == 4:  # a rotor on every other coordinate, geared up or down, either sense
        for name in movable[::2]:
            rotors.append(Rotor(f"rotor_{name}", float(rng.uniform(0.01, 0.2)), name, float(rng.uniform(-50, 50))))
            armature[movable.index(name)] += rotors[-1].inertia * rotors[-1].ratio ** 2
    desc = ArmDescription(name=f"chain{seed}", links=tuple(links), joint_map=T if seed in JOINT_MAP_SEEDS else None,
                          rotors=tuple(rotors), gravity=(0.0, 0.0, -9.81), base=base, tool=tool)

    inertials, axes = [(m, c, i) for m, c, i, _ in bodies], [a for _, _, _, a in bodies]
    model, ee, link_frames = pinocchio_chain(desc, inertials, axes, armature)
    return Chain(desc, model, ee, T, link_frames, types, inertials, axes, armature)


def pinocchio_chain(desc: ArmDescription, bodies, unit_axes, armature=None):
    """The Pinocchio model of a serial chain: one joint per movable link, a fixed link's body welded to the joint
    before it; ``bodies`` are (mass, CoM, inertia about the CoM) in each link's frame. Returns the model, the
    end-effector frame id and, per link, (joint id, placement of the link frame in that joint's frame)."""
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(desc.gravity, float), np.zeros(3))
    parent, placement = 0, se3(desc.base)
    link_frames = []
    for link, (mass, com, i_com), axis in zip(desc.links, bodies, unit_axes):
        placement = placement * se3(link.joint.origin)
        if link.joint.type == "fixed":
            assert parent != 0, "a body welded to the universe has no dynamics in Pinocchio"
            model.appendBodyToJoint(parent, pin.Inertia(mass, np.asarray(com, float), i_com), placement)
            link_frames.append((parent, placement))
            continue
        jm = (pin.JointModelRevoluteUnaligned(axis) if link.joint.type == "revolute"
              else pin.JointModelPrismaticUnaligned(axis))
        parent = model.addJoint(parent, jm, placement, link.joint.name)
        model.appendBodyToJoint(parent, pin.Inertia(mass, np.asarray(com, float), i_com), pin.SE3.Identity())
        placement = pin.SE3.Identity()
        link_frames.append((parent, placement))
    ee = model.addFrame(pin.Frame("ee", parent, placement * se3(desc.tool), pin.FrameType.OP_FRAME))
    if armature is not None:
        model.armature = np.asarray(armature, float)
    return model, ee, link_frames


def random_state(chain: Chain, rng: np.random.Generator):
    n = chain.model.nv
    q = np.array([rng.uniform(-np.pi, np.pi) if t == "revolute" else rng.uniform(-0.5, 0.5) for t in chain.types])
    return np.linalg.solve(chain.T, q), rng.normal(size=n), rng.normal(size=n)


class Coop:
    """coopsym's numeric functions of one model (VM backend: no compiler needed, fast to build)."""

    NAMES = ("fk", "jacobian", "jacobian_dot", "mass_matrix", "mass_matrix_dot", "coriolis", "gravity",
             "inverse_dynamics", "link_frames", "energy")

    def __init__(self, model, names=NAMES):
        self.model = model
        for name in names:
            setattr(self, name, numeric(model.function(name), backend="vm"))


class Pin:
    """Pinocchio's quantities at one state, in coopsym's coordinates q (theta = T q), named as coopsym's."""

    def __init__(self, model, ee_frame: int, q, qd, qdd, T=None):
        T = np.eye(model.nv) if T is None else np.asarray(T, float)
        q, qd, qdd = T @ q, T @ qd, T @ qdd
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        self.M = T.T @ M @ T
        self.C = T.T @ pin.computeCoriolisMatrix(model, data, q, qd) @ T
        self.G = T.T @ pin.computeGeneralizedGravity(model, data, q)
        self.tau = T.T @ pin.rnea(model, data, q, qd, qdd)
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        self.oMi = [data.oMi[j].copy() for j in range(model.njoints)]
        self.T_ee = data.oMf[ee_frame].homogeneous.copy()
        pin.computeJointJacobians(model, data, q)
        self.J = pin.getFrameJacobian(model, data, ee_frame, LWA) @ T
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        self.J_dot = pin.getFrameJacobianTimeVariation(model, data, ee_frame, LWA) @ T
        # the regressor excludes the armature: tau = Y pi + armature * qdd
        self.Y = T.T @ pin.computeJointTorqueRegressor(model, data, q, qd, qdd)
        self.armature = T.T @ np.diag(model.armature) @ T
        # kinetic energy: the bodies' (with the armature removed: this Pinocchio's computeKineticEnergy counts the
        # armature of some joint types, e.g. prismatic, but not of RevoluteUnaligned) plus armature * theta_dot^2 / 2
        bare = model.copy()
        bare.armature = np.zeros(model.nv)
        self.energy = (pin.computeKineticEnergy(bare, bare.createData(), q, qd) + 0.5 * qd @ (model.armature * qd),
                       pin.computePotentialEnergy(model, data, q))


CHAINS: dict[int, tuple] = {}


def chain_and_functions(seed: int, method: str = "auto"):
    if (seed, method) not in CHAINS:
        chain = random_chain(seed)
        model = derive_arm(chain.desc, inertial="barycentric", method=method)
        CHAINS[seed, method] = (chain, model, Coop(model))
    return CHAINS[seed, method]


def barycentric_names(desc: ArmDescription) -> list[str]:
    return [f"{link.name}.{s}" for link in desc.links for s in PIN_PARAMETER_ORDER]


def test_barycentric_names_follow_pinocchio_order():
    assert BARYCENTRIC_SUFFIXES == PIN_PARAMETER_ORDER
    inertia = pin.Inertia(2.0, np.array([0.1, 0.2, 0.3]), np.diag([1.0, 2.0, 3.0]))
    pi = inertia.toDynamicParameters()
    c, I_o = inertia.lever, inertia.inertia + 2.0 * (inertia.lever @ inertia.lever * np.eye(3)
                                                      - np.outer(inertia.lever, inertia.lever))
    expected = [2.0, *(2.0 * c), I_o[0, 0], I_o[0, 1], I_o[1, 1], I_o[0, 2], I_o[1, 2], I_o[2, 2]]
    assert_close(pi, expected, "pin_order")


def fixed_link_map(placement: "pin.SE3") -> np.ndarray:
    """The 10x10 matrix A with pi_joint = A pi_body for a body placed at ``placement`` in its joint's frame.

    Pinocchio's inertia transform is linear in the dynamic parameters; A's columns are the images of unit
    changes about a valid inertia (FromDynamicParameters of a bare unit vector would divide by a zero mass).
    """
    base = np.array([1.0, 0.1, -0.2, 0.05, 0.3, 0.01, 0.25, -0.02, 0.03, 0.2])
    f = lambda p: placement.act(pin.Inertia.FromDynamicParameters(p)).toDynamicParameters()  # noqa: E731
    f0 = f(base)
    return np.column_stack([f(base + e) - f0 for e in np.eye(10)])


def compare_regressor(chain: Chain, Y: np.ndarray, Y_pin: np.ndarray, what: str) -> None:
    """coopsym's ten barycentric columns per link against Pinocchio's per joint; a welded link's body belongs to
    the joint before it in Pinocchio, so its columns are Pinocchio's mapped by the body's placement."""
    joint_block = -1
    for i, link in enumerate(chain.desc.links):
        if link.joint.movable:
            joint_block += 1
        Y_ref = Y_pin[:, 10 * joint_block: 10 * joint_block + 10]
        if not link.joint.movable:
            Y_ref = Y_ref @ fixed_link_map(chain.link_frames[i][1])
        assert_close(Y[:, 10 * i: 10 * i + 10], Y_ref, f"{what} link {link.name}")


def rpy_analytic_jacobian(R: np.ndarray, J: np.ndarray, J_dot: np.ndarray, qd: np.ndarray):
    """Pinocchio's rpy of R and the analytic Jacobian [Jv; E^-1 Jw] with its time derivative (omega = E rpy_dot)."""
    rpy = pin.rpy.matrixToRpy(R)
    E = pin.rpy.computeRpyJacobian(rpy, pin.ReferenceFrame.WORLD)
    E_inv = np.linalg.inv(E)
    Ja = np.vstack([J[:3], E_inv @ J[3:]])
    rpy_dot = Ja[3:] @ qd
    E_dot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot, pin.ReferenceFrame.WORLD)
    Ja_dot = np.vstack([J_dot[:3], E_inv @ J_dot[3:] - E_inv @ E_dot @ E_inv @ J[3:]])
    return rpy, Ja, Ja_dot


def compare_state(coop: Coop, chain: Chain, ref: Pin, q, qd, qdd, w: str) -> None:
    """M, C, G, tau, Mdot - 2C skew, every link frame, T_ee, J and Jdot of coopsym against Pinocchio."""
    n = len(q)
    assert_close(coop.mass_matrix(q), ref.M, f"M {w}")
    assert_close(coop.coriolis(q, qd), ref.C, f"C {w}")
    assert_close(coop.gravity(q), ref.G, f"G {w}")
    assert_close(coop.inverse_dynamics(q, qd, qdd), ref.tau, f"tau {w}")
    M_dot = coop.mass_matrix_dot(q, qd)  # Mdot - 2C skew-symmetric, with Pinocchio's C
    S = M_dot - 2 * ref.C
    assert_close(S + S.T, np.zeros((n, n)), f"skew {w}", rtol=1e-9 * max(1.0, np.abs(M_dot).max()))
    T_ee, _ = coop.fk(q)
    assert_close(T_ee, ref.T_ee, f"T_ee {w}")
    frames = coop.link_frames(q)
    frames = frames if isinstance(frames, tuple) else (frames,)
    for T_link, (joint_id, placement) in zip(frames, chain.link_frames, strict=True):
        assert_close(T_link, (ref.oMi[joint_id] * placement).homogeneous, f"link_frame {w}")
    J, _ = coop.jacobian(q)
    assert_close(J, ref.J, f"J {w}")
    J_dot, _ = coop.jacobian_dot(q, qd)
    assert_close(J_dot, ref.J_dot, f"J_dot {w}")
    assert_close(coop.energy(q, qd), ref.energy, f"energy {w}")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", SEEDS)
def test_random_chain_matches_pinocchio(seed, method):
    chain, model, coop = chain_and_functions(seed, method)
    assert model.method == method
    n = chain.model.nv
    assert model.dof == n == len(chain.types)
    assert model.pose_kind == "spatial"
    rng = np.random.default_rng(1000 + seed)
    names = barycentric_names(chain.desc)
    reg = regressor(model, names)
    reg_fn = numeric(reg.function(), backend="vm")
    pi = model.params.nominal[model.params.indices(names)]
    pi_pin = np.concatenate([chain.model.inertias[j].toDynamicParameters() for j in range(1, n + 1)])
    for _ in range(STATES_PER_CHAIN):
        q, qd, qdd = random_state(chain, rng)
        ref = Pin(chain.model, chain.ee_frame, q, qd, qdd, chain.T)
        w = f"(seed {seed}, q={np.round(q, 3).tolist()})"

        compare_state(coop, chain, ref, q, qd, qdd, w)
        _, pose = coop.fk(q)
        J_analytic = coop.jacobian(q)[1]
        J_analytic_dot = coop.jacobian_dot(q, qd)[1]
        rpy, Ja, Ja_dot = rpy_analytic_jacobian(ref.T_ee[:3, :3], ref.J, ref.J_dot, qd)
        rpy = rpy + 2 * np.pi * np.round((pose[3:] - rpy) / (2 * np.pi))  # the same angle at a +-pi boundary
        assert_close(pose, np.concatenate([ref.T_ee[:3, 3], rpy]), f"pose {w}")
        assert_close(J_analytic, Ja, f"J_analytic {w}", rtol=1e-8)  # E^-1 amplifies round-off near pitch +-pi/2
        assert_close(J_analytic_dot, Ja_dot, f"J_analytic_dot {w}", rtol=1e-8)

        # regressor: coopsym's columns per link against Pinocchio's per joint (mapped for a welded link)
        Y, Y_known = reg_fn(q, qd, qd, qdd)
        assert_close(Y_known, ref.armature @ qdd, f"Y_known {w}", rtol=1e-9 * max(1.0, np.abs(ref.tau).max()))
        compare_regressor(chain, Y, ref.Y, f"Y {w}")
        assert_close(Y @ pi + Y_known, ref.tau, f"Y_pi {w}")
        # Pinocchio's own convention check: its regressor times its dynamic parameters is its RNEA
        assert_close(ref.Y @ pi_pin + ref.armature @ qdd, ref.tau, f"pin_Y_pi {w}")
        # with qr_dot != qd: M qr_ddot + C(q, qd) qr_dot + G, Pinocchio's C
        qr_dot, qr_ddot = rng.normal(size=n), rng.normal(size=n)
        Y2, Y2_known = reg_fn(q, qd, qr_dot, qr_ddot)
        assert_close(Y2 @ pi + Y2_known, ref.M @ qr_ddot + ref.C @ qr_dot + ref.G, f"Y_ref {w}")


def planar_chain(seed: int) -> Chain:
    """A random arm whose links all rotate about the world z axis: revolute joints about +-z, prismatic joints
    along any direction, origins with a yaw only, planar (izz-only) inertias about the CoM or the joint, CoMs off
    the plane, gravity in any direction, a fixed link for seed 1. coopsym takes its planar branch here (pose
    (x, y, psi), izz alone)."""
    rng = np.random.default_rng(500 + seed)
    n = int(rng.integers(3, 6))
    types = ["revolute"] * n
    types[int(rng.integers(1, n))] = "prismatic"
    kinds = list(types)
    if seed == 1:  # a welded link, with its own yaw
        kinds.insert(int(rng.integers(1, n + 1)), "fixed")

    def yaw_origin():
        return Origin(tuple(rng.uniform(-0.5, 0.5, 3)), (0.0, 0.0, float(rng.uniform(-np.pi, np.pi))))

    base, tool = yaw_origin(), yaw_origin()
    links, bodies, axes = [], [], []
    for k, kind in enumerate(kinds):
        if kind in ("revolute", "fixed"):
            axis = np.array([0.0, 0.0, rng.choice([-1.0, 1.0])])
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
        mass = float(rng.uniform(0.5, 5.0))
        com = rng.uniform(-0.3, 0.3, 3)
        izz_com = float(rng.uniform(0.01, 0.3))
        about = ("com", "joint")[k % 2]
        izz = izz_com if about == "com" else izz_com + mass * (com[0] ** 2 + com[1] ** 2)
        joint = Joint(f"j{k}", kind, tuple(float(rng.uniform(0.5, 3.0)) * axis), yaw_origin())
        links.append(Link(f"link{k}", joint, mass=mass, com=tuple(com), inertia=Inertia.planar_z(izz, about=about)))
        bodies.append((mass, com, planar_tensor(izz_com)))
        axes.append(axis)
    gravity = rng.normal(size=3)
    gravity *= 9.81 / np.linalg.norm(gravity)
    desc = ArmDescription(name=f"planar{seed}", links=tuple(links), gravity=tuple(gravity), base=base, tool=tool)
    model, ee, link_frames = pinocchio_chain(desc, bodies, axes)
    return Chain(desc, model, ee, np.eye(n), link_frames, types, bodies, axes, np.zeros(n))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", (0, 1))
def test_planar_chain_matches_pinocchio(seed, method):
    chain = planar_chain(seed)
    n = chain.model.nv
    physical = derive_arm(chain.desc, method=method)
    assert physical.pose_kind == "planar" and all(lk.planar for lk in physical.links)
    coop = Coop(physical)
    barycentric = derive_arm(chain.desc, inertial="barycentric", method=method)
    names = barycentric_names(chain.desc)
    reg_fn = numeric(regressor(barycentric, names).function(), backend="vm")
    desc = chain.desc
    yaw_offsets = desc.base.rpy[2] + desc.tool.rpy[2] + sum(lk.joint.origin.rpy[2] for lk in desc.links)
    signs = np.array([np.sign(lk.joint.axis[2]) if lk.joint.type == "revolute" else 0.0
                      for lk in chain.desc.links if lk.joint.movable])
    rng = np.random.default_rng(600 + seed)
    for _ in range(STATES_PER_CHAIN):
        q, qd, qdd = random_state(chain, rng)
        ref = Pin(chain.model, chain.ee_frame, q, qd, qdd)
        w = f"(planar seed {seed}, q={np.round(q, 3).tolist()})"
        compare_state(coop, chain, ref, q, qd, qdd, w)
        _, pose = coop.fk(q)
        psi = yaw_offsets + signs @ q  # accumulated, not wrapped
        assert_close(pose, [ref.T_ee[0, 3], ref.T_ee[1, 3], psi], f"planar_pose {w}")
        yaw_pin = np.arctan2(ref.T_ee[1, 0], ref.T_ee[0, 0])
        assert abs(np.angle(np.exp(1j * (psi - yaw_pin)))) < 1e-12
        assert_close(coop.jacobian(q)[1], ref.J[[0, 1, 5]], f"planar_J_analytic {w}")
        assert_close(coop.jacobian_dot(q, qd)[1], ref.J_dot[[0, 1, 5]], f"planar_J_analytic_dot {w}")
        Y, Y_known = reg_fn(q, qd, qd, qdd)
        assert_close(Y_known, np.zeros(n), f"planar_Y_known {w}", rtol=1e-9 * max(1.0, np.abs(ref.tau).max()))
        compare_regressor(chain, Y, ref.Y, f"planar_Y {w}")


def _physical_inertia(rng: np.random.Generator, scale: float) -> np.ndarray:
    """A random physical inertia tensor (tr(S) 1 - S with S a random PSD second-moment matrix)."""
    A = rng.normal(size=(3, 3))
    S = scale * A @ A.T
    return np.trace(S) * np.eye(3) - S


@pytest.mark.parametrize("seed", (4, 5))
def test_every_parameter_is_wired_like_pinocchio(seed):
    """With ``with_params=True``, a new value of every parameter (each joint origin, base, tool, the ten
    barycentric parameters of each link, rotor inertias) gives the dynamics of the Pinocchio model built with
    those values: each named symbol sits where its name says."""
    chain, model, _ = chain_and_functions(seed)
    rng = np.random.default_rng(3000 + seed)
    values = {}

    def moved(prefix, origin):
        xyz = np.asarray(origin.xyz) + rng.uniform(-0.1, 0.1, 3)
        values.update({f"{prefix}.origin_{a}": v for a, v in zip("xyz", xyz)})
        return Origin(tuple(xyz), origin.rpy)

    base, tool = moved("base", chain.desc.base), moved("tool", chain.desc.tool)
    links, bodies = [], []
    for link, (mass, com, i_com) in zip(chain.desc.links, chain.bodies):
        joint = dataclasses.replace(link.joint, origin=moved(link.joint.name, link.joint.origin))
        links.append(dataclasses.replace(link, joint=joint))
        mass = mass * rng.uniform(0.8, 1.2)
        com = com + rng.uniform(-0.05, 0.05, 3)
        i_com = i_com + _physical_inertia(rng, 0.01)
        bodies.append((mass, com, i_com))
        pi = pin.Inertia(mass, com, i_com).toDynamicParameters()
        values.update({f"{link.name}.{s}": v for s, v in zip(PIN_PARAMETER_ORDER, pi)})
    armature = np.zeros(chain.model.nv)
    movable = [lk.joint.name for lk in chain.desc.links if lk.joint.movable]
    for rotor in chain.desc.rotors:
        values[f"{rotor.name}.inertia"] = inertia = rotor.inertia * rng.uniform(0.5, 2.0)
        armature[movable.index(rotor.coordinate)] += inertia * rotor.ratio ** 2
    for coord in chain.desc.coordinates:
        values[f"{coord.name}.viscous"] = values[f"{coord.name}.coulomb"] = 0.0
    assert sorted(values) == sorted(model.params.names)  # every parameter is set, none is unknown
    p = np.array([values[name] for name in model.params.names])
    assert np.abs(p - model.params.nominal).max() > 1e-3

    desc = dataclasses.replace(chain.desc, links=tuple(links), base=base, tool=tool)
    pmodel, ee, _ = pinocchio_chain(desc, bodies, chain.axes, armature)
    fns = {name: numeric(model.function(name, with_params=True), backend="vm")
           for name in ("fk", "jacobian", "inverse_dynamics", "mass_matrix", "coriolis")}
    state_rng = np.random.default_rng(seed)
    for _ in range(2):
        q, qd, qdd = random_state(chain, state_rng)
        ref = Pin(pmodel, ee, q, qd, qdd, chain.T)
        w = f"(seed {seed}, new parameters)"
        assert_close(fns["fk"](q, p)[0], ref.T_ee, f"params_T_ee {w}")
        assert_close(fns["jacobian"](q, p)[0], ref.J, f"params_J {w}")
        assert_close(fns["mass_matrix"](q, p), ref.M, f"params_M {w}")
        assert_close(fns["coriolis"](q, qd, p), ref.C, f"params_C {w}")
        assert_close(fns["inverse_dynamics"](q, qd, qdd, p), ref.tau, f"params_tau {w}")
        # and the nominal model is not that one
        assert mismatch(fns["mass_matrix"](q, model.params.nominal), ref.M) > 1e3


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", (2, 5))
def test_physical_parameterization_matches_pinocchio(seed, method):
    """The physical parameterization ({link}.mass, .com_x.., .ixx.. about the CoM or the joint, as described) at
    its nominal values and at new values of every inertial parameter, against Pinocchio."""
    chain = random_chain(seed)
    model = derive_arm(chain.desc, method=method)
    assert model.inertial == "physical"
    fns = {name: numeric(model.function(name, with_params=True), backend="vm")
           for name in ("mass_matrix", "coriolis", "gravity", "inverse_dynamics")}
    rng = np.random.default_rng(4000 + seed)
    p_new = model.params.nominal.copy()
    bodies = []
    for link, (mass, com, i_com) in zip(chain.desc.links, chain.bodies):
        mass, com = mass * rng.uniform(0.8, 1.2), com + rng.uniform(-0.05, 0.05, 3)
        i_com = i_com + _physical_inertia(rng, 0.01)
        tensor = i_com if link.inertia.about == "com" else i_com + mass * (com @ com * np.eye(3) - np.outer(com, com))
        entries = {"mass": mass, "com_x": com[0], "com_y": com[1], "com_z": com[2],
                   "ixx": tensor[0, 0], "iyy": tensor[1, 1], "izz": tensor[2, 2],
                   "ixy": tensor[0, 1], "ixz": tensor[0, 2], "iyz": tensor[1, 2]}
        for key, value in entries.items():
            p_new[model.params.indices([f"{link.name}.{key}"])[0]] = value
        bodies.append((mass, com, i_com))
    pmodel, ee, _ = pinocchio_chain(chain.desc, bodies, chain.axes, chain.armature)
    for _ in range(2):
        q, qd, qdd = random_state(chain, rng)
        for p, ref_model, label in ((model.params.nominal, chain.model, "nominal"), (p_new, pmodel, "new")):
            ref = Pin(ref_model, ee, q, qd, qdd, chain.T)
            w = f"(seed {seed}, {label} parameters)"
            assert_close(fns["mass_matrix"](q, p), ref.M, f"physical_M {w}")
            assert_close(fns["coriolis"](q, qd, p), ref.C, f"physical_C {w}")
            assert_close(fns["gravity"](q, p), ref.G, f"physical_G {w}")
            assert_close(fns["inverse_dynamics"](q, qd, qdd, p), ref.tau, f"physical_tau {w}")


# ------------------------------------------------------------------------------------------ the thesis arm
T_MAP = np.array(JOINT_MAP)  # theta (relative angles) = T_MAP @ q (q1, q2 absolute, q3 relative)
I_COL = ARM["I_col"]


def planar_tensor(izz: float) -> np.ndarray:
    """A full tensor with the given izz (Pinocchio needs one; only izz acts when every axis is the world z)."""
    return np.diag([izz / 2, izz / 2, izz])


def thesis_pinocchio(index: int = 1, gravity=(0.0, 0.0, 0.0), **changes) -> tuple["pin.Model", int]:
    """The thesis arm in Pinocchio: three RZ joints in relative angles, no column, no friction.

    ``changes`` overrides entries of Table 3.2 (``ARM``) for the Pinocchio model only.
    """
    p = {**ARM, **changes}
    bx, by = ((0.0, 0.0), (1.0, 0.0))[index - 1]
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
    eye = np.eye(3)
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3(eye, np.array([bx, by, 0.0])), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(p["m1*"], np.zeros(3), planar_tensor(p["I1"])), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(eye, np.array([p["l1"], 0.0, 0.0])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(p["m2*"], np.array([p["r2"], 0.0, 0.0]), planar_tensor(p["I2"])),
                            pin.SE3.Identity())
    j3 = model.addJoint(j2, pin.JointModelRZ(), pin.SE3(eye, np.array([p["l2"], 0.0, 0.0])), "j3")
    model.appendBodyToJoint(j3, pin.Inertia(p["m3*"], np.zeros(3), planar_tensor(p["I3"])), pin.SE3.Identity())
    ee = model.addFrame(pin.Frame("ee", j3, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model, ee


def bare_thesis(index: int = 1, **changes) -> ArmDescription:
    """thesis_arm(index) without the transmission column and without friction."""
    return dataclasses.replace(thesis_arm(index), rotors=(), coordinates=tuple(Coordinate(f"q{j}") for j in (1, 2, 3)),
                               **changes)


def mapped_pin(model, ee, q, qd, qdd) -> Pin:
    """Pinocchio's relative chain at theta = T q, in the thesis's coordinates: M_q = T^T M_theta T, ..."""
    return Pin(model, ee, q, qd, qdd, T_MAP)


def thesis_states(rng: np.random.Generator, count: int = 4):
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("index, gravity", [(1, (0.0, 0.0, 0.0)), (2, (0.0, 0.0, 0.0)), (1, (0.0, -9.81, 0.0))])
def test_thesis_arm_without_column_matches_pinocchio(index, gravity, method):
    """The thesis arm (absolute q1, q2) against Pinocchio's relative chain, through theta = T q.

    The third case turns gravity into the plane of motion (a vertical arm), so G is not identically zero.
    """
    desc = bare_thesis(index, gravity=gravity)
    assert desc.rotors == () and all(c.viscous == c.coulomb == 0.0 for c in desc.coordinates)
    assert np.array_equal(desc.joint_map_matrix(), T_MAP)
    model = derive_arm(desc, method=method)
    coop = Coop(model)
    pmodel, ee = thesis_pinocchio(index, gravity)
    rng = np.random.default_rng(20 + index)
    for q, qd, qdd in thesis_states(rng):
        ref = mapped_pin(pmodel, ee, q, qd, qdd)
        w = f"(arm {index}, g={gravity}, q={np.round(q, 3).tolist()})"
        assert_close(coop.mass_matrix(q), ref.M, f"thesis_M {w}")
        assert_close(coop.coriolis(q, qd), ref.C, f"thesis_C {w}")
        assert_close(coop.gravity(q), ref.G, f"thesis_G {w}")
        assert_close(coop.inverse_dynamics(q, qd, qdd), ref.tau, f"thesis_tau {w}")
        T_ee, pose = coop.fk(q)
        assert_close(T_ee, ref.T_ee, f"thesis_T_ee {w}")
        J, J_analytic = coop.jacobian(q)
        assert_close(J, ref.J, f"thesis_J {w}")
        J_dot, J_analytic_dot = coop.jacobian_dot(q, qd)
        assert_close(J_dot, ref.J_dot, f"thesis_J_dot {w}")
        # planar pose (x, y, psi): psi = sum of the relative angles = q2 + q3, unwrapped
        theta = T_MAP @ q
        assert_close(pose, [ref.T_ee[0, 3], ref.T_ee[1, 3], theta.sum()], f"thesis_pose {w}")
        psi_pin = np.arctan2(ref.T_ee[1, 0], ref.T_ee[0, 0])
        assert abs(np.angle(np.exp(1j * (pose[2] - psi_pin)))) < 1e-12
        assert_close(J_analytic, ref.J[[0, 1, 5], :], f"thesis_J_analytic {w}")
        assert_close(J_analytic_dot, ref.J_dot[[0, 1, 5], :], f"thesis_J_analytic_dot {w}")
    if gravity == (0.0, 0.0, 0.0):
        assert np.abs(coop.gravity(q)).max() == 0.0


@pytest.mark.parametrize("method", METHODS)
def test_thesis_column_and_friction_on_their_own(method):
    """The full thesis arm minus the Pinocchio chain: I_col at M[1, 1] only, and the friction on each coordinate."""
    full = Coop(derive_arm(thesis_arm(1), method=method))
    pmodel, ee = thesis_pinocchio(1)
    vv, vs = ARM["VV"], ARM["VS"]
    rng = np.random.default_rng(7)
    column = np.zeros((3, 3))
    column[1, 1] = I_COL
    for q, qd, qdd in thesis_states(rng):
        ref = mapped_pin(pmodel, ee, q, qd, qdd)
        w = f"(q={np.round(q, 3).tolist()})"
        assert_close(full.mass_matrix(q) - ref.M, column, f"column_M {w}")
        assert_close(full.coriolis(q, qd), ref.C, f"column_C {w}")
        expected = ref.tau + column @ qdd + vv * qd + vs * np.sign(qd)
        assert_close(full.inverse_dynamics(q, qd, qdd), expected, f"column_tau {w}")


def test_thesis_parameter_names_are_wired_like_pinocchio():
    """Every entry of Table 3.2 changed through ``PARAMETER_NAMES`` (with_params=True) gives the dynamics of the
    Pinocchio arm built with the changed table (plus the changed column inertia and friction)."""
    model = derive_arm(thesis_arm(1))
    rng = np.random.default_rng(5)
    keys = ("I1", "I2", "I3", "m1*", "m2*", "m3*", "I_col", "l1", "l2", "r2")
    table = {k: ARM[k] * rng.uniform(0.7, 1.3) for k in keys}
    vv, vs = rng.uniform(0.5, 2.0, 3), rng.uniform(0.005, 0.05, 3)
    changed = dict(table, **{f"VV{j + 1}": vv[j] for j in range(3)}, **{f"VS{j + 1}": vs[j] for j in range(3)})
    assert set(changed) == set(PARAMETER_NAMES)
    p = model.params.nominal.copy()
    for key, value in changed.items():
        p[model.params.indices([PARAMETER_NAMES[key]])[0]] = value
    pmodel, ee = thesis_pinocchio(1, **{k: v for k, v in table.items() if k != "I_col"})
    fns = {name: numeric(model.function(name, with_params=True), backend="vm")
           for name in ("mass_matrix", "coriolis", "inverse_dynamics", "fk")}
    column = np.zeros((3, 3))
    column[1, 1] = table["I_col"]
    for q, qd, qdd in thesis_states(rng, 3):
        ref = mapped_pin(pmodel, ee, q, qd, qdd)
        w = f"(q={np.round(q, 3).tolist()})"
        assert_close(fns["mass_matrix"](q, p), ref.M + column, f"table_M {w}")
        assert_close(fns["coriolis"](q, qd, p), ref.C, f"table_C {w}")
        assert_close(fns["inverse_dynamics"](q, qd, qdd, p), ref.tau + column @ qdd + vv * qd + vs * np.sign(qd),
                     f"table_tau {w}")
        assert_close(fns["fk"](q, p)[0], ref.T_ee, f"table_T_ee {w}")
        assert mismatch(fns["mass_matrix"](q, model.params.nominal), ref.M + column) > 1e3


THESIS_PHYSICAL = ["link2.mass", "link3.mass", "link2.izz", "link3.izz", "link1.izz"]


def thesis_parameter_jacobian() -> np.ndarray:
    """d pi / d phys (30 x 5): Pinocchio's dynamic parameters of the relative chain w.r.t. THESIS_PHYSICAL.

    A mass with the CoM c and the inertia about the CoM fixed: d pi / dm = [1, c, c^T c I - c c^T] (Pinocchio's
    order xx, xy, yy, xz, yz, zz). An izz: the derivative of ``planar_tensor`` (xx, yy by 1/2, zz by 1).
    """
    def inertia_entries(S):
        return [S[0, 0], S[0, 1], S[1, 1], S[0, 2], S[1, 2], S[2, 2]]

    def d_mass(c):
        c = np.asarray(c, float)
        return np.array([1.0, *c, *inertia_entries(c @ c * np.eye(3) - np.outer(c, c))])

    d_izz = np.array([0.0, 0.0, 0.0, 0.0, *inertia_entries(planar_tensor(1.0))])
    D = np.zeros((30, 5))
    D[10:20, 0] = d_mass((ARM["r2"], 0.0, 0.0))  # link2.mass
    D[20:30, 1] = d_mass((0.0, 0.0, 0.0))  # link3.mass
    D[10:20, 2] = d_izz  # link2.izz
    D[20:30, 3] = d_izz  # link3.izz
    D[0:10, 4] = d_izz  # link1.izz (about the joint, CoM on the axis)
    return D


@pytest.mark.parametrize("method", METHODS)
def test_thesis_physical_regressor_matches_pinocchio(method):
    model = derive_arm(thesis_arm(1), method=method)
    reg = regressor(model, THESIS_PHYSICAL)
    fn = numeric(reg.function(), backend="vm")
    D = thesis_parameter_jacobian()
    pmodel, ee = thesis_pinocchio(1)
    # the chain rule agrees with Pinocchio's own parameters: d pi / d phys @ phys = pi of those bodies' share
    phys = np.array([ARM["m2*"], ARM["m3*"], ARM["I2"], ARM["I3"], ARM["I1"]])
    pi_pin = np.concatenate([pmodel.inertias[j].toDynamicParameters() for j in (1, 2, 3)])
    assert_close(D @ phys, np.where(D.any(axis=1), pi_pin, 0.0), "thesis_dpi")
    vv, vs = ARM["VV"], ARM["VS"]
    tau_fn = numeric(model.function("inverse_dynamics"), backend="vm")
    rng = np.random.default_rng(11)
    for q, qd, qdd in thesis_states(rng):
        w = f"(q={np.round(q, 3).tolist()})"
        ref = mapped_pin(pmodel, ee, q, qd, qdd)
        Y, Y_known = fn(q, qd, qd, qdd)
        assert_close(Y, ref.Y @ D, f"thesis_Y {w}")
        # what is left at phi = 0: the column and the friction (link1.mass has its CoM on the axis)
        assert_close(Y_known, I_COL * qdd * [0, 1, 0] + vv * qd + vs * np.sign(qd), f"thesis_Y_known {w}")
        assert_close(Y @ phys + Y_known, tau_fn(q, qd, qdd), f"thesis_Y_phi {w}")
        # qr_dot != qd: column k is d/dphys_k of M qr_ddot + C(q, qd) qr_dot, by exact differences of Pinocchio
        qr_dot, qr_ddot = rng.normal(size=3), rng.normal(size=3)
        Y2, _ = fn(q, qd, qr_dot, qr_ddot)
        assert_close(Y2, pin_reference_regressor(q, qd, qr_dot, qr_ddot), f"thesis_Y_ref {w}")


_PHYS_KEYS = {"link2.mass": "m2*", "link3.mass": "m3*", "link2.izz": "I2", "link3.izz": "I3", "link1.izz": "I1"}


def pin_reference_regressor(q, qd, qr_dot, qr_ddot) -> np.ndarray:
    """Columns d/dphys (T^T (M qr_ddot + C qr_dot)) from Pinocchio models with one parameter raised by 1."""
    def reference(**changes):
        model, ee = thesis_pinocchio(1, **changes)
        ref = mapped_pin(model, ee, q, qd, np.zeros(3))
        return ref.M @ qr_ddot + ref.C @ qr_dot

    base = reference()
    return np.column_stack([reference(**{_PHYS_KEYS[n]: ARM[_PHYS_KEYS[n]] + 1.0}) - base for n in THESIS_PHYSICAL])


# ------------------------------------------------------------------------------------- the checks can fail
def mismatch(actual, reference) -> float:
    """The residual in units of the tolerance assert_close allows (> 1: assert_close would fail)."""
    reference = np.asarray(reference, float)
    return residual(actual, reference) / (RTOL * max(1.0, float(np.abs(reference).max())))


def test_comparisons_detect_perturbed_models():
    """Each comparison above fails on a slightly wrong Pinocchio model (so agreement is not vacuous)."""
    seed = 1  # 5 joints with a welded link: the cheapest chain
    chain, model, coop = chain_and_functions(seed)
    rng = np.random.default_rng(99)
    q, qd, qdd = random_state(chain, rng)
    good = Pin(chain.model, chain.ee_frame, q, qd, qdd, chain.T)
    assert mismatch(coop.mass_matrix(q), good.M) < 1

    last = chain.model.njoints - 1
    heavy = chain.model.copy()
    inertia = heavy.inertias[last]
    heavy.inertias[last] = pin.Inertia(inertia.mass * 1.001, inertia.lever, inertia.inertia)
    bad = Pin(heavy, chain.ee_frame, q, qd, qdd, chain.T)
    for what, ours in (("M", coop.mass_matrix(q)), ("G", coop.gravity(q)), ("C", coop.coriolis(q, qd)),
                       ("tau", coop.inverse_dynamics(q, qd, qdd))):
        assert mismatch(ours, getattr(bad, what)) > 1e3, f"{what} does not see a 0.1% mass change"

    moved = chain.model.copy()
    moved.inertias[last] = pin.Inertia(inertia.mass, inertia.lever + np.array([1e-4, 0, 0]), inertia.inertia)
    bad = Pin(moved, chain.ee_frame, q, qd, qdd, chain.T)
    assert mismatch(coop.gravity(q), bad.G) > 1e3 and mismatch(coop.mass_matrix(q), bad.M) > 1e3

    bent = chain.model.copy()
    bent.jointPlacements[2] = bent.jointPlacements[2] * pin.SE3(pin.rpy.rpyToMatrix(1e-4, 0, 0), np.zeros(3))
    bad = Pin(bent, chain.ee_frame, q, qd, qdd, chain.T)
    J, _ = coop.jacobian(q)
    J_dot, _ = coop.jacobian_dot(q, qd)
    T_ee, _ = coop.fk(q)
    for what, ours, ref in (("T_ee", T_ee, bad.T_ee), ("J", J, bad.J), ("J_dot", J_dot, bad.J_dot),
                            ("M", coop.mass_matrix(q), bad.M)):
        assert mismatch(ours, ref) > 1e3, f"{what} does not see a 1e-4 rad joint placement change"
    names = barycentric_names(chain.desc)
    Y, _ = numeric(regressor(model, names).function(), backend="vm")(q, qd, qd, qdd)
    assert mismatch(Y[:, :10], bad.Y[:, :10]) < 1  # the first joint's column block is upstream of the change
    assert chain.desc.links[-1].joint.movable  # so the last ten columns of both are the last joint's body
    assert mismatch(Y[:, -10:], good.Y[:, -10:]) < 1
    assert mismatch(Y[:, -10:], bad.Y[:, -10:]) > 1e3

    # the thesis arm: a 1 mm error in l1, and the mapping T (a relative-angle reading of q2 must fail)
    coop_t = Coop(derive_arm(bare_thesis(1)))
    pmodel, ee = thesis_pinocchio(1, l1=ARM["l1"] + 1e-3)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3)
    assert mismatch(coop_t.mass_matrix(q), mapped_pin(pmodel, ee, q, qd, qdd).M) > 1e3
    pmodel, ee = thesis_pinocchio(1)
    unmapped = Pin(pmodel, ee, q, qd, qdd)
    assert mismatch(coop_t.mass_matrix(q), unmapped.M) > 1e3
    assert mismatch(coop_t.mass_matrix(q), mapped_pin(pmodel, ee, q, qd, qdd).M) < 1
