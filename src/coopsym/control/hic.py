"""The hierarchical hybrid controller (HIC) of Ch. 7: a CAC on a partial model plus an AFC offset.

For arm i, with the sliding reference (4.13)-(4.16):

    tau = tau^(c) + tau^(f)                                                                            (7.14)
    tau^(c) = Y* phi*^ - K_s s - J^T (K_i x~ + f_d),   phi*^_dot = -Gamma^-1 Y*^T s                       (7.6), (7.7)
    tau^(f) = sum_j U^1_j(q) qr_ddot_j + U^2(q, qd)                                                      (7.13)
    Theta^1_j_dot = -(Gamma^1)^-1 xi^1(q) s^T qr_ddot_j,   Theta^2_dot = -(Gamma^2)^-1 xi^2(q, qd) s^T    (7.11), (7.12)

Y* phi* is the CAC's partial model D* qr_ddot + C* qr_dot + G* with D* = 0.5 D, C* = 0.5 C, G* = 0.5 G (and half
the friction, which the thesis folds into Q and W), the payload's mass unknown (phi*^(0) = 0). U^1_j is a fuzzy
system of q (kappa^k = 125 rules, k outputs: the j-th column of D - D*), U^2 one of (q, qd) (kappa^(2k) = 15,625
rules); Theta(0) = 0. The CAC part runs at every sample; the fuzzy part at one sample in ``afc_every`` (4 in the
thesis): it evaluates tau^(f) and integrates its laws with the period afc_every * dt, and tau^(f) is held in
between (a short-circuit branch in the generated C, so the skipped samples cost nothing). The optional robust
term -W sgn(s) (7.35) is off unless ``robust`` gives W's diagonal.

Fuzzy structure (``structure``): ``"full"`` is the thesis's grid over all joints, kappa^k and kappa^(2k) rules,
which for a 6-joint arm would be 15,625 x 6 x 6 and 5^12 = 244 million x 6 parameters: out of reach.
``"per_joint"`` keeps (7.13) but gives every joint l its own systems on its own signals only,

    tau^(f)_l = (theta^1_l)^T xi(q_l) qr_ddot_l + (theta^2_l)^T xi(q_l, qd_l),
    theta^1_l_dot = -(Gamma^1)^-1 xi(q_l) s_l qr_ddot_l,   theta^2_l_dot = -(Gamma^2)^-1 xi(q_l, qd_l) s_l,

kappa = 5 and kappa^2 = 25 rules per joint (180 parameters for 6 joints): the diagonal of (7.13) (U^1_l's l-th
output multiplying qr_ddot_l) with each system's inputs restricted to the joint it drives. What it cannot
represent (off-diagonal inertia, couplings between joints) is left to the CAC part's partial model and K_s,
which is why the HIC, not the AFC, is the controller to scale this way: its model part carries the coupling.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..symbolic.cooperative import CooperativeModel, DecentralizedModel
from ..symbolic.fuzzy import basis, partition, thesis_partition
from ..symbolic.regressor import regressor
from .afc import fuzzy_term, law_coefficient, parameter_error_signals
from .base import (DecentralizedController, ParameterBlock, SplitLaw, check_theorem_conditions, per_arm, robust_term,
                   split_functions)
from .cac import CACGains, adaptation_step, adaptive_torque
from .reference import ExponentialTrajectory, sliding_reference


@dataclass(frozen=True)
class HICGains:
    """The CAC part's gains, the fuzzy part's ``rates`` = (1/Gamma^1, 1/Gamma^2), its period in samples
    ``afc_every``, the partial model's ``model_scale`` (0.5 in the thesis) and ``robust`` (W's diagonal or ())."""

    cac: CACGains
    rates: tuple[float, float]
    afc_every: int = 4
    model_scale: float = 0.5
    robust: tuple[float, ...] = ()
    labels: int = 5

    def problems(self, n: int, k0: int) -> list[str]:
        out = [f"cac.{p}" for p in self.cac.problems(n, k0, len(self.cac.Gamma))]
        if self.labels not in (1, 2, 3, 5):
            out.append(f"labels: fuzzy labels per input must be 5 (the thesis), 3, 2 or 1, got {self.labels}")
        if len(self.rates) != 2 or not all(r > 0 for r in self.rates):
            out.append(f"rates: expected 2 entries > 0, got {list(self.rates)}")
        if int(self.afc_every) != self.afc_every or self.afc_every < 1:
            out.append(f"afc_every: expected an integer >= 1, got {self.afc_every}")
        if not 0 <= self.model_scale:
            out.append(f"model_scale: expected >= 0, got {self.model_scale}")
        return out


STRUCTURES = ("full", "per_joint")
_FULL_RULE_LIMIT = 15_625  # the thesis's 3-joint U^2; beyond it the full grid is refused


def _cac_part(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: HICGains, c_value, dt: float,
              unknown: tuple[str, ...], q, qd, t, phi) -> tuple:
    """The HIC's CAC on the partial model (7.6)-(7.7): (x_err, s, qr_ddot, f_d, tau^(c), phi*^ after the step)."""
    cg = gains.cac
    ref = sliding_reference(dm, trajectory, cg.gamma, cg.K_i, cg.squeeze, fd_frame=cg.fd_frame, fd_angle=cg.fd_angle)
    x_err, s, qr_dot, qr_ddot, coupling, f_d = ref(q, qd, t)
    Y, Y_known = regressor(dm, unknown).function()(q, qd, qr_dot, qr_ddot, ca.DM(np.asarray(c_value, float)))
    Y, Y_known = gains.model_scale * Y, gains.model_scale * Y_known
    tau_c = adaptive_torque(Y, Y_known, phi, cg.K_s, s, coupling)                                    # (7.6)
    phi_next = adaptation_step(phi, Y, s, cg.Gamma, dt)                                               # (7.7)
    return x_err, s, qr_ddot, f_d, tau_c, phi_next


def hic_law(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: HICGains, c_value, dt: float, *,
            unknown: tuple[str, ...] = ("payload.mass",), adapt: bool = True,
            monitor: bool = False, structure: str = "full") -> tuple[ca.Function, tuple, int]:
    """Arm ``dm.index``'s HIC law (q, qd, t, state) -> (tau, state_next, log) and the state size.

    ``structure="full"``: state = [phi*^ (p); vec(Theta^1_1) ... vec(Theta^1_k) (125 x k each); vec(Theta^2)
    (15,625 x k); tau^(f) held (k)]. ``"per_joint"``: [phi*^; vec(theta^1) (5 x k); vec(theta^2) (25 x k);
    tau^(f) held] (see the module docstring). With ``monitor`` (full structure, for :mod:`coopsym.lyapunov`) the
    held tau^(f) is kept as its two parts (U^1 terms, U^2; 2k) followed by the constant Theta* blocks in the same
    layout as Theta; the law is unchanged and also logs ``theta_err_sq``, ``theta_err_rate`` (2 each: system 1
    over all j, system 2) and the applied parts ``tau_fuzzy_a``, ``tau_fuzzy_b``.
    """
    problems = gains.problems(dm.dof, dm.payload.k0)
    part = thesis_partition()
    if structure not in STRUCTURES:
        problems.append(f"structure: unknown {structure!r}; valid: {', '.join(STRUCTURES)}")
    elif structure == "full" and part.kappa ** (2 * dm.dof) > _FULL_RULE_LIMIT:
        problems.append(f"structure 'full' needs kappa^(2k) = {part.kappa ** (2 * dm.dof):,} rules for a "
                        f"{dm.dof}-joint arm; use structure='per_joint'")
    if monitor and structure != "full":
        problems.append("monitor: the Lyapunov monitor is built for the full rule grid (structure='full') only")
    if problems:
        raise ConfigError("HIC gains: " + "; ".join(problems))
    if structure == "per_joint":
        return _hic_law_per_joint(dm, trajectory, gains, c_value, dt, unknown=unknown, adapt=adapt)
    n, p = dm.dof, len(unknown)
    part = partition(gains.labels)
    L1, L2 = part.kappa**n, part.kappa ** (2 * n)
    q, qd, t = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("t")
    n_theta = n * L1 * n + L2 * n
    size = p + n_theta + (2 * n + n_theta if monitor else n)
    state = ca.MX.sym("state", size)
    phi = state[:p]
    off = p
    theta1 = []
    for _ in range(n):
        theta1.append(ca.reshape(state[off : off + L1 * n], L1, n))
        off += L1 * n
    theta2 = ca.reshape(state[off : off + L2 * n], L2, n)
    off += L2 * n
    held = state[off : off + (2 * n if monitor else n)]
    off += held.shape[0]
    if monitor:
        star1 = [ca.reshape(state[off + j * L1 * n : off + (j + 1) * L1 * n], L1, n) for j in range(n)]
        star2 = ca.reshape(state[off + n * L1 * n : off + n_theta], L2, n)

    x_err, s, qr_ddot, f_d, tau_c, phi_next = _cac_part(dm, trajectory, gains, c_value, dt, unknown, q, qd, t, phi)

    # The fuzzy part, as a Function evaluated only on its samples (period afc_every * dt).
    fq, fqd, fs, fqr = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("s", n), ca.MX.sym("qr_ddot", n)
    fth1 = [ca.MX.sym(f"theta1_{j}", L1, n) for j in range(n)]
    fth2 = ca.MX.sym("theta2", L2, n)
    xi1, xi2 = basis(part, fq), basis(part, ca.vertcat(fq, fqd))
    c1, c2 = _fuzzy_coefficients(gains, fs, fqr, dt)
    u1, th1_next = zip(*[fuzzy_term(xi1, fth1[j], c1[j]) for j in range(n)])                         # (7.11)
    tau_f2, th2_next = fuzzy_term(xi2, fth2, c2)                                                      # (7.12)
    parts = _fuzzy_torque(u1, tau_f2, fqr, monitor)
    th1_next = th1_next if adapt else fth1
    fuzzy = ca.Function(f"hic_fuzzy_arm{dm.index + 1}", [fq, fqd, fs, fqr, *fth1, fth2],
                        [*parts, *[ca.vec(x) for x in th1_next], ca.vec(th2_next if adapt else fth2)])
    hold = ca.Function(f"hic_hold_arm{dm.index + 1}", [fq, fqd, fs, fqr, *fth1, fth2],
                       [*[ca.MX.zeros(n)] * len(parts), *[ca.vec(x) for x in fth1], ca.vec(fth2)])
    now = _fuzzy_sample(gains, t, dt)
    branch = ca.Function.conditional(f"hic_switch_arm{dm.index + 1}", [hold], fuzzy)
    outs = branch(now, q, qd, s, qr_ddot, *theta1, theta2)
    held_new, tau = _held_and_torque(gains, now, outs[: len(parts)], held, tau_c, s, monitor)
    tau_f_new = held_new[:n] + held_new[n:] if monitor else held_new
    theta_next = outs[len(parts):]
    stars = []
    if monitor:
        stars = [ca.vec(x) for x in star1] + [ca.vec(star2)]
    state_next = ca.vertcat(phi_next if adapt else phi, *theta_next, held_new, *stars)
    log = [x_err, s, phi, f_d, tau_f_new]
    if monitor:
        # system 1 is the k matrices Theta^1_j together, system 2 is Theta^2
        th1 = ca.vertcat(*[ca.vec(x) for x in theta1])
        sq, rate = parameter_error_signals([th1, ca.vec(theta2)], [ca.vertcat(*stars[:n]), stars[n]],
                                           [ca.vertcat(*theta_next[:n]), theta_next[n]], dt)
        log += [sq, rate, held_new[:n], held_new[n:]]
    fn = ca.Function(f"hic_arm{dm.index + 1}", [q, qd, t, state], [tau, state_next, ca.vertcat(*log)],
                     ["q", "qd", "t", "state"], ["tau", "state_next", "log"])
    return fn, _signals(dm, p, monitor), size


def _fuzzy_sample(gains: HICGains, t, dt: float):
    """1 on the fuzzy part's samples (one in afc_every, from t = 0), else 0."""
    k = ca.floor(t / dt + 0.5)
    return ca.fmod(k, gains.afc_every) == 0


def _fuzzy_coefficients(gains: HICGains, s, qr_ddot, dt: float) -> tuple[list, ca.MX]:
    """The Euler steps' coefficients of (7.11) (one per joint j: s qr_ddot_j) and (7.12), at the fuzzy part's
    period afc_every * dt."""
    dt_f = gains.afc_every * dt
    n = s.shape[0]
    return ([law_coefficient(s * qr_ddot[j], gains.rates[0], dt_f) for j in range(n)],
            law_coefficient(s, gains.rates[1], dt_f))


def _fuzzy_torque(u1, u2, qr_ddot, monitor: bool) -> list:
    """tau^(f) = sum_j U^1_j qr_ddot_j + U^2 (7.13), or its two parts (monitor)."""
    tau_f1 = ca.MX.zeros(qr_ddot.shape[0])
    for j, u in enumerate(u1):
        tau_f1 = tau_f1 + u * qr_ddot[j]
    return [tau_f1, u2] if monitor else [tau_f1 + u2]


def _held_and_torque(gains: HICGains, now, parts, held, tau_c, s, monitor: bool) -> tuple[ca.MX, ca.MX]:
    """(tau^(f) as held after this sample, tau (7.14) with the robust term (7.35) when on)."""
    n = s.shape[0]
    held_new = ca.if_else(now, ca.vertcat(*parts), held)
    tau_f_new = held_new[:n] + held_new[n:] if monitor else held_new
    tau = tau_c + tau_f_new                                                                            # (7.14)
    if gains.robust:
        tau = tau - robust_term(gains.robust, s)                                                       # (7.35)
    return held_new, tau


def hic_split_law(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: HICGains, c_value,
                  dt: float, *, unknown: tuple[str, ...] = ("payload.mass",), adapt: bool = True,
                  monitor: bool = False) -> SplitLaw:
    """:func:`hic_law` (full structure) cut around Theta^1_1 ... Theta^1_k and Theta^2 (same state layout, same
    arithmetic in the same order); on the held samples the kernel touches none of them."""
    n, p = dm.dof, len(unknown)
    part = partition(gains.labels)
    L1, L2 = part.kappa**n, part.kappa ** (2 * n)
    n_theta = n * L1 * n + L2 * n
    n_held = 2 * n if monitor else n
    q, qd, t = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("t")
    small = ca.MX.sym("small", p + n_held)
    phi, held = small[:p], small[p:]
    cac = _cac_part(dm, trajectory, gains, c_value, dt, unknown, q, qd, t, phi)
    now = _fuzzy_sample(gains, t, dt)
    c1, c2 = _fuzzy_coefficients(gains, cac[1], cac[2], dt)
    carry = ca.MX.sym("carry", sum(x.shape[0] for x in cac) + 1)
    offs = np.cumsum([0] + [x.shape[0] for x in cac])
    x_err, s, qr_ddot, f_d, tau_c, phi_next = (carry[offs[i] : offs[i + 1]] for i in range(6))
    cnow = carry[offs[6]]
    us = [ca.MX.sym(f"U{b + 1}", n) for b in range(n + 1)]
    acc = ca.MX.sym("acc", 6 if monitor else 0)  # ||Theta^s - Theta^s*||^2, the traces, then after the step
    held_new, tau = _held_and_torque(gains, cnow, _fuzzy_torque(us[:n], us[n], qr_ddot, monitor), held, tau_c, s,
                                     monitor)
    tau_f_new = held_new[:n] + held_new[n:] if monitor else held_new
    log = [x_err, s, phi, f_d, tau_f_new]
    if monitor:
        log += [acc[0:2], acc[2:4] / dt, held_new[:n], held_new[n:]]
    offsets = [p + b * L1 * n for b in range(n + 1)]  # Theta^1_1 ... Theta^1_k, then Theta^2
    shift = n_theta + n_held  # Theta* follows the held torque in Theta's layout: block b's at offsets[b] + shift
    blocks = tuple(ParameterBlock(offsets[b], L1 if b < n else L2, n, int(b == n), b, **(
        dict(star=offsets[b] + shift, err_sq=int(b == n), err_rate=2 + int(b == n), err_sq_next=4 + int(b == n))
        if monitor else {})) for b in range(n + 1))
    pre, bases, mu, post = split_functions(
        f"hic_arm{dm.index + 1}", q, qd, t, small, active=now, inputs=[q, ca.vertcat(q, qd)],
        partitions=[part, part], coefficients=[*c1, c2], carry=ca.vertcat(*cac, now),
        post_outputs=[tau, ca.vertcat(phi_next if adapt else phi, held_new), ca.vertcat(*log)],
        post_symbols=[carry, *us, acc])
    return SplitLaw(pre, bases, mu, post, ((0, p), (p + n_theta, n_held)), blocks, ((n, part.kappa), (2 * n, part.kappa)),
                    int(acc.shape[0]), adapt)


def _hic_law_per_joint(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: HICGains, c_value,
                       dt: float, *, unknown: tuple[str, ...], adapt: bool) -> tuple[ca.Function, tuple, int]:
    """The HIC with per-joint fuzzy systems (module docstring); the CAC part as in :func:`hic_law`."""
    n, p = dm.dof, len(unknown)
    part = thesis_partition()
    L1, L2 = part.kappa, part.kappa**2
    q, qd, t = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("t")
    size = p + L1 * n + L2 * n + n
    state = ca.MX.sym("state", size)
    phi = state[:p]
    theta1 = ca.reshape(state[p : p + L1 * n], L1, n)
    theta2 = ca.reshape(state[p + L1 * n : p + (L1 + L2) * n], L2, n)
    tau_f_held = state[p + (L1 + L2) * n :]

    x_err, s, qr_ddot, f_d, tau_c, phi_next = _cac_part(dm, trajectory, gains, c_value, dt, unknown, q, qd, t, phi)

    dt_f = gains.afc_every * dt
    fq, fqd, fs, fqr = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("s", n), ca.MX.sym("qr_ddot", n)
    fth1, fth2 = ca.MX.sym("theta1", L1, n), ca.MX.sym("theta2", L2, n)
    tau_f, th1_next, th2_next = [], [], []
    for l in range(n):
        xi1 = basis(part, fq[l])
        xi2 = basis(part, ca.vertcat(fq[l], fqd[l]))
        tau_f.append(ca.dot(fth1[:, l], xi1) * fqr[l] + ca.dot(fth2[:, l], xi2))                   # (7.13)
        th1_next.append(fth1[:, l] - dt_f * gains.rates[0] * xi1 * (fs[l] * fqr[l]))                 # (7.11)
        th2_next.append(fth2[:, l] - dt_f * gains.rates[1] * xi2 * fs[l])                            # (7.12)
    th1_out = ca.vec(ca.horzcat(*th1_next)) if adapt else ca.vec(fth1)
    th2_out = ca.vec(ca.horzcat(*th2_next)) if adapt else ca.vec(fth2)
    fuzzy = ca.Function(f"hic_fuzzy_arm{dm.index + 1}", [fq, fqd, fs, fqr, fth1, fth2],
                        [ca.vertcat(*tau_f), th1_out, th2_out])
    hold = ca.Function(f"hic_hold_arm{dm.index + 1}", [fq, fqd, fs, fqr, fth1, fth2],
                       [ca.MX.zeros(n), ca.vec(fth1), ca.vec(fth2)])
    now = _fuzzy_sample(gains, t, dt)
    branch = ca.Function.conditional(f"hic_switch_arm{dm.index + 1}", [hold], fuzzy)
    outs = branch(now, q, qd, s, qr_ddot, theta1, theta2)
    tau_f_new = ca.if_else(now, outs[0], tau_f_held)
    tau = tau_c + tau_f_new                                                                            # (7.14)
    if gains.robust:
        tau = tau - robust_term(gains.robust, s)                                                       # (7.35)
    state_next = ca.vertcat(phi_next if adapt else phi, outs[1], outs[2], tau_f_new)
    log = ca.vertcat(x_err, s, phi, f_d, tau_f_new)
    fn = ca.Function(f"hic_arm{dm.index + 1}", [q, qd, t, state], [tau, state_next, log],
                     ["q", "qd", "t", "state"], ["tau", "state_next", "log"])
    return fn, _signals(dm, p), size


def _signals(dm: DecentralizedModel, p: int, monitor: bool = False) -> tuple:
    desc, n = dm.payload.description, dm.dof
    out = (("x_err_view", dm.payload.k0, desc.pose_units), ("s", n, "rad/s"), ("phi_hat", p, "kg"),
           ("f_d", dm.payload.k0, desc.wrench_units), ("tau_fuzzy", n, "N m"))
    if monitor:
        out += (("theta_err_sq", 2, "(N m s/rad)^2"), ("theta_err_rate", 2, "(N m s/rad)^2 / s"),
                ("tau_fuzzy_a", n, "N m"), ("tau_fuzzy_b", n, "N m"))
    return out


def hic_controller(model: CooperativeModel, trajectory: ExponentialTrajectory, gains: HICGains, dt: float, *,
                   unknown: tuple[str, ...] = ("payload.mass",), adapt: bool = True,
                   monitor: bool = False, structure: str = "full") -> DecentralizedController:
    """The HIC for every arm; phi*^(0) = 0 and Theta(0) = 0 (the thesis); ``structure``: the fuzzy part's
    ``"full"`` rule grid (the thesis; up to 3 joints) or ``"per_joint"`` systems (module docstring);
    ``monitor``: see :func:`hic_law`."""
    laws, logs, states, splits = [], [], [], []
    arm_gains = per_arm(gains, model.m)
    check_theorem_conditions([g.cac.gamma for g in arm_gains], [g.cac.K_s for g in arm_gains])
    for dm, c_i, g in zip(model.arms, model.description.load_distribution, arm_gains):
        fn, signals, size = hic_law(dm, trajectory, g, c_i, dt, unknown=unknown, adapt=adapt, monitor=monitor,
                                    structure=structure)
        if structure == "full":
            splits.append(hic_split_law(dm, trajectory, g, c_i, dt, unknown=unknown, adapt=adapt, monitor=monitor))
        laws.append(fn)
        logs.append(signals)
        states.append(np.zeros(size))
    part = partition(arm_gains[0].labels)
    n = model.arms[0].dof
    rules = ({"U1_per_joint": part.kappa**n, "U2": part.kappa ** (2 * n)} if structure == "full"
             else {"structure": "per_joint", "U1_each_joint": part.kappa, "U2_each_joint": part.kappa**2})
    config = {"controller": "hic", "gains": [asdict(g) for g in arm_gains], "unknown": list(unknown),
              "adapt": adapt, "dt": dt, "monitor": monitor, "rules": rules}
    return DecentralizedController("hic" if adapt else "hic_frozen", tuple(laws), tuple(states), tuple(logs), dt,
                                   config, tuple(splits) if splits else None)
