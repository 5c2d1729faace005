"""One pass over a serial chain's links, shared by the Lagrangian and the recursive derivations.

The pass names every parameter (in one order, so both routes share one :class:`ParameterSet`), builds each
link's world frame ``(R_k, p_k)`` and angular-velocity Jacobian, and each link's transform relative to its parent
``(E_k, r_k)`` with its body ``(m, h = m c, I_o)`` for the recursive algorithms. Conventions are those of
:mod:`coopsym.symbolic.bodies`: link k's frame is link k-1's composed with ``joint.origin`` (translation, then
rotation), then the joint's motion about (along) its axis.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import kinematics as kin
from .bodies import ArmDescription, Link
from .parameters import ParameterBuilder
from .rnea import ChainLink, RecursiveChain

# Pinocchio's order of the ten barycentric parameters of a body: m, m*c, inertia about the frame origin.
BARYCENTRIC_SUFFIXES = ("m", "mcx", "mcy", "mcz", "Ioxx", "Ioxy", "Ioyy", "Ioxz", "Ioyz", "Iozz")


def link_is_planar(desc: ArmDescription, upto: int) -> bool:
    """True when every rotation up to link ``upto`` is about the world z axis (so omega = (0, 0, w_z))."""
    if desc.base.rpy[0] != 0.0 or desc.base.rpy[1] != 0.0:
        return False
    for link in desc.links[: upto + 1]:
        j = link.joint
        if j.origin.rpy[0] != 0.0 or j.origin.rpy[1] != 0.0:
            return False
        if j.type == "revolute":
            a = np.asarray(j.axis, float)
            if abs(a[0]) > 0 or abs(a[1]) > 0:
                return False
    return True


def origin_parts(prefix: str, origin, builder: ParameterBuilder, zeros_symbolic: bool) -> tuple[ca.SX, ca.SX | None]:
    """(xyz as SX (3, 1), its named symbols; the rotation as SX (3, 3) or None when it is the identity). The
    rotation's entries within :data:`kinematics.SNAP_TOL` of 0 or +-1 are made exact (:func:`kinematics.snap_rotation`),
    so a quarter turn written to 11 digits folds like one written exactly."""
    xyz = builder.vec3(f"{prefix}.origin_", origin.xyz, zeros_symbolic=zeros_symbolic)
    rot = ca.SX(kin.snap_rotation(kin.rpy_matrix(origin.rpy))) if any(origin.rpy) else None
    return xyz, rot


def compose(R: ca.SX, p: ca.SX, xyz: ca.SX, rot: ca.SX | None) -> tuple[ca.SX, ca.SX]:
    """(R, p) composed with a fixed transform (translation ``xyz``, then rotation ``rot``)."""
    p = p + ca.mtimes(R, xyz)
    return (R if rot is None else ca.mtimes(R, rot)), p


def barycentric(link: Link, builder: ParameterBuilder, inertial: str,
                zeros_symbolic: bool) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(m, m*c (3x1), inertia about the link-frame origin (3x3)) as SX, in the chosen parameterization."""
    if inertial == "barycentric":
        c = np.asarray(link.com, float)
        m = float(link.mass)
        i_o = link.inertia.about_com(m, c) + m * (c @ c * np.eye(3) - np.outer(c, c))
        vals = [m, *(m * c), i_o[0, 0], i_o[0, 1], i_o[1, 1], i_o[0, 2], i_o[1, 2], i_o[2, 2]]
        s = [builder.add(f"{link.name}.{suffix}", v) for suffix, v in zip(BARYCENTRIC_SUFFIXES, vals)]
        mc = ca.vertcat(s[1], s[2], s[3])
        inertia_o = ca.vertcat(ca.horzcat(s[4], s[5], s[7]), ca.horzcat(s[5], s[6], s[8]),
                               ca.horzcat(s[7], s[8], s[9]))
        return s[0], mc, inertia_o
    m = builder.add(f"{link.name}.mass", link.mass)
    c = builder.vec3(f"{link.name}.com_", link.com, zeros_symbolic=zeros_symbolic)
    inertia = link.inertia
    if inertia.planar:
        izz = builder.add(f"{link.name}.izz", inertia.izz)
        tensor = ca.SX.zeros(3, 3)
        tensor[2, 2] = izz
    else:
        e = {n: builder.add(f"{link.name}.{n}", getattr(inertia, n)) for n in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        tensor = ca.vertcat(ca.horzcat(e["ixx"], e["ixy"], e["ixz"]), ca.horzcat(e["ixy"], e["iyy"], e["iyz"]),
                            ca.horzcat(e["ixz"], e["iyz"], e["izz"]))
    if inertia.about == "com":  # parallel-axis theorem to the link-frame origin
        tensor = tensor + m * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
    return m, m * c, tensor


@dataclass(frozen=True)
class ChainPass:
    """What one pass over the links gives.

    world : per link (name, R_k (3, 3), p_k (3, 1), angular Jacobian (3, n)), world coordinates;
    bodies : per link (m, m c, I_o), link coordinates;  R_ee, p_ee : the end-effector frame (after the tool);
    recursive : the chain for :mod:`coopsym.symbolic.rnea` (same symbols), or None.
    """

    world: tuple
    bodies: tuple
    R_ee: ca.SX
    p_ee: ca.SX
    recursive: RecursiveChain | None


def chain_pass(desc: ArmDescription, q: ca.SX, builder: ParameterBuilder, *, inertial: str,
               zeros_symbolic: bool, recursive: bool = True) -> ChainPass:
    """World frames, relative transforms and bodies of every link; parameters are named in the builder's order
    base origin, then per link (joint origin, body), then the tool origin. Without ``recursive`` the relative
    transforms are skipped (``recursive`` is then None: the Lagrangian route needs world frames only)."""
    n = desc.dof
    T_map = desc.joint_map_matrix()
    theta = ca.mtimes(ca.SX(T_map), q)
    xyz, rot = origin_parts("base", desc.base, builder, zeros_symbolic)
    R, p = compose(ca.SX.eye(3), ca.SX.zeros(3, 1), xyz, rot)
    R_base = R
    omega_jac = ca.SX.zeros(3, n)  # world angular velocity = omega_jac @ qd
    world, bodies, rec_links = [], [], []
    k_mov = 0
    for link in desc.links:
        j = link.joint
        xyz, rot = origin_parts(j.name, j.origin, builder, zeros_symbolic)
        R, p = compose(R, p, xyz, rot)
        E = ca.SX.eye(3) if rot is None else rot
        r = xyz
        index, joint_rot = None, None
        axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
        if j.movable:
            index = k_mov
            world_axis = ca.mtimes(R, ca.SX(axis))
            if j.type == "revolute":
                omega_jac = omega_jac + ca.mtimes(world_axis, ca.SX(T_map[k_mov: k_mov + 1, :]))
                joint_rot = kin.axis_rotation(axis, theta[k_mov])
                R = ca.mtimes(R, joint_rot)
                if recursive:
                    E = ca.mtimes(E, joint_rot)
            else:
                p = p + world_axis * theta[k_mov]
                if recursive:
                    r = r + ca.mtimes(E, ca.SX(axis)) * theta[k_mov]
            k_mov += 1
        body = barycentric(link, builder, inertial, zeros_symbolic)
        world.append((link.name, R, p, omega_jac))
        bodies.append(body)
        if recursive:
            fixed = None if rot is None else np.array(ca.DM(rot))
            rec_links.append(ChainLink(E, r, j.type, axis, index, body, fixed,
                                       joint_rot if j.type == "revolute" and j.movable else None))
    xyz, rot = origin_parts("tool", desc.tool, builder, zeros_symbolic)
    R_ee, p_ee = compose(R, p, xyz, rot)
    chain = None
    if recursive:
        gravity_base = ca.mtimes(R_base.T, ca.SX(np.asarray(desc.gravity, float)))
        chain = RecursiveChain(tuple(rec_links), T_map, gravity_base)
    return ChainPass(tuple(world), tuple(bodies), R_ee, p_ee, chain)
