"""The report's FL and effort narrative (report/comparisons.py) is computed from the stored numbers: the committed
report's sentences are what the committed reproduce.json renders, and changing a number that decides a clause
changes the clause (each perturbation below flips one verdict the committed text states)."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from coopsym.thesis.comparisons import effort_markdown, fl_verdict, motion_share
from coopsym.thesis.report import _squeeze_reason

REPORTS = Path(__file__).resolve().parents[1] / "reports"


@pytest.fixture(scope="module")
def data():
    return json.loads((REPORTS / "reproduce.json").read_text())


def test_committed_report_carries_the_narrative_its_numbers_give(data):
    text = (REPORTS / "REPORT.md").read_text()
    fl = fl_verdict(data["experiments"])
    assert fl in text
    assert effort_markdown(data)[-2] in text
    assert _squeeze_reason(data["experiments"]) in text
    # what the committed numbers say, clause by clause
    for clause in ("leaves the squeeze untracked", ": Fig. 4.2-4.3", "grows at every step",
                   "keeps growing after the motion stops", "Fig. 4.5's growth", "while the position still settles",
                   "diverges at 1.794 s", "at the start rather than 'towards the end'", "nearly invisible",
                   "tracks the squeeze open-loop", "reproduces neither figure"):
        assert clause in fl, clause


def _flip(data, key, path, value):
    d = copy.deepcopy(data)
    node = d["experiments"][key]
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return fl_verdict(d["experiments"])


def test_each_fl_clause_follows_its_numbers(data):
    # FL exact model: a squeeze that is tracked is not Fig. 4.2-4.3
    s = _flip(data, "fl_exact", ("steps", "force"), [0.1] * 10)
    assert "tracks the squeeze too" in s and ": Fig. 4.2-4.3" not in s
    # a position step missed
    s = _flip(data, "fl_exact", ("steps", "position"), [2e-3] * 10)
    assert "does not track each position step" in s and ": Fig. 4.2-4.3" not in s
    # 1.01 x, force term unscaled: a force error that falls from step to step is no growth
    s = _flip(data, "fl_model_1.01", ("steps", "force"), [50.0 - k for k in range(10)])
    assert "rises at 0 of 9 steps" in s and "Fig. 4.5's growth" not in s
    s = _flip(data, "fl_model_1.01", ("criterion", "force"), 40.0)    # below the 5 s before 30 s (45.3 N)
    assert "stops growing once the motion stops" in s
    # force term scaled: the divergence time decides "towards the end"
    s = _flip(data, "fl_model_1.01_force_scaled", ("diverged", "time"), 28.0)
    assert "towards the end, as in Fig. 4.4" in s and "at the start" not in s
    s = _flip(data, "fl_model_1.01_force_scaled", ("diverged",), None)
    assert "does not diverge in the run" in s
    # compliant: a model error that moves the force error by 1 N (2x its line) is visible
    ref = data["experiments"]["fl_exact_compliant"]["criterion"]["force"]
    s = _flip(data, "fl_model_1.01_compliant", ("criterion", "force"), ref + 1.0)
    assert "model error visible" in s and "nearly invisible" not in s
    # the feedforward variant: an untracked squeeze reproduces Fig. 4.2-4.3
    s = _flip(data, "fl_ff_exact", ("criterion", "force"), 5.0)
    assert "does not track the squeeze" in s and "reproduces Fig. 4.2-4.3" in s
    s = _flip(data, "fl_ff_model_1.01", ("criterion", "force"), 5.0)
    assert "reproduces Fig. 4.4-4.5" in s


def test_effort_reason_follows_its_numbers(data):
    E = data["experiments"]
    fl, cac = motion_share(E)
    assert fl == pytest.approx(sum(map(sum, E["fl_exact"]["effort_first_30s"].values())))
    assert cac == pytest.approx(E["cac_alpha0"]["summary"]["effort_total"], rel=1e-9)
    line = effort_markdown(data)[-2]
    assert f"({100 * fl / cac:.0f} %)" in line and "leaves the squeeze untracked" in line
    d = copy.deepcopy(data)
    d["experiments"]["fl_exact"]["steps"]["force"] = [0.1] * 10
    assert "tracks the squeeze here" in effort_markdown(d)[-2]
    # the "mostly the static squeeze" reason is given only while FL's share is small
    assert f"needs {100 * fl / cac:.0f} % of the CAC's" in _squeeze_reason(E)
    d = copy.deepcopy(data)
    d["experiments"]["fl_exact"]["effort_first_30s"] = copy.deepcopy(E["cac_alpha0"]["summary"]["effort_per_joint"])
    assert _squeeze_reason(d["experiments"]) == ""
