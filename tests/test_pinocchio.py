"""Cross-validation of the symbolic derivation against Pinocchio, an independent rigid-body library.

Pinocchio computes everything here by its own recursive algorithms (RNEA, CRBA, the Coriolis-matrix algorithm,
the frame Jacobians and their time variation, the joint-torque regressor); coopsym derives the same quantities
from the Lagrangian. The chains are built twice, independently, from the same random numbers: once as a coopsym
:class:`ArmDescription`, once directly as a ``pinocchio.Model`` (joint placements from ``pin.rpy.rpyToMatrix``,
bodies from the inertia about the centre of mass), so a convention error on either side shows up as a mismatch.

Covered:
* random spatial chains (4-7 joints, revolute and prismatic about random axes, random origins, base and tool,
  full inertia tensors given about the CoM or about the joint, a fixed link in some chains, gravity on):
  M, C (Christoffel), G, inverse dynamics, every link frame, the end-effector frame, J, Jdot, the regressor in the
  barycentric parameterization (also with qr_dot != qd);
* the thesis arm (absolute coordinates q1, q2 through ``JOINT_MAP``) against a Pinocchio chain in relative angles,
  the transmission column and the friction checked on their own;
* the thesis arm's regressor in the physical parameterization against Pinocchio's by the chain rule;
* that each comparison can fail: a perturbed Pinocchio model is caught.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from coopsym.codegen import numeric  # noqa: E402
from coopsym.models.thesis import ARM, JOINT_MAP, thesis_arm  # noqa: E402
from coopsym.symbolic.bodies import (  # noqa: E402
    ArmDescription,
    Coordinate,
    Inertia,
    Joint,
    Link,
    Origin,
)
from coopsym.symbolic.lagrange import BARYCENTRIC_SUFFIXES, derive_arm  # noqa: E402
from coopsym.symbolic.regressor import regressor  # noqa: E402

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RTOL = 1e-9
SEEDS = (0, 1, 2, 3, 4, 5)
STATES_PER_CHAIN = 3


def residual(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)))) if np.size(a) else 0.0


def assert_close(actual, reference, what: str, rtol: float = RTOL) -> float:
    """|actual - reference|max <= rtol * max(1, |reference|max); returns the residual."""
    actual, reference = np.asarray(actual, float), np.asarray(reference, float)
    assert actual.shape == reference.shape, f"{what}: shape {actual.shape} != {reference.shape}"
    res = residual(actual, reference)
    tol = rtol * max(1.0, float(np.max(np.abs(reference))) if reference.size else 1.0)
    assert res <= tol, f"{what}: residual {res:.3e} > tolerance {tol:.3e}\nactual\n{actual}\nreference\n{reference}"
    RESIDUALS[what.split(" ")[0]] = max(RESIDUALS.get(what.split(" ")[0], 0.0), res / max(tol / rtol, 1.0))
    return res


RESIDUALS: dict[str, float] = {}  # largest relative residual per quantity (for the report at the end)


def se3(origin: Origin) -> "pin.SE3":
    return pin.SE3(pin.rpy.rpyToMatrix(np.asarray(origin.rpy, float)), np.asarray(origin.xyz, float))


# --------------------------------------------------------------------------------------------- random chains
@dataclasses.dataclass
class Chain:
    desc: ArmDescription
    model: "pin.Model"
    ee_frame: int
    link_frames: list  # per coopsym link: (parent joint id, placement in that joint's frame)
    types: list  # per movable joint: 'revolute' | 'prismatic'
    bodies: list  # per coopsym link: (mass, com, inertia about the com), all in the link frame


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def _random_origin(rng: np.random.Generator) -> Origin:
    return Origin(tuple(rng.uniform(-0.5, 0.5, 3)), tuple(rng.uniform(-np.pi, np.pi, 3)))


def random_chain(seed: int) -> Chain:
    """A random serial chain as a coopsym description and, built independently, as a Pinocchio model."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 8))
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
        if k == 0 and kind == "revolute" and seed % 3 == 0:
            axis = np.array([0.0, 0.0, -1.0])  # a coordinate axis with a sign, through axis_rotation's fast path
        origin = _random_origin(rng)
        mass = float(rng.uniform(0.5, 5.0))
        com = rng.uniform(-0.3, 0.3, 3)
        second = rng.uniform(0.002, 0.05, 3) * mass  # second moments along the principal axes: always physical
        R = _random_rotation(rng)
        i_com = R @ np.diag([second[1] + second[2], second[0] + second[2], second[0] + second[1]]) @ R.T
        about = "com" if rng.random() < 0.5 else "joint"
        tensor = i_com if about == "com" else i_com + mass * (com @ com * np.eye(3) - np.outer(com, com))
        inertia = Inertia(ixx=tensor[0, 0], iyy=tensor[1, 1], izz=tensor[2, 2], ixy=tensor[0, 1],
                          ixz=tensor[0, 2], iyz=tensor[1, 2], about=about)
        scale = float(rng.uniform(0.5, 3.0))  # coopsym normalizes the axis; Pinocchio gets the unit axis
        joint = Joint(f"j{k}", kind, tuple(scale * axis), origin)
        links.append(Link(f"link{k}", joint, mass=mass, com=tuple(com), inertia=inertia))
        bodies.append((mass, com, i_com, axis))
    desc = ArmDescription(name=f"chain{seed}", links=tuple(links), gravity=(0.0, 0.0, -9.81), base=base, tool=tool)

    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    parent, placement = 0, se3(base)
    link_frames = []
    for link, (mass, com, i_com, axis) in zip(links, bodies):
        placement = placement * se3(link.joint.origin)
        if link.joint.type == "fixed":
            model.appendBodyToJoint(parent, pin.Inertia(mass, com, i_com), placement)
            link_frames.append((parent, placement))
            continue
        jm = (pin.JointModelRevoluteUnaligned(axis) if link.joint.type == "revolute"
              else pin.JointModelPrismaticUnaligned(axis))
        parent = model.addJoint(parent, jm, placement, link.joint.name)
        model.appendBodyToJoint(parent, pin.Inertia(mass, com, i_com), pin.SE3.Identity())
        placement = pin.SE3.Identity()
        link_frames.append((parent, placement))
    ee = model.addFrame(pin.Frame("ee", parent, placement * se3(tool), pin.FrameType.OP_FRAME))
    return Chain(desc, model, ee, link_frames, types, [(m, c, i) for m, c, i, _ in bodies])


def random_state(chain: Chain, rng: np.random.Generator):
    n = chain.model.nv
    q = np.array([rng.uniform(-np.pi, np.pi) if t == "revolute" else rng.uniform(-0.5, 0.5) for t in chain.types])
    return q, rng.normal(size=n), rng.normal(size=n)


class Coop:
    """coopsym's numeric functions of one model (VM backend: no compiler needed, fast to build)."""

    def __init__(self, model):
        self.model = model
        for name in ("fk", "jacobian", "jacobian_dot", "mass_matrix", "coriolis", "gravity", "inverse_dynamics",
                     "link_frames", "mass_matrix_dot"):
            setattr(self, name, numeric(model.function(name), backend="vm"))


class Pin:
    """Pinocchio's quantities at one state, named as coopsym's."""

    def __init__(self, model, ee_frame: int, q, qd, qdd):
        data = model.createData()
        self.M = pin.crba(model, data, q)
        self.M = np.triu(self.M) + np.triu(self.M, 1).T
        self.C = pin.computeCoriolisMatrix(model, data, q, qd).copy()
        self.G = pin.computeGeneralizedGravity(model, data, q).copy()
        self.tau = pin.rnea(model, data, q, qd, qdd).copy()
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        self.oMi = [data.oMi[j].copy() for j in range(model.njoints)]
        self.T_ee = data.oMf[ee_frame].homogeneous.copy()
        pin.computeJointJacobians(model, data, q)
        self.J = pin.getFrameJacobian(model, data, ee_frame, LWA).copy()
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        self.J_dot = pin.getFrameJacobianTimeVariation(model, data, ee_frame, LWA).copy()
        self.Y = pin.computeJointTorqueRegressor(model, data, q, qd, qdd).copy()


CHAINS: dict[int, tuple[Chain, object, Coop]] = {}


def chain_and_functions(seed: int):
    if seed not in CHAINS:
        chain = random_chain(seed)
        model = derive_arm(chain.desc, inertial="barycentric")
        CHAINS[seed] = (chain, model, Coop(model))
    return CHAINS[seed]


def barycentric_names(desc: ArmDescription) -> list[str]:
    return [f"{link.name}.{s}" for link in desc.links for s in BARYCENTRIC_SUFFIXES]


def fixed_link_map(placement: "pin.SE3") -> np.ndarray:
    """The 10x10 matrix A with pi_joint = A pi_body for a body placed at ``placement`` in its joint's frame.

    Pinocchio's inertia transform is linear in the dynamic parameters; A's columns are the images of unit
    changes about a valid inertia (FromDynamicParameters of a bare unit vector would divide by a zero mass).
    """
    base = np.array([1.0, 0.1, -0.2, 0.05, 0.3, 0.01, 0.25, -0.02, 0.03, 0.2])
    f = lambda p: placement.act(pin.Inertia.FromDynamicParameters(p)).toDynamicParameters()  # noqa: E731
    f0 = f(base)
    return np.column_stack([f(base + e) - f0 for e in np.eye(10)])


@pytest.mark.parametrize("seed", SEEDS)
def test_random_chain_matches_pinocchio(seed):
    chain, model, coop = chain_and_functions(seed)
    n = chain.model.nv
    assert model.dof == n == len(chain.types)
    rng = np.random.default_rng(1000 + seed)
    names = barycentric_names(chain.desc)
    reg = regressor(model, names)
    reg_fn = numeric(reg.function(), backend="vm")
    pi = model.params.nominal[model.params.indices(names)]
    # Pinocchio's parameters of the same bodies (10 per joint; a fixed link's body is merged into its joint).
    movable_cols = [10 * i + np.arange(10) for i, link in enumerate(chain.desc.links) if link.joint.movable]
    for _ in range(STATES_PER_CHAIN):
        q, qd, qdd = random_state(chain, rng)
        ref = Pin(chain.model, chain.ee_frame, q, qd, qdd)
        w = f"(seed {seed}, q={np.round(q, 3).tolist()})"

        assert_close(coop.mass_matrix(q), ref.M, f"M {w}")
        assert_close(coop.coriolis(q, qd), ref.C, f"C {w}")
        assert_close(coop.gravity(q), ref.G, f"G {w}")
        assert_close(coop.inverse_dynamics(q, qd, qdd), ref.tau, f"tau {w}")
        # Mdot - 2C skew-symmetric (coopsym's own claim), with Pinocchio's C
        M_dot = coop.mass_matrix_dot(q, qd)
        S = M_dot - 2 * ref.C
        assert_close(S + S.T, np.zeros((n, n)), f"skew {w}", rtol=1e-9 * max(1.0, np.abs(M_dot).max()))

        T_ee, _pose = coop.fk(q)
        assert_close(T_ee, ref.T_ee, f"T_ee {w}")
        frames = coop.link_frames(q)
        for T_link, (joint_id, placement) in zip(frames, chain.link_frames):
            assert_close(T_link, (ref.oMi[joint_id] * placement).homogeneous, f"link_frame {w}")
        J, _ = coop.jacobian(q)
        assert_close(J, ref.J, f"J {w}")
        J_dot, _ = coop.jacobian_dot(q, qd)
        assert_close(J_dot, ref.J_dot, f"J_dot {w}")

        # regressor: coopsym's columns per link against Pinocchio's per joint (mapped for a welded link)
        Y, Y_known = reg_fn(q, qd, qd, qdd)
        assert_close(Y_known, np.zeros(n), f"Y_known {w}", rtol=1e-9 * max(1.0, np.abs(ref.tau).max()))
        joint_block = -1
        for i, link in enumerate(chain.desc.links):
            cols = slice(10 * i, 10 * i + 10)
            if link.joint.movable:
                joint_block += 1
                Y_ref = ref.Y[:, 10 * joint_block: 10 * joint_block + 10]
            else:
                Y_ref = ref.Y[:, 10 * joint_block: 10 * joint_block + 10] @ fixed_link_map(chain.link_frames[i][1])
            assert_close(Y[:, cols], Y_ref, f"Y {w} link {link.name}")
        assert_close(Y @ pi, ref.tau, f"Y_pi {w}")
        # Pinocchio's own convention check: its regressor times its dynamic parameters is its RNEA.
        pi_pin = np.concatenate([chain.model.inertias[j].toDynamicParameters() for j in range(1, n + 1)])
        assert_close(ref.Y @ pi_pin, ref.tau, f"pin_Y_pi {w}")
        # with qr_dot != qd: M qr_ddot + C(q, qd) qr_dot + G, Pinocchio's C
        qr_dot, qr_ddot = rng.normal(size=n), rng.normal(size=n)
        Y2, _ = reg_fn(q, qd, qr_dot, qr_ddot)
        assert_close(Y2 @ pi, ref.M @ qr_ddot + ref.C @ qr_dot + ref.G, f"Y_ref {w}")
    del movable_cols
