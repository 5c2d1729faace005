"""The adaptive fuzzy controller (AFC) of Ch. 6, decentralized, with no model of the dynamics.

For arm i, with the sliding reference (4.13)-(4.16) of :func:`coopsym.control.reference.sliding_reference`:

    tau = U^1(q, qd) + U^2(q, qdd) + U^3(q, qr_ddot) - K_s s - J^T (K_i x~ + f_d)                      (6.8)
    U^k = (Theta^k)^T xi^k,   Theta^k_dot = -(Gamma^k)^-1 xi^k s^T,   Theta^k(0) = 0                  (6.6), (6.7)

Each xi^k is the normalized basis of a zero-order Sugeno system with 2k inputs and the thesis's five labels per
input (Sec. 6.5; :func:`coopsym.symbolic.fuzzy.thesis_partition`), kappa^(2k) = 15,625 rules for k = 3, so
Theta^k is 15,625 x 3 and the AFC adapts 140,625 parameters per arm.

Choices the thesis leaves open:

* "qdd_i", the input of U^2, depends on the torque being computed (an algebraic loop). The law uses a causal
  signal: the backward difference (qd_k - qd_(k-1)) / dt, i.e. the mean acceleration over the previous sample
  (zero at the first sample).
* Gamma^k = Gamma I (one scalar per system); the laws are integrated by explicit Euler at the controller's rate.
* The optional robust term -W sgn(s) of (6.24) is off unless ``robust`` gives W's diagonal.

The laws are CasADi MX Functions: the bases are Kronecker products and Theta^T xi, xi s^T matrix products, so
the generated C loops over the 15,625 rules instead of unrolling them.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..symbolic.cooperative import CooperativeModel, DecentralizedModel
from ..symbolic.fuzzy import basis, partition, thesis_partition
from .base import (DecentralizedController, ParameterBlock, SplitLaw, check_theorem_conditions, per_arm, robust_term,
                   split_functions)
from .reference import FD_FRAMES, ExponentialTrajectory, sliding_reference


@dataclass(frozen=True)
class AFCGains:
    """gamma [1/s], K_s and K_i diagonals, squeeze [N] (as the CAC); ``rates`` = 1 / Gamma^k for the three
    systems; ``robust`` = diagonal of W in -W sgn(s) (6.24), or () for none; ``firing_threshold``: rules whose
    unnormalized firing strength is below it are dropped (beyond the thesis, its Sec. 8.2), None for all rules."""

    gamma: float
    K_s: tuple[float, ...]
    K_i: tuple[float, ...]
    rates: tuple[float, float, float]
    squeeze: float = 10.0
    robust: tuple[float, ...] = ()
    firing_threshold: float | None = None
    labels: int = 5
    fd_frame: str = "grasp_line"  # f_d's frame (see coopsym.control.reference.desired_internal_force)
    fd_angle: float = 0.0  # [rad], the world line's angle from x when fd_frame = "world_x"

    def problems(self, n: int, k0: int) -> list[str]:
        out = []
        if self.fd_frame not in FD_FRAMES:
            out.append(f"fd_frame: unknown {self.fd_frame!r}; valid: {', '.join(FD_FRAMES)}")
        if self.labels not in (1, 2, 3, 5):
            out.append(f"labels: fuzzy labels per input must be 5 (the thesis), 3, 2 or 1, got {self.labels}")
        if self.firing_threshold is not None and not self.firing_threshold >= 0:
            out.append(f"firing_threshold must be >= 0 or None, got {self.firing_threshold}")
        if not self.gamma > 0:
            out.append(f"gamma must be > 0, got {self.gamma}")
        for name, vec, size in (("K_s", self.K_s, n), ("K_i", self.K_i, k0), ("rates", self.rates, 3)):
            if len(vec) != size or not all(v > 0 for v in vec):
                out.append(f"{name}: expected {size} entries > 0, got {list(vec)}")
        if self.robust and (len(self.robust) != n or any(v < 0 for v in self.robust)):
            out.append(f"robust: expected {n} entries >= 0, got {list(self.robust)}")
        return out


_RULE_LIMIT = 15_625  # kappa^(2k) for the thesis's k = 3; a 6-joint arm would need 5^12 = 244 million rules


def law_coefficient(s: ca.MX, rate: float, dt: float) -> ca.MX:
    """c = -dt rate s: the Euler step of (6.7) is Theta_next = Theta + xi c^T."""
    return (-dt * rate) * s


def fuzzy_term(xi: ca.MX, theta: ca.MX, c: ca.MX) -> tuple[ca.MX, ca.MX]:
    """(U = Theta^T xi, Theta + xi c^T): a system's output and its Euler-integrated law (6.7), c from
    :func:`law_coefficient`.

    Written as (xi^T Theta)^T and a multiply-accumulate into Theta, so the generated C makes one pass over
    Theta for each (no transposed copy of Theta, no temporary outer product)."""
    return ca.mtimes(xi.T, theta).T, ca.mac(xi, c.T, theta)


def parameter_error_signals(thetas, stars, nexts, dt: float) -> tuple[ca.MX, ca.MX]:
    """For the Lyapunov analysis: per system k, ||Theta^k - Theta^k*||_F^2 and
    tr((Theta^k - Theta^k*)^T (Theta^k_next - Theta^k)) / dt, i.e. the rate the law actually applied, measured on
    the controller's own state (not re-derived from the law)."""
    sq, rate = [], []
    for th, st, nx in zip(thetas, stars, nexts):
        err = ca.vec(th - st)
        sq.append(ca.dot(err, err))
        rate.append(ca.dot(err, ca.vec(nx) - ca.vec(th)) / dt)
    return ca.vertcat(*sq), ca.vertcat(*rate)


def _check(dm: DecentralizedModel, gains: AFCGains) -> None:
    problems = gains.problems(dm.dof, dm.payload.k0)
    part = thesis_partition()
    if part.kappa ** (2 * dm.dof) > _RULE_LIMIT:
        problems.append(f"the AFC's rule grid needs kappa^(2k) = {part.kappa ** (2 * dm.dof):,} rules per system "
                        f"for a {dm.dof}-joint arm (the thesis's 3-joint arms: {_RULE_LIMIT:,}); for more joints use "
                        f"the HIC with structure='per_joint'")
    if problems:
        raise ConfigError("AFC gains: " + "; ".join(problems))


def _signals(dm: DecentralizedModel, monitor: bool) -> tuple:
    n, desc = dm.dof, dm.payload.description
    out = (("x_err_view", dm.payload.k0, desc.pose_units), ("s", n, "rad/s"), ("f_d", dm.payload.k0, desc.wrench_units),
           ("U_fuzzy", n, "N m"), ("theta_norm", 1, "N m"))
    if monitor:
        out += (("theta_err_sq", 3, "(N m s/rad)^2"), ("theta_err_rate", 3, "(N m s/rad)^2 / s"))
    return out


def _afc_parts(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: AFCGains, dt: float, q, qd, t,
               qd_prev) -> tuple:
    """What the three systems need: (x_err, s, coupling, f_d, their inputs, their coefficients c^k)."""
    ref = sliding_reference(dm, trajectory, gains.gamma, gains.K_i, gains.squeeze, fd_frame=gains.fd_frame,
                            fd_angle=gains.fd_angle)
    x_err, s, qr_dot, qr_ddot, coupling, f_d = ref(q, qd, t)
    qdd_est = (qd - qd_prev) / dt
    inputs = (ca.vertcat(q, qd), ca.vertcat(q, qdd_est), ca.vertcat(q, qr_ddot))
    return x_err, s, coupling, f_d, inputs, [law_coefficient(s, rate, dt) for rate in gains.rates]


def _afc_torque(gains: AFCGains, us, s, coupling) -> tuple[ca.MX, ca.MX]:
    """(tau (6.8) with the robust term (6.24) when on, U = U^1 + U^2 + U^3)."""
    U = ca.MX.zeros(s.shape[0])
    for u in us:
        U = U + u
    tau = U - ca.mtimes(ca.diag(ca.DM(list(gains.K_s))), s) - coupling                               # (6.8)
    if gains.robust:
        tau = tau - robust_term(gains.robust, s)                                                      # (6.24)
    return tau, U


def afc_law(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: AFCGains, dt: float,
            *, adapt: bool = True, monitor: bool = False) -> tuple[ca.Function, tuple, int]:
    """Arm ``dm.index``'s AFC law (q, qd, t, state) -> (tau, state_next, log); also returns the state size.

    state = [vec(Theta^1); vec(Theta^2); vec(Theta^3); qd_prev], and with ``monitor`` the constant
    [vec(Theta^1*); vec(Theta^2*); vec(Theta^3*)] after it: the law is unchanged and also logs
    ``theta_err_sq`` and ``theta_err_rate`` (3 each, see :func:`parameter_error_signals`) for
    :mod:`coopsym.lyapunov`.
    """
    _check(dm, gains)
    n = dm.dof
    part = partition(gains.labels)
    L = part.kappa ** (2 * n)
    q, qd, t = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("t")
    base = 3 * L * n + n
    state = ca.MX.sym("state", base + (3 * L * n if monitor else 0))
    thetas = [ca.reshape(state[k * L * n : (k + 1) * L * n], L, n) for k in range(3)]
    stars = [ca.reshape(state[base + k * L * n : base + (k + 1) * L * n], L, n) for k in range(3)] if monitor else []
    x_err, s, coupling, f_d, inputs, coefs = _afc_parts(dm, trajectory, gains, dt, q, qd, t, state[3 * L * n : base])
    us, nexts, applied = [], [], []
    for theta, x, c in zip(thetas, inputs, coefs):
        u, theta_next = fuzzy_term(basis(part, x, firing_threshold=gains.firing_threshold), theta, c)
        us.append(u)
        applied.append(theta_next if adapt else theta)
        nexts.append(ca.vec(applied[-1]))
    tau, U = _afc_torque(gains, us, s, coupling)
    state_next = ca.vertcat(*nexts, qd, *(ca.vec(st) for st in stars))
    theta_norm = ca.sqrt(sum(ca.sumsqr(th) for th in thetas))
    log = [x_err, s, f_d, U, theta_norm]
    if monitor:
        log += list(parameter_error_signals(thetas, stars, applied, dt))
    fn = ca.Function(f"afc_arm{dm.index + 1}", [q, qd, t, state], [tau, state_next, ca.vertcat(*log)],
                     ["q", "qd", "t", "state"], ["tau", "state_next", "log"])
    return fn, _signals(dm, monitor), int(state.shape[0])


def afc_split_law(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: AFCGains, dt: float,
                  *, adapt: bool = True, monitor: bool = False) -> SplitLaw:
    """:func:`afc_law` cut around its three Theta^k (same state layout, same arithmetic in the same order): the
    kernel forms U^k = (Theta^k)^T xi^k and ||Theta^k||^2 and steps Theta^k in place (6.7)."""
    _check(dm, gains)
    n = dm.dof
    part = partition(gains.labels)
    L = part.kappa ** (2 * n)
    q, qd, t, qd_prev = ca.MX.sym("q", n), ca.MX.sym("qd", n), ca.MX.sym("t"), ca.MX.sym("qd_prev", n)
    x_err, s, coupling, f_d, inputs, coefs = _afc_parts(dm, trajectory, gains, dt, q, qd, t, qd_prev)
    carry_parts = (x_err, s, coupling, f_d)
    carry = ca.MX.sym("carry", sum(p.shape[0] for p in carry_parts))
    offs = np.cumsum([0] + [p.shape[0] for p in carry_parts])
    cx_err, cs, ccoupling, cf_d = (carry[offs[i] : offs[i + 1]] for i in range(4))
    us = [ca.MX.sym(f"U{k + 1}", n) for k in range(3)]
    acc = ca.MX.sym("acc", 9 if monitor else 3)  # ||Theta^k||^2, then ||Theta^k - Theta^k*||^2 and the traces
    tau, U = _afc_torque(gains, us, cs, ccoupling)
    log = [cx_err, cs, cf_d, U, ca.sqrt(sum(acc[k] for k in range(3)))]
    if monitor:
        log += [acc[3:6], acc[6:9] / dt]
    base = 3 * L * n + n
    blocks = tuple(ParameterBlock(k * L * n, L, n, k, k, norm=k, **(
        dict(star=base + k * L * n, err_sq=3 + k, err_rate=6 + k) if monitor else {})) for k in range(3))
    pre, bases, mu, post = split_functions(
        f"afc_arm{dm.index + 1}", q, qd, t, qd_prev, active=ca.MX(1), inputs=inputs, partitions=[part] * 3,
        coefficients=coefs, carry=ca.vertcat(*carry_parts), post_outputs=[tau, qd, ca.vertcat(*log)],
        post_symbols=[carry, *us, acc], firing_threshold=gains.firing_threshold)
    return SplitLaw(pre, bases, mu, post, ((3 * L * n, n),), blocks, ((2 * n, part.kappa),) * 3, int(acc.shape[0]),
                    adapt, gains.firing_threshold)


def afc_controller(model: CooperativeModel, trajectory: ExponentialTrajectory, gains: AFCGains, dt: float, *,
                   adapt: bool = True, monitor: bool = False) -> DecentralizedController:
    """The AFC for every arm, Theta^k(0) = 0 (the thesis); qd_prev starts at zero, which is the measured rate
    when the chain starts at rest (every experiment of the thesis). ``monitor``: see :func:`afc_law` (the
    Theta^k* blocks of the initial states are zero until :mod:`coopsym.lyapunov` fills them)."""
    laws, logs, states, splits = [], [], [], []
    arm_gains = per_arm(gains, model.m)
    check_theorem_conditions([g.gamma for g in arm_gains], [g.K_s for g in arm_gains])
    for dm, g in zip(model.arms, arm_gains):
        fn, signals, size = afc_law(dm, trajectory, g, dt, adapt=adapt, monitor=monitor)
        splits.append(afc_split_law(dm, trajectory, g, dt, adapt=adapt, monitor=monitor))
        laws.append(fn)
        logs.append(signals)
        states.append(np.zeros(size))
    config = {"controller": "afc", "gains": [asdict(g) for g in arm_gains], "adapt": adapt, "dt": dt,
              "rules_per_system": partition(arm_gains[0].labels).kappa ** (2 * model.arms[0].dof), "monitor": monitor,
              "qdd_input": "backward difference of qd over the previous sample"}
    return DecentralizedController("afc" if adapt else "afc_frozen", tuple(laws), tuple(states), tuple(logs), dt,
                                   config, tuple(splits))
