"""The payload: a rigid body in task coordinates, and the grasps that tie each arm's end effector to it.

Payload dynamics (3.5), in its pose coordinates x (k0 of them)::

    M0(x) xdd + Q0(x, xd) xd + W0(x) = F0 = -sum_i F_ce_i

A planar payload has x = (x, y, psi) [m, m, rad], M0 = diag(m, m, m rho^2) (rho: radius of gyration about the
centre of mass), Q0 = 0 and W0 = -m (g_x, g_y, 0). The interfaces carry k0 = len(x) and never assume 3, so a
spatial payload (position plus an orientation chart) slots in with its own M0, Q0, W0.

A grasp fixes arm i's end-effector pose in the payload frame: planar offset (o_x, o_y) [m] of the grasp point
from the centre of mass and the end effector's orientation o_psi relative to the payload [rad]. With it, the
payload pose seen through arm i's kinematics is phi_i(q_i) (3.1), and the grasp map J_ce_i(x) (3.6) maps payload
velocities to end-effector velocities, so that J_e_i = J_ce_i J_phi_i.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ModelError
from .parameters import ParameterBuilder, ParameterSet

PAYLOAD_KINDS = ("planar",)


@dataclass(frozen=True)
class PayloadDescription:
    """A rigid payload: ``mass`` [kg], ``inertia`` about its centre of mass [kg m^2], ``gravity`` [m/s^2]."""

    mass: float
    inertia: float
    kind: str = "planar"
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "payload"

    def __post_init__(self) -> None:
        problems = []
        if self.kind not in PAYLOAD_KINDS:
            problems.append(f"payload.kind: expected one of {', '.join(PAYLOAD_KINDS)}, got {self.kind!r}")
        for key in ("mass", "inertia"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                problems.append(f"payload.{key}: must be a finite number > 0, got {v!r}")
        if len(self.gravity) != 3 or not all(math.isfinite(g) for g in self.gravity):
            problems.append(f"payload.gravity: expected 3 finite numbers, got {self.gravity!r}")
        if problems:
            raise ModelError(problems, context="payload description")

    @property
    def k0(self) -> int:
        return 3

    @property
    def radius_of_gyration(self) -> float:
        return math.sqrt(self.inertia / self.mass)


@dataclass(frozen=True)
class Grasp:
    """Where arm i holds the payload: grasp point (offset_x, offset_y) [m] in the payload frame and the
    end effector's orientation relative to the payload, ``angle`` [rad]."""

    offset_x: float
    offset_y: float = 0.0
    angle: float = 0.0


@dataclass(frozen=True)
class PayloadModel:
    """Symbolic payload dynamics. ``x``, ``xd``: SX (k0, 1); ``M0``, ``Q0``: SX (k0, k0); ``W0``: SX (k0, 1).

    Parameters (``params``): ``payload.mass`` and ``payload.gyration`` (radius of gyration rho [m]); the inertia
    m rho^2 scales with the mass, so an unknown mass makes the inertia unknown too, and both stay linear in it.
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


def derive_payload(desc: PayloadDescription) -> PayloadModel:
    """The payload's M0, Q0, W0 (planar: constant M0, Q0 = 0, W0 from gravity in the plane)."""
    builder = ParameterBuilder()
    m = builder.add(f"{desc.name}.mass", desc.mass)
    rho = builder.add(f"{desc.name}.gyration", desc.radius_of_gyration)
    x = ca.SX.sym("x", 3)
    xd = ca.SX.sym("xd", 3)
    M0 = ca.diag(ca.vertcat(m, m, m * rho**2))
    Q0 = ca.SX.zeros(3, 3)
    g = np.asarray(desc.gravity, float)
    W0 = -m * ca.SX(np.array([g[0], g[1], 0.0]))
    return PayloadModel(desc, x, xd, builder.build(), M0, Q0, W0)


def grasp_pose_map(grasp: Grasp, payload_pose: ca.SX) -> ca.SX:
    """End-effector pose (x_e, y_e, psi_e) of a grasp when the payload is at ``payload_pose`` (rigid grasp)."""
    x, y, psi = payload_pose[0], payload_pose[1], payload_pose[2]
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(x + c * grasp.offset_x - s * grasp.offset_y, y + s * grasp.offset_x + c * grasp.offset_y,
                      psi + grasp.angle)


def payload_pose_from_end_effector(grasp: Grasp, ee_pose: ca.SX) -> ca.SX:
    """phi: the payload pose implied by an end-effector pose (the inverse of :func:`grasp_pose_map`)."""
    psi = ee_pose[2] - grasp.angle
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ee_pose[0] - (c * grasp.offset_x - s * grasp.offset_y),
                      ee_pose[1] - (s * grasp.offset_x + c * grasp.offset_y), psi)


def grasp_map(grasp: Grasp, payload_pose: ca.SX) -> ca.SX:
    """J_ce(x) = d(end-effector pose) / d(payload pose), SX (k0, k0)."""
    return ca.jacobian(grasp_pose_map(grasp, payload_pose), payload_pose)
