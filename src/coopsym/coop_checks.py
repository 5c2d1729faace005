"""Property checks of the cooperative system's decentralized model (3.12), returned as a :class:`CheckReport`.

Like :mod:`coopsym.checks`, every check is *numeric*: the generated functions (nominal parameters) are evaluated
at seeded random states of each arm, the largest residual over the samples, relative to the magnitudes
involved, is compared with a stated tolerance, and the worst arm is named in the detail. The states are not
constrained to the closed chain: every identity below holds for each arm's model on its own.

Checks (ids ``{prefix}.<name>``, prefix ``coop``):

* ``load_distribution``        sum_i c_i = I and every c_i positive definite (the description's c_i)
* ``jacobian_chain``           J_e = J_ce(phi_i) J_phi_i (end-effector analytic Jacobian = grasp map x J_phi)
* ``jacobian_fd``              J_phi_i against central differences of phi_i(q_i)
* ``mass_positive_definite``   D_i symmetric positive definite, at the nominal c_i and at random c in (0, 1)
* ``skew``                     2 C_i - (Ddot_i - J^T diag(cdot_i) M0 J) skew-symmetric, cdot_i != 0 (3.13)
* ``skew.printed_form``        2 C_i - (Ddot_i - cdot_i Q0(q_i, qd_i)) as printed; Q0(q_i, qd_i) = J^T Q0 J = 0
                               for the planar payload, so this is 2 C_i - Ddot_i: it fails when cdot_i != 0
                               (a finding, not a defect of the model) and holds when cdot_i = 0
* ``mdot0_notation``           the two readings of the thesis's "Mdot_0(q_i)" in C_i: (a) J^T M0 Jdot (coopsym)
                               makes (3.13) hold, (b) d/dt (J^T M0 J) does not; passes iff (a) holds and (b) fails
* ``regressor_identity``       Y phi + Y_known = D qr_ddot + C qr_dot + G + F_v qr_dot + F_c sgn(qd) for the
                               CAC's unknown (payload.mass) and for every linear parameter of the arm plus it
* ``internal_forces_sum``      sum_i f_i = 0 for random contact wrenches, f_i = F_ce_i - c_i sum_j F_ce_j

``coopsym check thesis`` reports these beside the arm checks. ``coop.skew.printed_form`` is a *finding*
(``CheckResult.finding``): it tests (3.13) as the thesis printed it, is expected to fail, and does not fail the
command (``CheckReport.passed`` is the exit rule).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .checks import CheckReport, CheckResult, result, sample_states
from .codegen import NumericFunction, numeric
from .symbolic.cooperative import CooperativeModel, DecentralizedModel, internal_forces
from .symbolic.regressor import linear_parameter_names, regressor

_EPS = np.finfo(float).eps
_TINY = 1e-300


# --------------------------------------------------------------------------------------------- functions
@dataclass(frozen=True)
class RegressorFunction:
    """One regressor of an arm's decentralized model: ``function`` (q, qd, qr_dot, qr_ddot, c) -> (Y, Y_known)."""

    label: str
    names: tuple[str, ...]
    phi_nominal: np.ndarray
    function: NumericFunction


@dataclass(frozen=True)
class CoopFunctions:
    """The numeric functions the cooperative checks evaluate for one arm (nominal parameters).

    ``kinematics`` (q, qd -> phi, J_phi, J_phi_dot, J_ce, J_e), ``dynamics`` (q, qd, c, c_dot -> D, D_dot, C,
    G, M0_joint), ``friction`` (qd, v -> F_v v + F_c sgn(qd)), ``payload_inertia`` (x -> M0), ``regressors``,
    ``payload_coriolis`` (x, xd -> Q0; zero for a planar payload)."""

    index: int
    name: str
    kinematics: NumericFunction
    dynamics: NumericFunction
    friction: NumericFunction
    payload_inertia: NumericFunction
    regressors: tuple[RegressorFunction, ...] = ()
    payload_coriolis: NumericFunction | None = None

    @property
    def label(self) -> str:
        return f"arm {self.index + 1} ({self.name})"

    @classmethod
    def of(cls, dm: DecentralizedModel, *, regressor_sets=None, backend: str = "vm") -> "CoopFunctions":
        """``regressor_sets``: (label, names) pairs; default the CAC's ``payload.mass`` and
        :func:`linear_parameter_names` of the arm plus ``payload.mass``."""
        payload = dm.payload
        M0 = ca.substitute(payload.M0, payload.params.symbols, ca.SX(payload.params.nominal))
        m0_fn = ca.Function(f"{payload.description.name}_M0", [payload.x], [M0], ["x"], ["M0"])
        Q0 = ca.substitute(payload.Q0, payload.params.symbols, ca.SX(payload.params.nominal))
        q0_fn = ca.Function(f"{payload.description.name}_Q0", [payload.x, payload.xd], [Q0], ["x", "xd"], ["Q0"])
        if regressor_sets is None:
            mass = f"{payload.description.name}.mass"
            regressor_sets = (("unknown payload mass (CAC)", (mass,)),
                              ("arm linear parameters + payload mass", linear_parameter_names(dm.arm) + (mass,)))
        regs = []
        for label, names in regressor_sets:
            reg = regressor(dm, names)
            regs.append(RegressorFunction(label, reg.names, reg.phi_nominal, numeric(reg.function(), backend=backend)))
        return cls(dm.index, dm.arm.name, numeric(dm.function("kinematics"), backend=backend),
                   numeric(dm.function("dynamics"), backend=backend),
                   numeric(dm.arm.function("friction"), backend=backend), numeric(m0_fn, backend=backend),
                   tuple(regs), numeric(q0_fn, backend=backend))


@dataclass(frozen=True)
class CoopSample:
    """One random state of an arm: q uniform in [-pi, pi]; qd, qr_dot, qr_ddot, c_dot standard normal; c uniform
    in (0.2, 0.8); ``c_unit`` uniform in (0, 1) (for positive definiteness)."""

    q: np.ndarray
    qd: np.ndarray
    qr_dot: np.ndarray
    qr_ddot: np.ndarray
    c: np.ndarray
    c_dot: np.ndarray
    c_unit: np.ndarray


def coop_samples(dof: int, k0: int, samples: int, seed: int) -> list[CoopSample]:
    """Seeded random :class:`CoopSample` s (arm states from :func:`coopsym.checks.sample_states`).

    For a spatial payload (k0 = 6) the three rotational entries of c, c_dot and c_unit are drawn once and
    repeated: the load distributions the model admits (c_i M0 symmetric, see
    :class:`~coopsym.symbolic.cooperative.CooperativeDescription`)."""
    rng = np.random.default_rng([seed, 1])
    out = []
    for q, qd, qr_dot, qr_ddot, _ in sample_states(dof, samples, seed):
        c = rng.uniform(0.2, 0.8, k0)
        c_dot = rng.standard_normal(k0)
        c_unit = rng.uniform(0.0, 1.0, k0)
        if k0 == 6:
            for v in (c, c_dot, c_unit):
                v[3:] = v[3]
        out.append(CoopSample(q, qd, qr_dot, qr_ddot, c, c_dot, c_unit))
    return out


ArmSamples = list  # of (CoopFunctions, list[CoopSample]) pairs, one per arm


def _worst(per_arm: list[tuple[float, str]], *, lowest: bool = False) -> tuple[float, str]:
    """The largest (or, with ``lowest``, smallest) value over arms and the arm it came from; NaN wins."""
    for value, label in per_arm:
        if not np.isfinite(value):
            return value, label
    return (min if lowest else max)(per_arm, key=lambda t: t[0])


def _n_samples(arms: ArmSamples) -> int:
    return max((len(s) for _, s in arms), default=0)


def _skew_residual(C: np.ndarray, D_dot: np.ndarray, removed: np.ndarray | None = None) -> float:
    """max |N + N^T| / (2 max |C| + max |Ddot| + max |removed|) for N = 2C - (Ddot - removed): relative to the
    magnitudes before the cancellation (the cdot part of Ddot cancels against ``removed``)."""
    removed = np.zeros_like(D_dot) if removed is None else removed
    N = 2.0 * C - (D_dot - removed)
    scale = 2.0 * np.abs(C).max() + np.abs(D_dot).max() + np.abs(removed).max()
    return float(np.abs(N + N.T).max() / max(scale, _TINY))


# ------------------------------------------------------------------------------------------------- checks
def check_load_distribution(load_distribution, prefix: str = "coop") -> CheckResult:
    """sum_i c_i = I (residual max |sum - 1|) and every c_i positive definite (every diagonal entry > 0)."""
    c = np.asarray(load_distribution, dtype=float)
    total = c.sum(axis=0)
    dev = np.abs(total - 1.0)
    residual = float(dev.max()) if dev.size else float("nan")
    lowest = float(c.min()) if c.size else float("nan")
    tol = 1e3 * _EPS
    where = int(np.argmax(dev)) if dev.size else -1
    row, col = np.unravel_index(int(np.argmin(c)), c.shape) if c.size else (-1, -1)
    detail = (f"max over components of |sum_i c_i - 1| (worst: component {where}, sum {total[where]:.17g}); "
              f"smallest c_i entry {lowest:.4g} (arm {row + 1}, component {col}) must be > 0; "
              f"c = {c.tolist()}") if c.size else "no load distribution"
    return result(f"{prefix}.load_distribution", residual, tol, detail, 1, "sum_i c_i = I, c_i > 0",
                  passed=bool(np.isfinite(residual) and residual <= tol and lowest > 0))


def check_jacobian_chain(arms: ArmSamples, prefix: str = "coop") -> CheckResult:
    per_arm = []
    for fns, samples in arms:
        worst = 0.0
        for s in samples:
            _, J_phi, _, J_ce, J_e = fns.kinematics(s.q, s.qd)
            worst = max(worst, np.abs(J_ce @ J_phi - J_e).max() / max(np.abs(J_e).max(), _TINY))
        per_arm.append((worst, fns.label))
    worst, arm = _worst(per_arm)
    return result(f"{prefix}.jacobian_chain", worst, 1e3 * _EPS,
                  f"max |J_ce(phi_i) J_phi_i - J_e_i| / max |J_e_i| (J_e_i: the arm's analytic Jacobian); "
                  f"worst: {arm}", _n_samples(arms), "J_e = J_ce J_phi")


def check_jacobian_fd(arms: ArmSamples, prefix: str = "coop", h: float = 1e-6) -> CheckResult:
    per_arm = []
    for fns, samples in arms:
        worst = 0.0
        for s in samples:
            _, J, *_ = fns.kinematics(s.q, s.qd)
            fd = np.zeros_like(J)
            for j in range(s.q.size):
                e = np.zeros(s.q.size)
                e[j] = h
                fd[:, j] = (fns.kinematics(s.q + e, s.qd)[0] - fns.kinematics(s.q - e, s.qd)[0]) / (2 * h)
            worst = max(worst, np.abs(fd - J).max() / max(np.abs(J).max(), 1.0))
        per_arm.append((worst, fns.label))
    worst, arm = _worst(per_arm)
    return result(f"{prefix}.jacobian_fd", worst, 1e-6,
                  f"J_phi_i vs central differences of phi_i(q_i), step {h:g}, relative to max(|J_phi|, 1); "
                  f"worst: {arm}", _n_samples(arms), "J_phi matches finite differences")


def check_mass_positive_definite(arms: ArmSamples, load_distribution, prefix: str = "coop") -> CheckResult:
    """D_i symmetric (to 100 eps) and lambda_min / lambda_max > 1e-12 at the nominal c_i and at random c."""
    c_nominal = np.asarray(load_distribution, dtype=float)
    ratios, asym = [], []
    for fns, samples in arms:
        worst_ratio, worst_asym = np.inf, 0.0
        for s in samples:
            for c in (c_nominal[fns.index], s.c_unit):
                D = fns.dynamics(s.q, s.qd, c, s.c_dot)[0]
                worst_asym = max(worst_asym, np.abs(D - D.T).max() / max(np.abs(D).max(), _TINY))
                eig = np.linalg.eigvalsh(0.5 * (D + D.T))
                worst_ratio = min(worst_ratio, eig[0] / max(abs(eig[-1]), _TINY))
        ratios.append((float(worst_ratio), fns.label))
        asym.append((float(worst_asym), fns.label))
    ratio, arm = _worst(ratios, lowest=True)
    sym, sym_arm = _worst(asym)
    tol, sym_tol = 1e-12, 100 * _EPS
    return result(
        f"{prefix}.mass_positive_definite", max(0.0, -ratio), 0.0,
        f"min over samples of lambda_min(D_i) / lambda_max(D_i) = {ratio:.4g} (must exceed {tol:g}; worst: {arm}), "
        f"at the nominal c_i and at random c in (0, 1); max |D - D^T| / max |D| = {sym:.3g} (must be <= "
        f"{sym_tol:.3g}; worst: {sym_arm})",
        _n_samples(arms), "D_i positive definite", passed=bool(ratio > tol and sym <= sym_tol),
    )


def _skew_forms(fns: CoopFunctions, s: CoopSample) -> dict[str, float]:
    """Skew residuals at one sample: (3.13) as coopsym states it, with C_i of reading (a) and (b) of
    "Mdot_0(q_i)", and the printed form with cdot random and cdot = 0."""
    D, D_dot, C, *_ = fns.dynamics(s.q, s.qd, s.c, s.c_dot)
    phi, J, J_dot, *_ = fns.kinematics(s.q, s.qd)
    M0 = fns.payload_inertia(phi)
    removed = J.T @ np.diag(s.c_dot) @ M0 @ J  # cdot_i times the joint-space payload inertia
    C_b = C + J_dot.T @ np.diag(s.c) @ M0 @ J  # C with the full derivative d/dt (J^T M0 J) in place of J^T M0 Jdot
    D_dot_still = fns.dynamics(s.q, s.qd, s.c, np.zeros_like(s.c_dot))[1]
    # the printed term cdot_i Q0(q_i, qd_i), Q0 in joint space: J^T diag(cdot) Q0(phi, J qd) J (0 when planar)
    Q0 = np.zeros_like(M0) if fns.payload_coriolis is None else fns.payload_coriolis(phi, J @ s.qd)
    printed = J.T @ np.diag(s.c_dot) @ Q0 @ J
    return {
        "a": _skew_residual(C, D_dot, removed),
        "b": _skew_residual(C_b, D_dot, removed),
        "printed": _skew_residual(C, D_dot, printed),
        "printed_still": _skew_residual(C, D_dot_still),
    }


def _skew_table(arms: ArmSamples) -> dict[str, tuple[float, str]]:
    per: dict[str, list[tuple[float, str]]] = {}
    for fns, samples in arms:
        worst: dict[str, float] = {}
        for s in samples:
            for key, val in _skew_forms(fns, s).items():
                worst[key] = max(worst.get(key, 0.0), val) if np.isfinite(val) else val
        for key, val in worst.items():
            per.setdefault(key, []).append((val, fns.label))
    return {key: _worst(vals) for key, vals in per.items()}


def check_skew(arms: ArmSamples, prefix: str = "coop", *, table=None) -> CheckResult:
    t = table or _skew_table(arms)
    worst, arm = t["a"]
    return result(f"{prefix}.skew", worst, 1e3 * _EPS,
                  f"max |N + N^T| / (2|C| + |Ddot| + |J^T diag(cdot) M0 J|), N = 2 C_i - (Ddot_i - J^T diag(cdot_i) "
                  f"M0 J): (3.13) with c in (0.2, 0.8) and cdot ~ N(0, 1); worst: {arm}", _n_samples(arms),
                  "2C - (Ddot - cdot J^T M0 J) skew-symmetric (3.13)")


def check_skew_printed_form(arms: ArmSamples, prefix: str = "coop", *, table=None) -> CheckResult:
    t = table or _skew_table(arms)
    worst, arm = t["printed"]
    still, still_arm = t["printed_still"]
    tol = 1e3 * _EPS
    held = "holds" if still <= tol else "does NOT hold"
    return result(f"{prefix}.skew.printed_form", worst, tol,
                  f"(3.13) as printed, 2 C_i - (Ddot_i - cdot_i Q0(q_i, qd_i)) with Q0(q_i, qd_i) = J^T Q0 J (0 "
                  f"for the planar payload, so N' = 2C - Ddot), with cdot ~ N(0, 1) (worst: {arm}): expected to "
                  f"fail, since the symmetric part of N' keeps -J^T diag(cdot) M0 J; with cdot = 0 it {held} "
                  f"(residual {still:.3g}, worst: {still_arm}). The term to remove is cdot_i J^T M0 J (see "
                  f"{prefix}.skew)", _n_samples(arms), "(3.13) as printed (a finding when it fails)", finding=True)


def check_mdot0_notation(arms: ArmSamples, prefix: str = "coop", *, table=None) -> CheckResult:
    t = table or _skew_table(arms)
    (ra, arm_a), (rb, arm_b) = t["a"], t["b"]
    tol = 1e3 * _EPS
    a_ok, b_ok = bool(np.isfinite(ra) and ra <= tol), bool(np.isfinite(rb) and rb <= tol)
    if a_ok and not b_ok:
        verdict = "(a) makes (3.13) hold, (b) does not"
    elif a_ok and b_ok:
        verdict = "both readings satisfy (3.13) here (they coincide: Jdot^T c M0 J vanishes)"
    elif b_ok:
        verdict = "(b) makes (3.13) hold, (a) does not"
    else:
        verdict = "neither reading makes (3.13) hold"
    return result(
        f"{prefix}.mdot0_notation", ra, tol,
        f"skew residual of 2C - (Ddot - J^T diag(cdot) M0 J) with the thesis's 'Mdot_0(q_i)' read as "
        f"(a) J^T M0 Jdot (coopsym's C_i): {ra:.3g} (worst: {arm_a}); as (b) d/dt (J^T M0 J) = Jdot^T M0 J + "
        f"J^T M0 Jdot, C_b = C_i + Jdot^T diag(c) M0 J: {rb:.3g} (worst: {arm_b}); {verdict}",
        _n_samples(arms), "'Mdot_0(q_i)' = J^T M0 Jdot", passed=a_ok and not b_ok,
    )


def check_regressor_identity(arms: ArmSamples, prefix: str = "coop") -> CheckResult:
    per_arm, used = [], []
    for fns, samples in arms:
        worst = 0.0
        for reg in fns.regressors:
            for s in samples:
                Y, Yk = reg.function(s.q, s.qd, s.qr_dot, s.qr_ddot, s.c)
                lhs = Y @ reg.phi_nominal + Yk
                D, _, C, G, _ = fns.dynamics(s.q, s.qd, s.c, s.c_dot)
                rhs = D @ s.qr_ddot + C @ s.qr_dot + G + fns.friction(s.qd, s.qr_dot)
                worst = max(worst, np.abs(lhs - rhs).max() / max(np.abs(rhs).max(), 1.0))
            if fns.index == arms[0][0].index:
                used.append(f"{reg.label}: {', '.join(reg.names)}")
        per_arm.append((worst if fns.regressors else float("nan"), fns.label))
    worst, arm = _worst(per_arm) if per_arm else (float("nan"), "no arm")
    return result(f"{prefix}.regressor_identity", worst, 1e3 * _EPS,
                  f"Y phi + Y_known vs D qr_ddot + C qr_dot + G + F_v qr_dot + F_c sgn(qd) (dynamics and friction "
                  f"functions, random c in (0.2, 0.8)), relative to max(|rhs|, 1); phi = [{'; '.join(used)}]; "
                  f"worst: {arm}", _n_samples(arms), "Y phi identity (3.15)")


def check_internal_forces_sum(load_distribution, samples: int, seed: int, prefix: str = "coop") -> CheckResult:
    c = np.asarray(load_distribution, dtype=float)
    rng = np.random.default_rng([seed, 2])
    F = rng.standard_normal((samples, *c.shape))
    f = internal_forces(F, c)
    sums = np.abs(f.sum(axis=-2)).max(axis=-1)
    scale = np.maximum(np.abs(F).max(axis=(-2, -1)), _TINY)
    residual = float((sums / scale).max()) if samples else float("nan")
    return result(f"{prefix}.internal_forces_sum", residual, 1e3 * _EPS,
                  f"max |sum_i f_i| / max |F_ce| for random contact wrenches F_ce ({c.shape[0]} x {c.shape[1]}), "
                  f"f_i = F_ce_i - c_i sum_j F_ce_j (3.8)-(3.11), c_i from the description", samples,
                  "sum_i f_i = 0 (3.8)")


def cooperative_checks(model: CooperativeModel, *, samples: int = 20, seed: int = 0, prefix: str = "coop",
                       backend: str = "vm", functions=None) -> CheckReport:
    """Every property check of the cooperative model, at ``samples`` seeded random states per arm.

    ``functions`` (one :class:`CoopFunctions` per arm) replaces the functions derived from ``model``.
    """
    fns_all = functions if functions is not None else [CoopFunctions.of(dm, backend=backend) for dm in model.arms]
    arms = [(fns, coop_samples(dm.dof, model.k0, samples, seed + fns.index))
            for fns, dm in zip(fns_all, model.arms)]
    c = model.description.load_distribution
    table = _skew_table(arms)
    checks = (
        check_load_distribution(c, prefix),
        check_jacobian_chain(arms, prefix),
        check_jacobian_fd(arms, prefix),
        check_mass_positive_definite(arms, c, prefix),
        check_skew(arms, prefix, table=table),
        check_skew_printed_form(arms, prefix, table=table),
        check_mdot0_notation(arms, prefix, table=table),
        check_regressor_identity(arms, prefix),
        check_internal_forces_sum(c, samples, seed, prefix),
    )
    names = [dm.arm.name for dm in model.arms]
    meta = {"arms": names, "m": model.m, "k0": model.k0, "samples": samples, "seed": seed,
            "load_distribution": [list(map(float, ci)) for ci in c],
            "note": "numeric checks at seeded random states of each arm (not constrained to the closed chain); "
                    "a '*.printed_form' failure is a finding about the thesis's printed (3.13)"}
    return CheckReport(f"cooperative checks of {', '.join(names)} ({samples} random states per arm, seed {seed})",
                       checks, meta)
