"""The AFC's and HIC's Lyapunov functions (Thm 6.4.1 with (6.17), Thm 7.4.1 with (7.32)-(7.34)) along short runs:
the Theta* fit, the monitored run, and every check on a case where it must hold and on one built to break it.

The fuzzy systems here have 3 labels per input (729 rules) so that each run takes seconds; the thesis's 5 labels
go through the same code (``coopsym lyapunov --controller afc`` and the report use them)."""
import dataclasses

import numpy as np
import pytest

from coopsym.control.base import TheoremConditionWarning
from coopsym.errors import ConfigError
from coopsym.thesis.gains import THESIS_AFC_GAINS, THESIS_HIC_GAINS
from coopsym.runs import make_config, compiled_loop, setup_run, simulate, with_options
from coopsym.lyapunov import (analyse, arm_signals, check_adaptation_terms_vanish, fit_prediction, fit_theta_star,
                              fuzzy_lyapunov_terms, lyapunov_checks, monitored_states, run_context)
from coopsym.symbolic.fuzzy import basis_numpy, partition

T = 2.0
N_FIT = 600


def afc(labels=3, **kw):
    return make_config("afc", duration=T, gains=dataclasses.replace(THESIS_AFC_GAINS, labels=labels), **kw)


def hic(every=4, **kw):
    return make_config("hic", duration=T, gains=dataclasses.replace(THESIS_HIC_GAINS, labels=3, afc_every=every), **kw)


@pytest.fixture(scope="module")
def afc_analysis():
    return analyse(afc(), n_fit=N_FIT)


@pytest.fixture(scope="module")
def hic_analysis():
    return analyse(hic(), n_fit=N_FIT)


def test_afc_holds_every_proof_step(afc_analysis):
    rep = afc_analysis.report
    assert rep.ids == ("lyap.derivative_consistency", "lyap.internal_force_terms_cancel",
                       "lyap.adaptation_terms_vanish", "lyap.approximation_error", "lyap.nonincreasing",
                       "lyap.gain_condition", "lyap.skew_along_trajectory")
    assert rep.all_passed, rep.table()
    assert rep["lyap.adaptation_terms_vanish"].max_residual < 1e-7
    assert rep["lyap.internal_force_terms_cancel"].max_residual < 1e-6
    assert rep["lyap.derivative_consistency"].max_residual < 0.01  # O(dt) from the zero-order hold
    assert "Theorem 6.4.1" in rep.title


def test_monitoring_does_not_change_the_law(afc_analysis, hic_analysis):
    """The monitored controller carries Theta* and logs more, but its torques are the plain controller's."""
    for an in (afc_analysis, hic_analysis):
        assert an.terms.info["monitor_trajectory_diff"] < 1e-12
        np.testing.assert_allclose(an.result["tau1"], an.plain["tau1"], rtol=0, atol=1e-10)


def test_V_contains_the_fitted_parameter_error(afc_analysis):
    """At t = 0 Theta = 0, so V_i(0) - (s^T D s + x~^T K x~)/2 = sum_k Gamma^k ||Theta^k*||^2 / 2, computed here
    from the fitted matrices (the monitored run logged ||Theta - Theta*||^2 in the loop)."""
    an = afc_analysis
    for i in range(2):
        star = sum(np.sum(m**2) / r for m, r in zip(an.fit.theta_star[i], an.fit.rates[i]))
        np.testing.assert_allclose(an.result[f"theta_err_sq{i + 1}"][0].sum(),
                                   sum(np.sum(m**2) for m in an.fit.theta_star[i]), rtol=1e-10)
        assert an.terms.V_i[i, 0] > 0.5 * star
        assert an.terms.V_i[i, 0] - 0.5 * star < 0.01 * an.terms.V_i[i, 0] + 50.0


def test_fit_prediction_equals_theta_star_times_the_explicit_basis(afc_analysis):
    """The Gram-matrix prediction against Theta*^T xi(x) from the explicit 729-rule bases (basis_numpy)."""
    an = afc_analysis
    res = an.plain
    setup = setup_run(afc())
    preds = fit_prediction(an.fit, res, 0, arm_signals(run_context(setup, res), res)[0])
    idx = np.arange(0, res.time.size, 97)
    q, qd = res["q1"][idx], res["qd1"][idx]
    part = partition(3)
    U1 = basis_numpy(part, np.hstack([q, qd])) @ an.fit.theta_star[0][0]
    np.testing.assert_allclose(preds[0][idx], U1, rtol=1e-9, atol=1e-9 * np.abs(U1).max())


def test_fit_quality_is_reported_and_good_along_the_trajectory(afc_analysis):
    for q in afc_analysis.fit.quality:
        assert 0 < q["w_rms_rel"] < 0.01
        # between the fit samples the error is the fit's own size: the fit interpolates, it does not memorize
        assert q["w_rms_rel_between"] < 2 * q["w_rms_rel_fit"]
        assert q["n_fit"] == N_FIT and q["ridge"] == 1e-4
        assert q["theta_star_energy"] > 0


def test_a_one_label_partition_leaves_w_large():
    """With one label per input every fuzzy system is a constant: it cannot follow the torque along the run, so
    eps_i = w_i is a large part of it and the check fails (the same code passes with 3 labels above)."""
    an = analyse(afc(labels=1), n_fit=N_FIT)
    check = an.report["lyap.approximation_error"]
    assert not check.passed
    assert check.max_residual > 0.2
    # the other steps still hold: w_i enters only Vdot_6
    assert an.report["lyap.adaptation_terms_vanish"].passed
    assert an.report["lyap.derivative_consistency"].passed


def test_disturbance_makes_eps_nonzero(afc_analysis):
    """alpha > 0 adds tau_d with rho(t) = sin(10 t), which no smooth function of the AFC's inputs follows
    (Sec. 6.6): at the same ridge budget w_i grows several-fold, past the 1 % reading of "practically zero", and
    the parameters that come closest carry several times the energy."""
    an1 = analyse(afc(alpha=1.0), n_fit=N_FIT)
    c0, c1 = afc_analysis.report["lyap.approximation_error"], an1.report["lyap.approximation_error"]
    assert c0.passed and not c1.passed
    assert c1.max_residual > 3 * c0.max_residual  # measured 0.0045 -> 0.020
    e0 = afc_analysis.fit.quality[0]["theta_star_energy"]
    assert an1.fit.quality[0]["theta_star_energy"] > 3 * e0


def test_corrupted_rate_breaks_the_adaptation_check(afc_analysis):
    lt = afc_analysis.terms
    bad = dict(lt.terms)
    bad["Vdot_3a_arm1"] = 1.05 * lt.terms["Vdot_3a_arm1"]
    bad["Vdot_3_arm1"] = bad["Vdot_3a_arm1"] + lt.terms["Vdot_3b_arm1"]
    check = check_adaptation_terms_vanish(dataclasses.replace(lt, terms=bad))
    assert not check.passed and check.max_residual > 1e-3


def test_unequal_gammas_break_the_cancellation_for_the_afc():
    with pytest.warns(TheoremConditionWarning):
        an = analyse(afc(arm_gamma=(2.0, 4.0)), n_fit=300)
    check = an.report["lyap.internal_force_terms_cancel"]
    assert not check.passed and check.max_residual > 0.05


def test_hic_every_sample_cancels_exactly_and_the_held_fuzzy_part_does_not(hic_analysis):
    """afc_every = 1: Vdot_4, Vdot_5 vanish sample by sample. afc_every = 4 (the thesis): the fuzzy torque is held
    over 4 samples, so they vanish only to O(4 dt) - a measured gap the continuous-time proof does not see;
    halving dt about halves it (first order)."""
    every1 = analyse(hic(every=1), n_fit=N_FIT)
    assert every1.report.all_passed, every1.report.table()
    assert every1.report["lyap.adaptation_terms_vanish"].max_residual < 1e-6
    rep4 = hic_analysis.report
    r4 = rep4["lyap.adaptation_terms_vanish"].max_residual
    assert not rep4["lyap.adaptation_terms_vanish"].passed and r4 > 1e-3
    half = analyse(hic(every=4, dt=5e-4), n_fit=N_FIT)
    r4_half = half.report["lyap.adaptation_terms_vanish"].max_residual
    assert 0.3 < r4_half / r4 < 0.7
    for name in ("lyap.derivative_consistency", "lyap.internal_force_terms_cancel", "lyap.approximation_error",
                 "lyap.skew_along_trajectory"):
        assert rep4[name].passed, rep4.table()
    assert "Theorem 7.4.1" in rep4.title


def test_hic_terms_cover_the_partial_model_and_both_fuzzy_systems(hic_analysis):
    lt = hic_analysis.terms
    assert lt.term_names == ("Vdot_1", "Vdot_2", "Vdot_3", "Vdot_4", "Vdot_5", "Vdot_6")
    # Vdot_3 is the partial model's phi*: its two parts cancel sample by sample
    a, b = lt.terms["Vdot_3a"][:-1], lt.terms["Vdot_3b"][:-1]  # the last forward rate is a repeat
    assert np.max(np.abs(a + b)) < 1e-8 * np.max(np.abs(a))
    # the fuzzy rate parts are zero between fuzzy samples (Theta steps once per period)
    every = lt.info["afc_every"]
    rate = lt.terms["Vdot_5a_arm1"]
    off = np.ones(rate.size, bool)
    off[::every] = False
    assert np.all(rate[off] == 0) and np.any(rate[::every] != 0)


def test_skew_check_fails_with_viscous_friction_in_C(afc_analysis):
    """The thesis folds viscous friction into Q_i: Ddot - 2(C + F_v) is not skew (its symmetric part is -4 F_v)."""
    from coopsym.lyapunov import check_skew_along_trajectory

    setup = afc_analysis.setup
    assert check_skew_along_trajectory(setup, afc_analysis.result).passed
    bad = check_skew_along_trajectory(setup, afc_analysis.result, include_viscous=True)
    assert not bad.passed and bad.max_residual > 1e-3


def test_misuse_is_a_clear_error(afc_analysis):
    cac_setup = setup_run(make_config(duration=0.1))
    with pytest.raises(ConfigError, match="only the AFC and HIC"):
        fit_theta_star(cac_setup, simulate(cac_setup))
    with pytest.raises(ConfigError, match="not monitored"):
        fuzzy_lyapunov_terms(setup_run(afc()), afc_analysis.plain, afc_analysis.fit)
    with pytest.raises(ConfigError, match="monitor"):
        simulate(make_config(duration=0.1, monitor=True))
    plain_ctrl = compiled_loop(afc()).controller
    with pytest.raises(ConfigError, match="monitor=True"):
        monitored_states(plain_ctrl, afc_analysis.fit)
    with pytest.raises(ConfigError, match="unknown tolerance"):
        lyapunov_checks(afc_analysis.terms, wrong=1.0)


def test_cli_lyapunov_afc_json(tmp_path, capsys):
    import json

    from coopsym.cli import main

    rc = main(["lyapunov", "--controller", "afc", "--labels", "3", "--duration", "1", "--n-fit", "300",
               "--out", str(tmp_path), "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    ids = [c["id"] for c in data["checks"]]
    assert "lyap.approximation_error" in ids and "lyap.skew_along_trajectory" in ids
    for c in data["checks"]:
        assert set(c) >= {"id", "passed", "max_residual", "tolerance", "detail"}
    stem = "lyapunov_afc_alpha0_labels3_1s"  # what was analysed: a short, coarse analysis keeps its own name
    assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / f"{stem}.json").read_text())
    assert [c["id"] for c in saved["checks"]] == ids


def test_cli_lyapunov_rejects_labels_for_the_cac(tmp_path, capsys):
    from coopsym.cli import main

    assert main(["lyapunov", "--labels", "3", "--duration", "0.1", "--out", str(tmp_path)]) != 0
    assert "no fuzzy systems" in capsys.readouterr().err


def test_report_section_reads_cached_analyses(tmp_path, monkeypatch):
    """reproduce's Lyapunov section: one row per analysed run, failing steps listed with their measured reason,
    and a second reproduce reads the analysis back instead of recomputing it."""
    import coopsym.thesis.experiments as ex
    from coopsym.thesis.experiments import lyapunov_cached
    from coopsym.thesis.report import _lyapunov_markdown

    runs = tmp_path / "runs"
    runs.mkdir()
    configs = {"cac_alpha1": make_config(duration=1.0, alpha=1.0), "afc_alpha0": with_options(afc(), duration=1.0)}
    lyap = {k: lyapunov_cached(c, str(runs), tmp_path, k) for k, c in configs.items()}
    assert (tmp_path / "lyapunov_afc_alpha0.png").exists()
    text = "\n".join(_lyapunov_markdown(lyap))
    assert "| cac_alpha1 | " in text and "| afc_alpha0 | " in text
    assert "**cac_alpha1**, `lyap.approximation_error`" in text  # eps = tau_d != 0 at alpha = 1
    assert "| afc_alpha0 | 1 | " in text  # the fit table
    # the same proofs over a region, stored beside the checks (REPORT.md's next section)
    ids = {c["id"] for c in lyap["cac_alpha1"]["region"]["region_checks"]}
    assert {"lyap.region.skew_arm1", "lyap.region.internal_force_cancel", "lyap.region.vdot_alpha1"} <= ids

    def boom(*a, **k):
        raise AssertionError("recomputed")

    monkeypatch.setattr(ex, "analyse", boom)
    again = {k: lyapunov_cached(c, str(runs), tmp_path, k) for k, c in configs.items()}
    assert again == lyap
    # over two processes (reproduce's stage), fresh: the same analyses, in the same order
    monkeypatch.undo()
    runs2 = tmp_path / "runs2"
    runs2.mkdir()
    both = ex.lyapunov_analyses(list(configs.items()), runs2, tmp_path / "fig2", {}, processes=2)
    untimed = lambda d: {k: {**r, "region": {**r["region"], "region_checks": [  # noqa: E731
        {c: v for c, v in chk.items() if c not in ("seconds", "samples_per_second")}
        for chk in r["region"]["region_checks"]]}} for k, r in d.items()}
    assert list(both) == list(configs) and untimed(both) == untimed(lyap)
