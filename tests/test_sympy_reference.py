"""coopsym's Lagrangian dynamics against independent references.

* The thesis's 3-DOF arm derived from scratch with ``sympy.physics.mechanics`` (``LagrangesMethod``), with
  nothing taken from coopsym but the parameter table ``ARM``: its mass matrix and forcing vector (which, with
  no external force and no gravity, is minus the velocity terms, ``forcing = -C(q, qd) qd``), the Christoffel
  matrix built from sympy's own M, the friction vector and the full inverse dynamics and regressor.
* Textbook closed forms: a pendulum, the planar two-link elbow arm (relative angles), and the same arm with
  its second link driven from the base (absolute angles, coopsym's ``joint_map``).

Every comparison is paired with a deliberately wrong reference (one mass 10 % too large) that must *not*
match at the same tolerance, so none of them passes vacuously.
"""
from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

sp = pytest.importorskip("sympy")
me = pytest.importorskip("sympy.physics.mechanics")

from coopsym.symbolic.bodies import ArmDescription, Coordinate, Inertia, Joint, Link, Origin  # noqa: E402
from coopsym.symbolic.lagrange import derive_arm  # noqa: E402
from coopsym.symbolic.regressor import linear_parameter_names, regressor  # noqa: E402
from coopsym.models.thesis import ARM, printed_M, thesis_arm  # noqa: E402

RTOL = 1e-10
ATOL = 1e-10
N_STATES = 25


def assert_matches(actual, expected, wrong, *, rtol=RTOL, atol=ATOL, what=""):
    """``actual`` equals ``expected`` to the tolerance, and the tolerance is tight enough to reject ``wrong``."""
    actual, expected, wrong = (np.asarray(x, dtype=float) for x in (actual, expected, wrong))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=atol, err_msg=what)
    assert not np.allclose(wrong, expected, rtol=rtol, atol=atol), f"{what}: the wrong reference is not rejected"
    assert not np.allclose(actual, wrong, rtol=rtol, atol=atol), f"{what}: coopsym also matches the wrong value"


def states(n: int, count: int = N_STATES, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, (count, n))
    qd = rng.normal(0.0, 1.5, (count, n))
    qdd = rng.normal(0.0, 1.5, (count, n))
    return q, qd, qdd


def dm(x) -> np.ndarray:
    return np.array(ca.DM(x).full(), dtype=float)


# =============================================================================== sympy model of the thesis arm
class SympyThesisArm:
    """The thesis arm (Sec. 3.5, Table 3.2) by ``sympy.physics.mechanics``, independent of coopsym.

    q1, q2: absolute link angles; q3: wrist angle relative to link 2. Link 1 rotates about the base z axis
    (inertia I1 about it; its mass is irrelevant since its origin is fixed); link 2 carries mass m2 at r2 from
    joint 2 (which is l1 along link 1), inertia I2 about its centre of mass; link 3 is a body of mass m3 at the
    wrist (l2 along link 2), inertia I3, orientation q2 + q3; the transmission column (inertia I_col) spins at
    q2dot. No gravity (horizontal plane).
    """

    def __init__(self):
        t = me.dynamicsymbols._t
        self.q = me.dynamicsymbols("q1 q2 q3")
        q1, q2, q3 = self.q
        self.qd = [qi.diff(t) for qi in self.q]
        self.sym = dict(zip(
            ["I1", "I2", "I3", "m1*", "m2*", "m3*", "I_col", "l1", "l2", "r2"],
            sp.symbols("I1 I2 I3 m1 m2 m3 I_col l1 l2 r2", positive=True),
        ))
        s = self.sym
        N = me.ReferenceFrame("N")
        A = me.ReferenceFrame("A")  # link 1
        B = me.ReferenceFrame("B")  # link 2
        W = me.ReferenceFrame("W")  # link 3 (wrist)
        D = me.ReferenceFrame("D")  # transmission column
        A.orient_axis(N, N.z, q1)
        B.orient_axis(N, N.z, q2)
        W.orient_axis(N, N.z, q2 + q3)
        D.orient_axis(N, N.z, q2)
        O = me.Point("O")
        O.set_vel(N, 0)
        P2 = O.locatenew("P2", s["l1"] * A.x)
        G2 = P2.locatenew("G2", s["r2"] * B.x)
        P3 = P2.locatenew("P3", s["l2"] * B.x)
        P2.v2pt_theory(O, N, A)
        G2.v2pt_theory(P2, N, B)
        P3.v2pt_theory(P2, N, B)
        bodies = [
            me.RigidBody("link1", O, A, s["m1*"], (me.inertia(A, 0, 0, s["I1"]), O)),
            me.RigidBody("link2", G2, B, s["m2*"], (me.inertia(B, 0, 0, s["I2"]), G2)),
            me.RigidBody("link3", P3, W, s["m3*"], (me.inertia(W, 0, 0, s["I3"]), P3)),
            me.RigidBody("column", O, D, 0, (me.inertia(D, 0, 0, s["I_col"]), O)),
        ]
        self.L = me.Lagrangian(N, *bodies)
        self.lm = me.LagrangesMethod(self.L, self.q)
        self.lm.form_lagranges_equations()
        # Plain symbols for lambdify: derivatives first, then the coordinates themselves.
        self.x = sp.symbols("x1:4")
        self.v = sp.symbols("v1:4")
        self.a = sp.symbols("a1:4")
        self._plain = {**dict(zip(self.qd, self.v)), **dict(zip(self.q, self.x))}
        self.M = self.plain(self.lm.mass_matrix)
        self.forcing = self.plain(self.lm.forcing)

    def plain(self, expr):
        return sp.Matrix(expr).xreplace(self._plain)

    def values(self, **override) -> dict:
        vals = {self.sym[k]: ARM[k] for k in self.sym}
        for k, v in override.items():
            vals[self.sym[k]] = v
        return vals

    def christoffel(self):
        """C_kj = sum_i (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2 * qd_i, from sympy's own M."""
        M, x, v = self.M, self.x, self.v
        n = len(x)
        C = sp.zeros(n, n)
        for k in range(n):
            for j in range(n):
                C[k, j] = sum(
                    sp.Rational(1, 2) * (M[k, j].diff(x[i]) + M[k, i].diff(x[j]) - M[i, j].diff(x[k])) * v[i]
                    for i in range(n)
                )
        return C

    def lambdify(self, expr, **override):
        e = sp.Matrix(expr).xreplace(self.values(**override))
        return sp.lambdify([self.x, self.v, self.a], e, modules="numpy")


@pytest.fixture(scope="module")
def ref() -> SympyThesisArm:
    return SympyThesisArm()


def frictionless(desc: ArmDescription) -> ArmDescription:
    return dataclasses.replace(desc, coordinates=tuple(Coordinate(f"q{j}") for j in (1, 2, 3)))


@pytest.fixture(scope="module")
def arm():
    return derive_arm(thesis_arm(1))


@pytest.fixture(scope="module")
def arm0():
    return derive_arm(frictionless(thesis_arm(1)))


WRONG = {"m2*": 1.1 * ARM["m2*"]}  # the deliberately wrong reference: link 2 mass + 10 %


def test_friction_removal_by_replace():
    """``dataclasses.replace`` with frictionless coordinates: same coordinates, zero friction, rest unchanged."""
    desc = thesis_arm(1)
    desc0 = frictionless(desc)
    assert desc0.coordinate_names == desc.coordinate_names == ("q1", "q2", "q3")
    assert all(c.viscous == 0.0 and c.coulomb == 0.0 for c in desc0.coordinates)
    assert all(c.viscous == ARM["VV"] and c.coulomb == ARM["VS"] for c in desc.coordinates)
    assert desc0.links == desc.links and desc0.rotors == desc.rotors and desc0.joint_map == desc.joint_map
    m0 = derive_arm(desc0)
    f = m0.function("friction")
    q, qd, _ = states(3)
    for k in range(N_STATES):
        assert np.all(dm(f(qd[k], qd[k])) == 0.0)


def test_sympy_mass_matrix_is_the_printed_one(ref):
    """Sanity of the reference itself: sympy's M simplifies exactly to the matrix printed after Table 3.2."""
    s = ref.sym
    a = s["I1"] + (s["m2*"] + s["m3*"]) * s["l1"] ** 2
    b = s["m2*"] * s["l1"] * s["r2"] + s["m3*"] * s["l1"] * s["l2"]
    c = s["I_col"] + s["I2"] + s["I3"] + s["m2*"] * s["r2"] ** 2 + s["m3*"] * s["l2"] ** 2
    x1, x2, _ = ref.x
    cb = b * sp.cos(x2 - x1)
    printed = sp.Matrix([[a, cb, 0], [cb, c, s["I3"]], [0, s["I3"], s["I3"]]])
    assert sp.simplify(ref.M - printed) == sp.zeros(3, 3)
    # ... and numerically against coopsym.models.thesis.printed_M, with the same parameter table.
    Mf = ref.lambdify(ref.M)
    Mw = ref.lambdify(ref.M, **WRONG)
    q, qd, qdd = states(3)
    for k in range(N_STATES):
        assert_matches(Mf(q[k], qd[k], qdd[k]), printed_M(q[k]), Mw(q[k], qd[k], qdd[k]), what="sympy M vs printed")


def test_mass_matrix_matches_sympy(ref, arm0):
    Mf, Mw = ref.lambdify(ref.M), ref.lambdify(ref.M, **WRONG)
    fn = arm0.function("mass_matrix")
    q, qd, qdd = states(3, seed=1)
    for k in range(N_STATES):
        assert_matches(dm(fn(q[k])), Mf(q[k], qd[k], qdd[k]), Mw(q[k], qd[k], qdd[k]), what=f"M at state {k}")


def test_velocity_terms_match_sympy_forcing(ref, arm0):
    """No gravity, no external force: sympy's forcing is -C(q, qd) qd."""
    Ff, Fw = ref.lambdify(ref.forcing), ref.lambdify(ref.forcing, **WRONG)
    fn = arm0.function("coriolis")
    q, qd, qdd = states(3, seed=2)
    for k in range(N_STATES):
        cqd = dm(fn(q[k], qd[k])) @ qd[k]
        assert_matches(cqd, -Ff(q[k], qd[k], qdd[k])[:, 0], -Fw(q[k], qd[k], qdd[k])[:, 0], what=f"C qd at {k}")


def test_coriolis_matrix_matches_sympy_christoffel(ref, arm0):
    """The whole matrix C, not only C qd: Christoffel symbols of sympy's M (C qd alone does not fix C)."""
    C = ref.christoffel()
    assert sp.simplify(C * sp.Matrix(ref.v) + ref.forcing) == sp.zeros(3, 1)  # consistent with sympy's forcing
    Cf, Cw = ref.lambdify(C), ref.lambdify(C, **WRONG)
    fn = arm0.function("coriolis")
    q, qd, qdd = states(3, seed=3)
    for k in range(N_STATES):
        assert_matches(dm(fn(q[k], qd[k])), Cf(q[k], qd[k], qdd[k]), Cw(q[k], qd[k], qdd[k]), what=f"C at {k}")


def test_gravity_is_zero(arm):
    fn = arm.function("gravity")
    q, _, _ = states(3, seed=4)
    for k in range(N_STATES):
        assert np.all(dm(fn(q[k])) == 0.0)


def test_friction_vector(arm):
    """With the thesis's friction kept: friction(qd) = VV qd + VS sign(qd) (sign(0) = 0), per coordinate."""
    fn = arm.function("friction")
    q, qd, _ = states(3, seed=5)
    qd[0] = [0.0, 1.0, -1.0]  # sign(0) = 0 in both
    qd[1] = [-0.0, -2.5, 1e-12]
    vv, vs = ARM["VV"], ARM["VS"]
    for k in range(N_STATES):
        expected = vv * qd[k] + vs * np.sign(qd[k])
        wrong = 1.1 * vv * qd[k] + vs * np.sign(qd[k]) if k != 0 else vv * qd[k] + 1.1 * vs * np.sign(qd[k])
        assert_matches(dm(fn(qd[k], qd[k]))[:, 0], expected, wrong, what=f"friction at {k}")
    # the viscous part multiplies the velocity argument v, the Coulomb part the sign of the measured qd
    v = np.array([0.3, -0.2, 0.1])
    got = dm(fn(qd[2], v))[:, 0]
    assert_matches(got, vv * v + vs * np.sign(qd[2]), vv * qd[2] + vs * np.sign(qd[2]), what="friction(qd, v)")


def test_inverse_dynamics_with_friction_matches_sympy(ref, arm):
    """tau = M qdd - forcing + VV qd + VS sign(qd): the whole thesis model, friction included."""
    tau_s = ref.M * sp.Matrix(ref.a) - ref.forcing
    Tf, Tw = ref.lambdify(tau_s), ref.lambdify(tau_s, **WRONG)
    fn = arm.function("inverse_dynamics")
    q, qd, qdd = states(3, seed=6)
    fr = lambda v: ARM["VV"] * v + ARM["VS"] * np.sign(v)  # noqa: E731
    for k in range(N_STATES):
        got = dm(fn(q[k], qd[k], qdd[k]))[:, 0]
        assert_matches(got, Tf(q[k], qd[k], qdd[k])[:, 0] + fr(qd[k]), Tw(q[k], qd[k], qdd[k])[:, 0] + fr(qd[k]),
                       what=f"tau at {k}")


# coopsym parameter name -> the sympy symbol its regressor column is the derivative with respect to
REGRESSOR_COLUMNS = {"link1.izz": "I1", "link2.mass": "m2*", "link2.izz": "I2", "link3.mass": "m3*",
                     "link3.izz": "I3", "column.inertia": "I_col"}


def test_regressor_matches_sympy_derivative(ref, arm):
    """Y = d tau / d phi column by column against sympy's derivative of its torque; Y phi_nominal + Y_known = tau."""
    names = linear_parameter_names(arm)
    reg = regressor(arm, names)
    fn = reg.function()
    tau_s = ref.M * sp.Matrix(ref.a) - ref.forcing
    cols = []
    for name in names:
        if name in REGRESSOR_COLUMNS:
            cols.append(tau_s.diff(ref.sym[REGRESSOR_COLUMNS[name]]))
        elif name == "link1.mass":  # link 1's origin is fixed: its mass does no work
            cols.append(sp.zeros(3, 1))
        else:  # friction, filled in numerically below
            cols.append(None)
    q, qd, qdd = states(3, seed=7)
    lam = {k: ref.lambdify(c) for k, c in enumerate(cols) if c is not None}
    # Y does not depend on the masses (it is their coefficient), so the wrong reference is a link length + 10 %
    lam_wrong = {k: ref.lambdify(c, l1=1.1 * ARM["l1"]) for k, c in enumerate(cols) if c is not None}
    Tf = ref.lambdify(tau_s)
    for s in range(N_STATES):
        Y, Yk = (dm(v) for v in fn(q[s], qd[s], qd[s], qdd[s]))
        args = (q[s], qd[s], qdd[s])
        expected = np.zeros_like(Y)
        wrong = np.zeros_like(Y)
        for k, name in enumerate(names):
            if k in lam:
                expected[:, k] = lam[k](*args)[:, 0]
                wrong[:, k] = lam_wrong[k](*args)[:, 0]
            else:
                j = int(name[1]) - 1  # q{j}.viscous / q{j}.coulomb
                expected[j, k] = wrong[j, k] = qd[s, j] if name.endswith("viscous") else np.sign(qd[s, j])
        assert_matches(Y, expected, wrong, what=f"Y at {s}")
        tau = Y @ reg.phi_nominal + Yk[:, 0]
        fr = ARM["VV"] * qd[s] + ARM["VS"] * np.sign(qd[s])
        np.testing.assert_allclose(tau, Tf(*args)[:, 0] + fr, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(dm(Yk), 0.0, atol=0)  # every term of this arm is in phi


# ====================================================================================== textbook closed forms
G0 = 9.81


def pendulum(m: float, l: float, I: float, *, full_tensor: bool = False) -> ArmDescription:
    """A rigid pendulum: revolute about z, CoM at l from the pivot, inertia I about the CoM, gravity along -y.

    The base is yawed by -pi/2 so that theta = 0 hangs straight down (theta measured from the downward
    vertical, as the textbook pendulum is).
    """
    inertia = Inertia(ixx=I, iyy=I, izz=I) if full_tensor else Inertia.planar_z(I)
    return ArmDescription(
        name="pendulum",
        links=(Link("bob", Joint("pivot", "revolute", (0, 0, 1)), mass=m, com=(l, 0.0, 0.0), inertia=inertia),),
        gravity=(0.0, -G0, 0.0),
        base=Origin(rpy=(0.0, 0.0, -math.pi / 2)),
    )


@pytest.mark.parametrize("I,full_tensor", [(0.0, False), (0.04, False), (0.04, True)])
def test_pendulum(I, full_tensor):
    """Standard result for a compound pendulum (any dynamics textbook): (I + m l^2) thdd + m g l sin(th) = tau,
    I about the centre of mass (parallel-axis theorem); I = 0 is the point-mass pendulum, M = m l^2."""
    m, l = 1.3, 0.7
    model = derive_arm(pendulum(m, l, I, full_tensor=full_tensor))
    fM, fC, fG = (model.function(n) for n in ("mass_matrix", "coriolis", "gravity"))
    q, qd, _ = states(1, seed=8)
    for k in range(N_STATES):
        th = q[k, 0]
        assert_matches(dm(fM(q[k]))[0, 0], I + m * l**2, I + 1.1 * m * l**2, what="pendulum M")
        assert_matches(dm(fG(q[k]))[0, 0], m * G0 * l * math.sin(th), 1.1 * m * G0 * l * math.sin(th),
                       what="pendulum G")
        assert dm(fC(q[k], qd[k]))[0, 0] == 0.0
    # the energy convention: V = -m g l cos(th) (zero at the pivot's height)
    T, V = model.function("energy")(q[0], qd[0])
    assert float(V) == pytest.approx(-m * G0 * l * math.cos(q[0, 0]), rel=1e-12, abs=1e-12)
    assert float(T) == pytest.approx(0.5 * (I + m * l**2) * qd[0, 0] ** 2, rel=1e-12, abs=1e-12)


P2R = {"m1": 2.3, "m2": 1.7, "l1": 0.9, "lc1": 0.4, "lc2": 0.35, "I1": 0.12, "I2": 0.07}


def two_link(p: dict, *, absolute: bool = False) -> ArmDescription:
    """Planar 2R arm in the xy plane, gravity along -y, angles from the x axis; I_i about each link's CoM.

    ``absolute``: q2 is link 2's angle from the x axis (link 2 driven from the base), theta2 = q2 - q1.
    """
    links = (
        Link("link1", Joint("j1", "revolute", (0, 0, 1)), mass=p["m1"], com=(p["lc1"], 0.0, 0.0),
             inertia=Inertia.planar_z(p["I1"])),
        Link("link2", Joint("j2", "revolute", (0, 0, 1), Origin((p["l1"], 0.0, 0.0))), mass=p["m2"],
             com=(p["lc2"], 0.0, 0.0), inertia=Inertia.planar_z(p["I2"])),
    )
    return ArmDescription(name="planar2r", links=links, gravity=(0.0, -G0, 0.0),
                          joint_map=((1.0, 0.0), (-1.0, 1.0)) if absolute else None)


def elbow_closed_form(p: dict, q, qd):
    """The two-link planar elbow manipulator, relative angles (Spong, Hutchinson & Vidyasagar, *Robot Modeling
    and Control*, the planar elbow manipulator example of the dynamics chapter): M, C (Christoffel), G."""
    m1, m2, l1, lc1, lc2, I1, I2 = (p[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2"))
    c2 = math.cos(q[1])
    M11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    M12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    M22 = m2 * lc2**2 + I2
    h = -m2 * l1 * lc2 * math.sin(q[1])
    C = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
    G = np.array([(m1 * lc1 + m2 * l1) * G0 * math.cos(q[0]) + m2 * lc2 * G0 * math.cos(q[0] + q[1]),
                  m2 * lc2 * G0 * math.cos(q[0] + q[1])])
    return np.array([[M11, M12], [M12, M22]]), C, G


def remote_closed_form(p: dict, q, qd):
    """The same arm with link 2 driven from the base, q2 absolute (a remotely driven link; derived by hand here and
    checked by sympy below): M12 = m2 l1 lc2 cos(q2 - q1), G2 = m2 lc2 g cos(q2)."""
    m1, m2, l1, lc1, lc2, I1, I2 = (p[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2"))
    b = m2 * l1 * lc2
    M = np.array([[m1 * lc1**2 + m2 * l1**2 + I1, b * math.cos(q[1] - q[0])],
                  [b * math.cos(q[1] - q[0]), m2 * lc2**2 + I2]])
    s = b * math.sin(q[1] - q[0])
    C = np.array([[0.0, -s * qd[1]], [s * qd[0], 0.0]])
    G = np.array([(m1 * lc1 + m2 * l1) * G0 * math.cos(q[0]), m2 * lc2 * G0 * math.cos(q[1])])
    return M, C, G


@pytest.mark.parametrize("absolute", [False, True], ids=["relative", "absolute"])
def test_two_link_planar(absolute):
    closed = remote_closed_form if absolute else elbow_closed_form
    model = derive_arm(two_link(P2R, absolute=absolute))
    fM, fC, fG = (model.function(n) for n in ("mass_matrix", "coriolis", "gravity"))
    wrong_p = {**P2R, "m2": 1.1 * P2R["m2"]}
    q, qd, _ = states(2, seed=9)
    for k in range(N_STATES):
        M, C, G = closed(P2R, q[k], qd[k])
        Mw, Cw, Gw = closed(wrong_p, q[k], qd[k])
        assert_matches(dm(fM(q[k])), M, Mw, what=f"2R M at {k}")
        assert_matches(dm(fC(q[k], qd[k])), C, Cw, what=f"2R C at {k}")  # the matrix itself, Christoffel form
        assert_matches(dm(fG(q[k]))[:, 0], G, Gw, what=f"2R G at {k}")


@pytest.mark.parametrize("absolute", [False, True], ids=["relative", "absolute"])
def test_two_link_closed_form_by_sympy(absolute):
    """The hand-written closed forms above, re-derived by sympy's LagrangesMethod (guards the reference)."""
    q1, q2 = me.dynamicsymbols("q1 q2")
    t = me.dynamicsymbols._t
    m1, m2, l1, lc1, lc2, I1, I2, g = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2 g", positive=True)
    N, A, B = me.ReferenceFrame("N"), me.ReferenceFrame("A"), me.ReferenceFrame("B")
    A.orient_axis(N, N.z, q1)
    if absolute:
        B.orient_axis(N, N.z, q2)
    else:
        B.orient_axis(A, A.z, q2)
    O = me.Point("O")
    O.set_vel(N, 0)
    G1 = O.locatenew("G1", lc1 * A.x)
    P2 = O.locatenew("P2", l1 * A.x)
    G2 = P2.locatenew("G2", lc2 * B.x)
    for pt, fr, base in ((G1, A, O), (P2, A, O), (G2, B, P2)):
        pt.v2pt_theory(base, N, fr)
    b1 = me.RigidBody("b1", G1, A, m1, (me.inertia(A, 0, 0, I1), G1))
    b2 = me.RigidBody("b2", G2, B, m2, (me.inertia(B, 0, 0, I2), G2))
    b1.potential_energy = m1 * g * G1.pos_from(O).dot(N.y)
    b2.potential_energy = m2 * g * G2.pos_from(O).dot(N.y)
    lm = me.LagrangesMethod(me.Lagrangian(N, b1, b2), [q1, q2])
    lm.form_lagranges_equations()
    x = sp.symbols("x1:3")
    v = sp.symbols("v1:3")
    sub = {q1.diff(t): v[0], q2.diff(t): v[1], q1: x[0], q2: x[1]}
    M = sp.Matrix(lm.mass_matrix).xreplace(sub)
    rhs = sp.Matrix(lm.forcing).xreplace(sub)  # = -(C qd + G)
    vals = {m1: P2R["m1"], m2: P2R["m2"], l1: P2R["l1"], lc1: P2R["lc1"], lc2: P2R["lc2"], I1: P2R["I1"],
            I2: P2R["I2"], g: G0}
    fM = sp.lambdify([x], M.xreplace(vals))
    fR = sp.lambdify([x, v], rhs.xreplace(vals))
    q, qd, _ = states(2, seed=10)
    for k in range(N_STATES):
        Mc, Cc, Gc = (remote_closed_form if absolute else elbow_closed_form)(P2R, q[k], qd[k])
        np.testing.assert_allclose(fM(q[k]), Mc, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(-fR(q[k], qd[k])[:, 0], Cc @ qd[k] + Gc, rtol=RTOL, atol=ATOL)
