"""Each property check passes on a derived model and fails on a case built to break it."""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from coopsym.checks import (ArmFunctions, CheckReport, arm_checks, check_regressor_identity, result,
                            sample_states)
from coopsym.codegen import numeric

ARM_CHECK_IDS = {"arm.mass_symmetric", "arm.mass_positive_definite", "arm.mass_matrix_hessian", "arm.skew",
                 "arm.mass_dot_fd",
                 "arm.regressor_identity", "arm.jacobian_fd", "arm.analytic_jacobian_fd", "arm.jacobian_dot_fd"}


def test_all_checks_pass_on_the_derived_thesis_arm(thesis_model):
    report = arm_checks(thesis_model, samples=10)
    assert set(report.ids) == ARM_CHECK_IDS
    assert report.all_passed, report.table()
    for c in report.checks:
        assert c.samples == 10 and c.max_residual <= c.tolerance


def _broken(model, **fields):
    return dataclasses.replace(model, **fields)


@pytest.mark.parametrize("field, make, failing", [
    ("C", lambda m: m.C + ca.SX(np.diag([1.0, 0.0, 0.0])), "arm.skew"),
    ("M", lambda m: m.M - 50.0 * ca.SX.eye(3), "arm.mass_positive_definite"),
    ("M", lambda m: m.M * 1.001, "arm.mass_matrix_hessian"),
    ("M", lambda m: m.M + ca.SX(np.triu(np.ones((3, 3)), 1)), "arm.mass_symmetric"),
    ("M_dot", lambda m: 1.01 * m.M_dot, "arm.mass_dot_fd"),
    ("J", lambda m: ca.vertcat(1.001 * m.J[:3, :], m.J[3:, :]), "arm.jacobian_fd"),
    ("J_analytic", lambda m: m.J_analytic + 1e-3 * ca.SX.ones(3, 3), "arm.analytic_jacobian_fd"),
    ("J_dot", lambda m: 0.99 * m.J_dot, "arm.jacobian_dot_fd"),
])
def test_each_check_fails_when_its_property_is_broken(thesis_model, field, make, failing):
    report = arm_checks(_broken(thesis_model, **{field: make(thesis_model)}), samples=5)
    assert not report[failing].passed, report.table()


def test_regressor_identity_fails_against_wrong_dynamics(thesis_model):
    states = sample_states(3, 5, 0)
    good = ArmFunctions.of(thesis_model)
    assert check_regressor_identity(thesis_model, good, states, "arm").passed
    heavier = dataclasses.replace(thesis_model, M=thesis_model.M * 1.001)
    wrong = dataclasses.replace(good, mass_matrix=numeric(heavier.function("mass_matrix"), backend="vm"))
    assert not check_regressor_identity(thesis_model, wrong, states, "arm").passed


def test_nan_residual_never_passes():
    assert not result("x", float("nan"), 1.0, "", 1).passed
    assert result("x", 0.5, 1.0, "", 1).passed


def test_report_json_shape(thesis_model):
    import json

    report = arm_checks(thesis_model, samples=3)
    data = json.loads(report.to_json())
    assert {"id", "passed", "max_residual", "tolerance", "detail"} <= set(data["checks"][0])
    with pytest.raises(KeyError, match="no check"):
        report["nope"]
    assert isinstance(report, CheckReport) and "arm.skew" in report.table()
