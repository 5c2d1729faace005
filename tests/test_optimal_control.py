"""Compiled functions carry their derivatives when asked, so casadi.Opti solves on them."""
import casadi as ca
import numpy as np
import pytest

import coopsym
from coopsym.codegen import compile_function, derivative_functions
from coopsym.control.trajectory_optimization import point_to_point
from coopsym.errors import ConfigError
from coopsym.models.thesis import thesis_arm

START, GOAL = [0.0, 1.0, 0.0], [0.6, 1.6, -0.3]


@pytest.fixture(scope="module")
def inverse_dynamics():
    return coopsym.derive_arm(thesis_arm(1), coulomb_smoothing=0.01).function("inverse_dynamics")


def test_compiled_derivatives_equal_the_symbolic_ones(inverse_dynamics):
    compiled = compile_function(inverse_dynamics, derivatives=2).function
    q, qd, qdd = (ca.MX.sym(n, 3) for n in ("q", "qd", "qdd"))
    x = ca.vertcat(q, qd, qdd)
    rng = np.random.default_rng(3)
    for fn_kind in ("jacobian", "hessian"):
        outs = []
        for fn in (inverse_dynamics, compiled):
            tau = fn(q, qd, qdd)
            expr = ca.jacobian(tau, x) if fn_kind == "jacobian" else ca.hessian(ca.sumsqr(tau), x)[0]
            outs.append(ca.Function("d", [x], [expr]))
        for _ in range(5):
            point = rng.normal(size=9)
            ref, got = (np.asarray(f(point)) for f in outs)
            assert np.allclose(got, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max()), fn_kind


def test_opti_solves_on_the_compiled_function_as_on_the_symbolic_one(inverse_dynamics):
    symbolic = point_to_point(inverse_dynamics, START, GOAL)
    compiled = point_to_point(compile_function(inverse_dynamics, derivatives=2), START, GOAL)
    assert symbolic.success and compiled.success, (symbolic.status, compiled.status)
    assert compiled.effort == pytest.approx(symbolic.effort, rel=1e-8)
    assert np.allclose(compiled.q, symbolic.q, atol=1e-7)
    # the solution is a motion from rest to rest whose torques are the model's inverse dynamics
    assert np.allclose(compiled.q[0], START) and np.allclose(compiled.q[-1], GOAL)
    assert np.allclose(compiled.qd[[0, -1]], 0.0, atol=1e-9)
    tau = np.array([np.asarray(inverse_dynamics(compiled.q[k], compiled.qd[k], compiled.qdd[k])).ravel()
                    for k in range(len(compiled.tau))])
    assert np.allclose(tau, compiled.tau, atol=1e-9)


def test_without_derivatives_opti_is_refused_with_what_to_do(inverse_dynamics):
    with pytest.raises(ConfigError, match="derivatives=2"):
        point_to_point(compile_function(inverse_dynamics), START, GOAL)
    with pytest.raises(ConfigError, match="expected one of"):
        compile_function(inverse_dynamics, derivatives=3)


def test_derivative_functions_are_named_for_casadi_external(inverse_dynamics):
    names = [f.name() for f in derivative_functions(inverse_dynamics, 2)]
    base = inverse_dynamics.name()
    assert names[:3] == [base, f"fwd1_{base}", f"adj1_{base}"] and len(names) == 7
