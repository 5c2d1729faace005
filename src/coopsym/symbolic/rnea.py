"""Recursive rigid-body dynamics of a serial chain, symbolically (CasADi SX): RNEA, CRBA, C, Y's torque, FD.

The same canonical form as :mod:`coopsym.symbolic.lagrange`, in the joint variables theta = T q first and then
mapped to the coordinates q (``M_q = T^T M_theta T``, ``tau_q = T^T tau_theta``)::

    M(q) qdd + C(q, qd) qd + G(q) = tau_rigid                          (3.4, without friction and rotors)

* ``rnea(qd, qdd, gravity)``: the recursive Newton-Euler algorithm (Featherstone 2008, Table 5.1; Luh, Walker
  and Paul 1980): one outward pass for velocities and accelerations, one inward pass for forces. The ten
  barycentric parameters of each body enter linearly (Atkeson, An and Hollerbach 1986): ``regressor()`` builds
  Y from one body regressor per link on the velocity split below taken apart at body level;
* ``crba()``: M by the composite-rigid-body algorithm (Featherstone 2008, Table 6.2; Walker and Orin 1982);
* ``C`` from RNEA's velocity term h(q, v) = RNEA(q, v, 0) without gravity, which is the quadratic form
  h_k = sum_ij Gamma_kij v_i v_j with the Christoffel symbols Gamma_kij (symmetric in i, j). Hence the velocity
  split h((a + b) / 2) - h((a - b) / 2) = C(q, a) b exactly, the Christoffel C of (3.4), and ``Mdot - 2C`` is
  skew-symmetric (3.13). C itself is (1/2) dh/dv at v = qd (d(v^T Gamma v)/dv = 2 Gamma v), which is the same
  matrix in fewer instructions than d/db of the split;
* the Slotine-Li reference torque ``M qr_ddot + C(q, qd) qr_dot + G = RNEA(q, (qd + qr_dot)/2, qr_ddot, g) -
  RNEA(q, (qd - qr_dot)/2, 0, no g)`` (Slotine and Li 1987; Niemeyer and Slotine 1991), linear in the
  barycentric parameters;
* forward dynamics ``qdd = M^-1 (tau - h)`` by a symbolic LDL^T factorization of M (n^3/6 operations; the
  Cholesky of an SPD matrix needs no pivoting).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import spatial as sp


@dataclass(frozen=True)
class ChainLink:
    """One link of the chain, relative to its parent (the previous link, or the arm's base frame).

    E : SX (3, 3), rotation parent -> link (a link vector in parent coordinates is E x);
    r : SX (3, 1), the link origin in parent coordinates (for a prismatic joint: including its travel);
    joint : 'revolute', 'prismatic' or 'fixed';  axis : ndarray (3,), unit, in link coordinates;
    index : the joint variable's position in theta (None for a fixed joint);
    body : (m, h, I_o), SX: mass, first moment m c and inertia about the link origin, link coordinates;
    fixed : ndarray (3, 3) or None, the joint origin's rotation (E = fixed joint_rot; None: the identity);
    joint_rot : SX (3, 3) or None, the revolute joint's rotation (its entries are E's cos and sin nodes).
    """

    E: ca.SX
    r: ca.SX
    joint: str
    axis: np.ndarray
    index: int | None
    body: tuple
    fixed: np.ndarray | None = None
    joint_rot: ca.SX | None = None


@dataclass(frozen=True)
class RecursiveChain:
    """A serial chain for the recursive algorithms.

    links : tuple of ChainLink;  joint_map : ndarray (n_theta, n), theta = joint_map q;
    gravity_base : SX (3, 1), the gravity vector in the base frame's coordinates.
    """

    links: tuple[ChainLink, ...]
    joint_map: np.ndarray
    gravity_base: ca.SX

    @property
    def n_theta(self) -> int:
        return self.joint_map.shape[0]

    def _to_theta(self, x: ca.SX) -> ca.SX:
        return x if _is_identity(self.joint_map) else ca.mtimes(ca.SX(self.joint_map), x)

    def _to_q(self, x: ca.SX) -> ca.SX:
        return x if _is_identity(self.joint_map) else ca.mtimes(ca.SX(self.joint_map.T), x)

    def _subspace(self, link: ChainLink, rate) -> sp.Motion:
        """S rate: (axis rate, 0) for a revolute joint, (0, axis rate) for a prismatic one."""
        a = ca.SX(link.axis) * rate
        zero = ca.SX.zeros(3, 1)
        return (a, zero) if link.joint == "revolute" else (zero, a)

    def _project(self, link: ChainLink, f: sp.Force) -> ca.SX:
        """S^T f."""
        part = f[0] if link.joint == "revolute" else f[1]
        return ca.dot(ca.SX(link.axis), part)

    def _forward(self, qd: ca.SX | None, qdd: ca.SX | None, *, gravity: bool) -> list[tuple[sp.Motion, sp.Motion]]:
        """RNEA's outward pass: per link (velocity, acceleration), link coordinates; None for a zero qd or qdd."""
        thd = None if qd is None else self._to_theta(qd)
        thdd = None if qdd is None else self._to_theta(qdd)
        zero = ca.SX.zeros(3, 1)
        vel: sp.Motion = (zero, zero)
        acc: sp.Motion = (zero, -self.gravity_base if gravity else zero)
        out = []
        for link in self.links:
            vel = sp.motion_to_child(link.E, link.r, vel)
            acc = sp.motion_to_child(link.E, link.r, acc)
            if link.index is not None:
                if thd is not None:
                    s_rate = self._subspace(link, thd[link.index])
                    vel = sp.add(vel, s_rate)
                    acc = sp.add(acc, sp.cross_motion(vel, s_rate))
                if thdd is not None:
                    acc = sp.add(acc, self._subspace(link, thdd[link.index]))
            out.append((vel, acc))
        return out

    def rnea(self, qd: ca.SX | None, qdd: ca.SX | None, *, gravity: bool) -> ca.SX:
        """tau (n, 1) = M qdd + h(q, qd) (+ G with ``gravity``), by RNEA; None for a zero qd or qdd."""
        forces = []
        for link, (vel, acc) in zip(self.links, self._forward(qd, qdd, gravity=gravity)):
            m, h, I_o = link.body
            f = sp.inertia_times(m, h, I_o, acc)
            if qd is not None:
                f = sp.add(f, sp.cross_force(vel, sp.inertia_times(m, h, I_o, vel)))
            forces.append(f)
        tau = [ca.SX(0)] * self.n_theta
        carried = None
        for k in range(len(self.links) - 1, -1, -1):
            link = self.links[k]
            f = forces[k] if carried is None else sp.add(forces[k], carried)
            if link.index is not None:
                tau[link.index] = self._project(link, f)
            carried = sp.force_to_parent(link.E, link.r, f)
        return self._to_q(ca.vertcat(*tau))

    def _forward_reference(self, qd: ca.SX, qr_dot: ca.SX, qr_ddot: ca.SX) -> list[tuple[sp.Motion, ...]]:
        """The kinematics of the Slotine-Li torque, once: per link (v, v_r, a_r), link coordinates, with v the
        velocity of qd, v_r that of qr_dot and a_r = X a_r + S qr_ddot + (v x S qr_dot + v_r x S qd) / 2 from
        a_r = -g at the base. These are the split's two passes taken apart at body level: with v_u, v_w =
        (v +- v_r) / 2, a_u - a_w = a_r and v_u x* I v_u - v_w x* I v_w = (v x* I v_r + v_r x* I v) / 2."""
        thd, thr, thrr = self._to_theta(qd), self._to_theta(qr_dot), self._to_theta(qr_ddot)
        zero = ca.SX.zeros(3, 1)
        vel: sp.Motion = (zero, zero)
        ref: sp.Motion = (zero, zero)
        acc: sp.Motion = (zero, -self.gravity_base)
        out = []
        for link in self.links:
            vel = sp.motion_to_child(link.E, link.r, vel)
            ref = sp.motion_to_child(link.E, link.r, ref)
            acc = sp.motion_to_child(link.E, link.r, acc)
            if link.index is not None:
                s_d, s_r = self._subspace(link, thd[link.index]), self._subspace(link, thr[link.index])
                vel, ref = sp.add(vel, s_d), sp.add(ref, s_r)
                mixed = sp.add(sp.cross_motion(vel, s_r), sp.cross_motion(ref, s_d))
                acc = sp.add(sp.add(acc, self._subspace(link, thrr[link.index])), sp.scale(mixed, 0.5))
            out.append((vel, ref, acc))
        return out

    def regressor(self, qd: ca.SX, qr_dot: ca.SX, qr_ddot: ca.SX) -> ca.SX:
        """Y (n, 10 L) with ``split_velocity_torque(qd, qr_dot, qr_ddot, gravity=True) = Y pi``, pi the ten
        barycentric parameters of every link (Pinocchio's order, links in chain order).

        The body force is linear in its body's parameters (Atkeson, An and Hollerbach 1986): f_k = I_k a_r +
        (v x* I_k v_r + v_r x* I_k v) / 2 = A_k pi_k, one 6x10 block per body from the kinematics of
        :meth:`_forward_reference` (one pass for the three motions; the split's Christoffel C, since the
        bilinear term is the symmetrized velocity product). And S_j^T X*_{j<-k} A_k = (X_{k<-j} S_j)^T A_k, so
        each joint's axis is carried outward once (a 6-vector per link) instead of each 6x10 block inward."""
        blocks = [_reference_body_regressor(*kin) for kin in self._forward_reference(qd, qr_dot, qr_ddot)]
        return self._project_blocks(blocks)

    def regressor_by_split(self, qd: ca.SX, qr_dot: ca.SX, qr_ddot: ca.SX) -> ca.SX:
        """The same Y from the split's two RNEA passes, u = ((qd + qr_dot) / 2, qr_ddot, g) and w = ((qd -
        qr_dot) / 2, 0, no g), block A(u) - A(w) per body (the route before :meth:`regressor`; kept as an
        independent check)."""
        u = self._forward(0.5 * (qd + qr_dot), qr_ddot, gravity=True)
        w = self._forward(0.5 * (qd - qr_dot), None, gravity=False)
        blocks = [_body_regressor(*u[k][::-1]) - _body_regressor(*w[k][::-1]) for k in range(len(self.links))]
        return self._project_blocks(blocks)

    def _project_blocks(self, blocks: list[ca.SX]) -> ca.SX:
        """Y[j, body k] = (X_{k<-j} S_j)^T A_k for k at or beyond joint j, in q."""
        Y = ca.SX.zeros(self.n_theta, 10 * len(self.links))
        for j, link in enumerate(self.links):
            if link.index is None:
                continue
            axis = self._subspace(link, 1.0)
            for k in range(j, len(self.links)):
                if k > j:
                    axis = sp.motion_to_child(self.links[k].E, self.links[k].r, axis)
                Y[link.index, 10 * k: 10 * k + 10] = ca.mtimes(ca.vertcat(*axis).T, blocks[k])
        return self._to_q(Y)

    def crba(self) -> ca.SX:
        """M (n, n) by the composite-rigid-body algorithm."""
        nl = len(self.links)
        composite = [None] * nl
        for k in range(nl - 1, -1, -1):
            body = self.links[k].body
            composite[k] = body if k + 1 == nl else inertia_to_parent(self.links[k + 1], composite[k + 1], body)
        M = ca.SX.zeros(self.n_theta, self.n_theta)
        for i, link in enumerate(self.links):
            if link.index is None:
                continue
            f = sp.inertia_times(*composite[i], self._subspace(link, 1.0))
            M[link.index, link.index] = self._project(link, f)
            for j in range(i, 0, -1):
                f = sp.force_to_parent(self.links[j].E, self.links[j].r, f)
                parent = self.links[j - 1]
                if parent.index is not None:
                    M[parent.index, link.index] = M[link.index, parent.index] = self._project(parent, f)
        return M if _is_identity(self.joint_map) else ca.mtimes(ca.SX(self.joint_map.T),
                                                                  ca.mtimes(M, ca.SX(self.joint_map)))

    def split_velocity_torque(self, a: ca.SX, b: ca.SX, acc: ca.SX | None, *, gravity: bool) -> ca.SX:
        """RNEA(q, (a + b)/2, acc, gravity) - RNEA(q, (a - b)/2, 0, no gravity) = M acc + C(q, a) b (+ G)."""
        return self.rnea(0.5 * (a + b), acc, gravity=gravity) - self.rnea(0.5 * (a - b), None, gravity=False)

    def coriolis(self, qd: ca.SX) -> ca.SX:
        """C(q, qd) (n, n), the Christoffel matrix, by the recursive algorithm of :mod:`coopsym.symbolic.coriolis`
        on the outward pass's link velocities."""
        from .coriolis import coriolis_matrix

        vel = [v for v, _ in self._forward(qd, None, gravity=False)]
        C = coriolis_matrix(self.links, vel, self._subspace, self._project, self.n_theta)
        return C if _is_identity(self.joint_map) else ca.mtimes(ca.SX(self.joint_map.T),
                                                                  ca.mtimes(C, ca.SX(self.joint_map)))

    def coriolis_by_differentiation(self, qd: ca.SX) -> ca.SX:
        """The same C as (1/2) d h(q, qd) / d qd, since h = qd^T Gamma qd with Gamma symmetric in its lower
        indices (the route before the recursive algorithm; kept as an independent check)."""
        return 0.5 * ca.jacobian(self.rnea(qd, None, gravity=False), qd)

    def kinetic_energy(self, qd: ca.SX) -> ca.SX:
        """T = sum over links of v^T I v / 2, from the outward pass's velocities (not from M)."""
        thd = self._to_theta(qd)
        zero = ca.SX.zeros(3, 1)
        vel: sp.Motion = (zero, zero)
        total = ca.SX(0)
        for link in self.links:
            vel = sp.motion_to_child(link.E, link.r, vel)
            if link.index is not None:
                vel = sp.add(vel, self._subspace(link, thd[link.index]))
            total += sp.kinetic_energy(*link.body, vel)
        return total


_PI = ca.SX.sym("pi", 10)  # m, mcx, mcy, mcz, Ioxx, Ioxy, Ioyy, Ioxz, Ioyz, Iozz (Pinocchio's order)
_PI_INERTIA = ca.vertcat(ca.horzcat(_PI[4], _PI[5], _PI[7]), ca.horzcat(_PI[5], _PI[6], _PI[8]),
                         ca.horzcat(_PI[7], _PI[8], _PI[9]))


def _body_regressor(acc: sp.Motion, vel: sp.Motion) -> ca.SX:
    """A (6, 10) with I a + v x* I v = A pi for a body's ten barycentric parameters pi (exactly linear, so the
    Jacobian of that small expression in pi is A itself, its entries folded by SX)."""
    m, h = _PI[0], _PI[1:4]
    f = sp.add(sp.inertia_times(m, h, _PI_INERTIA, acc),
               sp.cross_force(vel, sp.inertia_times(m, h, _PI_INERTIA, vel)))
    return ca.jacobian(ca.vertcat(*f), _PI)


# Pinocchio's order of the six inertia parameters as index pairs of I_o, and the Levi-Civita symbol
_INERTIA_PAIRS = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
_EPS = {(0, 1, 2): 1.0, (1, 2, 0): 1.0, (2, 0, 1): 1.0, (0, 2, 1): -1.0, (2, 1, 0): -1.0, (1, 0, 2): -1.0}


def _reference_body_regressor(vel: sp.Motion, ref: sp.Motion, acc: sp.Motion) -> ca.SX:
    """A (6, 10) with I a_r + (v x* I v_r + v_r x* I v) / 2 = A pi (the Slotine-Li body force, linear in pi),
    written out (Atkeson, An and Hollerbach 1986, in polarized form). With v = (w, nu), v_r = (w_r, nu_r),
    a_r = (al, be), P = sym(w w_r^T) (the polarized w w^T) and g = be + (w x nu_r + w_r x nu) / 2:

        moment = I_o al + (w x I_o w)~ - g x h,    force = m g + al x h + (P - tr(P) 1) h

    where (w x I_o w)~_a = eps_acd (I_o)_db P_cb. Six products make P; every entry of A is then a signed sum of
    a few of them, the accelerations and g (the generic Jacobian of the bilinear form spends ~300 instructions a
    body, this ~60)."""
    w, nu = vel
    w_r, nu_r = ref
    al, be = acc
    P = [[None] * 3 for _ in range(3)]
    for i in range(3):
        P[i][i] = w[i] * w_r[i]
        for j in range(i + 1, 3):
            P[i][j] = P[j][i] = 0.5 * (w[i] * w_r[j] + w[j] * w_r[i])
    g = be + 0.5 * (sp.cross(w, nu_r) + sp.cross(w_r, nu))
    trace = P[0][0] + P[1][1] + P[2][2]
    A = ca.SX(6, 10)  # structurally zero where no term lands
    for a in range(3):
        A[3 + a, 0] = g[a]
        for b in range(3):  # the first moment h_b: moment -g x h, force al x h + (P - tr P) h
            c = 3 - a - b
            if a != b:  # (-g x h)_a = -eps_acb g_c h_b; (al x h)_a = eps_acb al_c h_b
                sign = _EPS[(a, c, b)]
                A[a, 1 + b] = -sign * g[c]
                A[3 + a, 1 + b] = P[a][b] + al[c] if sign > 0 else P[a][b] - al[c]
            else:
                A[3 + a, 1 + b] = P[a][a] - trace
        for col, (d, b) in enumerate(_INERTIA_PAIRS):  # (I_o)_db and, off the diagonal, (I_o)_bd
            plus = ([al[b]] if a == d else []) + ([al[d]] if a == b and d != b else [])
            minus = []
            for dd, bb in ((d, b), (b, d)) if d != b else ((d, b),):
                for c in range(3):
                    sign = _EPS.get((a, c, dd), 0.0)
                    (plus if sign > 0 else minus if sign < 0 else []).append(P[c][bb])
            if plus or minus:
                A[a, 4 + col] = _signed_sum(plus, minus)
    return A


def _signed_sum(plus: list, minus: list) -> ca.SX:
    """sum(plus) - sum(minus), as additions and subtractions only (no negations where a term is added)."""
    total = plus[0] if plus else -minus[0]
    for x in plus[1:]:
        total = total + x
    for x in minus[0 if plus else 1:]:
        total = total - x
    return total


def inertia_to_parent(link: ChainLink, body: tuple, onto=None) -> tuple:
    """:func:`spatial.inertia_to_parent` through ``link`` (plus the body ``onto``, :func:`spatial.inertia_shift`).
    A revolute joint about a coordinate axis is taken in two steps, E I E^T = F (R I R^T) F^T: the joint's
    rotation R by the double angle (:func:`spatial.rotate_inertia_about_axis`), then the origin's fixed rotation
    F: free when F is a signed permutation (every entry 0 or +-1, as URDF quarter turns are once snapped), by the
    double angle again, with numeric cos and sin, when F turns about another coordinate axis (the xArm7's
    quarter turns written as 1.5708 about x, its joints about z); then the shift by r. Other joints and origins
    (a dense F, or one about the joint's own axis): E I E^T from E's rows, F folded into E once."""
    k = _coordinate_axis(link)
    F = link.fixed
    permutation = F is None or bool(np.all(np.isin(F, (-1.0, 0.0, 1.0))))
    turn = None if permutation else _rotation_axis(F)
    if k is None or link.joint_rot is None or not (permutation or (turn is not None and turn != k)):
        m, h, I_o = body
        IEt = ca.mtimes(I_o, link.E.T)
        rot = ca.SX.zeros(3, 3)
        for a in range(3):
            for b in range(a, 3):
                rot[a, b] = rot[b, a] = ca.dot(link.E[a, :].T, IEt[:, b])
        return sp.inertia_shift(link.r, (m, ca.mtimes(link.E, h), rot), onto)
    i, j = (k + 1) % 3, (k + 2) % 3
    m, h, I_o = sp.rotate_inertia_about_axis(k, link.joint_rot[i, i], link.joint_rot[j, i], body)
    if turn is not None:
        a, b = (turn + 1) % 3, (turn + 2) % 3
        m, h, I_o = sp.rotate_inertia_about_axis(turn, ca.SX(F[a, a]), ca.SX(F[b, a]), (m, h, I_o))
    elif F is not None:
        F = ca.SX(F)
        h, I_o = ca.mtimes(F, h), ca.mtimes(F, ca.mtimes(I_o, F.T))
    return sp.inertia_shift(link.r, (m, h, I_o), onto)


def _rotation_axis(F: np.ndarray) -> int | None:
    """k where the numeric rotation F turns about coordinate axis k (F[:, k] = F[k, :] = e_k), else None."""
    for k in range(3):
        unit = np.zeros(3)
        unit[k] = 1.0
        if np.array_equal(F[:, k], unit) and np.array_equal(F[k, :], unit):
            return k
    return None


def _coordinate_axis(link: ChainLink) -> int | None:
    """k where the joint axis is +-e_k, else None."""
    nonzero = np.flatnonzero(link.axis)
    return int(nonzero[0]) if nonzero.size == 1 else None


def _is_identity(T: np.ndarray) -> bool:
    return T.shape[0] == T.shape[1] and np.array_equal(T, np.eye(T.shape[0]))


def solve_spd(M: ca.SX, b: ca.SX) -> ca.SX:
    """M^-1 b for a symmetric positive-definite SX matrix M (n, n), by LDL^T written out (no pivoting needed)."""
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) / D[j]
    y = [None] * n
    for i in range(n):  # L y = b
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [None] * n
    for i in range(n - 1, -1, -1):  # D L^T x = y
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)
