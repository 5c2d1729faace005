"""What every controller tracks: the desired payload trajectory, the sliding reference built on it, and the
desired internal force.

``ExponentialTrajectory``: each component is ``a + b exp(-t / tau_b) + c exp(-t / tau_c)`` — the form of the
thesis's desired trajectory (Sec. 3.5).

The sliding reference of arm i, shared by the CAC, AFC and HIC, with its own view of the payload x_i = phi_i(q_i),
J = J_phi_i, J^+ = J^T (J J^T)^-1:

    x~ = x_i - x_d,  x~dot = J qd - xd_d
    qr_dot  = J^+ (xd_d - gamma x~)                                                                 (4.13)
    qr_ddot = J^+ (xdd_d - gamma x~dot) + (d/dt J^+) (xd_d - gamma x~)                                (4.15)
    s = qd - qr_dot                                                                                  (4.16)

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
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..symbolic.cooperative import DecentralizedModel
from ..symbolic.payload import SpatialGrasp, rotation_zyx


@dataclass(frozen=True)
class ExponentialTrajectory:
    """Components ``(a, b, tau_b, c, tau_c)``: x_d = a + b e^(-t/tau_b) + c e^(-t/tau_c)."""

    components: tuple[tuple[float, float, float, float, float], ...]

    @property
    def k0(self) -> int:
        return len(self.components)

    def expressions(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(x_d, xd_d, xdd_d) as SX (k0, 1) in the symbol ``t``."""
        x = ca.vertcat(*[a + b * ca.exp(-t / tb) + c * ca.exp(-t / tc) for a, b, tb, c, tc in self.components])
        xd = ca.jacobian(x, t)
        return x, xd, ca.jacobian(xd, t)

    def __call__(self, t: float) -> np.ndarray:
        """x_d(t), numerically."""
        return np.array([a + b * math.exp(-t / tb) + c * math.exp(-t / tc) for a, b, tb, c, tc in self.components])

    def velocity(self, t: float) -> np.ndarray:
        return np.array([-b / tb * math.exp(-t / tb) - c / tc * math.exp(-t / tc)
                         for a, b, tb, c, tc in self.components])


FD_FRAMES = ("grasp_line", "world_x")  # the readings of "on the line connecting the two end-effectors"


def desired_internal_force(grasp, pose: ca.SX, squeeze: float, frame: str = "grasp_line",
                           angle: float = 0.0) -> ca.SX:
    """f_d_i = squeeze * R o_i / |o_i| (force components), no moment, at payload pose ``pose`` (k0, 1): planar
    R = R(psi), spatial R = R(eta) (ZYX; the moment's generalized components T^T n are then 0 too).

    ``frame="world_x"`` (planar only): the other reading of the thesis's words, a line fixed in the world,
    f_d_i = squeeze sign(o_x,i) (cos a, sin a, 0) with a = ``angle`` [rad] (0: the world x axis, the line joining
    the grasps at psi = 0), fixed while the payload turns."""
    if frame not in FD_FRAMES:
        raise ConfigError(f"f_d frame: unknown {frame!r}; valid: {', '.join(FD_FRAMES)}")
    if frame == "world_x":
        if isinstance(grasp, SpatialGrasp):
            raise ConfigError("f_d frame 'world_x' is defined for planar payloads only")
        k = squeeze * float(np.sign(grasp.offset_x))
        return ca.SX([k * math.cos(angle), k * math.sin(angle), 0.0])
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
                      *, null_space: NullSpace | None = None, fd_frame: str = "grasp_line", fd_angle: float = 0.0):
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
    f_d = desired_internal_force(dm.grasp, x_i, squeeze, fd_frame, fd_angle)
    coupling = ca.mtimes(J.T, ca.mtimes(ca.diag(ca.SX(list(K_i))), x_err) + f_d)
    return ca.Function(f"reference_arm{dm.index + 1}", [q, qd, t], [x_err, s, qr_dot, qr_ddot, coupling, f_d],
                       ["q", "qd", "t"], ["x_err", "s", "qr_dot", "qr_ddot", "coupling", "f_d"])
