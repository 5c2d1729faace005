"""Spatial (6-D) algebra for the recursive algorithms, as small CasADi SX helpers.

Featherstone's notation (Rigid Body Dynamics Algorithms, 2008, ch. 2), with every spatial vector kept as a pair
of 3x1 SX columns in the coordinates of one link frame:

* a motion vector ``(w, v)``: angular velocity and the linear velocity of the frame's origin;
* a force vector ``(n, f)``: moment about the frame's origin and force;
* a rigid body's spatial inertia about the frame's origin by its ten barycentric parameters ``(m, h, I_o)``:
  mass, first moment ``h = m c`` and the rotational inertia about the origin (3x3, symmetric).

No 6x6 matrix is ever formed: transforms are a rotation ``E`` (parent -> child, so a child vector in parent
coordinates is ``E x``) and the child origin ``r`` in parent coordinates, and each helper writes out only the
3x3 blocks that are not structurally zero (eq. 2.24-2.27 of the book, in its block form). Constant axes are
numeric, so SX folds products with their zero entries away.
"""
from __future__ import annotations

import casadi as ca

Motion = tuple[ca.SX, ca.SX]
Force = tuple[ca.SX, ca.SX]


def cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """a x b of two 3x1 SX columns, written out (ca.cross's generic path costs more instructions)."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rotate_in(E: ca.SX, x: ca.SX) -> ca.SX:
    """E^T x: a parent-coordinate 3-vector in the child's coordinates."""
    return ca.mtimes(E.T, x)


def motion_to_child(E: ca.SX, r: ca.SX, m: Motion) -> Motion:
    """X m: a motion vector at the parent origin, expressed at the child origin in child coordinates (2.24)."""
    w, v = m
    return rotate_in(E, w), rotate_in(E, v + cross(w, r))


def force_to_parent(E: ca.SX, r: ca.SX, f: Force) -> Force:
    """X^* f: a force at the child origin (child coordinates) at the parent origin in parent coordinates (2.25)."""
    n, lin = f
    lin_p = ca.mtimes(E, lin)
    return ca.mtimes(E, n) + cross(r, lin_p), lin_p


def cross_motion(a: Motion, b: Motion) -> Motion:
    """a x b, the spatial cross product of two motion vectors (2.31): (wa x wb, wa x vb + va x wb)."""
    wa, va = a
    wb, vb = b
    return cross(wa, wb), cross(wa, vb) + cross(va, wb)


def cross_force(a: Motion, f: Force) -> Force:
    """a x* f, the spatial cross product of a motion and a force (2.32): (wa x n + va x f, wa x f)."""
    wa, va = a
    n, lin = f
    return cross(wa, n) + cross(va, lin), cross(wa, lin)


def inertia_times(m: ca.SX, h: ca.SX, I_o: ca.SX, a: Motion) -> Force:
    """I a for the body (m, h, I_o) about the frame origin (2.63): (I_o w + h x v, m v - h x w)."""
    w, v = a
    return ca.mtimes(I_o, w) + cross(h, v), m * v - cross(h, w)


def add(a: tuple[ca.SX, ca.SX], b: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    return a[0] + b[0], a[1] + b[1]


def scale(a: tuple[ca.SX, ca.SX], s) -> tuple[ca.SX, ca.SX]:
    return a[0] * s, a[1] * s


def inertia_to_parent(E: ca.SX, r: ca.SX, body: tuple[ca.SX, ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX, ca.SX]:
    """X^T I X: the body (m, h, I_o) about the child origin, as (m, h, I_o) about the parent origin in parent
    coordinates (2.66): rotate, then :func:`inertia_shift`. E I E^T is symmetric, so only the six entries on and
    above the diagonal are computed (rows of E times the columns of I E^T), and mirrored."""
    m, h, I_o = body
    IEt = ca.mtimes(I_o, E.T)
    rot = ca.SX.zeros(3, 3)
    for i in range(3):
        for j in range(i, 3):
            rot[i, j] = ca.dot(E[i, :].T, IEt[:, j])
            if j != i:
                rot[j, i] = rot[i, j]
    return inertia_shift(r, (m, ca.mtimes(E, h), rot))


def inertia_shift(r: ca.SX, body: tuple[ca.SX, ca.SX, ca.SX], onto=None) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The body (m, h, I) about a point, in coordinates already aligned with the parent's, moved to the point -r
    (the parent origin, r the child origin in parent coordinates): h_p = h + m r and I_p = I - m [r]x^2 - ([r]x
    [h]x + [h]x [r]x), that is I + m (|r|^2 1 - r r^T) - (r h^T + h r^T) + 2 (r . h) 1 (with [a]x [b]x = b a^T
    - (a . b) 1). Symmetric, so six entries are computed and mirrored. With ``onto`` (a body about the parent
    origin) the sum of the two is returned, the terms in m and r first: at nominal parameters they and ``onto``
    are numbers, which then fold into one constant per entry."""
    m, h, I_o = body
    m0, h0, I0 = onto if onto is not None else (ca.SX(0), ca.SX.zeros(3, 1), ca.SX.zeros(3, 3))
    rh, rr = ca.dot(r, h), ca.dot(r, r)
    out = ca.SX.zeros(3, 3)
    for i in range(3):
        for j in range(i, 3):
            fixed = I0[i, j] + (m * (rr - r[i] * r[j]) if i == j else -m * r[i] * r[j])
            moving = -(r[i] * h[j] + h[i] * r[j]) + (2.0 * rh if i == j else 0.0)
            out[i, j] = (fixed + I_o[i, j]) + moving
            if j != i:
                out[j, i] = out[i, j]
    return m0 + m, (h0 + m * r) + h, out


def rotate_inertia_about_axis(k: int, c: ca.SX, s: ca.SX, body: tuple[ca.SX, ca.SX, ca.SX]):
    """(m, R h, R I_o R^T) for R the rotation about coordinate axis k with R[i, i] = R[j, j] = c, R[j, i] = -R[i, j]
    = s ((i, j, k) cyclic): in the (i, j) plane by the double angle (c2 = c^2 - s^2, s2 = 2 c s), so
    a' = (a + e)/2 + t, e' = (a + e)/2 - t with t = (a - e)/2 c2 - b s2, b' = (a - e)/2 s2 + b c2 (~23 operations
    instead of ~33 for the product of three matrices); the k column turns as a vector, I_kk stays."""
    m, h, I_o = body
    i, j = (k + 1) % 3, (k + 2) % 3
    c2, s2 = c * c - s * s, 2.0 * c * s
    a, e, b = I_o[i, i], I_o[j, j], I_o[i, j]
    half_sum, half_diff = 0.5 * (a + e), 0.5 * (a - e)
    t = half_diff * c2 - b * s2
    out = ca.SX.zeros(3, 3)
    out[i, i], out[j, j] = half_sum + t, half_sum - t
    out[i, j] = out[j, i] = half_diff * s2 + b * c2
    out[i, k] = out[k, i] = c * I_o[i, k] - s * I_o[j, k]
    out[j, k] = out[k, j] = s * I_o[i, k] + c * I_o[j, k]
    out[k, k] = I_o[k, k]
    h_rot = ca.SX.zeros(3, 1)
    h_rot[i], h_rot[j], h_rot[k] = c * h[i] - s * h[j], s * h[i] + c * h[j], h[k]
    return m, h_rot, out


def kinetic_energy(m: ca.SX, h: ca.SX, I_o: ca.SX, a: Motion) -> ca.SX:
    """v^T I v / 2 = m |v|^2 / 2 + v . (w x h) + w^T I_o w / 2 (the body's kinetic energy at velocity a)."""
    w, v = a
    return 0.5 * m * ca.dot(v, v) + ca.dot(v, cross(w, h)) + 0.5 * ca.dot(w, ca.mtimes(I_o, w))
