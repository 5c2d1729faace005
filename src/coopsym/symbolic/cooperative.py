"""The cooperative system: m arms rigidly holding one payload, and the decentralized model of Sec. 3.4.

For arm i, with J = J_phi_i(q_i) = d phi_i / d q_i and c_i = diag(c) its share of the payload's dynamics
(3.10), the decentralized model (3.12) is::

    tau_i = D_i qdd_i + C_i qd_i + G_i + F_v qd_i + F_c sgn(qd_i) - J^T f_i - tau_d_i
    D_i = M_i + J^T c_i M0 J
    C_i = C_arm,i + J^T c_i (M0 Jdot + Q0 J)
    G_i = G_arm,i + J^T c_i W0

Here C_arm is the arm's Christoffel matrix (Q0 = 0 for a planar payload, the payload's Christoffel matrix for a
spatial one; see :mod:`coopsym.symbolic.payload`) and friction is kept apart (the thesis folds viscous friction into
Q_i). The thesis writes the middle term as ``c_i (Mdot_0(q_i) + Q0(q_i, qd_i))``; the form that makes the
property (3.13) hold is ``Mdot_0(q_i) = J^T M0 Jdot`` (not the full time derivative of J^T M0 J), and then

    2 C_i - (Ddot_i - cdot_i J^T M0 J)    is skew-symmetric                                             (3.13)

(it needs c_i M0 symmetric: any diagonal c_i for the planar payload's diagonal M0, equal rotational entries of c_i
for a spatial payload, whose M0 has a full rotational block; the description enforces it),
i.e. the term removed from Ddot is cdot_i times the joint-space payload inertia J^T M0 J, where the thesis prints
``cdot_i Q0(q_i, qd_i)`` (these coincide only when cdot_i = 0). ``coopsym check thesis`` measures both.

Internal forces (3.7)-(3.11): with F_ce_i the wrench the payload exerts on arm i (in payload coordinates),
f_i = F_ce_i - c_i sum_j F_ce_j, and sum_i f_i = 0 when sum_i c_i = I.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ModelError
from .bodies import ArmDescription
from .lagrange import ArmModel, derive_arm
from .parameters import ParameterSet
from .payload import (Grasp, PayloadDescription, PayloadModel, SpatialGrasp, derive_payload, grasp_map,
                      payload_pose_from_end_effector, payload_pose_from_frame)


@dataclass(frozen=True)
class CooperativeDescription:
    """m >= 2 arms, their grasps, the payload and the constant load distribution c_i (diagonal entries).

    ``load_distribution[i]`` has k0 entries, each > 0, and the entries of all arms sum to 1 per component
    (sum_i c_i = I). Time-varying c_i(t) enter the symbolic model as inputs (``c``, ``c_dot``).
    """

    arms: tuple[ArmDescription, ...]
    grasps: tuple[Grasp | SpatialGrasp, ...]
    payload: PayloadDescription
    load_distribution: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "arms", tuple(self.arms))
        object.__setattr__(self, "grasps", tuple(self.grasps))
        m, k0 = len(self.arms), self.payload.k0
        if self.load_distribution is None:
            object.__setattr__(self, "load_distribution", tuple((1.0 / m,) * k0 for _ in range(m)))
        problems = self.problems()
        if problems:
            raise ModelError(problems, context="cooperative system")

    @property
    def m(self) -> int:
        return len(self.arms)

    @property
    def k0(self) -> int:
        return self.payload.k0

    def problems(self) -> list[str]:
        out = []
        m, k0 = self.m, self.k0
        if m < 2:
            out.append(f"arms: a cooperative system needs at least 2 arms, got {m}")
        if len(self.grasps) != m:
            out.append(f"grasps: expected one per arm ({m}), got {len(self.grasps)}")
        grasp_type = SpatialGrasp if self.payload.kind == "spatial" else Grasp
        for i, g in enumerate(self.grasps):
            if not isinstance(g, grasp_type):
                out.append(f"grasps[{i}]: a {self.payload.kind} payload needs a {grasp_type.__name__}, "
                           f"got {type(g).__name__}")
        names = [a.name for a in self.arms]
        if len(set(names)) != len(names):
            out.append(f"arms: names must differ (they name the generated functions), got {names}")
        for i, arm in enumerate(self.arms):
            if arm.dof < k0:
                out.append(f"arms[{i}] ({arm.name!r}): has {arm.dof} joints, fewer than the payload's k0 = {k0}")
        c = self.load_distribution
        if len(c) != m or any(len(ci) != k0 for ci in c):
            out.append(f"load_distribution: expected {m} rows of {k0} entries, got {[len(ci) for ci in c]}")
        else:
            arr = np.asarray(c, float)
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                out.append(f"load_distribution: every c_i entry must be finite and > 0 (c_i positive definite), "
                           f"got {arr.tolist()}")
            total = arr.sum(axis=0)
            if np.abs(total - 1.0).max() > 1e-12:
                out.append(f"load_distribution: sum_i c_i must be the identity; column sums are {total.tolist()}")
            if self.payload.kind == "spatial":
                # c_i M0 must be symmetric for D_i to be and for (3.13): M0's rotational block is full, so c_i's
                # three rotational entries must be equal (its translational block m I3 commutes with any c_i).
                for i, ci in enumerate(arr):
                    if np.ptp(ci[3:]) > 1e-12:
                        out.append(f"load_distribution[{i}]: a spatial payload needs equal rotational entries "
                                   f"(c_i M0 symmetric), got {ci[3:].tolist()}")
        return out


@dataclass(frozen=True)
class DecentralizedModel:
    """Arm i's decentralized model (3.12) in its own coordinates.

    Symbols: ``q``, ``qd`` (k_i, 1) of the arm; ``c``, ``c_dot`` (k0, 1), the diagonal of c_i(t) and its rate.
    Parameters ``params`` = the arm's followed by the payload's. Shapes: D, C, J^T... (k_i, k_i); G (k_i, 1);
    ``phi`` (k0, 1) the payload pose through arm i's kinematics; ``J_phi``, ``J_phi_dot`` (k0, k_i).
    """

    index: int
    arm: ArmModel
    payload: PayloadModel
    grasp: Grasp
    c: ca.SX
    c_dot: ca.SX
    params: ParameterSet
    phi: ca.SX
    J_phi: ca.SX
    J_phi_dot: ca.SX
    J_ce: ca.SX
    D: ca.SX
    C: ca.SX
    G: ca.SX
    payload_inertia_joint: ca.SX
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def q(self) -> ca.SX:
        return self.arm.q

    @property
    def qd(self) -> ca.SX:
        return self.arm.qd

    @property
    def dof(self) -> int:
        return self.arm.dof

    @property
    def name(self) -> str:
        return f"{self.arm.name}_coop"

    @property
    def extra_inputs(self) -> tuple[tuple[str, ca.SX], ...]:
        """Inputs besides (q, qd, qr_dot, qr_ddot) that a regressor Function takes: the load share c."""
        return (("c", self.c),)

    def reference_torque(self, qr_dot: ca.SX, qr_ddot: ca.SX) -> ca.SX:
        """D qr_ddot + C qr_dot + G + F_v qr_dot + F_c sgn(qd), SX (k_i, 1): the left side of (3.15)."""
        return (ca.mtimes(self.D, qr_ddot) + ca.mtimes(self.C, qr_dot) + self.G + ca.mtimes(self.arm.F_v, qr_dot)
                + self.arm.coulomb)

    def nominal(self, *exprs: ca.SX, keep: tuple[str, ...] = ()):
        """The expressions with nominal parameters except ``keep`` (one in, one out; several in, a list out)."""
        out = self.params.substitute(list(exprs), keep)
        return out[0] if len(out) == 1 else out

    def function(self, name: str) -> ca.Function:
        """Named Functions (nominal parameters): ``kinematics`` (q, qd -> phi, J_phi, J_phi_dot, J_ce, J_e),
        ``dynamics`` (q, qd, c, c_dot -> D, D_dot, C, G, M0_joint)."""
        if name in self._cache:
            return self._cache[name]
        q, qd = self.q, self.qd
        if name == "kinematics":
            outs = self.nominal(self.phi, self.J_phi, self.J_phi_dot, self.J_ce, self.arm.J_analytic)
            fn = ca.Function(f"{self.name}_kinematics", [q, qd], outs, ["q", "qd"],
                             ["phi", "J_phi", "J_phi_dot", "J_ce", "J_e"])
        elif name == "dynamics":
            D_dot = ca.jtimes(ca.reshape(self.D, -1, 1), ca.vertcat(q, self.c), ca.vertcat(qd, self.c_dot))
            D_dot = ca.reshape(D_dot, self.dof, self.dof)
            outs = self.nominal(self.D, D_dot, self.C, self.G, self.payload_inertia_joint)
            fn = ca.Function(f"{self.name}_dynamics", [q, qd, self.c, self.c_dot], outs,
                             ["q", "qd", "c", "c_dot"], ["D", "D_dot", "C", "G", "M0_joint"])
        else:
            raise ModelError(f"unknown function {name!r}; available: kinematics, dynamics",
                             context="function request")
        self._cache[name] = fn
        return fn


def _merge(a: ParameterSet, b: ParameterSet) -> ParameterSet:
    return ParameterSet(a.names + b.names, ca.vertcat(a.symbols, b.symbols), np.concatenate([a.nominal, b.nominal]))


def decentralized_model(arm: ArmModel, payload: PayloadModel, grasp: Grasp, index: int = 0) -> DecentralizedModel:
    """Arm ``index``'s decentralized model (3.12) (see the module docstring).

    A planar payload reads phi_i from the planar arm pose (x, y, psi); a spatial payload from the end-effector
    frame (:func:`~coopsym.symbolic.payload.payload_pose_from_frame`), in the payload's ZYX chart.
    """
    kind = payload.description.kind
    if arm.pose_kind != kind:
        raise ModelError(f"arm {arm.name!r}: the {kind} payload needs a {kind} arm pose, got {arm.pose_kind} "
                         f"(a planar arm moves in the xy plane about z axes only)", context="cooperative model")
    q, qd = arm.q, arm.qd
    k0 = payload.k0
    phi = (payload_pose_from_frame(grasp, arm.ee_frame) if kind == "spatial"
           else payload_pose_from_end_effector(grasp, arm.pose))
    J = ca.jacobian(phi, q)
    J_dot = ca.reshape(ca.jtimes(ca.reshape(J, -1, 1), q, qd), k0, arm.dof)
    c = ca.SX.sym("c", k0)
    c_dot = ca.SX.sym("c_dot", k0)
    Cmat = ca.diag(c)
    M0 = ca.substitute(payload.M0, payload.x, phi)
    Q0 = ca.substitute(ca.substitute(payload.Q0, payload.x, phi), payload.xd, ca.mtimes(J, qd))
    W0 = ca.substitute(payload.W0, payload.x, phi)
    M0_joint = ca.mtimes(J.T, ca.mtimes(M0, J))
    D = arm.M + ca.mtimes(J.T, ca.mtimes(Cmat, ca.mtimes(M0, J)))
    C = arm.C + ca.mtimes(J.T, ca.mtimes(Cmat, ca.mtimes(M0, J_dot) + ca.mtimes(Q0, J)))
    G = arm.G + ca.mtimes(J.T, ca.mtimes(Cmat, W0))
    J_ce = ca.substitute(grasp_map(grasp, payload.x), payload.x, phi)
    return DecentralizedModel(index, arm, payload, grasp, c, c_dot, _merge(arm.params, payload.params), phi, J,
                              J_dot, J_ce, D, C, G, M0_joint)


@dataclass(frozen=True)
class CooperativeModel:
    """The whole system's symbolic models: each arm's decentralized model, and the payload's."""

    description: CooperativeDescription
    payload: PayloadModel
    arms: tuple[DecentralizedModel, ...]

    @property
    def m(self) -> int:
        return len(self.arms)

    @property
    def k0(self) -> int:
        return self.payload.k0


def derive_cooperative(desc: CooperativeDescription, *, coulomb_smoothing: float = 0.0) -> CooperativeModel:
    """Derive every arm and the payload, and each arm's decentralized model."""
    payload = derive_payload(desc.payload)
    arms = tuple(
        decentralized_model(derive_arm(a, coulomb_smoothing=coulomb_smoothing), payload, g, i)
        for i, (a, g) in enumerate(zip(desc.arms, desc.grasps))
    )
    return CooperativeModel(desc, payload, arms)


def internal_forces(contact_wrenches, load_distribution):
    """f_i = F_ce_i - c_i sum_j F_ce_j (3.7)-(3.11), for numpy arrays of shape (..., m, k0).

    ``load_distribution`` holds the diagonals of c_i, shape (m, k0) (or broadcastable, e.g. (N, m, k0)).
    """
    F = np.asarray(contact_wrenches, dtype=float)
    c = np.asarray(load_distribution, dtype=float)
    return F - c * F.sum(axis=-2, keepdims=True)
