"""The payload: a rigid body in task coordinates, and the grasps that tie each arm's end effector to it.

Payload dynamics (3.5), in its pose coordinates x (k0 of them)::

    M0(x) xdd + Q0(x, xd) xd + W0(x) = F0 = -sum_i F_ce_i

**Planar** (``kind="planar"``, k0 = 3): x = (x, y, psi) [m, m, rad], M0 = diag(m, m, m rho^2) (rho: radius of
gyration about the centre of mass), Q0 = 0 and W0 = -m (g_x, g_y, 0).

**Spatial** (``kind="spatial"``, k0 = 6): x = (p, eta), p the centre of mass [m] and eta = (roll, pitch, yaw)
[rad] the ZYX Euler angles of the payload frame, R(eta) = Rz(yaw) Ry(pitch) Rx(roll) (the chart the spatial
arms' end-effector pose already uses, :func:`coopsym.symbolic.kinematics.zyx_euler`). The angular velocity in the
world frame is

    omega = T(eta) eta_dot,   T = [[c_y c_p, -s_y, 0], [s_y c_p, c_y, 0], [-s_p, 0, 1]],   det T = cos(pitch),

so the chart is singular only at pitch = +-90 deg (and angles are read with atan2, so roll and yaw jump at
+-180 deg): a trajectory must keep |pitch| < 90 deg and |roll|, |yaw| < 180 deg, which a payload carried near
level does with a wide margin. Euler angles were chosen over a rotation vector about a reference attitude
because the arm pose (and with it ``solve_ik``) already uses them, and because pose errors are then plain
differences of the coordinates (what (4.13) and the coupling term K_i x~ assume). With I_c the inertia about
the centre of mass in the payload frame (principal axes: I_c = m diag(rho_x^2, rho_y^2, rho_z^2)) and
E(eta) = R^T T the map to the body angular velocity,

    M0 = blockdiag(m I3, E^T I_c E)            (= T^T R I_c R^T T, the world-frame inertia pulled back)
    Q0 = (M0dot + d(M0 xd)/dx - d(M0 xd)/dx^T) / 2     (Christoffel symbols of T0 = xd^T M0 xd / 2)
    W0 = (-m g, 0)

so 2 Q0 - M0dot is skew-symmetric by construction, and M0 xdd + Q0 xd is [m pdd; T^T (I_w omegadot +
omega x I_w omega)] (Newton-Euler, I_w = R I_c R^T): the generalized force on the angles is T^T n for the world
moment n. Contact wrenches F_ce and internal wrenches f_i are in these generalized coordinates: (force; T^T
moment), both at the centre of mass.

A grasp fixes arm i's end-effector frame in the payload frame. Planar (:class:`Grasp`): offset (o_x, o_y) [m] of
the grasp point from the centre of mass and the end effector's orientation o_psi relative to the payload [rad].
Spatial (:class:`SpatialGrasp`): offset o (3-vector, payload frame) and relative orientation R_g (roll-pitch-yaw
``rpy``), so that R_ee = R(eta) R_g and p_ee = p + R(eta) o. With it, the payload pose seen through arm i's
kinematics is phi_i(q_i) (3.1), and the grasp map J_ce_i(x) (3.6) = d(end-effector pose)/d(payload pose) maps
payload velocities to end-effector pose rates, so that J_e_i = J_ce_i J_phi_i (J_e the arm's analytic Jacobian).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ModelError
from . import kinematics as kin
from .parameters import ParameterBuilder, ParameterSet

PAYLOAD_KINDS = ("planar", "spatial")


def _finite_positive(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


@dataclass(frozen=True)
class PayloadDescription:
    """A rigid payload: ``mass`` [kg], ``inertia`` about its centre of mass [kg m^2], ``gravity`` [m/s^2].

    ``inertia``: one number (planar: about the plane's normal) or, for ``kind="spatial"``, the three principal
    moments (I_xx, I_yy, I_zz) about the payload frame's axes (they must satisfy the triangle inequalities).
    """

    mass: float
    inertia: float | tuple[float, float, float]
    kind: str = "planar"
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "payload"

    def __post_init__(self) -> None:
        problems = []
        if self.kind not in PAYLOAD_KINDS:
            problems.append(f"payload.kind: expected one of {', '.join(PAYLOAD_KINDS)}, got {self.kind!r}")
        if not _finite_positive(self.mass):
            problems.append(f"payload.mass: must be a finite number > 0, got {self.mass!r}")
        if self.kind == "spatial":
            inertia = self.inertia
            if isinstance(inertia, (list, tuple)) and len(inertia) == 3 and all(_finite_positive(v) for v in inertia):
                object.__setattr__(self, "inertia", tuple(float(v) for v in inertia))
                a, b, c = self.inertia
                if a + b < c or b + c < a or a + c < b:
                    problems.append(f"payload.inertia: principal moments must satisfy the triangle inequalities "
                                    f"(I_xx + I_yy >= I_zz, ...), got {list(self.inertia)}")
            else:
                problems.append(f"payload.inertia: a spatial payload needs 3 principal moments > 0 "
                                f"[I_xx, I_yy, I_zz] (kg m^2), got {inertia!r}")
        elif not _finite_positive(self.inertia):
            problems.append(f"payload.inertia: must be a finite number > 0, got {self.inertia!r}")
        if len(self.gravity) != 3 or not all(math.isfinite(g) for g in self.gravity):
            problems.append(f"payload.gravity: expected 3 finite numbers, got {self.gravity!r}")
        if problems:
            raise ModelError(problems, context="payload description")

    @property
    def k0(self) -> int:
        return 6 if self.kind == "spatial" else 3

    @property
    def pose_units(self) -> str:
        return "m, m, m, rad, rad, rad" if self.kind == "spatial" else "m, m, rad"

    @property
    def pose_components(self) -> tuple[str, ...]:
        """Names of the pose coordinates, in order (the components of x, x_d, x_err)."""
        return ("x", "y", "z", "roll", "pitch", "yaw") if self.kind == "spatial" else ("x", "y", "psi")

    @property
    def wrench_components(self) -> tuple[str, ...]:
        """Names of the generalized forces on the pose coordinates, in order (components of F_ce, f, f_err)."""
        return ("fx", "fy", "fz", "m_roll", "m_pitch", "m_yaw") if self.kind == "spatial" else ("fx", "fy", "m_psi")

    @property
    def wrench_units(self) -> str:
        """Units of generalized forces on the pose coordinates (spatial: force, then T^T times a moment)."""
        return "N, N, N, N m, N m, N m" if self.kind == "spatial" else "N, N, N m"

    @property
    def radius_of_gyration(self) -> float | tuple[float, float, float]:
        if self.kind == "spatial":
            return tuple(math.sqrt(i / self.mass) for i in self.inertia)
        return math.sqrt(self.inertia / self.mass)


@dataclass(frozen=True)
class Grasp:
    """Where arm i holds the payload: grasp point (offset_x, offset_y) [m] in the payload frame and the
    end effector's orientation relative to the payload, ``angle`` [rad]."""

    offset_x: float
    offset_y: float = 0.0
    angle: float = 0.0


@dataclass(frozen=True)
class SpatialGrasp:
    """A grasp of a spatial payload: grasp point ``offset`` [m] in the payload frame and the end-effector
    frame's orientation relative to the payload frame, ``rpy`` [rad] (R_g = Rz(yaw) Ry(pitch) Rx(roll))."""

    offset: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        problems = []
        for key in ("offset", "rpy"):
            value = getattr(self, key)
            try:
                vec = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                vec = ()
            if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
                problems.append(f"grasp.{key}: expected 3 finite numbers, got {value!r}")
            else:
                object.__setattr__(self, key, vec)
        if problems:
            raise ModelError(problems, context="spatial grasp")

    @property
    def rotation(self) -> np.ndarray:
        """R_g, the end-effector frame's orientation in the payload frame."""
        return kin.rpy_matrix(self.rpy)


@dataclass(frozen=True)
class PayloadModel:
    """Symbolic payload dynamics. ``x``, ``xd``: SX (k0, 1); ``M0``, ``Q0``: SX (k0, k0); ``W0``: SX (k0, 1).

    Parameters (``params``): ``payload.mass`` and ``payload.gyration`` (planar: radius of gyration rho [m]) or
    ``payload.gyration_x``, ``_y``, ``_z`` (spatial: about the principal axes); the inertia m rho^2 scales with the
    mass, so an unknown mass makes the inertia unknown too, and both stay linear in it.
    """

    description: PayloadDescription
    x: ca.SX
    xd: ca.SX
    params: ParameterSet
    M0: ca.SX
    Q0: ca.SX
    W0: ca.SX
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def k0(self) -> int:
        return self.x.shape[0]


def rotation_zyx(eta) -> ca.SX:
    """R(eta) = Rz(yaw) Ry(pitch) Rx(roll) for eta = (roll, pitch, yaw), SX (3, 3)."""
    r, p, y = eta[0], eta[1], eta[2]
    return ca.mtimes(kin.axis_rotation((0, 0, 1), y), ca.mtimes(kin.axis_rotation((0, 1, 0), p),
                                                                kin.axis_rotation((1, 0, 0), r)))


def angular_velocity_map(eta) -> ca.SX:
    """T(eta) with omega_world = T(eta) eta_dot (see the module docstring; det T = cos(pitch)), SX (3, 3)."""
    p, y = eta[1], eta[2]
    cp, sp, cy, sy = ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    return ca.vertcat(ca.horzcat(cy * cp, -sy, 0), ca.horzcat(sy * cp, cy, 0), ca.horzcat(-sp, 0, 1))


def derive_payload(desc: PayloadDescription) -> PayloadModel:
    """The payload's M0, Q0, W0 (see the module docstring for both kinds)."""
    builder = ParameterBuilder()
    m = builder.add(f"{desc.name}.mass", desc.mass)
    g = np.asarray(desc.gravity, float)
    if desc.kind == "spatial":
        rho = [builder.add(f"{desc.name}.gyration_{a}", r) for a, r in zip("xyz", desc.radius_of_gyration)]
        x = ca.SX.sym("x", 6)
        xd = ca.SX.sym("xd", 6)
        eta = x[3:]
        E = ca.mtimes(rotation_zyx(eta).T, angular_velocity_map(eta))  # body angular velocity = E eta_dot
        I_c = ca.diag(ca.vertcat(*[m * r**2 for r in rho]))
        M0 = ca.diagcat(m * ca.SX.eye(3), ca.mtimes(E.T, ca.mtimes(I_c, E)))
        M0_dot = kin.time_derivative(M0, x, xd)
        dMxd = ca.jacobian(ca.mtimes(M0, xd), x)
        Q0 = 0.5 * (M0_dot + dMxd - dMxd.T)
        W0 = ca.vertcat(-m * ca.SX(g), ca.SX.zeros(3))
        return PayloadModel(desc, x, xd, builder.build(), M0, Q0, W0)
    rho = builder.add(f"{desc.name}.gyration", desc.radius_of_gyration)
    x = ca.SX.sym("x", 3)
    xd = ca.SX.sym("xd", 3)
    M0 = ca.diag(ca.vertcat(m, m, m * rho**2))
    Q0 = ca.SX.zeros(3, 3)
    W0 = -m * ca.SX(np.array([g[0], g[1], 0.0]))
    return PayloadModel(desc, x, xd, builder.build(), M0, Q0, W0)


def _check_grasp(grasp, payload_pose) -> None:
    spatial = isinstance(grasp, SpatialGrasp)
    k0 = payload_pose.shape[0] if hasattr(payload_pose, "shape") else len(payload_pose)
    if (k0 == 6) != spatial:
        raise ModelError(f"a {'spatial' if spatial else 'planar'} grasp ({type(grasp).__name__}) needs a "
                         f"{'6' if spatial else '3'}-coordinate payload pose, got {k0}; use SpatialGrasp with a "
                         f"spatial payload and Grasp with a planar one", context="grasp")


def grasp_pose_map(grasp: Grasp | SpatialGrasp, payload_pose: ca.SX) -> ca.SX:
    """End-effector pose of a grasp when the payload is at ``payload_pose`` (rigid grasp): planar (x_e, y_e,
    psi_e); spatial (p_e, roll_e, pitch_e, yaw_e), the arm's pose coordinates."""
    _check_grasp(grasp, payload_pose)
    if isinstance(grasp, SpatialGrasp):
        R0 = rotation_zyx(payload_pose[3:])
        R_ee = ca.mtimes(R0, ca.SX(grasp.rotation))
        return ca.vertcat(payload_pose[:3] + ca.mtimes(R0, ca.SX(np.asarray(grasp.offset))), kin.zyx_euler(R_ee))
    x, y, psi = payload_pose[0], payload_pose[1], payload_pose[2]
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(x + c * grasp.offset_x - s * grasp.offset_y, y + s * grasp.offset_x + c * grasp.offset_y,
                      psi + grasp.angle)


def payload_pose_from_end_effector(grasp: Grasp, ee_pose: ca.SX) -> ca.SX:
    """phi: the payload pose implied by a planar end-effector pose (the inverse of :func:`grasp_pose_map`)."""
    psi = ee_pose[2] - grasp.angle
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ee_pose[0] - (c * grasp.offset_x - s * grasp.offset_y),
                      ee_pose[1] - (s * grasp.offset_x + c * grasp.offset_y), psi)


def payload_pose_from_frame(grasp: SpatialGrasp, ee_frame: ca.SX) -> ca.SX:
    """phi (3.1) for a spatial grasp: the payload pose (p, roll, pitch, yaw) implied by the end-effector frame
    (4x4), R0 = R_ee R_g^T, p = p_ee - R0 o. Read from the rotation matrix, so it never sees the end-effector
    chart's own singularity."""
    R0 = ca.mtimes(ee_frame[:3, :3], ca.SX(grasp.rotation.T))
    return ca.vertcat(ee_frame[:3, 3] - ca.mtimes(R0, ca.SX(np.asarray(grasp.offset))), kin.zyx_euler(R0))


def grasp_map(grasp: Grasp | SpatialGrasp, payload_pose: ca.SX) -> ca.SX:
    """J_ce(x) = d(end-effector pose) / d(payload pose), SX (k0, k0)."""
    return ca.jacobian(grasp_pose_map(grasp, payload_pose), payload_pose)


def wrench_from_generalized(F, payload_pose) -> np.ndarray:
    """Physical wrench (force [N], world moment about the centre of mass [N m]) of generalized forces ``F`` of a
    spatial payload, (..., 6), at attitude ``payload_pose[..., 3:]``: n = T(eta)^-T F_eta (numpy)."""
    F = np.asarray(F, float)
    eta = np.broadcast_to(np.asarray(payload_pose, float), F.shape)[..., 3:]
    p, y = eta[..., 1], eta[..., 2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    zero, one = np.zeros_like(p), np.ones_like(p)
    T = np.stack([np.stack([cy * cp, -sy, zero], -1), np.stack([sy * cp, cy, zero], -1),
                  np.stack([-sp, zero, one], -1)], -2)
    n = np.linalg.solve(np.swapaxes(T, -1, -2), F[..., 3:, None])[..., 0]
    return np.concatenate([F[..., :3], n], axis=-1)


def grasp_points_function(grasps, kind: str) -> ca.Function:
    """``grasp_points``: payload pose (k0,) -> the grasp points' positions in the world, (3, len(grasps)) [m]
    (planar points at z = 0); with the payload's centre, what a drawing of the payload needs."""
    k0 = 6 if kind == "spatial" else 3
    pose = ca.SX.sym("x", k0)
    cols = []
    for g in grasps:
        e = grasp_pose_map(g, pose)
        cols.append(e[:3] if kind == "spatial" else ca.vertcat(e[0], e[1], 0))
    return ca.Function("grasp_points", [pose], [ca.horzcat(*cols)], ["x"], ["points"])
