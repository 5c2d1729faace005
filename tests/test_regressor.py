"""Regressors: linearity verified, nonlinear parameters named, base parameters against closed forms."""
import numpy as np
import pytest

from coopsym import ArmDescription, Inertia, Joint, Link, ModelError, NonlinearParameterError, Origin, derive_arm
from coopsym.codegen import numeric
from coopsym.symbolic.regressor import (base_parameters, linear_parameter_names, random_states, regressor,
                                        stacked_regressor)


def planar_2r(gravity=(0.0, 0.0, 0.0), about="com"):
    """Planar elbow arm: l1 = 0.5, centres of mass at 0.2 and 0.15, masses 2 and 1."""
    return ArmDescription("two_r", (
        Link("link1", Joint("j1"), 2.0, com=(0.2, 0.0, 0.0), inertia=Inertia.planar_z(0.03)),
        Link("link2", Joint("j2", origin=Origin((0.5, 0.0, 0.0))), 1.0, com=(0.15, 0.0, 0.0),
             inertia=Inertia.planar_z(0.05 if about == "joint" else 0.02, about=about)),
    ), gravity=gravity)


def test_lengths_and_centres_of_mass_are_named_as_nonlinear():
    model = derive_arm(planar_2r())
    with pytest.raises(NonlinearParameterError) as exc:
        regressor(model, ["j2.origin_x", "link2.com_x", "link2.mass"])
    assert set(exc.value.names) == {"j2.origin_x", "link2.com_x"}  # the mass itself enters linearly
    assert "nonlinear in parameter 'j2.origin_x'" in str(exc.value)


def test_products_of_linear_parameters_are_reported_as_pairs():
    # With link 2's inertia about its joint, its CoM only enters through m*c: m and c are each linear, not both.
    model = derive_arm(planar_2r(about="joint"))
    regressor(model, ["link2.mass"])
    regressor(model, ["link2.com_x"])
    with pytest.raises(NonlinearParameterError) as exc:
        regressor(model, ["link2.mass", "link2.com_x"])
    assert exc.value.names == ()
    assert exc.value.products == (("link2.mass", "link2.com_x"),)


def test_unknown_parameter_suggests_close_names():
    model = derive_arm(planar_2r())
    with pytest.raises(ModelError, match=r"unknown parameter 'link2.masss' \(did you mean link2.mass"):
        regressor(model, ["link2.masss"])


def test_regressor_of_the_mass_matches_finite_difference_in_the_mass():
    # Y's column for a parameter is d tau / d p: compare with two derivations at different masses.
    desc = planar_2r(gravity=(0.0, -9.81, 0.0))
    reg = regressor(derive_arm(desc), ["link2.mass"])
    y = numeric(reg.function(), backend="vm")
    import dataclasses
    heavier = dataclasses.replace(desc, links=(desc.links[0], dataclasses.replace(desc.links[1], mass=2.0)))
    tau = [numeric(derive_arm(d).function("inverse_dynamics"), backend="vm") for d in (desc, heavier)]
    rng = np.random.default_rng(1)
    for s in random_states(2, 5, rng):
        q, qd, _, qdd = np.split(s, 4)
        Y, Yk = y(q, qd, qd, qdd)
        assert Y[:, 0] == pytest.approx(tau[1](q, qd, qdd) - tau[0](q, qd, qdd), rel=1e-12, abs=1e-12)
        assert Yk + Y[:, 0] * 1.0 == pytest.approx(tau[0](q, qd, qdd), rel=1e-12, abs=1e-12)


def test_base_parameters_of_planar_2r_closed_form():
    # Without gravity M depends on 3 constants: a1 = I1 + m1 c1^2 + m2 l1^2 + I2 + m2 c2^2, b = m2 l1 c2,
    # d = I2 + m2 c2^2 (e.g. Spong et al., planar elbow arm). Gravity in the plane adds m1 c1 + m2 l1 ...
    names = ["link1.mass", "link1.izz", "link2.mass", "link2.izz"]
    flat = base_parameters(derive_arm(planar_2r()), names)
    assert flat.rank == 3
    vertical = base_parameters(derive_arm(planar_2r(gravity=(0.0, -9.81, 0.0))), names)
    assert vertical.rank == 4
    assert flat.no_effect == ()


def test_base_parameters_reproduce_the_torque():
    model = derive_arm(planar_2r())
    names = linear_parameter_names(model)
    bp = base_parameters(model, names)
    reg = regressor(model, names)
    W = stacked_regressor(reg, random_states(2, 30, np.random.default_rng(7)))
    phi = dict(zip(names, reg.phi_nominal))
    cols = [names.index(n) for n in bp.base]
    full = W @ reg.phi_nominal
    reduced = W[:, cols] @ bp.values(phi)
    assert np.allclose(full, reduced, rtol=1e-10, atol=1e-10)
    # ... and a base set that drops a dependent column without regrouping does not.
    assert not np.allclose(full, W[:, cols] @ reg.phi_nominal[cols], rtol=1e-6)


def test_barycentric_regressor_is_complete():
    # In the barycentric parameterization with no friction, tau = Y phi exactly (Y_known = 0).
    model = derive_arm(planar_2r(gravity=(0.0, -9.81, 0.0)), inertial="barycentric")
    names = [n for n in linear_parameter_names(model) if not n.endswith(("viscous", "coulomb"))]
    reg = regressor(model, names)
    y = numeric(reg.function(), backend="vm")
    for s in random_states(2, 5, np.random.default_rng(2)):
        _, Yk = y(*np.split(s, 4))
        assert np.abs(Yk).max() < 1e-12
