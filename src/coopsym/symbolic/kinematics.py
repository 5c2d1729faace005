"""Kinematics of serial chains in CasADi SX: homogeneous transforms, Jacobians and their time derivatives.

All frames are 4x4 homogeneous transforms in the world frame. The geometric Jacobian ``J`` (shape (6, n)) maps
qd to the end-effector twist ``[v; omega]`` (linear velocity of the frame origin, then angular velocity, both in
world coordinates). Time derivatives are directional derivatives along qd (``jtimes``), so
``Jdot = d/dt J(q(t))`` for ``q' = qd``.
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation of fixed-axis roll-pitch-yaw angles: R = Rz(yaw) Ry(pitch) Rx(roll) (URDF convention)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _clean(matrix: np.ndarray, tol: float = 1e-15) -> np.ndarray:
    """Zero entries that are round-off (cos(pi/2) = 6e-17), so SX folds them away as structural zeros."""
    out = np.array(matrix, dtype=float)
    out[np.abs(out) < tol] = 0.0
    return out


# Rotation entries within this of 0 or +-1 are taken as exactly that (:func:`snap_rotation`). URDFs write pi/2 and
# pi to 11-12 digits (1.57079632679, 3.14159265359: entries of 4.9e-12 and 2.1e-13 where the rotation has a
# structural zero), and those leftovers keep every product with them alive in the generated code (Kinova's M: 950
# instructions, 548 snapped). 1e-9 is 200x the largest such leftover in example-robot-data and 10x below the
# 1e-8 relative agreement benchmarks/pinocchio_cpp.py demands against Pinocchio, which keeps the URDF's values;
# a rotation perturbed by at most ~1e-9 rad changes M, C, G by at most ~1e-9 relative. Angles meant to be off a
# quarter turn by more (SO-101's pi written as 3.14159: 2.7e-6) are kept as written.
SNAP_TOL = 1e-9


def snap_rotation(matrix: np.ndarray, tol: float | None = None) -> np.ndarray:
    """``matrix`` (a rotation) with entries within ``tol`` (default :data:`SNAP_TOL`, read at call time) of 0 set to
    0, and then an entry within ``tol`` of +-1 whose row and column are otherwise 0 set to +-1, provided the result
    is still a rotation to within ``4 tol``; otherwise, and with ``tol = 0``, only round-off below 1e-15 is
    cleared (as :func:`_clean`)."""
    tol = SNAP_TOL if tol is None else tol
    out = np.array(matrix, dtype=float)
    out[np.abs(out) < max(tol, 1e-15)] = 0.0
    for i, j in zip(*np.nonzero(np.abs(np.abs(out) - 1.0) < tol)):
        if np.count_nonzero(out[i, :]) == 1 and np.count_nonzero(out[:, j]) == 1:
            out[i, j] = np.sign(out[i, j])
    if np.max(np.abs(out @ out.T - np.eye(3))) > 4 * tol or abs(np.linalg.det(out) - 1.0) > 4 * tol:
        return _clean(matrix)
    return out


_BOTTOM_ROW = ca.SX(ca.DM([[0.0, 0.0, 0.0, 1.0]]))


def transform(rotation: ca.SX | np.ndarray, translation: ca.SX | np.ndarray) -> ca.SX:
    """The homogeneous transform [[R, p], [0, 1]]."""
    return ca.vertcat(ca.horzcat(ca.SX(rotation), ca.SX(translation)), _BOTTOM_ROW)


def skew(v: ca.SX) -> ca.SX:
    """[v]x, the cross-product matrix: skew(a) @ b = a x b."""
    return ca.skew(v)


def axis_rotation(axis: Sequence[float], angle: ca.SX) -> ca.SX:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues' formula, axis numeric so zeros fold)."""
    u = np.asarray(axis, float)
    u = u / np.linalg.norm(u)
    axis_index = np.flatnonzero(u)
    if axis_index.size == 1:  # a coordinate axis: the plain rotation matrix, without Rodrigues' 1 - (1 - cos)
        k = int(axis_index[0])
        c, s = ca.cos(angle), ca.sin(angle) * float(np.sign(u[k]))
        i, j = (k + 1) % 3, (k + 2) % 3
        R = ca.SX.eye(3)
        R[i, i], R[j, j], R[i, j], R[j, i] = c, c, -s, s
        return R
    K = _clean(np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]]))
    K2 = _clean(K @ K)
    return ca.SX(np.eye(3)) + ca.sin(angle) * ca.SX(K) + (1 - ca.cos(angle)) * ca.SX(K2)


def time_derivative(expr: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """d/dt expr(q(t)) with q' = qd, for a matrix or vector expression (``jtimes`` column by column)."""
    n_rows, n_cols = expr.shape
    flat = ca.reshape(expr, n_rows * n_cols, 1)
    return ca.reshape(ca.jtimes(flat, q, qd), n_rows, n_cols)


def zyx_euler(rotation: ca.SX) -> ca.SX:
    """Roll-pitch-yaw (fixed-axis XYZ, i.e. R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix.

    Singular at pitch = +-pi/2; used only as the analytic orientation of spatial arms.
    """
    roll = ca.atan2(rotation[2, 1], rotation[2, 2])
    pitch = ca.atan2(-rotation[2, 0], ca.sqrt(rotation[2, 1] ** 2 + rotation[2, 2] ** 2))
    yaw = ca.atan2(rotation[1, 0], rotation[0, 0])
    return ca.vertcat(roll, pitch, yaw)


def rotation_log_error(r_a: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """Axis-angle vector of R_a R_b^T (numeric), for comparing orientations in finite-difference checks."""
    r = r_a @ r_b.T
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-12:
        return 0.5 * w
    return angle / (2.0 * np.sin(angle)) * w
