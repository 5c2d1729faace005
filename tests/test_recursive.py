"""The recursive route (RNEA, CRBA, C from RNEA's velocity split, LDL^T forward dynamics) against the Lagrangian
route, quantity by quantity, to 1e-12 relative, and the property checks on either.

Pinocchio checks both routes on every robot the tests use (tests/test_pinocchio.py and tests/test_urdf.py are
parametrized by ``method``); here the two routes are compared with each other on the same chains (random spatial
chains with welded links, joint maps and rotors; planar chains; the thesis arm; UR5 and Panda), at the nominal
parameters and, through ``with_params=True``, at perturbed ones. A perturbed model shows that the comparison can
fail. Forward dynamics is checked as the inverse of Pinocchio's RNEA and of our own.
"""
from __future__ import annotations

import numpy as np
import pytest

from coopsym.checks import arm_checks
from coopsym.codegen import numeric
from coopsym.errors import ModelError
from coopsym.models.thesis import thesis_arm
from coopsym.symbolic.lagrange import BARYCENTRIC_SUFFIXES, derive_arm, expression_size, resolve_method
from coopsym.symbolic.regressor import regressor
from test_urdf import assert_close  # noqa: E402 (tests/ is on the path: pytest's rootdir-relative imports)

RTOL = 1e-12
FUNCTIONS = {  # name -> which of (q, qd, qdd) it takes
    "mass_matrix": 1, "coriolis": 2, "gravity": 1, "inverse_dynamics": 3, "forward_dynamics": 3,
    "mass_matrix_dot": 2, "energy": 2, "jacobian": 1, "jacobian_dot": 2, "fk": 1,
}


def _descriptions():
    pin_tests = pytest.importorskip("test_pinocchio")
    out = {f"chain{s}": (lambda s=s: pin_tests.random_chain(s).desc) for s in range(7)}
    out.update({f"planar{s}": (lambda s=s: pin_tests.planar_chain(s).desc) for s in (0, 1)})
    out["thesis"] = lambda: thesis_arm(1)
    return out


def _urdf(name: str):
    urdf_tests = pytest.importorskip("test_urdf")
    from coopsym.models.urdf import load_urdf

    if name == "ur5":
        return load_urdf(urdf_tests.robot_file(urdf_tests.UR5))
    return load_urdf(urdf_tests.robot_file(urdf_tests.PANDA), tip_link="panda_link8")


CASES = [f"chain{s}" for s in range(7)] + ["planar0", "planar1", "thesis", "ur5", "panda"]


def description(case: str):
    return _urdf(case) if case in ("ur5", "panda") else _descriptions()[case]()


def compare_routes(desc, *, inertial: str, seed: int, with_params: bool, perturb=None,
                   geometry: str = "nonzero") -> dict[str, float]:
    """Largest relative residual per quantity between the two routes at 3 random states (and, with
    ``with_params``, random parameter values near the nominal ones). ``perturb`` changes the Lagrangian
    route's description (to show the comparison fails)."""
    lag = derive_arm(perturb(desc) if perturb else desc, inertial=inertial, method="lagrange", geometry=geometry)
    rec = derive_arm(desc, inertial=inertial, method="recursive", geometry=geometry)
    assert (lag.method, rec.method) == ("lagrange", "recursive")
    assert lag.params.names == rec.params.names
    rng = np.random.default_rng(seed)
    n = desc.dof
    k = lag.params.nominal.size
    p = lag.params.nominal * (1.0 + 0.1 * rng.standard_normal(k)) + 1e-3 * rng.standard_normal(k)  # zeros move too
    worst: dict[str, float] = {}
    fns = {name: [numeric(m.function(name, with_params=with_params), backend="vm") for m in (lag, rec)]
           for name in FUNCTIONS}
    names = [f"{link.name}.{s}" for link in desc.links for s in BARYCENTRIC_SUFFIXES] if inertial == "barycentric" \
        else [nm for nm in lag.params.names if nm.endswith((".mass", ".izz", ".inertia", ".viscous"))]
    regs = [numeric(regressor(m, names).function(), backend="vm") for m in (lag, rec)]
    for _ in range(3):
        state = [rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n)]
        for name, count in FUNCTIONS.items():
            args = state[:count] + ([p] if with_params else [])
            a, b = (f(*args) for f in fns[name])
            for k, (x, y) in enumerate(zip(*(v if isinstance(v, tuple) else (v,) for v in (b, a)))):
                key = f"{name}[{k}]"
                worst[key] = max(worst.get(key, 0.0), _relative(x, y))
        qr_dot, qr_ddot = rng.normal(size=n), rng.normal(size=n)
        (Y_l, K_l), (Y_r, K_r) = (r(state[0], state[1], qr_dot, qr_ddot) for r in regs)
        worst["Y"] = max(worst.get("Y", 0.0), _relative(Y_r, Y_l), _relative(K_r, K_l))
    return worst


def _relative(actual, reference) -> float:
    actual, reference = np.asarray(actual, float), np.asarray(reference, float)
    return float(np.max(np.abs(actual - reference))) / max(1.0, float(np.max(np.abs(reference))))


@pytest.mark.parametrize("case", CASES)
def test_routes_agree_at_nominal_parameters(case):
    desc = description(case)
    worst = compare_routes(desc, inertial="barycentric", seed=CASES.index(case), with_params=False)
    assert len(worst) == 15 and max(worst.values()) <= RTOL, worst


@pytest.mark.parametrize("case, geometry", [("chain2", "nonzero"), ("chain4", "all"), ("chain5", "nonzero"),
                                            ("thesis", "all")])
def test_routes_agree_at_other_parameter_values(case, geometry):
    """Physical parameterization (CoMs, inertias about the CoM or the joint, geometry symbols, also the zero
    offsets with geometry='all'), parameters moved 10 % off nominal: every symbol is wired the same way on both
    routes."""
    desc = description(case)
    worst = compare_routes(desc, inertial="physical", seed=7, with_params=True, geometry=geometry)
    assert max(worst.values()) <= RTOL, worst


def test_the_comparison_catches_a_different_model():
    import dataclasses

    desc = description("chain3")

    def heavier(d):
        links = list(d.links)
        links[2] = dataclasses.replace(links[2], mass=links[2].mass * 1.001)
        return dataclasses.replace(d, links=tuple(links))

    worst = compare_routes(desc, inertial="barycentric", seed=3, with_params=False, perturb=heavier)
    # (Y itself does not depend on the barycentric values it multiplies, so it is not expected to differ)
    for key in ("mass_matrix[0]", "gravity[0]", "inverse_dynamics[0]", "forward_dynamics[0]", "energy[0]"):
        assert worst[key] > 1e3 * RTOL, (key, worst[key])


@pytest.mark.parametrize("case", ["chain1", "chain4", "chain6"])
def test_forward_dynamics_inverts_pinocchio(case):
    """FD(q, qd, tau_pin(q, qd, qdd)) = qdd with Pinocchio's RNEA (joint maps and rotors included)."""
    pin_tests = pytest.importorskip("test_pinocchio")
    chain = pin_tests.random_chain(int(case[-1]))
    model = derive_arm(chain.desc, method="recursive")
    fd = numeric(model.function("forward_dynamics"), backend="vm")
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, qd, qdd = pin_tests.random_state(chain, rng)
        ref = pin_tests.Pin(chain.model, chain.ee_frame, q, qd, qdd, chain.T)
        tau = ref.tau  # Pinocchio's rnea counts the armature (the rotors) itself
        assert_close(fd(q, qd, tau), qdd, f"fd {case}", rtol=1e-10)
        assert _relative(fd(q, qd, 1.01 * tau), qdd) > 1e-6  # a wrong torque is not mapped back to qdd


@pytest.mark.parametrize("case", ["chain0", "chain4", "thesis", "ur5"])
def test_property_checks_pass_on_the_recursive_route(case):
    """Skew symmetry of Mdot - 2C, M symmetric PD and the Hessian of T, Mdot by finite differences, Y phi = tau,
    Jacobians: the same checks as the Lagrangian route's (tests/test_checks.py), on the recursive model."""
    model = derive_arm(description(case), method="recursive")
    report = arm_checks(model, samples=5)
    assert report.all_passed, report.table()


@pytest.mark.parametrize("case", CASES)
def test_recursive_coriolis_matches_the_differentiated_one(case):
    """C by the recursive algorithm (coopsym.symbolic.coriolis) against C = (1/2) dh/dqd (the route before it,
    kept as RecursiveChain.coriolis_by_differentiation), at perturbed parameter values so that every symbol is
    wired; and Mdot - 2C skew-symmetric with Mdot by CRBA's time derivative, both to 1e-12 relative."""
    import casadi as ca

    model = derive_arm(description(case), method="recursive")
    chain, q, qd, p = model.recursive, model.q, model.qd, model.params.symbols
    fn = ca.Function("c", [q, qd, p], [chain.coriolis(qd), chain.coriolis_by_differentiation(qd), model.M_dot])
    rng = np.random.default_rng(3)
    for _ in range(3):
        pv = model.params.nominal * (1.0 + 0.1 * rng.standard_normal(p.shape[0])) + 1e-3 * rng.standard_normal(
            p.shape[0])
        C, C_ref, M_dot = (np.array(x) for x in fn(rng.uniform(-np.pi, np.pi, model.dof), rng.normal(size=model.dof), pv))
        assert_close(C, C_ref, f"{case}: recursive C", rtol=RTOL)
        N = M_dot - 2.0 * C
        assert_close(N + N.T, np.zeros_like(N), f"{case}: Mdot - 2C + (Mdot - 2C)^T", rtol=RTOL * max(1.0, np.abs(M_dot).max()))


def test_recursive_coriolis_comparison_catches_a_wrong_sign():
    """The comparison above fails for a C with the skew part's sign flipped (C^T: same Mdot = C + C^T, wrong C)."""
    import casadi as ca

    model = derive_arm(description("chain2"), method="recursive")
    chain = model.recursive
    fn = ca.Function("c", [model.q, model.qd], model.nominal(chain.coriolis(model.qd).T,
                                                             chain.coriolis_by_differentiation(model.qd)))
    rng = np.random.default_rng(0)
    C_t, C_ref = (np.array(x) for x in fn(rng.uniform(-3, 3, model.dof), rng.normal(size=model.dof)))
    with pytest.raises(AssertionError, match="recursive C"):
        assert_close(C_t, C_ref, "recursive C", rtol=RTOL)


def test_property_checks_catch_a_broken_recursive_coriolis():
    import dataclasses

    import casadi as ca

    model = derive_arm(description("chain0"), method="recursive")
    broken = dataclasses.replace(model, C=model.C + ca.SX(np.diag([1.0, 0.0, 0.0, 0.0])))
    assert not arm_checks(broken, samples=5)["arm.skew"].passed


def test_method_choice():
    """'auto' measures: the route with the smaller M, C, G (recursive on a random 2-joint and 5-joint chain and
    on a planar one); a description that names its route keeps it (the thesis arm: its stored runs are
    Lagrangian), and an explicit method wins over both."""
    import dataclasses

    for case in ("chain0", "planar0"):
        desc = description(case)
        sizes = {m: expression_size(derive_arm(desc, method=m)) for m in ("recursive", "lagrange")}
        assert derive_arm(desc).method == min(sizes, key=sizes.get), sizes
    thesis = thesis_arm(1)
    assert thesis.method == "lagrange" and resolve_method("auto", thesis) == "lagrange"
    assert derive_arm(thesis).method == "lagrange"
    assert derive_arm(thesis, method="recursive").method == "recursive"
    assert derive_arm(dataclasses.replace(thesis, method="auto")).method == "recursive"  # smaller there too
    with pytest.raises(ModelError, match="method must be one of auto, recursive, lagrange, got 'newton'"):
        derive_arm(thesis_arm(1), method="newton")
    with pytest.raises(ModelError, match="method: expected 'auto', 'recursive' or 'lagrange', got 'newton'"):
        dataclasses.replace(thesis, method="newton")


def test_spatial_helpers_match_pinocchio():
    """The spatial helpers against Pinocchio's own spatial algebra: a body's inertia moved to the parent frame
    (SE3.act on Inertia), motion and force transforms, and the two spatial cross products."""
    import casadi as ca

    pin = pytest.importorskip("pinocchio")
    from coopsym.symbolic import spatial as sp

    rng = np.random.default_rng(5)
    placement = pin.SE3(pin.rpy.rpyToMatrix(rng.uniform(-3, 3, 3)), rng.normal(size=3))  # child in parent
    E, r = ca.SX(placement.rotation), ca.SX(placement.translation)
    body = pin.Inertia(2.0, rng.normal(size=3) * 0.1, np.diag([0.3, 0.2, 0.25]))
    pi = body.toDynamicParameters()  # m, m c, inertia about the frame origin (Pinocchio's order)
    I_o = np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])
    m, h, I_p = (np.array(ca.DM(x)) for x in sp.inertia_to_parent(E, r, (ca.SX(pi[0]), ca.SX(pi[1:4]), ca.SX(I_o))))
    ref = placement.act(body).toDynamicParameters()
    assert_close([m.item(), *h.ravel(), I_p[0, 0], I_p[0, 1], I_p[1, 1], I_p[0, 2], I_p[1, 2], I_p[2, 2]], ref,
                 "inertia_to_parent", rtol=1e-13)

    def dm(pair):
        return np.concatenate([np.array(ca.DM(x)).ravel() for x in pair])

    a, b = rng.normal(size=6), rng.normal(size=6)
    mot = (ca.SX(a[:3]), ca.SX(a[3:]))  # (w, v): coopsym's order; Pinocchio's Motion is (linear, angular)
    frc = (ca.SX(b[:3]), ca.SX(b[3:]))  # (n, f); Pinocchio's Force is (linear, angular)
    pm, pf = pin.Motion(a[3:], a[:3]), pin.Force(b[3:], b[:3])
    child = placement.actInv(pm)
    assert_close(dm(sp.motion_to_child(E, r, mot)), np.r_[child.angular, child.linear], "motion_to_child", 1e-13)
    parent = placement.act(pf)
    assert_close(dm(sp.force_to_parent(E, r, frc)), np.r_[parent.angular, parent.linear], "force_to_parent", 1e-13)
    m2 = pin.Motion(b[3:], b[:3])
    cm = pm.cross(m2)
    assert_close(dm(sp.cross_motion(mot, (ca.SX(b[:3]), ca.SX(b[3:])))), np.r_[cm.angular, cm.linear], "crm", 1e-13)
    cf = pm.cross(pf)
    assert_close(dm(sp.cross_force(mot, frc)), np.r_[cf.angular, cf.linear], "crf", 1e-13)
    with pytest.raises(AssertionError):  # a transposed rotation is caught
        assert_close(dm(sp.motion_to_child(E.T, r, mot)), np.r_[child.angular, child.linear], "wrong", 1e-13)


def _regressor_pair(model):
    """A Function (q, qd, qr_dot, qr_ddot, p) -> (Y by the body-level split, Y by the two RNEA passes)."""
    import casadi as ca

    n, chain = model.dof, model.recursive
    qr, qrr = ca.SX.sym("qr", n), ca.SX.sym("qrr", n)
    return ca.Function("y", [model.q, model.qd, qr, qrr, model.params.symbols],
                       [chain.regressor(model.qd, qr, qrr), chain.regressor_by_split(model.qd, qr, qrr)])


def _compare_regressors(model, seed: int) -> float:
    fn = _regressor_pair(model)
    rng = np.random.default_rng(seed)
    k, n, worst = model.params.nominal.size, model.dof, 0.0
    for _ in range(4):
        pv = model.params.nominal * (1.0 + 0.1 * rng.standard_normal(k)) + 1e-3 * rng.standard_normal(k)
        Y, Y_ref = (np.array(x) for x in fn(rng.uniform(-np.pi, np.pi, n), *rng.normal(size=(3, n)), pv))
        worst = max(worst, _relative(Y, Y_ref))
    return worst


@pytest.mark.parametrize("case", CASES)
def test_body_level_regressor_matches_the_two_pass_one(case):
    """Y from one pass of (v, v_r, a_r) and the written-out body blocks (RecursiveChain.regressor) against Y from
    the split's two RNEA passes and the Jacobian of each body force (regressor_by_split, the route before it), at
    random states and perturbed parameters (geometry included), to 1e-12 relative; and fewer instructions."""
    import casadi as ca

    model = derive_arm(description(case), method="recursive", inertial="barycentric")
    assert _compare_regressors(model, CASES.index(case)) <= RTOL
    n, chain = model.dof, model.recursive
    qr, qrr = ca.SX.sym("qr", n), ca.SX.sym("qrr", n)
    sizes = [ca.Function("y", [model.q, model.qd, qr, qrr], [model.nominal(y(model.qd, qr, qrr))]).n_instructions()
             for y in (chain.regressor, chain.regressor_by_split)]
    assert sizes[0] < sizes[1], sizes


def test_body_level_regressor_comparison_catches_another_factorization(monkeypatch):
    """A body force I a_r + v x* I v_r (a valid C(q, qd) qd = h, not the Christoffel one) is caught."""
    import casadi as ca

    from coopsym.symbolic import rnea
    from coopsym.symbolic import spatial as sp

    def unpolarized(vel, ref, acc):
        m, h, I_o = rnea._PI[0], rnea._PI[1:4], rnea._PI_INERTIA
        f = sp.add(sp.inertia_times(m, h, I_o, acc), sp.cross_force(vel, sp.inertia_times(m, h, I_o, ref)))
        return ca.jacobian(ca.vertcat(*f), rnea._PI)

    model = derive_arm(description("chain2"), method="recursive", inertial="barycentric")
    monkeypatch.setattr(rnea, "_reference_body_regressor", unpolarized)
    assert _compare_regressors(model, 0) > 1e-3


def test_composites_through_each_origin_rotation_match_the_lagrangian_route():
    """rnea.inertia_to_parent's paths on one chain: joints about z behind origins that are a signed permutation
    (an exact and an 11-digit quarter turn, snapped), a turn about x written as 1.5708 (3.7e-6 off a quarter
    turn: numeric double angle), one about the joint's own axis and a general rotation (E's rows), and a joint
    about a non-coordinate axis; M, C and the rest against the Lagrangian route to 1e-12."""
    from coopsym.symbolic.bodies import ArmDescription, Inertia, Joint, Link, Origin

    rng = np.random.default_rng(5)
    origins = [(0.0, 0.0, 0.0), (np.pi / 2, 0.0, 0.0), (1.57079632679, 0.0, 3.14159265359), (1.5708, 0.0, 0.0),
               (0.0, 0.0, 0.7), (0.3, -0.4, 1.1), (-1.5708, 0.0, 0.0)]
    axes = [(0.0, 0.0, 1.0)] * 6 + [(0.0, 0.6, 0.8)]
    links = tuple(
        Link(f"l{k}", Joint(f"j{k}", "revolute", axes[k], Origin(tuple(rng.uniform(-0.2, 0.2, 3)), rpy)),
             mass=1.0 + k, com=tuple(rng.uniform(-0.1, 0.1, 3)),
             inertia=Inertia(0.03, 0.02, 0.025, 0.001, -0.002, 0.0015))
        for k, rpy in enumerate(origins))
    worst = compare_routes(ArmDescription("origins", links), inertial="barycentric", seed=11, with_params=False)
    assert max(worst.values()) <= RTOL, worst
