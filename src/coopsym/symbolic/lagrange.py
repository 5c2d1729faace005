"""From a physical arm description to its Lagrangian dynamics, symbolically (CasADi SX).

Canonical form (joint space, n generalized coordinates q)::

    M(q) qdd + C(q, qd) qd + G(q) + F_v qd + F_c sgn(qd) = tau                                     (3.4)

* ``M = d^2 T / d qd^2``, the Hessian of the kinetic energy T in qd, symmetric positive definite. It is
  assembled link by link in closed form from T's quadratic structure (cheaper than differentiating T twice),
  and T itself is kept as written from its definition, so the check ``arm.mass_matrix_hessian`` verifies
  ``M = d^2 T / d qd^2`` numerically;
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
    potential_energy: ca.SX
    M: ca.SX
    M_dot: ca.SX
    C: ca.SX
    G: ca.SX
    F_v: ca.SX
    coulomb: ca.SX
    energy_terms: tuple = field(default=(), compare=False, repr=False)
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def kinetic_energy(self) -> ca.SX:
        """T written from its definition, sum over links of m |v_o|^2 / 2 + v_o . (omega x R mc)
        + omega_l^T I_o omega_l / 2, plus the rotors' J w^2 / 2 (built on first use: only checks need it)."""
        if "kinetic" not in self._cache:
            qd = self.qd
            kinetic = ca.SX(0)
            for Jo, Jw, RJw, a, m, inertia_o in self.energy_terms[0]:
                v_o, omega_l = ca.mtimes(Jo, qd), ca.mtimes(RJw, qd)
                kinetic += (0.5 * m * ca.dot(v_o, v_o) + ca.dot(v_o, ca.cross(ca.mtimes(Jw, qd), a))
                            + 0.5 * ca.dot(omega_l, ca.mtimes(inertia_o, omega_l)))
            for i, inertia, ratio in self.energy_terms[1]:
                kinetic += 0.5 * inertia * (ratio * qd[i]) ** 2
            self._cache["kinetic"] = kinetic
        return self._cache["kinetic"]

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

    @property
    def extra_inputs(self) -> tuple[tuple[str, ca.SX], ...]:
        """Inputs besides (q, qd, qr_dot, qr_ddot) that a regressor Function takes (none for a lone arm)."""
        return ()

    def reference_torque(self, qr_dot: ca.SX, qr_ddot: ca.SX) -> ca.SX:
        """M qr_ddot + C(q, qd) qr_dot + G + F_v qr_dot + F_c sgn(qd), SX (n, 1)."""
        return ca.mtimes(self.M, qr_ddot) + ca.mtimes(self.C, qr_dot) + self.G + self.friction(qr_dot)

    def inverse_dynamics(self, qdd: ca.SX | None = None) -> ca.SX:
        """tau = M qdd + C qd + G + friction, SX (n, 1)."""
        a = self.qdd if qdd is None else qdd
        return ca.mtimes(self.M, a) + ca.mtimes(self.C, self.qd) + self.G + self.friction()

    def nominal(self, *exprs: ca.SX, keep: tuple[str, ...] = ()) -> ca.SX | list[ca.SX]:
        """The expressions with every parameter replaced by its nominal value, except those named in ``keep``
        (one substitution pass for all of them; one expression in, one out; several in, a list out)."""
        out = self._nominal_list(list(exprs), keep)
        return out[0] if len(out) == 1 else out

    def _nominal_list(self, exprs: list[ca.SX], keep: tuple[str, ...] = ()) -> list[ca.SX]:
        return self.params.substitute(exprs, keep)

    def function(self, name: str, *, with_params: bool = False) -> ca.Function:
        """A named ``casadi.Function`` of a derived quantity (nominal parameters unless ``with_params``).

        Names: ``fk`` (q -> T_ee, pose), ``jacobian`` (q -> J, J_analytic), ``jacobian_dot`` (q, qd -> J_dot,
        J_analytic_dot), ``mass_matrix`` (q -> M), ``mass_matrix_dot`` (q, qd -> M_dot), ``coriolis``
        (q, qd -> C), ``gravity`` (q -> G), ``friction`` (qd, v -> friction), ``inverse_dynamics``
        (q, qd, qdd -> tau), ``energy`` (q, qd -> T, V), ``kinetic_hessian`` (q, qd -> d^2 T / d qd^2),
        ``link_frames`` (q -> one 4x4 per link).
        """
        key = (name, with_params)
        if key in self._cache:
            return self._cache[key]
        e = self._expressions(nominal=not with_params)
        q, qd, qdd = self.q, self.qd, self.qdd
        v = ca.SX.sym("v", self.dof)

        def tau():
            return ca.mtimes(e["M"], qdd) + ca.mtimes(e["C"], qd) + e["G"] + ca.mtimes(e["F_v"], qd) + e["coulomb"]

        specs = {  # built on request only: name -> (inputs, input names, outputs, output names)
            "fk": lambda: ([q], ["q"], [e["ee_frame"], e["pose"]], ["T_ee", "pose"]),
            "jacobian": lambda: ([q], ["q"], [e["J"], e["J_analytic"]], ["J", "J_analytic"]),
            "jacobian_dot": lambda: ([q, qd], ["q", "qd"], [e["J_dot"], e["J_analytic_dot"]],
                                     ["J_dot", "J_analytic_dot"]),
            "mass_matrix": lambda: ([q], ["q"], [e["M"]], ["M"]),
            "mass_matrix_dot": lambda: ([q, qd], ["q", "qd"], [e["M_dot"]], ["M_dot"]),
            "coriolis": lambda: ([q, qd], ["q", "qd"], [e["C"]], ["C"]),
            "gravity": lambda: ([q], ["q"], [e["G"]], ["G"]),
            "friction": lambda: ([qd, v], ["qd", "v"], [ca.mtimes(e["F_v"], v) + e["coulomb"]], ["friction"]),
            "inverse_dynamics": lambda: ([q, qd, qdd], ["q", "qd", "qdd"], [tau()], ["tau"]),
            "energy": lambda: ([q, qd], ["q", "qd"], [e["kinetic_energy"], e["potential_energy"]], ["T", "V"]),
            "kinetic_hessian": lambda: ([q, qd], ["q", "qd"],
                                        [ca.jacobian(ca.jacobian(e["kinetic_energy"], qd).T, qd)], ["M"]),
            "link_frames": lambda: ([q], ["q"], [e[f"frame:{lk.name}"] for lk in self.links],
                                    [f"T_{lk.name}" for lk in self.links]),
        }
        if name not in specs:
            raise ModelError(f"unknown function {name!r}; available: {', '.join(specs)}", context="function request")
        inputs, in_names, outputs, out_names = specs[name]()
        if with_params:
            inputs, in_names = inputs + [self.params.symbols], in_names + ["p"]
        fn = ca.Function(f"{self.name}_{name}", inputs, outputs, in_names, out_names)
        self._cache[key] = fn
        return fn

    def _expressions(self, *, nominal: bool) -> dict[str, ca.SX]:
        """The model's expressions by name; with ``nominal``, substituted and cached, in two passes (kinematics
        and dynamics together; energies and link frames, which fewer functions need, on first use)."""
        main = ("ee_frame", "pose", "J", "J_analytic", "J_dot", "J_analytic_dot", "M", "M_dot", "C", "G", "F_v",
                "coulomb")
        exprs = {n: getattr(self, n) for n in main}
        cache = self._cache.setdefault("nominal", {})
        if nominal and "M" not in cache:
            cache.update(zip(exprs, self._nominal_list(list(exprs.values()))))
        return _Expressions(self, cache if nominal else exprs, nominal)


class _Expressions(dict):
    """Expressions by name; the rarely used group (energies, link frames) is built, and substituted, on first
    access."""

    def __init__(self, model: "ArmModel", known: dict, nominal: bool):
        super().__init__(known)
        self._model, self._nominal = model, nominal

    def __missing__(self, key):
        m = self._model
        extra = {"kinetic_energy": m.kinetic_energy, "potential_energy": m.potential_energy}
        extra.update({f"frame:{lk.name}": lk.frame for lk in m.links})
        if key not in extra:
            raise KeyError(key)
        if self._nominal:
            cache = m._cache["nominal"]
            if key not in cache:
                cache.update(zip(extra, m._nominal_list(list(extra.values()))))
            extra = {k: cache[k] for k in extra}
        self.update(extra)
        return extra[key]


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


def _origin(prefix: str, origin, builder: ParameterBuilder, zeros_symbolic: bool, R: ca.SX,
            p: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R, p) composed with the fixed transform ``origin`` (translation, then rotation)."""
    xyz = builder.vec3(f"{prefix}.origin_", origin.xyz, zeros_symbolic=zeros_symbolic)
    p = p + ca.mtimes(R, xyz)
    if any(origin.rpy):
        R = ca.mtimes(R, ca.SX(kin._clean(kin.rpy_matrix(origin.rpy))))
    return R, p


def _barycentric(link: Link, builder: ParameterBuilder, inertial: str,
                 zeros_symbolic: bool) -> tuple[ca.SX, ca.SX, ca.SX]:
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
    c = builder.vec3(f"{link.name}.com_", link.com, zeros_symbolic=zeros_symbolic)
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


def derive_arm(desc: ArmDescription, *, inertial: str = "physical", coulomb_smoothing: float = 0.0,
               geometry: str = "nonzero") -> ArmModel:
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
    geometry : {'nonzero', 'all'}
        Which joint-origin offsets and centre-of-mass coordinates become named symbols: only the non-zero ones
        (default; zeros stay constants, which keeps the expressions small), or all of them.
    """
    if inertial not in INERTIAL_PARAMETERIZATIONS:
        raise ModelError(f"inertial must be one of {', '.join(INERTIAL_PARAMETERIZATIONS)}, got {inertial!r}",
                         context="derivation options")
    if geometry not in ("nonzero", "all"):
        raise ModelError(f"geometry must be 'nonzero' or 'all', got {geometry!r}", context="derivation options")
    zeros_symbolic = geometry == "all"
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

    # The chain as (R, p) pairs: R_k = R_{k-1} R_origin R_joint(theta), p_k = p_{k-1} + R_{k-1} xyz (+ prismatic).
    R, p = _origin("base", desc.base, builder, zeros_symbolic, ca.SX.eye(3), ca.SX.zeros(3, 1))
    omega_jac = ca.SX.zeros(3, n)  # world angular velocity = omega_jac @ qd
    T_map = desc.joint_map_matrix()
    links: list[LinkKinematics] = []
    inertials = []
    k_mov = 0
    for k, link in enumerate(desc.links):
        j = link.joint
        R, p = _origin(j.name, j.origin, builder, zeros_symbolic, R, p)
        if j.movable:
            axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
            world_axis = ca.mtimes(R, ca.SX(axis))
            if j.type == "revolute":
                omega_jac = omega_jac + ca.mtimes(world_axis, ca.SX(T_map[k_mov : k_mov + 1, :]))
                R = ca.mtimes(R, kin.axis_rotation(axis, theta[k_mov]))
            else:
                p = p + world_axis * theta[k_mov]
            k_mov += 1
        links.append(LinkKinematics(link.name, kin.transform(R, p), omega_jac, _link_is_planar(desc, k)))
        inertials.append((R, p, *_barycentric(link, builder, inertial, zeros_symbolic)))

    R_ee, p_ee = _origin("tool", desc.tool, builder, zeros_symbolic, R, p)
    ee_frame = kin.transform(R_ee, p_ee)
    for coord in desc.coordinates:
        builder.add(f"{coord.name}.viscous", coord.viscous)
        builder.add(f"{coord.name}.coulomb", coord.coulomb)
    rotor_syms = [builder.add(f"{r.name}.inertia", r.inertia) for r in desc.rotors]
    gravity = ca.SX(np.asarray(desc.gravity, float))
    params = builder.build()

    # Kinetic energy of link k in barycentric form, with v_o = Jo qd and omega = Jw qd (world):
    #   T_k = m |v_o|^2 / 2 + v_o . (omega x R mc) + omega^T R I_o R^T omega / 2, hence
    #   M_k = m Jo^T Jo - (Jo^T S(R mc) Jw + its transpose) + Jw^T R I_o R^T Jw.
    M = ca.SX.zeros(n, n)
    potential = ca.SX(0)
    link_energy, rotor_energy = [], []
    # One Jacobian of every link origin (and the end effector) at once: one pass over the shared graph.
    origins_jac = ca.jacobian(ca.vertcat(*[ine[1] for ine in inertials], p_ee), q)
    for k, (lk, (R_k, p_k, m, mc, inertia_o)) in enumerate(zip(links, inertials)):
        Jo = origins_jac[3 * k : 3 * k + 3, :]
        Jw = lk.angular_jacobian
        a = ca.mtimes(R_k, mc)
        cross = ca.mtimes(Jo.T, ca.mtimes(kin.skew(a), Jw))
        RJw = ca.mtimes(R_k.T, Jw)
        M += m * ca.mtimes(Jo.T, Jo) - cross - cross.T + ca.mtimes(RJw.T, ca.mtimes(inertia_o, RJw))
        link_energy.append((Jo, Jw, RJw, a, m, inertia_o))
        potential -= ca.dot(gravity, m * p_k + a)
    coord_index = {c.name: i for i, c in enumerate(desc.coordinates)}
    for rotor, inertia in zip(desc.rotors, rotor_syms):
        i = coord_index[rotor.coordinate]
        M[i, i] += inertia * rotor.ratio**2
        rotor_energy.append((i, inertia, rotor.ratio))

    M_dot = kin.time_derivative(M, q, qd)
    dMqd = ca.jacobian(ca.mtimes(M, qd), q)
    C = 0.5 * (M_dot + dMqd - dMqd.T)
    G = ca.jacobian(potential, q).T

    viscous = ca.vertcat(*[params.symbol(f"{c.name}.viscous") for c in desc.coordinates])
    coulomb_coef = ca.vertcat(*[params.symbol(f"{c.name}.coulomb") for c in desc.coordinates])
    sgn = ca.sign(qd) if coulomb_smoothing == 0 else ca.tanh(qd / coulomb_smoothing)
    F_v = ca.diag(viscous)
    coulomb = coulomb_coef * sgn

    J = ca.vertcat(origins_jac[-3:, :], links[-1].angular_jacobian)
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
        pose = ca.vertcat(p_ee, kin.zyx_euler(R_ee))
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
        potential_energy=potential,
        M=M,
        M_dot=M_dot,
        C=C,
        G=G,
        F_v=F_v,
        coulomb=coulomb,
        energy_terms=(tuple(link_energy), tuple(rotor_energy)),
    )
