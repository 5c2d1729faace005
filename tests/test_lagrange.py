"""Derivation: closed-form cases and structural properties of the derived model."""
import math

import casadi as ca
import numpy as np
import pytest

from coopsym import ArmDescription, Coordinate, Inertia, Joint, Link, ModelError, Origin, Rotor, derive_arm
from coopsym.codegen import numeric


def _vm(model, name):
    return numeric(model.function(name), backend="vm")


def test_prismatic_point_mass_closed_form():
    # One prismatic joint along world x carrying m: M = m, C = 0, G = -m g_x, tau = m a - m g_x.
    m, g = 2.5, (3.0, 0.0, -9.81)
    desc = ArmDescription("slider", (Link("cart", Joint("x", "prismatic", (1.0, 0.0, 0.0)), m, inertia=Inertia(0.1, 0.1, 0.1)),),
                          gravity=g)
    model = derive_arm(desc)
    q, qd = np.array([0.7]), np.array([-1.3])
    # M and C stay matrices for one joint; G (a vector of length 1) comes back as a float
    assert _vm(model, "mass_matrix")(q) == pytest.approx(np.array([[m]]))
    assert _vm(model, "gravity")(q) == pytest.approx(-m * g[0])
    assert np.all(_vm(model, "coriolis")(q, qd) == 0.0)
    T_ee, pose = _vm(model, "fk")(q)
    assert T_ee[:3, 3] == pytest.approx([0.7, 0.0, 0.0])


def test_rotor_adds_inertia_times_ratio_squared():
    link = Link("l", Joint("j"), 1.0, com=(0.3, 0.0, 0.0), inertia=Inertia.planar_z(0.05))
    bare = derive_arm(ArmDescription("a", (link,), gravity=(0, 0, 0)))
    geared = derive_arm(ArmDescription("a", (link,), gravity=(0, 0, 0), rotors=(Rotor("motor", 2e-4, "j", 50.0),)))
    q = np.array([0.4])
    # A single link about its joint: M = I_c + m c^2 (parallel axis), plus the rotor J r^2.
    assert _vm(bare, "mass_matrix")(q)[0, 0] == pytest.approx(0.05 + 1.0 * 0.3**2)
    assert (_vm(geared, "mass_matrix")(q) - _vm(bare, "mass_matrix")(q))[0, 0] == pytest.approx(2e-4 * 50.0**2)


def test_kinetic_energy_is_quadratic_form_of_M(thesis_model):
    rng = np.random.default_rng(3)
    energy, mass = _vm(thesis_model, "energy"), _vm(thesis_model, "mass_matrix")
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 3), rng.normal(size=3)
        T, V = energy(q, qd)
        assert T == pytest.approx(0.5 * qd @ mass(q) @ qd, rel=1e-13)
        assert V == 0.0  # horizontal plane


def test_coulomb_sign_and_smoothing():
    link = Link("l", Joint("j"), 1.0, inertia=Inertia.planar_z(0.05))
    desc = ArmDescription("a", (link,), coordinates=(Coordinate("j", viscous=0.5, coulomb=0.2),), gravity=(0, 0, 0))
    exact = _vm(derive_arm(desc), "friction")
    smooth = _vm(derive_arm(desc, coulomb_smoothing=0.01), "friction")
    assert exact(np.array([0.1]), np.array([0.1])) == pytest.approx(0.5 * 0.1 + 0.2)
    assert exact(np.array([-0.1]), np.array([0.0])) == pytest.approx(-0.2)
    assert smooth(np.array([0.005]), np.array([0.0])) == pytest.approx(0.2 * math.tanh(0.5))
    with pytest.raises(ModelError, match="coulomb_smoothing"):
        derive_arm(desc, coulomb_smoothing=-1.0)


def test_pose_kinds_and_psi_does_not_wrap(thesis_model):
    assert thesis_model.pose_kind == "planar"
    fk = _vm(thesis_model, "fk")
    _, pose = fk(np.array([0.0, 3.0, 3.0]))
    assert pose[2] == pytest.approx(6.0)  # q2 + q3, continuous (atan2 would give 6 - 2 pi)
    spatial = derive_arm(ArmDescription("s", (
        Link("l1", Joint("j1", axis=(0.0, 0.0, 1.0)), 1.0, inertia=Inertia(0.1, 0.1, 0.1)),
        Link("l2", Joint("j2", axis=(0.0, 1.0, 0.0), origin=Origin((0.0, 0.0, 0.3))), 1.0, inertia=Inertia(0.1, 0.1, 0.1)),
    )))
    assert spatial.pose_kind == "spatial"
    assert spatial.pose.shape == (6, 1)


def test_christoffel_matrix_structure(thesis_model):
    # C qd must equal the classical Coriolis/centrifugal vector d/dt(M qd) - dT/dq (Lagrange's equations).
    qd_sym = thesis_model.qd
    vec = ca.jtimes(ca.mtimes(thesis_model.M, qd_sym), thesis_model.q, qd_sym) - ca.jacobian(
        thesis_model.kinetic_energy, thesis_model.q).T
    f = ca.Function("h", [thesis_model.q, qd_sym], [thesis_model.nominal(vec), thesis_model.nominal(ca.mtimes(thesis_model.C, qd_sym))])
    rng = np.random.default_rng(0)
    for _ in range(5):
        a, b = f(rng.uniform(-3, 3, 3), rng.normal(size=3))
        assert np.allclose(np.array(a), np.array(b), atol=1e-13)


def test_unknown_function_name_lists_valid_ones(thesis_model):
    with pytest.raises(ModelError, match="available: fk, jacobian"):
        thesis_model.function("mass")


def test_function_with_params_matches_nominal(thesis_model):
    f = thesis_model.function("mass_matrix", with_params=True)
    assert f.name_in() == ["q", "p"]
    q = np.array([0.2, -0.4, 1.0])
    p = thesis_model.params.nominal.copy()
    assert np.allclose(np.array(f(q, p)), np.array(thesis_model.function("mass_matrix")(q)), atol=1e-15)
    p[thesis_model.params.indices(["link3.mass"])[0]] += 1.0
    assert not np.allclose(np.array(f(q, p)), np.array(thesis_model.function("mass_matrix")(q)))
