"""The plant: m arms and the payload as one physical system ("reality" in every experiment).

State ``X = [q_1; ...; q_m; x0; qd_1; ...; qd_m; xd0]`` (arm joints, then the payload's own pose x0 and
their rates). Each arm obeys its Lagrangian dynamics with the contact wrench F_ce_i that the payload exerts on it
(in payload coordinates, so on the joints it acts as J_phi_i^T F_ce_i, (3.4), (3.6)); the payload obeys (3.5):

    M_i qdd_i + C_i qd_i + G_i + friction_i = tau_i + tau_d_i + J_phi_i^T F_ce_i
    M0 xdd0 + Q0 xd0 + W0 = -sum_i F_ce_i

* **rigid grasp** (Assumption 3.1.1, the default): the grasps are holonomic constraints g_i = phi_i(q_i) - x0 = 0.
  F_ce_i are their multipliers, solved exactly at every evaluation from the KKT system through its Schur
  complement (block-diagonal M, so each arm's M_i is factored on its own). Drift is stabilized with Baumgarte's
  method, gdd + 2 w_b gd + w_b^2 g = 0 (critically damped, w_b = ``baumgarte`` [rad/s]); the remaining drift is
  measured along every run.
* **compliant grasp** (an option): each grasp is a spring-damper between the end effector and the payload,
  acting on the pose mismatch g_i: F_ce_i = -(K g_i + B gd_i), K = diag(k_c, k_c, k_r), B = diag(b_c, b_c, b_r)
  (spatial: k_c, b_c on the three positions, k_r, b_r on the three Euler angles).

Disturbances (3.16)-(3.17): tau_d_i = alpha * sign_i * (F_r qd_i + rho sin(omega t) + lambda).

Run-time plant parameters ``w`` (:data:`PLANT_PARAMETERS`, an input of every plant Function, so one compiled plant
serves a whole Monte-Carlo study): the disturbance amplitude alpha and frequency omega, and scale factors on the
plant's own physical parameters. They change only "reality": a controller built on the same model keeps its
nominal parameters. At the nominal ``w`` (``plant.parameter_vector()``) the plant is today's nominal plant: a
scaled parameter enters as ``nominal * s`` and s = 1 is exact in floating point. :data:`PLANT_PARAMETERS` is
their one declaration (name, unit, default, valid range, which model parameters each scales by role); the
configuration, the studies and the reports read it, and a scale factor needs nothing else: the plant applies it
to every parameter whose role (:func:`coopsym.symbolic.parameters.parameter_role`) it names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ModelError
from .cooperative import CooperativeModel

GRASPS = ("rigid", "compliant")



@dataclass(frozen=True)
class PlantParameter:
    """One run-time plant parameter (an entry of ``w``).

    ``default``: its nominal value, or None when ``nominal_from`` names the :class:`Disturbance` field that gives
    it; ``lower``: the smallest valid value (``strict``: excluded), None for any finite value; ``arm_roles`` and
    ``payload_roles``: the roles of the arms' and the payload's parameters it multiplies (empty: the plant reads
    it directly, as the disturbance reads alpha and omega).
    """

    name: str
    unit: str
    description: str
    default: float | None
    lower: float | None = None
    strict: bool = False
    arm_roles: tuple[str, ...] = ()
    payload_roles: tuple[str, ...] = ()
    nominal_from: str | None = None

    def problem(self, value) -> str | None:
        """What is wrong with ``value`` for this parameter (None: nothing)."""
        if value is None and self.default is None:
            return None
        ok = isinstance(value, (int, float)) and math.isfinite(value)
        if ok and self.lower is not None:
            ok = value > self.lower if self.strict else value >= self.lower
        if ok:
            return None
        bound = "" if self.lower is None else f" {'>' if self.strict else '>='} {self.lower:g}"
        what = "a finite factor" if self.unit == "1" else f"finite [{self.unit}]"
        return f"{self.name}: must be {what}{bound}" + (" or None (the model's)" if self.default is None else "") \
            + f", got {value}"


# The run-time parameter vector w, in order: the one declaration of what "reality" may vary at run time.
PLANT_PARAMETERS = (
    PlantParameter("alpha", "1", "disturbance amplitude of (3.16)-(3.17)", 0.0),
    PlantParameter("payload_mass_scale", "1", "the payload's mass (its inertia m rho^2 follows, rho fixed)", 1.0,
                   lower=0.0, strict=True, payload_roles=("mass",)),
    PlantParameter("link_inertia_scale", "1", "every link's mass and inertia tensor (same shape, other density; "
                   "centres of mass, geometry and rotor inertias fixed)", 1.0, lower=0.0, strict=True,
                   arm_roles=("mass", "inertia")),
    PlantParameter("friction_scale", "1", "every joint's viscous and Coulomb coefficient", 1.0, lower=0.0,
                   arm_roles=("friction",)),
    PlantParameter("disturbance_omega", "rad/s", "the disturbance's frequency omega (None: the model's)", None,
                   nominal_from="omega"),
)
PLANT_PARAMETER_NAMES = tuple(p.name for p in PLANT_PARAMETERS)


@dataclass(frozen=True)
class Disturbance:
    """tau_d_i = alpha * signs[i] * (friction * qd_i + rho * sin(omega t) + lam); vectors have one entry per joint
    (the same for every arm). ``omega`` [rad/s] is the nominal frequency: the plant reads the run-time
    ``disturbance_omega`` (see :data:`PLANT_PARAMETERS`), nominally this."""

    friction: tuple[float, ...]
    rho: tuple[float, ...]
    omega: float
    lam: tuple[float, ...]
    signs: tuple[float, ...]


@dataclass(frozen=True)
class Compliance:
    """Grasp spring-damper: translational ``k_c`` [N/m] and ``b_c`` [N s/m], rotational ``k_r`` [N m/rad] and
    ``b_r`` [N m s/rad]."""

    k_c: float
    k_r: float
    b_c: float
    b_r: float

    def __post_init__(self) -> None:
        bad = [f"{k} = {getattr(self, k)!r}" for k in ("k_c", "k_r", "b_c", "b_r")
               if not (isinstance(getattr(self, k), (int, float)) and math.isfinite(getattr(self, k))
                       and getattr(self, k) >= 0)]
        if bad:
            raise ModelError([f"compliance: {b} must be a finite number >= 0" for b in bad],
                             context="plant options")


@dataclass(frozen=True)
class StateLayout:
    """Where each part of the plant state lives: arm i's q in ``X[q_slices[i]]`` and so on."""

    dofs: tuple[int, ...]
    k0: int

    @property
    def n_q(self) -> int:
        return sum(self.dofs) + self.k0

    @property
    def size(self) -> int:
        return 2 * self.n_q

    def _offsets(self) -> list[int]:
        return list(np.cumsum([0, *self.dofs]))

    @property
    def q_slices(self) -> tuple[slice, ...]:
        o = self._offsets()
        return tuple(slice(o[i], o[i + 1]) for i in range(len(self.dofs)))

    @property
    def qd_slices(self) -> tuple[slice, ...]:
        return tuple(slice(s.start + self.n_q, s.stop + self.n_q) for s in self.q_slices)

    @property
    def x_slice(self) -> slice:
        return slice(sum(self.dofs), self.n_q)

    @property
    def xd_slice(self) -> slice:
        return slice(self.n_q + sum(self.dofs), self.size)

    @property
    def tau_slices(self) -> tuple[slice, ...]:
        return self.q_slices


@dataclass(frozen=True)
class ClosedChainPlant:
    """The plant's Functions (``w``: the run-time parameters :data:`PLANT_PARAMETERS`, shape (n_w,)):

    * ``ode``: (X, tau, t, w) -> (Xdot, F_ce (k0 x m: column i is arm i's contact wrench), tau_d)
    * ``energy``: (X, w) -> (T, V) total kinetic and potential energy (springs included when compliant)
    * ``constraint``: (X) -> g (k0 x m), column i = phi_i(q_i) - x0, the grasp mismatch (drift when rigid)

    ``parameters``: the declaration of ``w`` (:data:`PLANT_PARAMETERS` unless the plant was built with others),
    ``parameter_nominal``: its nominal values.
    """

    model: CooperativeModel
    grasp: str
    layout: StateLayout
    baumgarte: float
    compliance: Compliance | None
    disturbance: Disturbance | None
    ode: ca.Function
    energy: ca.Function
    constraint: ca.Function
    parameters: tuple[PlantParameter, ...]
    parameter_nominal: tuple[float, ...]

    def parameter_vector(self, values: float | dict | np.ndarray = 0.0) -> np.ndarray:
        """The run-time vector w, shape (n_w,): from a float (alpha, the rest nominal), a dict {name: value} (the
        rest nominal) or a full vector (checked)."""
        w = np.array(self.parameter_nominal, dtype=float)
        names = [p.name for p in self.parameters]
        if isinstance(values, dict):
            unknown = [k for k in values if k not in names]
            if unknown:
                raise ModelError(f"unknown run-time plant parameter(s) {', '.join(map(repr, unknown))}; valid: "
                                 f"{', '.join(names)}", context="plant parameters")
            for k, v in values.items():
                w[names.index(k)] = float(v)
            return w
        arr = np.asarray(values, dtype=float)
        if arr.ndim == 0:
            w[0] = float(arr)
            return w
        if arr.shape != w.shape:
            raise ModelError(f"run-time plant parameters: expected a float (alpha) or {w.size} values "
                             f"({', '.join(names)}), got shape {arr.shape}", context="plant parameters")
        return arr.copy()


def build_plant(model: CooperativeModel, *, grasp: str = "rigid", baumgarte: float = 50.0,
                compliance: Compliance | None = None, disturbance: Disturbance | None = None,
                parameters: tuple[PlantParameter, ...] = PLANT_PARAMETERS) -> ClosedChainPlant:
    """The closed-chain plant of ``model`` (see the module docstring); ``parameters``: the declaration of the
    run-time vector w (a scale factor in it needs nothing more; one the plant reads directly, its use here)."""
    if grasp not in GRASPS:
        raise ModelError(f"grasp must be one of {', '.join(GRASPS)}, got {grasp!r}", context="plant options")
    if grasp == "compliant" and compliance is None:
        raise ModelError("a compliant grasp needs a Compliance (k_c, k_r, b_c, b_r)", context="plant options")
    if not (math.isfinite(baumgarte) and baumgarte >= 0):
        raise ModelError(f"baumgarte must be a finite rate >= 0 [rad/s], got {baumgarte}", context="plant options")
    arms = model.arms
    k0 = model.k0
    layout = StateLayout(tuple(a.dof for a in arms), k0)
    if disturbance is not None:
        lengths = {len(disturbance.friction), len(disturbance.rho), len(disturbance.lam)}
        if lengths != set(layout.dofs) or len(disturbance.signs) != len(arms):
            raise ModelError(f"disturbance: expected vectors of {layout.dofs[0]} entries and {len(arms)} signs",
                             context="plant options")

    X = ca.SX.sym("X", layout.size)
    tau = ca.SX.sym("tau", sum(layout.dofs))
    t = ca.SX.sym("t")
    w_run = ca.SX.sym("w", len(parameters))  # (``w`` below is the Baumgarte rate)
    w_named = {p.name: w_run[k] for k, p in enumerate(parameters)}
    alpha, omega = w_named["alpha"], w_named["disturbance_omega"]
    payload_mass_scale = w_named["payload_mass_scale"]
    x0, xd0 = X[layout.x_slice], X[layout.xd_slice]
    arm_scale = {role: w_named[p.name] for p in parameters for role in p.arm_roles}
    payload_scale = {role: w_named[p.name] for p in parameters for role in p.payload_roles}

    # Per arm: its dynamics at (q_i, qd_i), its view of the payload and the constraint Jacobian.
    per_arm = []
    for i, dm in enumerate(arms):
        arm = dm.arm
        qi, qdi = X[layout.q_slices[i]], X[layout.qd_slices[i]]
        # dm.params: the arm's parameters, then the payload's
        arm_roles = [(role, arm_scale) for role in arm.params.roles] + [(role, payload_scale)
                                                                         for role in model.payload.params.roles]
        exprs = _actual(dm.params, [arm.M, arm.C, arm.G, arm.F_v, arm.coulomb, dm.phi, dm.J_phi, dm.J_phi_dot],
                        arm_roles)
        exprs = [ca.substitute(e, ca.vertcat(arm.q, arm.qd), ca.vertcat(qi, qdi)) for e in exprs]
        M, C, G, F_v, coulomb, phi, J, J_dot = exprs
        tau_d = ca.SX.zeros(dm.dof)
        if disturbance is not None:
            tau_d = alpha * disturbance.signs[i] * (ca.SX(np.asarray(disturbance.friction)) * qdi
                                                    + ca.SX(np.asarray(disturbance.rho)) * ca.sin(omega * t)
                                                    + ca.SX(np.asarray(disturbance.lam)))
        f = tau[layout.tau_slices[i]] + tau_d - ca.mtimes(C, qdi) - G - ca.mtimes(F_v, qdi) - coulomb
        per_arm.append(dict(q=qi, qd=qdi, M=M, f=f, phi=phi, J=J, J_dot=J_dot, tau_d=tau_d))

    pm = model.payload
    M0, Q0, W0 = _payload_actual(pm, x0, xd0, payload_scale)
    f0 = -ca.mtimes(Q0, xd0) - W0
    g = ca.horzcat(*[a["phi"] - x0 for a in per_arm])
    gd = ca.horzcat(*[ca.mtimes(a["J"], a["qd"]) - xd0 for a in per_arm])

    if grasp == "rigid":
        # KKT through the Schur complement: with a_i = M_i^-1 (f_i + J_i^T lam_i), xdd0 = M0^-1 (f0 - sum lam_i),
        # the constraints J_i a_i + Jdot_i qd_i - xdd0 = -2 w gd_i - w^2 g_i give S lam = r.
        w = baumgarte
        Minv_f = [ca.solve(a["M"], a["f"]) for a in per_arm]
        Minv_JT = [ca.solve(a["M"], a["J"].T) for a in per_arm]
        # M0 is linear in the payload mass (m and m rho^2), so M0^-1 = M0_nominal^-1 / s: the constant inverse the
        # nominal plant folds, and the same numbers at s = 1 (a symbolic inv(M0) rounds differently).
        M0inv = ca.inv(_payload_actual(pm, x0, xd0, {})[0]) / payload_mass_scale
        m_arms = len(per_arm)
        blocks, rhs = [], []
        M0inv_f0 = ca.mtimes(M0inv, f0)
        for i, a in enumerate(per_arm):
            row = []
            for j in range(m_arms):
                S_ij = M0inv + (ca.mtimes(a["J"], Minv_JT[i]) if i == j else 0)
                row.append(S_ij)
            blocks.append(row)
            rhs.append(-(ca.mtimes(a["J"], Minv_f[i]) + ca.mtimes(a["J_dot"], a["qd"]) - M0inv_f0)
                       - 2 * w * gd[:, i] - w * w * g[:, i])
        S = ca.vertcat(*[ca.horzcat(*row) for row in blocks])
        lam = ca.solve(S, ca.vertcat(*rhs))
        F_ce = ca.reshape(lam, k0, m_arms)
        spring_energy = ca.SX(0)
    else:
        n_rot = 3 if k0 == 6 else 1  # position coordinates first, then the orientation chart's
        K = ca.diag(ca.SX([compliance.k_c] * (k0 - n_rot) + [compliance.k_r] * n_rot))
        B = ca.diag(ca.SX([compliance.b_c] * (k0 - n_rot) + [compliance.b_r] * n_rot))
        F_ce = -(ca.mtimes(K, g) + ca.mtimes(B, gd))
        spring_energy = 0.5 * ca.sum2(ca.sum1(g * ca.mtimes(K, g)))

    qdd = [ca.solve(a["M"], a["f"] + ca.mtimes(a["J"].T, F_ce[:, i])) for i, a in enumerate(per_arm)]
    xdd0 = ca.solve(M0, f0 - ca.sum2(F_ce))
    Xdot = ca.vertcat(X[layout.n_q:], *qdd, xdd0)
    tau_d_all = ca.vertcat(*[a["tau_d"] for a in per_arm])
    ode = ca.Function("plant_ode", [X, tau, t, w_run], [Xdot, F_ce, tau_d_all], ["X", "tau", "t", "w"],
                      ["Xdot", "F_ce", "tau_d"])

    kinetic = 0.5 * ca.mtimes(xd0.T, ca.mtimes(M0, xd0))
    potential = ca.dot(W0, x0)  # W0 = (-m g, 0) is constant (both kinds), so V0 = W0 . x0 = -m g . p
    for a, dm in zip(per_arm, arms):
        arm = dm.arm
        T_i, V_i = _actual(arm.params, [arm.kinetic_energy, arm.potential_energy],
                           [(role, arm_scale) for role in arm.params.roles])
        T_i, V_i = (ca.substitute(e, ca.vertcat(arm.q, arm.qd), ca.vertcat(a["q"], a["qd"])) for e in (T_i, V_i))
        kinetic += T_i
        potential += V_i
    energy = ca.Function("plant_energy", [X, w_run], [kinetic, potential + spring_energy], ["X", "w"], ["T", "V"])
    constraint = ca.Function("plant_constraint", [X], [g], ["X"], ["g"])
    nominal_w = tuple(float(p.default) if p.nominal_from is None else
                      (float(getattr(disturbance, p.nominal_from)) if disturbance is not None else 0.0)
                      for p in parameters)
    return ClosedChainPlant(model, grasp, layout, baumgarte, compliance, disturbance, ode, energy, constraint,
                            tuple(parameters), nominal_w)


def _actual(params, exprs: list, roles: list) -> list:
    """``exprs`` with every parameter at its nominal value, times the run-time scale of its role where the scales
    of its body have one (``roles``: per parameter, (role, {role: scale}); one pass; an unscaled parameter becomes
    the same constant as in ``ParameterSet.substitute``)."""
    values = [ca.SX(v) if role not in scale else ca.SX(v) * scale[role]
              for (role, scale), v in zip(roles, params.nominal)]
    return list(ca.substitute(list(exprs), [params.symbols], [ca.vertcat(*values)]))


def _payload_actual(pm, x0: ca.SX, xd0: ca.SX, scale: dict) -> tuple[ca.SX, ca.SX, ca.SX]:
    out = _actual(pm.params, [pm.M0, pm.Q0, pm.W0], [(role, scale) for role in pm.params.roles])
    return tuple(ca.substitute(ca.substitute(e, pm.x, x0), pm.xd, xd0) for e in out)
