"""The conventional adaptive controller (CAC) of Sec. 4.3 (after the thesis's ref. [70]), decentralized.

For arm i, with its own view of the payload x_i = phi_i(q_i), J = J_phi_i, J^+ = J^T (J J^T)^-1:

    x~ = x_i - x_d,  x~dot = J qd - xd_d
    qr_dot  = J^+ (xd_d - gamma x~)                                                                 (4.13)
    qr_ddot = J^+ (xdd_d - gamma x~dot) + (d/dt J^+) (xd_d - gamma x~)                                (4.15)
    s = qd - qr_dot                                                                                  (4.16)
    tau = Y(q, qd, qr_dot, qr_ddot, c) phi^ + Y_known - K_s s - J^T (K_i x~ + f_d) - tau_d^            (4.19)
    phi^dot = -Gamma^-1 Y^T s                                                                       (4.20)

Y is derived automatically for the unknown parameters (the payload's mass, hence its inertia); every other
parameter is known at its nominal value and enters through Y_known. tau_d^ = 0: the controller has no model of
the disturbance (Theorem 4.3.1 assumes tau_d^ - tau_d = 0, which then holds only at alpha = 0). The adaptation
law is integrated at the controller's rate by explicit Euler: phi^_{k+1} = phi^_k - dt Gamma^-1 Y^T s.

The desired internal force on arm i acts along the line from its grasp point through the payload's centre
(for the thesis: the line joining the end effectors), f_d_i = f_squeeze R(psi) o_i / |o_i| (o_i: grasp offset),
so a positive ``squeeze`` pushes each arm away from the payload: the arms squeeze it, and sum_i f_d_i = 0 for
the thesis's symmetric grasps (f_d1 = -f_d2, |f_d_i| = 10 N, Sec. 3.5). A spatial payload's f_d_i is the same
force along R(eta) o_i / |o_i| with no moment.

Redundant arms (k_i > k0): J^+ is the minimum-norm right inverse, and a :class:`NullSpace` term (I - J^+ J) z
can be added to (4.13); it is off (z = 0) unless given.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..symbolic.cooperative import CooperativeModel, DecentralizedModel
from ..symbolic.payload import SpatialGrasp, rotation_zyx
from ..symbolic.regressor import regressor
from .base import DecentralizedController, check_theorem_conditions, per_arm
from .reference import ExponentialTrajectory


@dataclass(frozen=True)
class CACGains:
    """gamma [1/s]; K_s, K_i diagonals; Gamma (diagonal of the adaptation gain matrix); squeeze [N]."""

    gamma: float
    K_s: tuple[float, ...]
    K_i: tuple[float, ...]
    Gamma: tuple[float, ...]
    squeeze: float = 10.0

    def problems(self, n: int, k0: int, p: int) -> list[str]:
        out = []
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            out.append(f"gamma must be > 0, got {self.gamma}")
        for name, vec, size in (("K_s", self.K_s, n), ("K_i", self.K_i, k0), ("Gamma", self.Gamma, p)):
            if len(vec) != size:
                out.append(f"{name}: expected {size} diagonal entries, got {len(vec)}")
            elif not all(math.isfinite(v) and v > 0 for v in vec):
                out.append(f"{name}: entries must be > 0 (positive definite), got {list(vec)}")
        return out


def desired_internal_force(grasp, pose: ca.SX, squeeze: float) -> ca.SX:
    """f_d_i = squeeze * R o_i / |o_i| (force components), no moment, at payload pose ``pose`` (k0, 1): planar
    R = R(psi), spatial R = R(eta) (ZYX; the moment's generalized components T^T n are then 0 too)."""
    if isinstance(grasp, SpatialGrasp):
        o = np.asarray(grasp.offset, float)
        norm = float(np.linalg.norm(o))
        if norm == 0.0:
            return ca.SX.zeros(6)
        return ca.vertcat(squeeze / norm * ca.mtimes(rotation_zyx(pose[3:]), ca.SX(o)), ca.SX.zeros(3))
    ox, oy = grasp.offset_x, grasp.offset_y
    norm = math.hypot(ox, oy)
    if norm == 0.0:
        return ca.SX.zeros(3)
    c, s = ca.cos(pose[2]), ca.sin(pose[2])
    return squeeze / norm * ca.vertcat(c * ox - s * oy, s * ox + c * oy, 0.0)


@dataclass(frozen=True)
class NullSpace:
    """The null-space term of a redundant arm's joint reference (k_i > k0), added to (4.13):

        qr_dot = J^+ (xd_d - gamma x~) + (I - J^+ J) z,    z = gain (rest - q)

    z is the negative gradient of gain |q - rest|^2 / 2, so the self-motion is damped toward the posture ``rest``
    [rad]; (I - J^+ J) z lies in the null space of J, so J s = x~dot + gamma x~ is unchanged and so is the task
    error's dynamics. ``gain`` [1/s] = 0 is the default behaviour (no null-space term)."""

    gain: float
    rest: tuple[float, ...]

    def problems(self, n: int, k0: int) -> list[str]:
        out = []
        if not (math.isfinite(self.gain) and self.gain >= 0):
            out.append(f"null_space.gain must be a finite rate >= 0 [1/s], got {self.gain}")
        if len(self.rest) != n or not all(math.isfinite(v) for v in self.rest):
            out.append(f"null_space.rest: expected {n} finite joint angles, got {list(self.rest)}")
        if n <= k0:
            out.append(f"null_space: the arm has {n} joints and the task k0 = {k0}: no null space (k_i > k0 needed)")
        return out


def sliding_reference(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gamma: float, K_i, squeeze: float,
                      *, null_space: NullSpace | None = None):
    """Arm ``dm.index``'s reference signals (4.13)-(4.16), shared by the CAC, AFC and HIC: a Function
    (q, qd, t) -> (x_err, s, qr_dot, qr_ddot, coupling = J^T (K_i x~ + f_d), f_d).

    J^+ = J^T (J J^T)^-1 is the inverse of a square J and the minimum-norm right inverse of a redundant one
    (k_i > k0); ``null_space`` adds (I - J^+ J) z to qr_dot (and its rate along qd to qr_ddot)."""
    if trajectory.k0 != dm.payload.k0:
        raise ConfigError(f"trajectory has {trajectory.k0} components, the payload k0 = {dm.payload.k0}")
    q, qd = dm.q, dm.qd
    t = ca.SX.sym("t")
    x_d, xd_d, xdd_d = trajectory.expressions(t)
    x_i, J = dm.nominal(dm.phi, dm.J_phi)
    J_pinv = ca.mtimes(J.T, ca.inv(ca.mtimes(J, J.T)))
    J_pinv_dot = ca.reshape(ca.jtimes(ca.reshape(J_pinv, -1, 1), q, qd), J_pinv.shape[0], J_pinv.shape[1])
    x_err = x_i - x_d
    x_err_dot = ca.mtimes(J, qd) - xd_d
    v = xd_d - gamma * x_err
    qr_dot = ca.mtimes(J_pinv, v)
    qr_ddot = ca.mtimes(J_pinv, xdd_d - gamma * x_err_dot) + ca.mtimes(J_pinv_dot, v)
    if null_space is not None:
        problems = null_space.problems(dm.dof, dm.payload.k0)
        if problems:
            raise ConfigError("; ".join(problems))
    if null_space is not None and null_space.gain > 0:
        z = null_space.gain * (ca.SX(np.asarray(null_space.rest, float)) - q)
        self_motion = ca.mtimes(ca.SX.eye(dm.dof) - ca.mtimes(J_pinv, J), z)
        qr_dot = qr_dot + self_motion
        qr_ddot = qr_ddot + ca.jtimes(self_motion, q, qd)  # self_motion depends on q only
    s = qd - qr_dot
    f_d = desired_internal_force(dm.grasp, x_i, squeeze)
    coupling = ca.mtimes(J.T, ca.mtimes(ca.diag(ca.SX(list(K_i))), x_err) + f_d)
    return ca.Function(f"reference_arm{dm.index + 1}", [q, qd, t], [x_err, s, qr_dot, qr_ddot, coupling, f_d],
                       ["q", "qd", "t"], ["x_err", "s", "qr_dot", "qr_ddot", "coupling", "f_d"])


def cac_law(dm: DecentralizedModel, trajectory: ExponentialTrajectory, gains: CACGains, c_value, dt: float,
            *, unknown: tuple[str, ...] = ("payload.mass",), adapt: bool = True,
            model_scale: float = 1.0, null_space: NullSpace | None = None) -> tuple[ca.Function, tuple]:
    """Arm ``dm.index``'s CAC law as a Function (q, qd, t, phi_hat) -> (tau, phi_hat_next, log).

    ``model_scale`` scales the controller's model, Y phi = model_scale (D qr_ddot + C qr_dot + G + friction):
    1 for the CAC of Sec. 4.3, 0.5 for the HIC's partial model D* = 0.5 D, C* = 0.5 C, G* = 0.5 G (7.6)-(7.7).
    """
    reg = regressor(dm, unknown)
    problems = gains.problems(dm.dof, dm.payload.k0, len(unknown))
    if problems:
        raise ConfigError("CAC gains: " + "; ".join(problems))
    q, qd = dm.q, dm.qd
    t = ca.SX.sym("t")
    phi_hat = ca.SX.sym("phi_hat", len(unknown))
    x_err, s, qr_dot, qr_ddot, coupling, f_d = sliding_reference(dm, trajectory, gains.gamma, gains.K_i,
                                                                 gains.squeeze, null_space=null_space)(q, qd, t)
    c = ca.SX(np.asarray(c_value, float))
    Y, Y_known = reg.function()(q, qd, qr_dot, qr_ddot, c)
    Y, Y_known = model_scale * Y, model_scale * Y_known
    K_s = ca.diag(ca.SX(gains.K_s))
    tau = ca.mtimes(Y, phi_hat) + Y_known - ca.mtimes(K_s, s) - coupling                          # (4.19)
    rate = -ca.mtimes(ca.diag(ca.SX([1.0 / g for g in gains.Gamma])), ca.mtimes(Y.T, s))            # (4.20)
    phi_next = phi_hat + dt * rate if adapt else phi_hat
    log = ca.vertcat(x_err, s, phi_hat, f_d)
    name = f"cac_arm{dm.index + 1}"
    fn = ca.Function(name, [q, qd, t, phi_hat], [tau, phi_next, log], ["q", "qd", "t", "state"],
                     ["tau", "state_next", "log"])
    return fn, CAC_SIGNALS(dm, len(unknown))


def CAC_SIGNALS(dm: DecentralizedModel, p: int) -> tuple:
    """The CAC's log layout: (name, size, unit)."""
    desc = dm.payload.description
    return (("x_err_view", dm.payload.k0, desc.pose_units), ("s", dm.dof, "rad/s"), ("phi_hat", p, "kg"),
            ("f_d", dm.payload.k0, desc.wrench_units))


def cac_controller(model: CooperativeModel, trajectory: ExponentialTrajectory, gains: CACGains, dt: float, *,
                   unknown: tuple[str, ...] = ("payload.mass",), phi0: float = 0.0,
                   adapt: bool = True, null_space=None) -> DecentralizedController:
    """The CAC for every arm (``gains``, or a tuple of per-arm gains), phi^(0) = ``phi0`` (the thesis: 0);
    ``null_space``: None, a :class:`NullSpace` for every arm, or a tuple with one (or None) per arm."""
    laws, logs = [], []
    arm_gains = per_arm(gains, model.m)
    null_spaces = null_space if isinstance(null_space, tuple) else (null_space,) * model.m
    if len(null_spaces) != model.m:
        raise ConfigError(f"null_space: expected one entry per arm ({model.m}), got {len(null_spaces)}")
    check_theorem_conditions([g.gamma for g in arm_gains], [g.K_s for g in arm_gains])
    for dm, c_i, g, ns in zip(model.arms, model.description.load_distribution, arm_gains, null_spaces):
        fn, signals = cac_law(dm, trajectory, g, c_i, dt, unknown=unknown, adapt=adapt, null_space=ns)
        laws.append(fn)
        logs.append(signals)
    config = {"controller": "cac", "gains": [asdict(g) for g in arm_gains], "unknown": list(unknown), "phi0": phi0,
              "adapt": adapt, **({"null_space": [asdict(ns) if ns else None for ns in null_spaces]}
                                 if any(null_spaces) else {}),
              "dt": dt, "tau_d_hat": 0.0}
    return DecentralizedController("cac" if adapt else "cac_frozen", tuple(laws),
                                   tuple(np.full(len(unknown), phi0) for _ in laws), tuple(logs), dt, config)
