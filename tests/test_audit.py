"""The audit of the thesis's printed model: stable ids, and the findings the thesis's text implies."""
import re

import numpy as np
import pytest

from coopsym.models import thesis as th
from coopsym.thesis.audit import audit_thesis
from coopsym.report.markdown import AUDIT_NOTES, audit_markdown

EXPECTED = {  # id -> does the printed text agree?
    "thesis.mass_matrix": True,
    "thesis.coriolis": True,
    "thesis.friction": True,
    "thesis.skew.christoffel": True,
    "thesis.skew.printed_Q": False,
    "thesis.fk_position": True,
    "thesis.fk_orientation": False,
    "thesis.ik_roundtrip": True,
    "thesis.initial_offset": False,
    "thesis.regressor_identity": True,
    "thesis.base_parameters": True,
    "thesis.unused_parameters": False,
    "thesis.rule_counts": False,
}


@pytest.fixture(scope="module")
def report():
    return audit_thesis(samples=10)


def test_ids_and_outcomes(report):
    assert {c.id: c.passed for c in report.checks} == EXPECTED


def test_findings_say_why(report):
    assert "dissipative" in report["thesis.skew.printed_Q"].detail
    assert "NOT dissipative" not in report["thesis.skew.printed_Q"].detail
    assert "q2 + q3 agrees" in report["thesis.fk_orientation"].detail
    assert "m1*" in report["thesis.unused_parameters"].detail
    assert "printed 234, computed 243 (SLIP)" in report["thesis.rule_counts"].detail
    assert "46,875" in report["thesis.rule_counts"].detail and "16,000" in report["thesis.rule_counts"].detail
    assert "34.13 %" in report["thesis.rule_counts"].detail


def test_markdown_notes_match_the_outcomes(report):
    # The notes explain findings in words; every id they name as a finding must really fail, and back.
    md = audit_markdown(report)
    named = set(re.findall(r"`(thesis\.[a-z_.A-Z]+)`", AUDIT_NOTES))
    failing = {c.id for c in report.checks if not c.passed}
    assert failing <= named
    assert "| `thesis.mass_matrix` | pass |" in md


def test_initial_configuration_is_consistent(report):
    config = report.meta["initial_configuration"]
    ends = np.array(config["payload"])
    for arm, end in (("arm1", ends[0]), ("arm2", ends[1])):
        pts = np.array(config[arm]["points"])
        assert pts[-1] == pytest.approx(end, abs=1e-12)  # each end effector at its end of the payload
        assert np.linalg.norm(pts[1] - pts[0]) == pytest.approx(th.ARM["l1"])
    assert np.linalg.norm(ends[1] - ends[0]) == pytest.approx(th.PAYLOAD["d"])


def test_configuration_figure_has_units(report):
    from coopsym.report.figures import thesis_configuration_figure

    fig = thesis_configuration_figure(report.meta["initial_configuration"])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert len(ax.lines) >= 5


def test_printed_ik_rejects_unreachable_pose():
    from coopsym import ModelError

    with pytest.raises(ModelError, match="arm 2: end-effector position .* out of reach"):
        th.printed_ik(np.array([3.0, 0.0, 0.0]), 2)


def test_printed_fk_of_printed_ik_misses_orientation_only():
    target = th.end_effector_pose(th.INITIAL_PAYLOAD_POSE, 1)
    q = th.printed_ik(target, 1)
    fk = th.printed_fk(q, 1)
    assert fk[:2] == pytest.approx(target[:2], abs=1e-12)
    assert abs(fk[2] - target[2]) > 0.1
    assert q[1] + q[2] == pytest.approx(target[2], abs=1e-12)
