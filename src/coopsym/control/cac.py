"""The conventional adaptive controller (CAC) of Sec. 4.3 (after the thesis's ref. [70]), decentralized.

For arm i, with its own view of the payload x_i = phi_i(q_i), J = J_phi_i, J^+ = J^T (J J^T)^-1:

    x~, qr_dot, qr_ddot, s: the sliding reference (4.13)-(4.16) of :func:`coopsym.control.reference.sliding_reference`
    tau = Y(q, qd, qr_dot, qr_ddot, c) phi^ + Y_known - K_s s - J^T (K_i x~ + f_d) - tau_d^            (4.19)
    phi^dot = -Gamma^-1 Y^T s                                                                       (4.20)

Y is derived automatically for the unknown parameters (the payload's mass, hence its inertia); every other
parameter is known at its nominal value and enters through Y_known. tau_d^ = 0: the controller has no model of
the disturbance (Theorem 4.3.1 assumes tau_d^ - tau_d = 0, which then holds only at alpha = 0). The adaptation
law is integrated at the controller's rate by explicit Euler: phi^_{k+1} = phi^_k - dt Gamma^-1 Y^T s.

"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..symbolic.cooperative import CooperativeModel, DecentralizedModel
from ..symbolic.regressor import regressor
from .base import DecentralizedController, check_theorem_conditions, per_arm
from .reference import FD_FRAMES, ExponentialTrajectory, NullSpace, desired_internal_force, sliding_reference  # noqa: F401


@dataclass(frozen=True)
class CACGains:
    """gamma [1/s]; K_s, K_i diagonals; Gamma (diagonal of the adaptation gain matrix); squeeze [N]; the frame of
    f_d (``fd_frame``, see :func:`~coopsym.control.reference.desired_internal_force`)."""

    gamma: float
    K_s: tuple[float, ...]
    K_i: tuple[float, ...]
    Gamma: tuple[float, ...]
    squeeze: float = 10.0
    fd_frame: str = "grasp_line"
    fd_angle: float = 0.0  # [rad], the world line's angle from x when fd_frame = "world_x"

    def problems(self, n: int, k0: int, p: int) -> list[str]:
        out = []
        if self.fd_frame not in FD_FRAMES:
            out.append(f"fd_frame: unknown {self.fd_frame!r}; valid: {', '.join(FD_FRAMES)}")
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            out.append(f"gamma must be > 0, got {self.gamma}")
        for name, vec, size in (("K_s", self.K_s, n), ("K_i", self.K_i, k0), ("Gamma", self.Gamma, p)):
            if len(vec) != size:
                out.append(f"{name}: expected {size} diagonal entries, got {len(vec)}")
            elif not all(math.isfinite(v) and v > 0 for v in vec):
                out.append(f"{name}: entries must be > 0 (positive definite), got {list(vec)}")
        return out


def _constant(like, values) -> ca.SX | ca.DM:
    """A constant column for an expression of ``like``'s kind (SX laws and MX laws alike)."""
    return ca.SX(list(values)) if isinstance(like, ca.SX) else ca.DM(list(values))


def adaptive_torque(Y, Y_known, phi, K_s, s, coupling):
    """Y phi^ + Y_known - K_s s - J^T (K_i x~ + f_d): the CAC's law (4.19) with tau_d^ = 0, and the HIC's model
    part (7.6) (Y, Y_known then scaled to the partial model)."""
    return ca.mtimes(Y, phi) + Y_known - ca.mtimes(ca.diag(_constant(s, K_s)), s) - coupling


def adaptation_step(phi, Y, s, Gamma, dt: float):
    """phi^ - dt Gamma^-1 Y^T s: the explicit Euler step of (4.20), and of the HIC's (7.7)."""
    return phi - dt * ca.mtimes(ca.diag(_constant(s, [1.0 / g for g in Gamma])), ca.mtimes(Y.T, s))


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
                                                                 gains.squeeze, null_space=null_space,
                                                                 fd_frame=gains.fd_frame,
                                                                 fd_angle=gains.fd_angle)(q, qd, t)
    c = ca.SX(np.asarray(c_value, float))
    Y, Y_known = reg.function()(q, qd, qr_dot, qr_ddot, c)
    Y, Y_known = model_scale * Y, model_scale * Y_known
    tau = adaptive_torque(Y, Y_known, phi_hat, gains.K_s, s, coupling)                               # (4.19)
    phi_next = adaptation_step(phi_hat, Y, s, gains.Gamma, dt) if adapt else phi_hat                 # (4.20)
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
