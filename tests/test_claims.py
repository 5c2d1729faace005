"""The one criterion (coopsym.thesis.verdicts) and the claims table (coopsym.thesis.claims) on made-up numbers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from coopsym.thesis.claims import Part, claim_rows, claims_markdown, judge_parts
from coopsym.thesis.verdicts import CRITERION, FORCE_TOL, MOMENT_TOL, ORIENT_TOL, POS_TOL, settling_time


def test_settling_time():
    t = np.arange(10.0)
    assert settling_time(t, np.array([5, 5, 0.1, 5, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]), 1.0) == 4.0
    assert settling_time(t, np.full(10, 0.1), 1.0) == 0.0
    assert settling_time(t, np.r_[np.full(9, 0.1), 2.0], 1.0) is None       # ends above: never settled
    assert settling_time(t, np.r_[np.full(9, 0.1), np.nan], 1.0) is None    # NaN is not below


def test_margins_and_the_deciding_part():
    # below the line: (line - value) / line; above: (value - line) / line; all-of takes the smallest
    assert Part("p", 0.8e-3, POS_TOL, "<").margin == pytest.approx(0.2)
    assert Part("f", 0.6, FORCE_TOL, ">").margin == pytest.approx(0.2)
    assert Part("s", None, 1.0, ">").margin == -math.inf                     # never measured: the wrong side
    assert Part("t", math.inf, 21.0, ">").margin == math.inf and Part("t", math.inf, 35.0, "<").margin == -math.inf
    holds, m, d = judge_parts([Part("a", 0.1, 1.0, "<"), Part("b", 0.95, 1.0, "<")])
    assert holds and m == pytest.approx(0.05) and d.what == "b"
    holds, m, _ = judge_parts([Part("a", 2.0, 1.0, "<"), Part("b", 0.5, 1.0, "<")], "any")
    assert holds and m == pytest.approx(0.5)


def _crit(pos, force, settle=1.0, lines=None, orient=1e-5, moment=1e-4):
    conv = pos < POS_TOL and force < FORCE_TOL
    return {"position": pos, "force": force, "orientation": orient, "moment": moment, "converged": conv,
            "settling_position": settle, "settling_force": settle, "settling_both": settle if conv else None,
            "settling_lines": lines or {"1": settle, "0.3": settle, "0.1": settle},
            "position_half": pos, "force_half": force}


def _data(cac_alpha1=(7.5e-4, 0.30), efforts=(100.0, 95.0, 90.0)):
    eff = {"arm1": [1.0, 1.0, 1.0], "arm2": [1.0, 1.0, 1.0]}
    E = {}
    for c, tot in zip(("cac", "afc", "hic"), efforts):
        s = {"cac": 1.0, "afc": 2.0, "hic": 3.0}[c]
        E[f"{c}_alpha0"] = {"criterion": _crit(1e-5, 1e-3, s), "diverged": None,
                            "summary": {"effort_total": tot, "effort_per_joint": eff}}
        E[f"{c}_alpha1"] = {"criterion": _crit(2e-4, 0.1), "diverged": None, "summary": {"effort_total": tot}}
    E["cac_alpha1"]["criterion"] = _crit(*cac_alpha1)
    sweep = [{"controller": c, "alpha": a, "summary": {"max_abs_position_error_last_5s": 1e-4,
                                                       "max_abs_force_error_last_5s": 0.1}, "diverged": None}
             for c in ("cac", "afc", "hic") for a in (0.0, 1.0, 2.5)]
    for r in sweep:
        if r["alpha"] == 1.0:
            r["summary"] = {"max_abs_position_error_last_5s": E[f"{r['controller']}_alpha1"]["criterion"]["position"],
                            "max_abs_force_error_last_5s": E[f"{r['controller']}_alpha1"]["criterion"]["force"]}
    return {"experiments": E, "sweep": sweep}


def test_the_criterion_judges_every_row_the_same_way():
    rows = {r["key"]: r for r in claim_rows(_data())}
    # 0.75 mm / 0.30 N is below both lines: "neither error converges" fails, by the part farther from flipping
    # (force -40 %; position -25 %): both must rise above their lines
    assert rows["cac_alpha1"]["holds"] is False and rows["afc_alpha1"]["holds"] is True
    assert rows["cac_alpha1"]["margin"] == pytest.approx(-0.4) and "force" in rows["cac_alpha1"]["deciding"]
    assert rows["slower"]["holds"] is True and rows["robust"]["holds"] is False
    rows = {r["key"]: r for r in claim_rows(_data(cac_alpha1=(2e-3, 0.6)))}   # both above their lines now
    assert rows["cac_alpha1"]["holds"] is True and rows["outperform"]["holds"] is True
    assert rows["cac_alpha1"]["margin"] == pytest.approx(0.2) and rows["cac_alpha1"]["marginal"]


def test_orientation_and_moment_are_judged():
    data = _data()
    data["experiments"]["afc_alpha0"]["criterion"]["orientation"] = 2 * ORIENT_TOL
    data["experiments"]["hic_alpha0"]["criterion"]["moment"] = 0.5 * MOMENT_TOL
    rows = {r["key"]: r for r in claim_rows(data)}
    assert rows["afc_alpha0"]["holds"] is False and "orientation" in rows["afc_alpha0"]["deciding"]
    assert rows["hic_alpha0"]["holds"] is True and rows["hic_alpha0"]["margin"] == pytest.approx(0.5)


def test_slower_is_judged_on_the_settling_ratio_at_several_lines():
    data = _data()
    E = data["experiments"]
    # the AFC settles later than the CAC at the tight lines only (a plateau under the 1 mm line): median decides
    E["cac_alpha0"]["criterion"]["settling_lines"] = {"1": 2.0, "0.3": 2.5, "0.1": 3.0}
    E["afc_alpha0"]["criterion"]["settling_lines"] = {"1": 1.5, "0.3": 4.0, "0.1": None}
    E["hic_alpha0"]["criterion"]["settling_lines"] = {"1": 1.9, "0.3": 2.6, "0.1": 9.9}
    rows = {r["key"]: r for r in claim_rows(data)}
    assert rows["slower"]["holds"] is True
    assert "never" in rows["slower"]["measured"]
    E["hic_alpha0"]["criterion"]["settling_lines"] = {"1": 1.0, "0.3": 1.0, "0.1": 9.9}
    assert {r["key"]: r for r in claim_rows(data)}["slower"]["holds"] is False


def test_effort_rows_judge_the_ratio():
    rows = {r["key"]: r for r in claim_rows(_data(efforts=(100.0, 95.0, 90.0)))}
    assert rows["effort_afc_cac"]["holds"] and rows["effort_afc_cac"]["margin"] == pytest.approx(0.05)
    assert rows["effort_afc_cac"]["marginal"] and rows["effort_hic"]["holds"]
    rows = {r["key"]: r for r in claim_rows(_data(efforts=(100.0, 101.0, 100.5)))}
    assert not rows["effort_afc_cac"]["holds"] and not rows["effort_hic"]["holds"]   # HIC/CAC > 1: no
    assert "HIC/CAC" in rows["effort_hic"]["deciding"]


def test_fl_rows_need_the_whole_sentence():
    data = _data()
    E = data["experiments"]
    grow = {"force": [1.0 + k for k in range(10)], "position": [0.0] * 10}
    for key, div, steps in (("fl_model_1.01", None, grow), ("fl_model_1.01_force_scaled", {"time": 1.79},
                                                             {"force": [], "position": []})):
        E[key] = {"criterion": _crit(1e-5, 40.0), "diverged": div, "summary": {}, "steps": steps,
                  "staircase_s": 30.0}
    rows = {r["key"]: r for r in claim_rows(data)}
    # grows at every step but never goes unstable; the other goes unstable in the first step: neither holds
    assert rows["fl_model_1.01"]["holds"] is False and "divergence" in rows["fl_model_1.01"]["deciding"]
    assert rows["fl_model_1.01_force_scaled"]["holds"] is False
    E["fl_model_1.01"]["diverged"] = {"time": 27.0}
    assert {r["key"]: r for r in claim_rows(data)}["fl_model_1.01"]["holds"] is True


def test_best_fit_column_names_the_choice_behind_a_flip():
    data = _data()
    # the best fit differs in two choices; applied alone, fd_frame flips the CAC's alpha = 1 verdict, K_s does not
    single = {"fd_frame": {"experiments": _data(cac_alpha1=(2e-3, 0.6))["experiments"]},
              "K_s": {"experiments": _data()["experiments"]}}
    data["best_fit"] = {**_data(cac_alpha1=(2e-3, 0.6)), "choices": {"fd_frame": "world_x", "K_s": 1.5},
                        "single": single}
    text = "\n".join(claims_markdown(data))
    assert CRITERION in text and "under the best-fit setup" in text and "| margin |" in text
    # (the sweep's claim is not separated into single choices)
    flipped = [line for line in text.splitlines() if "**flips**" in line and "stay robust" not in line]
    assert len(flipped) >= 1 and all("alone, fd_frame flips it" in line for line in flipped)
    assert not any("K_s flips" in line for line in flipped)
    assert any(line.startswith("| CAC, alpha = 1") for line in flipped)
    assert "| CAC, alpha = 0" not in "\n".join(flipped)
    # every judged row of the table has a margin cell
    table = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert table and all(("%" in line.split(" | ")[3]) or line.split(" | ")[3] in ("-", "+inf", "-inf")
                         for line in table)
