"""From a physical arm description to its Lagrangian dynamics, symbolically (CasADi SX).

Canonical form (joint space, n generalized coordinates q)::

    M(q) qdd + C(q, qd) qd + G(q) + F_v qd + F_c sgn(qd) = tau                                     (3.4)

* ``M = d^2 T / d qd^2`` (the Hessian of the kinetic energy T in qd), symmetric positive definite;
* ``C`` from the Christoffel symbols of the first kind, c_kji = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2,
  C_kj = sum_i c_kji qd_i, computed as ``C = (Mdot + d(M qd)/dq - d(M qd)/dq^T) / 2``, so that
  ``Mdot - 2 C`` is skew-symmetric by construction (the property (3.13) rests on);
* ``G = dV/dq`` with V the potential energy in the gravity field;
* ``F_v = diag(viscous)``, ``F_c = diag(coulomb)``; ``sgn`` is ``sign`` or, when ``coulomb_smoothing = eps > 0``,
  ``tanh(qd / eps)`` (explicit, never implicit).

The thesis writes the velocity terms as ``Q(q, qd) qd = (C + F_v) qd`` and the Coulomb term inside ``W``.

Units: SI throughout (m, kg, kg m^2, rad, N, N m). Shapes are stated on :class:`ArmModel`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ModelError
from . import kinematics as kin
from .bodies import ArmDescription, Link
from .parameters import ParameterBuilder, ParameterSet

INERTIAL_PARAMETERIZATIONS = ("physical", "barycentric")
# Pinocchio's order of the ten barycentric parameters of a body: m, m*c, inertia about the frame origin.
BARYCENTRIC_SUFFIXES = ("m", "mcx", "mcy", "mcz", "Ioxx", "Ioxy", "Ioyy", "Ioxz", "Ioyz", "Iozz")


@dataclass(frozen=True)
class LinkKinematics:
    """World frame of one link (4x4 SX) and its angular-velocity Jacobian (3 x n SX)."""

    name: str
    frame: ca.SX
    angular_jacobian: ca.SX
    planar: bool


@dataclass(frozen=True)
class ArmModel:
    """An arm's symbolic kinematics and dynamics, derived by :func:`derive_arm`.

    Every expression depends on the symbols ``q``, ``qd`` (shape (n, 1)) and ``params.symbols`` (shape (n_p, 1)).

    Attributes
    ----------
    description : ArmDescription
    inertial : 'physical' or 'barycentric', the inertial parameterization of ``params``
    coulomb_smoothing : float, 0 for the exact ``sign``
    q, qd, qdd : SX (n, 1)
    params : ParameterSet
    links : tuple of LinkKinematics
    ee_frame : SX (4, 4), end-effector frame in the world
    pose : SX (k, 1), task-space pose: (x, y, psi) for planar arms, (x, y, z, roll, pitch, yaw) otherwise
    pose_kind : 'planar' or 'spatial'
    J : SX (6, n), geometric Jacobian [v; omega] of the end-effector frame (world coordinates)
    J_dot : SX (6, n)
    J_analytic : SX (k, n) = d pose / d q;  J_analytic_dot : SX (k, n)
    kinetic_energy, potential_energy : SX (1, 1)
    M : SX (n, n);  M_dot : SX (n, n);  C : SX (n, n);  G : SX (n, 1)
    F_v : SX (n, n) viscous friction matrix;  coulomb : SX (n, 1) = F_c sgn(qd)
    """

    description: ArmDescription
    inertial: str
    coulomb_smoothing: float
    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    params: ParameterSet
    links: tuple[LinkKinematics, ...]
    ee_frame: ca.SX
    pose: ca.SX
    pose_kind: str
    J: ca.SX
    J_dot: ca.SX
    J_analytic: ca.SX
    J_analytic_dot: ca.SX
    kinetic_energy: ca.SX
    potential_energy: ca.SX
    M: ca.SX
    M_dot: ca.SX
    C: ca.SX
    G: ca.SX
    F_v: ca.SX
    coulomb: ca.SX
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def dof(self) -> int:
        return self.q.shape[0]

    @property
    def name(self) -> str:
        return self.description.name

    def friction(self, velocity: ca.SX | None = None) -> ca.SX:
        """``F_v v + F_c sgn(qd)``; ``v`` defaults to qd (the CAC passes qr_dot, see (4.17))."""
        v = self.qd if velocity is None else velocity
        return ca.mtimes(self.F_v, v) + self.coulomb

    def inverse_dynamics(self, qdd: ca.SX | None = None) -> ca.SX:
        """tau = M qdd + C qd + G + friction, SX (n, 1)."""
        a = self.qdd if qdd is None else qdd
        return ca.mtimes(self.M, a) + ca.mtimes(self.C, self.qd) + self.G + self.friction()

    def nominal(self, expr: ca.SX, *, keep: tuple[str, ...] = ()) -> ca.SX:
        """``expr`` with every parameter replaced by its nominal value, except those named in ``keep``."""
        idx = [k for k, n in enumerate(self.params.names) if n not in set(keep)]
        if not idx:
            return expr
        syms = ca.vertcat(*[self.params.symbols[k] for k in idx])
        vals = ca.SX(self.params.nominal[idx])
        return ca.substitute(expr, syms, vals)

    def function(self, name: str, *, with_params: bool = False) -> ca.Function:
        """A named ``casadi.Function`` of a derived quantity (nominal parameters unless ``with_params``).

        Names: ``fk`` (q -> T_ee, pose), ``jacobian`` (q -> J, J_analytic), ``jacobian_dot`` (q, qd -> J_dot,
        J_analytic_dot), ``mass_matrix`` (q -> M), ``mass_matrix_dot`` (q, qd -> M_dot), ``coriolis``
        (q, qd -> C), ``gravity`` (q -> G), ``friction`` (qd, v -> friction), ``inverse_dynamics``
        (q, qd, qdd -> tau), ``energy`` (q, qd -> T, V), ``link_frames`` (q -> one 4x4 per link).
        """
        key = (name, with_params)
        if key in self._cache:
            return self._cache[key]
        v = ca.SX.sym("v", self.dof)
        specs = {
            "fk": ([self.q], ["q"], [self.ee_frame, self.pose], ["T_ee", "pose"]),
            "jacobian": ([self.q], ["q"], [self.J, self.J_analytic], ["J", "J_analytic"]),
            "jacobian_dot": ([self.q, self.qd], ["q", "qd"], [self.J_dot, self.J_analytic_dot],
                             ["J_dot", "J_analytic_dot"]),
            "mass_matrix": ([self.q], ["q"], [self.M], ["M"]),
            "mass_matrix_dot": ([self.q, self.qd], ["q", "qd"], [self.M_dot], ["M_dot"]),
            "coriolis": ([self.q, self.qd], ["q", "qd"], [self.C], ["C"]),
            "gravity": ([self.q], ["q"], [self.G], ["G"]),
            "friction": ([self.qd, v], ["qd", "v"], [self.friction(v)], ["friction"]),
            "inverse_dynamics": ([self.q, self.qd, self.qdd], ["q", "qd", "qdd"], [self.inverse_dynamics()],
                                 ["tau"]),
            "energy": ([self.q, self.qd], ["q", "qd"], [self.kinetic_energy, self.potential_energy], ["T", "V"]),
            "link_frames": ([self.q], ["q"], [lk.frame for lk in self.links],
                            [f"T_{lk.name}" for lk in self.links]),
        }
        if name not in specs:
            raise ModelError(f"unknown function {name!r}; available: {', '.join(specs)}", context="function request")
        inputs, in_names, outputs, out_names = specs[name]
        if with_params:
            inputs, in_names = inputs + [self.params.symbols], in_names + ["p"]
        else:
            outputs = [self.nominal(o) for o in outputs]
        fn = ca.Function(f"{self.name}_{name}", inputs, outputs, in_names, out_names, {"cse": True})
        self._cache[key] = fn
        return fn


# ------------------------------------------------------------------------------------------------ derivation
def _link_is_planar(desc: ArmDescription, upto: int) -> bool:
    """True when every rotation up to link ``upto`` is about the world z axis (so omega = (0, 0, w_z))."""
    if desc.base.rpy[0] != 0.0 or desc.base.rpy[1] != 0.0:
        return False
    for link in desc.links[: upto + 1]:
        j = link.joint
        if j.origin.rpy[0] != 0.0 or j.origin.rpy[1] != 0.0:
            return False
        if j.type == "revolute":
            a = np.asarray(j.axis, float)
            if abs(a[0]) > 0 or abs(a[1]) > 0:
                return False
    return True


def _origin_transform(prefix: str, origin, builder: ParameterBuilder) -> ca.SX:
    xyz = builder.vec3(f"{prefix}.origin_", origin.xyz)
    return kin.transform(kin._clean(kin.rpy_matrix(origin.rpy)), xyz)


def _barycentric(link: Link, builder: ParameterBuilder, inertial: str) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(m, m*c (3x1), inertia about the link-frame origin (3x3)) as SX, in the chosen parameterization."""
    if inertial == "barycentric":
        c = np.asarray(link.com, float)
        m = float(link.mass)
        i_o = link.inertia.about_com(m, c) + m * (c @ c * np.eye(3) - np.outer(c, c))
        vals = [m, *(m * c), i_o[0, 0], i_o[0, 1], i_o[1, 1], i_o[0, 2], i_o[1, 2], i_o[2, 2]]
        s = [builder.add(f"{link.name}.{suffix}", v) for suffix, v in zip(BARYCENTRIC_SUFFIXES, vals)]
        mc = ca.vertcat(s[1], s[2], s[3])
        inertia_o = ca.vertcat(ca.horzcat(s[4], s[5], s[7]), ca.horzcat(s[5], s[6], s[8]),
                               ca.horzcat(s[7], s[8], s[9]))
        return s[0], mc, inertia_o
    m = builder.add(f"{link.name}.mass", link.mass)
    c = builder.vec3(f"{link.name}.com_", link.com)
    inertia = link.inertia
    if inertia.planar:
        izz = builder.add(f"{link.name}.izz", inertia.izz)
        tensor = ca.SX.zeros(3, 3)
        tensor[2, 2] = izz
    else:
        e = {n: builder.add(f"{link.name}.{n}", getattr(inertia, n)) for n in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        tensor = ca.vertcat(ca.horzcat(e["ixx"], e["ixy"], e["ixz"]), ca.horzcat(e["ixy"], e["iyy"], e["iyz"]),
                            ca.horzcat(e["ixz"], e["iyz"], e["izz"]))
    if inertia.about == "com":  # parallel-axis theorem to the link-frame origin
        tensor = tensor + m * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
    return m, m * c, tensor


def derive_arm(desc: ArmDescription, *, inertial: str = "physical", coulomb_smoothing: float = 0.0) -> ArmModel:
    """Derive kinematics and Lagrangian dynamics of ``desc`` (see the module docstring for the form).

    Parameters
    ----------
    desc : ArmDescription
    inertial : {'physical', 'barycentric'}
        Which inertial parameters become symbols: the description's own (``{link}.mass``, ``{link}.com_x``, ...,
        ``{link}.ixx`` ..., about the frame the description states) or the ten barycentric parameters per link
        (``{link}.m, .mcx, .mcy, .mcz, .Ioxx, .Ioxy, .Ioyy, .Ioxz, .Ioyz, .Iozz``; first moment and inertia about
        the link-frame origin, Pinocchio's order), in which the dynamics are always linear.
    coulomb_smoothing : float
        0 for ``sign(qd)``; eps > 0 for ``tanh(qd / eps)``.
    """
    if inertial not in INERTIAL_PARAMETERIZATIONS:
        raise ModelError(f"inertial must be one of {', '.join(INERTIAL_PARAMETERIZATIONS)}, got {inertial!r}",
                         context="derivation options")
    if not (np.isfinite(coulomb_smoothing) and coulomb_smoothing >= 0):
        raise ModelError(f"coulomb_smoothing must be a finite number >= 0, got {coulomb_smoothing}",
                         context="derivation options")
    problems = [
        f"links[{k}] ({link.name!r}).inertia: planar (izz only) but the link rotates about a non-z axis; "
        f"give the full tensor"
        for k, link in enumerate(desc.links)
        if link.inertia.planar and not _link_is_planar(desc, k)
    ]
    if problems:
        raise ModelError(problems, context=f"arm description {desc.name!r}")

    n = desc.dof
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    qdd = ca.SX.sym("qdd", n)
    builder = ParameterBuilder()
    theta = ca.mtimes(ca.SX(desc.joint_map_matrix()), q)

    frame = _origin_transform("base", desc.base, builder)
    omega_jac = ca.SX.zeros(3, n)  # world angular velocity = omega_jac @ qd
    T_map = desc.joint_map_matrix()
    links: list[LinkKinematics] = []
    inertials = []
    k_mov = 0
    for k, link in enumerate(desc.links):
        j = link.joint
        frame = ca.mtimes(frame, _origin_transform(j.name, j.origin, builder))
        if j.movable:
            axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
            if j.type == "revolute":
                motion = kin.transform(kin.axis_rotation(axis, theta[k_mov]), np.zeros(3))
                world_axis = ca.mtimes(kin.rotation_of(frame), ca.SX(axis))
                omega_jac = omega_jac + ca.mtimes(world_axis, ca.SX(T_map[k_mov : k_mov + 1, :]))
            else:
                motion = kin.transform(np.eye(3), ca.SX(axis) * theta[k_mov])
            frame = ca.mtimes(frame, motion)
            k_mov += 1
        links.append(LinkKinematics(link.name, frame, omega_jac, _link_is_planar(desc, k)))
        inertials.append(_barycentric(link, builder, inertial))

    ee_frame = ca.mtimes(frame, _origin_transform("tool", desc.tool, builder))
    for coord in desc.coordinates:
        builder.add(f"{coord.name}.viscous", coord.viscous)
        builder.add(f"{coord.name}.coulomb", coord.coulomb)
    rotor_syms = [builder.add(f"{r.name}.inertia", r.inertia) for r in desc.rotors]
    gravity = ca.SX(np.asarray(desc.gravity, float))
    params = builder.build()

    # Energies in barycentric form: T_k = m |v_o|^2 / 2 + v_o . (omega x R mc) + omega_l^T I_o omega_l / 2.
    kinetic = ca.SX(0)
    potential = ca.SX(0)
    for lk, (m, mc, inertia_o) in zip(links, inertials):
        R = kin.rotation_of(lk.frame)
        p = kin.position_of(lk.frame)
        v_o = ca.mtimes(ca.jacobian(p, q), qd)
        omega = ca.mtimes(lk.angular_jacobian, qd)
        omega_l = ca.mtimes(R.T, omega)
        kinetic += 0.5 * m * ca.dot(v_o, v_o) + ca.dot(v_o, ca.cross(omega, ca.mtimes(R, mc)))
        kinetic += 0.5 * ca.mtimes(omega_l.T, ca.mtimes(inertia_o, omega_l))
        potential -= ca.dot(gravity, m * p + ca.mtimes(R, mc))
    coord_index = {c.name: i for i, c in enumerate(desc.coordinates)}
    for rotor, inertia in zip(desc.rotors, rotor_syms):
        w = rotor.ratio * qd[coord_index[rotor.coordinate]]
        kinetic += 0.5 * inertia * w * w

    M = ca.jacobian(ca.jacobian(kinetic, qd).T, qd)
    M = 0.5 * (M + M.T)  # exact already; removes any asymmetric round-off in the graph
    M_dot = kin.time_derivative(M, q, qd)
    dMqd = ca.jacobian(ca.mtimes(M, qd), q)
    C = 0.5 * (M_dot + dMqd - dMqd.T)
    G = ca.jacobian(potential, q).T

    viscous = ca.vertcat(*[params.symbol(f"{c.name}.viscous") for c in desc.coordinates])
    coulomb_coef = ca.vertcat(*[params.symbol(f"{c.name}.coulomb") for c in desc.coordinates])
    sgn = ca.sign(qd) if coulomb_smoothing == 0 else ca.tanh(qd / coulomb_smoothing)
    F_v = ca.diag(viscous)
    coulomb = coulomb_coef * sgn

    p_ee = kin.position_of(ee_frame)
    J = ca.vertcat(ca.jacobian(p_ee, q), links[-1].angular_jacobian)
    if all(lk.planar for lk in links) and _link_is_planar(desc, len(desc.links) - 1) and desc.tool.rpy[0] == 0 and desc.tool.rpy[1] == 0:
        # Planar: psi accumulates exactly (no atan2 wrapping): psi = yaw offsets + sum of signed joint angles.
        psi = ca.SX(desc.base.rpy[2] + desc.tool.rpy[2])
        k_mov = 0
        for link in desc.links:
            psi += link.joint.origin.rpy[2]
            if link.joint.movable:
                if link.joint.type == "revolute":
                    psi += float(np.sign(link.joint.axis[2])) * theta[k_mov]
                k_mov += 1
        pose = ca.vertcat(p_ee[0], p_ee[1], psi)
        pose_kind = "planar"
    else:
        pose = ca.vertcat(p_ee, kin.zyx_euler(kin.rotation_of(ee_frame)))
        pose_kind = "spatial"
    J_analytic = ca.jacobian(pose, q)
    return ArmModel(
        description=desc,
        inertial=inertial,
        coulomb_smoothing=float(coulomb_smoothing),
        q=q,
        qd=qd,
        qdd=qdd,
        params=params,
        links=tuple(links),
        ee_frame=ee_frame,
        pose=pose,
        pose_kind=pose_kind,
        J=J,
        J_dot=kin.time_derivative(J, q, qd),
        J_analytic=J_analytic,
        J_analytic_dot=kin.time_derivative(J_analytic, q, qd),
        kinetic_energy=kinetic,
        potential_energy=potential,
        M=M,
        M_dot=M_dot,
        C=C,
        G=G,
        F_v=F_v,
        coulomb=coulomb,
    )
