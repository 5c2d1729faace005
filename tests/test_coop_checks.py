"""Each cooperative check passes on the derived thesis system and fails on a case built to break it."""
import dataclasses
import json
import types

import casadi as ca
import numpy as np
import pytest

from coopsym.checks import CheckReport, CheckResult
from coopsym.cli import main
from coopsym.coop_checks import (CoopFunctions, check_internal_forces_sum, check_load_distribution,
                                 check_regressor_identity, check_skew_printed_form, coop_samples, cooperative_checks)
from coopsym.models.thesis import thesis_system
from coopsym.symbolic.cooperative import derive_cooperative

COOP_IDS = ("coop.load_distribution", "coop.jacobian_chain", "coop.jacobian_fd", "coop.mass_positive_definite",
            "coop.skew", "coop.skew.printed_form", "coop.mdot0_notation", "coop.regressor_identity",
            "coop.internal_forces_sum")


@pytest.fixture(scope="module")
def system():
    return derive_cooperative(thesis_system())


@pytest.fixture(scope="module")
def report(system):
    return cooperative_checks(system, samples=8)


def test_every_check_but_the_printed_form_passes_on_the_thesis_system(report):
    assert report.ids == COOP_IDS
    for c in report.checks:
        assert isinstance(c, CheckResult) and c.samples >= 1
        if c.id != "coop.skew.printed_form":
            assert c.passed, report.table()
    assert report["coop.skew"].max_residual < 1e3 * np.finfo(float).eps
    assert report.passed and not report.all_passed
    assert [c.id for c in report.findings] == ["coop.skew.printed_form"] and report.failures == ()


def test_printed_form_fails_with_cdot_and_holds_without(system, report):
    printed = report["coop.skew.printed_form"]
    assert not printed.passed and printed.max_residual > 1e-3
    assert "with cdot = 0 it holds" in printed.detail
    fns = CoopFunctions.of(system.arms[0], regressor_sets=())
    samples = [dataclasses.replace(s, c_dot=np.zeros(3)) for s in coop_samples(3, 3, 4, 0)]
    assert check_skew_printed_form([(fns, samples)]).passed


def test_mdot0_notation_reports_both_readings(report):
    c = report["coop.mdot0_notation"]
    assert c.passed and "(a) makes (3.13) hold, (b) does not" in c.detail
    rb = float(c.detail.split("Jdot^T diag(c) M0 J: ")[1].split(" ")[0])
    assert rb > 1e-3


def _with_arm(system, index, **fields):
    arms = list(system.arms)
    arms[index] = dataclasses.replace(arms[index], **fields)
    return dataclasses.replace(system, arms=tuple(arms))


def _eye(scale):
    return scale * ca.SX.eye(3)


@pytest.mark.parametrize("field, make, failing", [
    ("J_phi", lambda dm: 1.001 * dm.J_phi, ("coop.jacobian_chain", "coop.jacobian_fd")),
    ("J_ce", lambda dm: dm.J_ce + 1e-3 * ca.SX.ones(3, 3), ("coop.jacobian_chain",)),
    ("D", lambda dm: dm.D - _eye(10.0), ("coop.mass_positive_definite",)),
    ("D", lambda dm: dm.D + ca.SX(np.triu(np.ones((3, 3)), 1)), ("coop.mass_positive_definite",)),
    ("C", lambda dm: dm.C + _eye(0.1), ("coop.skew", "coop.mdot0_notation")),
    # C_i with the full time derivative d/dt (J^T M0 J): reading (b) of "Mdot_0(q_i)" breaks (3.13).
    ("C", lambda dm: dm.C + ca.mtimes([dm.J_phi_dot.T, ca.diag(dm.c), dm.payload.M0, dm.J_phi]),
     ("coop.skew", "coop.mdot0_notation")),
])
def test_each_check_fails_when_its_property_is_broken(system, field, make, failing):
    index = 1  # break arm 2: the detail must name it
    broken = _with_arm(system, index, **{field: make(system.arms[index])})
    rep = cooperative_checks(broken, samples=3)
    for check_id in failing:
        assert not rep[check_id].passed, rep.table()
        assert "arm 2" in rep[check_id].detail
    assert rep["coop.regressor_identity"].passed  # the regressor follows the (broken) model it was taken of


def test_regressor_identity_fails_against_wrong_dynamics(system):
    dm = system.arms[0]
    good = CoopFunctions.of(dm)
    samples = coop_samples(3, 3, 3, 0)
    assert check_regressor_identity([(good, samples)]).passed
    heavier = dataclasses.replace(dm, G=dm.G + 0.1, D=1.001 * dm.D)
    wrong = dataclasses.replace(good, dynamics=CoopFunctions.of(heavier, regressor_sets=()).dynamics)
    assert not check_regressor_identity([(wrong, samples)]).passed


def test_load_distribution_and_internal_forces_fail_when_c_does_not_sum_to_identity(system):
    good = ((0.5, 0.5, 0.5), (0.5, 0.5, 0.5))
    assert check_load_distribution(good).passed and check_internal_forces_sum(good, 5, 0).passed
    thirds = ((1 / 3, 0.25, 0.9), (2 / 3, 0.75, 0.1))
    assert check_load_distribution(thirds).passed and check_internal_forces_sum(thirds, 5, 0).passed
    too_much = ((0.5, 0.5, 0.5), (0.6, 0.5, 0.5))
    res = check_load_distribution(too_much)
    assert not res.passed and res.max_residual == pytest.approx(0.1)
    assert not check_internal_forces_sum(too_much, 5, 0).passed
    negative = ((1.2, 0.5, 0.5), (-0.2, 0.5, 0.5))
    res = check_load_distribution(negative)
    assert not res.passed and res.max_residual < 1e-12 and "arm 2" in res.detail
    # The description refuses such a c_i, so the report-level path is exercised with a stand-in description.
    fake = types.SimpleNamespace(load_distribution=too_much)
    rep = cooperative_checks(dataclasses.replace(system, description=fake), samples=2)
    assert not rep["coop.load_distribution"].passed and not rep["coop.internal_forces_sum"].passed


def test_report_passes_with_findings_and_fails_on_a_failed_check():
    ok = CheckResult("a.x", True, 0.0, 1.0, "")
    finding = CheckResult("coop.skew.printed_form", False, 1.0, 0.0, "", finding=True)
    bad = CheckResult("coop.skew", False, 1.0, 0.0, "")
    assert CheckReport("t", (ok, finding)).passed
    assert not CheckReport("t", (ok, finding, bad)).passed
    # the role is data on the check, not its name: the same id without the flag is a failure
    assert not CheckReport("t", (ok, CheckResult("coop.skew.printed_form", False, 1.0, 0.0, ""))).passed
    text = CheckReport("t", (ok, finding, bad)).table()
    assert "finding" in text and "FAIL" in text and "1 of 3 checks FAILED: coop.skew" in text


def test_cli_check_thesis_merges_arm_and_cooperative_checks(capsys):
    assert main(["check", "thesis", "--json", "--samples", "5"]) == 0
    data = json.loads(capsys.readouterr().out)
    ids = [c["id"] for c in data["checks"]]
    for expected in ("arm.skew", "coop.skew", "coop.regressor_identity", "coop.jacobian_chain",
                     "coop.load_distribution", "coop.skew.printed_form"):
        assert expected in ids
    assert len(ids) == len(set(ids))
    assert all(c["passed"] for c in data["checks"] if not c["id"].endswith(".printed_form"))
    # the JSON, the table and the exit status say the same: no failure, one finding about the printed text
    assert data["passed"] is True and data["failures"] == [] and data["findings"] == ["coop.skew.printed_form"]
    printed = next(c for c in data["checks"] if c["id"] == "coop.skew.printed_form")
    assert printed["status"] == "finding" and printed["finding"] is True
    assert main(["check", "thesis", "--samples", "3"]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and "1 finding(s) about the thesis's printed text" in out
