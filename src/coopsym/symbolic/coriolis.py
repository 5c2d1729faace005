"""The Christoffel-consistent Coriolis matrix C(q, qd) of a serial chain by a recursive algorithm (CasADi SX).

With M = sum_k J_k^T I_k J_k (J_k body k's spatial Jacobian, I_k its spatial inertia, both in one frame), the
matrix

    C = sum_k J_k^T (I_k Jdot_k + B_k J_k),   B_k = (1/2) [ (v_k x*) I_k - I_k (v_k x) + (I_k v_k) xbar ]     (1)

(v_k the body's spatial velocity, (f xbar) u = u x* f) satisfies Mdot = C + C^T, because B_k + B_k^T = Idot_k,
and C qd = h, because B_k v_k = v_k x* I_k v_k: it is the matrix of the Christoffel symbols, the same as the
Lagrangian route's (Echeandia and Wensing 2021; the structure of Pinocchio's computeCoriolisMatrix). Every term of
(1) is covariant, so it is evaluated in each link's own frame, where I_k is constant and the joint axis S_k a
numeric unit motion. Column j of J_k is S_j carried to the body (zero off j's subtree), its rate
Sdot_j = v_j x S_j; on a chain, a and b both support body k exactly when k lies in the subtree of the deeper one,
so with composites over the subtree of i, carried to frame i (I^c_i, B^c_i = sum_{k >= i} B_k)

    C[a, b] = S_a . (I^c_b Sdot_b + B^c_b S_b)                  a <= b (the force at b carried inward to a)  (2)
    C[a, b] = Sdot_b . (I^c_a S_a) + S_b . (B^c_a^T S_a)        a > b  (the forces at a carried inward to b) (3)

B^c is never formed as a 6x6 matrix: (1) splits into a symmetric and a skew part, B_k = (Idot_k + (I_k v_k) xbar)
/ 2, where Idot_k = (v_k x*) I_k - I_k (v_k x) is again of rigid-body form (mass 0, first moment
w x h + m v_lin, rotational part [w] I_o - I_o [w] - [v_lin][h] - [h][v_lin]) and a congruence takes f xbar to
(X^* f) xbar. So the composites are two rigid-body inertias (I^c, Idot^c) carried to the parent by the 3x3-block
formula of :func:`rnea.inertia_to_parent`, and one force, the subtree's momentum p^c = sum I_k v_k:
B^c S = (Idot^c S + S x* p^c) / 2 and B^c^T S = (Idot^c S - S x* p^c) / 2.
"""
from __future__ import annotations

import casadi as ca

from . import spatial as sp
from .rnea import inertia_to_parent


def _skew(a: ca.SX) -> ca.SX:
    return ca.skew(a)


def _inertia_rate(body, vel: sp.Motion):
    """Idot = (v x*) I - I (v x) of the body (m, h, I_o) at velocity v, as (0, h', I_o')."""
    m, h, I_o = body
    w, lin = vel
    Sw, Sv, Sh = _skew(w), _skew(lin), _skew(h)
    rot = ca.mtimes(Sw, I_o) - ca.mtimes(I_o, Sw) - ca.mtimes(Sv, Sh) - ca.mtimes(Sh, Sv)
    return ca.SX(0), sp.cross(w, h) + m * lin, rot


def _dot(a: sp.Motion, f: sp.Force) -> ca.SX:
    return ca.dot(a[0], f[0]) + ca.dot(a[1], f[1])


def coriolis_matrix(links, velocities, subspace, project, n_theta: int) -> ca.SX:
    """C (n_theta, n_theta) in the joint variables theta, by (2) and (3).

    links : the chain's ChainLink objects (E, r, joint, axis, index, body), base to tip;
    velocities : per link its spatial velocity (w, v_lin) in link coordinates (RNEA's outward pass);
    subspace(link, rate) -> S rate and project(link, force) -> S^T force (numeric axes).
    """
    nl = len(links)
    S = [subspace(lk, 1.0) if lk.index is not None else None for lk in links]
    Sdot = [None if S[k] is None else sp.cross_motion(velocities[k], S[k]) for k in range(nl)]
    Ic, Idc, pc = [None] * nl, [None] * nl, [None] * nl
    for k in range(nl - 1, -1, -1):  # composites, tip to base
        body = links[k].body
        Ic[k], Idc[k] = body, _inertia_rate(body, velocities[k])
        pc[k] = sp.inertia_times(*body, velocities[k])
        if k + 1 < nl:
            child = links[k + 1]
            Ic[k] = inertia_to_parent(child, Ic[k + 1], Ic[k])
            Idc[k] = inertia_to_parent(child, Idc[k + 1], Idc[k])
            pc[k] = sp.add(pc[k], sp.force_to_parent(child.E, child.r, pc[k + 1]))

    C = ca.SX.zeros(n_theta, n_theta)
    for b in range(nl):
        if S[b] is None:
            continue
        j = links[b].index
        rate = sp.inertia_times(*Idc[b], S[b])
        gyro = sp.cross_force(S[b], pc[b])
        column = sp.add(sp.inertia_times(*Ic[b], Sdot[b]), sp.scale(sp.add(rate, gyro), 0.5))  # (2) at b
        inertia_force = sp.inertia_times(*Ic[b], S[b])  # (3): the forces of row b
        coriolis_force = sp.scale(sp.add(rate, sp.scale(gyro, -1.0)), 0.5)
        C[j, j] = project(links[b], column)
        # the three forces as the columns of one (moments, forces) pair of 3x3 matrices: one transform per link
        # for all three (the same instructions, a third of the graph-building calls on long chains)
        N = ca.horzcat(column[0], inertia_force[0], coriolis_force[0])
        F = ca.horzcat(column[1], inertia_force[1], coriolis_force[1])
        for a in range(b, 0, -1):  # carried inward through every link, fixed ones included
            E, r = links[a].E, links[a].r
            F = ca.mtimes(E, F)
            N = ca.mtimes(E, N) + ca.mtimes(ca.skew(r), F)
            if S[a - 1] is not None:
                i = links[a - 1].index
                C[i, j] = project(links[a - 1], (N[:, 0], F[:, 0]))
                C[j, i] = _dot(Sdot[a - 1], (N[:, 1], F[:, 1])) + project(links[a - 1], (N[:, 2], F[:, 2]))
    return C
