"""The one criterion (coopsym.verdicts) and the claims table (coopsym.report.claims) on made-up numbers."""
from __future__ import annotations

import numpy as np
import pytest

from coopsym.report.claims import claim_rows, claims_markdown
from coopsym.verdicts import CRITERION, FORCE_TOL, POS_TOL, settling_time


def test_settling_time():
    t = np.arange(10.0)
    assert settling_time(t, np.array([5, 5, 0.1, 5, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]), 1.0) == 4.0
    assert settling_time(t, np.full(10, 0.1), 1.0) == 0.0
    assert settling_time(t, np.r_[np.full(9, 0.1), 2.0], 1.0) is None       # ends above: never settled
    assert settling_time(t, np.r_[np.full(9, 0.1), np.nan], 1.0) is None    # NaN is not below


def _crit(pos, force, settle=1.0):
    conv = pos < POS_TOL and force < FORCE_TOL
    return {"position": pos, "force": force, "converged": conv, "settling_position": settle,
            "settling_force": settle, "settling_both": settle if conv else None, "position_half": pos,
            "force_half": force}


def _data(cac_alpha1=(7.5e-4, 0.30)):
    eff = {"arm1": [1.0, 1.0, 1.0], "arm2": [1.0, 1.0, 1.0]}
    E = {}
    for c in ("cac", "afc", "hic"):
        E[f"{c}_alpha0"] = {"criterion": _crit(1e-5, 1e-3, {"cac": 1.0, "afc": 2.0, "hic": 3.0}[c]), "diverged": None,
                            "summary": {"effort_total": 100.0, "effort_per_joint": eff}}
        E[f"{c}_alpha1"] = {"criterion": _crit(2e-4, 0.1), "diverged": None, "summary": {"effort_total": 100.0}}
    E["cac_alpha1"]["criterion"] = _crit(*cac_alpha1)
    sweep = [{"controller": c, "alpha": a, "summary": {"max_abs_position_error_last_5s": 1e-4,
                                                       "max_abs_force_error_last_5s": 0.1}, "diverged": None}
             for c in ("cac", "afc", "hic") for a in (0.0, 2.5)]
    return {"experiments": E, "sweep": sweep}


def test_the_criterion_judges_every_row_the_same_way():
    rows = {r["key"]: r for r in claim_rows(_data())}
    # 0.75 mm / 0.30 N is converged by the stated thresholds: "the CAC does not converge at alpha = 1" fails
    assert rows["cac_alpha1"]["holds"] is False and rows["afc_alpha1"]["holds"] is True
    assert rows["slower"]["holds"] is True and rows["robust"]["holds"] is False
    rows = {r["key"]: r for r in claim_rows(_data(cac_alpha1=(2e-3, 0.3)))}   # must flip: 2 mm is above 1 mm
    assert rows["cac_alpha1"]["holds"] is True and rows["outperform"]["holds"] is True


def test_best_fit_column_names_the_choice_behind_a_flip():
    data = _data()
    # the best fit differs in two choices; applied alone, fd_frame flips the CAC's alpha = 1 verdict, K_s does not
    single = {"fd_frame": {"experiments": _data(cac_alpha1=(2e-3, 0.3))["experiments"]},
              "K_s": {"experiments": _data()["experiments"]}}
    data["best_fit"] = {**_data(cac_alpha1=(2e-3, 0.3)), "choices": {"fd_frame": "world_x", "K_s": 1.5},
                        "single": single}
    text = "\n".join(claims_markdown(data))
    assert CRITERION in text and "under the best-fit setup" in text
    flipped = [line for line in text.splitlines() if "**flips**" in line]
    assert len(flipped) >= 1 and all("alone, fd_frame flips it" in line for line in flipped)
    assert not any("K_s flips" in line for line in flipped)
    assert any(line.startswith("| CAC, alpha = 1") for line in flipped)
    assert "| CAC, alpha = 0" not in "\n".join(flipped)
