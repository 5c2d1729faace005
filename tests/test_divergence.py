"""Divergence that cannot be missed: a non-finite state or log stops the run inside the compiled loop (the CasADi
loop, the VM and the fuzzy controllers' split loop), the cause and the first non-finite signal are named, the
summary claims no settling, studies count such runs as diverged and the Lyapunov checks refuse a non-finite V.

NaN is injected through a gain (the CAC's and the AFC's squeeze, which reaches the torque at once) and through
alpha (1e300: the disturbance overflows the state to inf within a sample)."""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from coopsym.codegen import compile_function
from coopsym.errors import SimulationDiverged
from coopsym.lyapunov.checks import check_nonincreasing
from coopsym.lyapunov.terms import LyapunovTerms
from coopsym.runs import make_config, setup_run, simulate
from coopsym.thesis.gains import THESIS_AFC_GAINS, THESIS_CAC_GAINS
from coopsym.runs.simulate import guard_summary
from coopsym.sim.engine import all_finite

NAN = float("nan")


def diverged(config) -> SimulationDiverged:
    with pytest.raises(SimulationDiverged) as info:
        simulate(config)
    return info.value


def assert_partial_is_finite(err: SimulationDiverged) -> None:
    result = err.result
    assert result.diverged is not None and result.diverged["time"] == err.time
    for name, values in result.signals.items():
        assert np.isfinite(values).all(), name
    assert result.summary.get("settling_time_1mm") is None
    assert np.isfinite(err.last_state).all()


def test_the_finiteness_test_survives_casadi_and_the_c_compiler():
    """CasADi folds ``x - x == 0`` to 1 (what the loop used before: it missed NaN); ``all_finite`` stays a
    comparison in the generated C and is 0 for NaN and +-inf, 1 for finite values up to DBL_MAX."""
    x = ca.MX.sym("x", 3)
    folded = ca.Function("folded", [x], [ca.mmin(ca.fabs(x - x) == 0)])
    assert float(folded([1.0, NAN, 2.0])) == 1.0  # the old test: NaN passes as finite
    fn = compile_function(ca.Function("finite3", [x], [all_finite(x)]))
    big = float(np.finfo(float).max)
    cases = {(1.0, 2.0, 3.0): 1.0, (1.0, NAN, 3.0): 0.0, (np.inf, 0.0, 0.0): 0.0, (0.0, 0.0, -np.inf): 0.0,
             (big, -big, 0.0): 1.0}
    for value, expected in cases.items():
        assert float(np.asarray(fn(np.array(value))).ravel()[0]) == expected, value


def test_the_generated_c_of_the_loop_holds_the_finiteness_comparisons():
    """In the step the loop compiles: the comparison with DBL_MAX survives CasADi's simplification (twice: the
    next state and the log)."""
    from coopsym.codegen import generate_source

    source = generate_source(setup_run(make_config(duration=0.05)).loop.step)
    constants = [line for line in source.splitlines() if "= 1.7976931348623157e+308;" in line]
    assert constants, "DBL_MAX is not in the generated step"
    compared = [line for line in source.splitlines() if "<=" in line and "(*cr++)<=" in line.replace(" ", "")]
    assert len(compared) >= 2, compared


@pytest.mark.parametrize("backend", ["c", "vm"])
def test_nan_through_a_gain_stops_the_run_at_once_and_names_the_torque(backend):
    gains = dataclasses.replace(THESIS_CAC_GAINS, squeeze=NAN)
    err = diverged(make_config(duration=0.05, gains=gains, backend=backend))
    assert err.time == 0.0 and err.result.diverged["signal"] == "tau"
    assert "non-finite signal tau[" in str(err)
    assert err.result.steps == 0
    assert_partial_is_finite(err)


@pytest.mark.parametrize("backend", ["c", "vm"])
def test_nan_through_alpha_stops_the_run_with_a_non_finite_state(backend):
    err = diverged(make_config(duration=0.05, alpha=1e300, backend=backend))
    assert err.result.diverged["reason"] == "non-finite state"
    assert err.time == pytest.approx(0.001) and err.result.steps == 1
    assert_partial_is_finite(err)


def test_a_finite_run_is_not_flagged():
    result = simulate(make_config(duration=0.05))
    assert result.diverged is None and result.steps == 50
    assert "non_finite_samples" not in result.summary


@pytest.mark.parametrize("case", ["gain", "alpha"])
def test_the_split_fuzzy_loop_stops_on_non_finite_values_too(case):
    config = (make_config("afc", duration=0.05, gains=dataclasses.replace(THESIS_AFC_GAINS, squeeze=NAN))
              if case == "gain" else make_config("afc", duration=0.05, alpha=1e300))
    assert setup_run(config).loop.kernel == "exact"  # the split loop, not the whole-law one
    err = diverged(config)
    assert err.result.diverged["signal"] == ("tau" if case == "gain" else "X")
    assert_partial_is_finite(err)


def test_a_summary_with_non_finite_samples_claims_no_settling():
    summary = {"settling_time_1mm": 0.001, "final_position_error": 0.0}
    assert guard_summary(dict(summary), {"x": np.zeros((3, 2))}, None) == summary  # finite: unchanged
    guarded = guard_summary(dict(summary), {"x": np.array([[0.0, NAN], [np.inf, 0.0]])}, None)
    assert guarded["settling_time_1mm"] is None and guarded["non_finite_samples"] == 2
    assert guard_summary(dict(summary), {"x": np.zeros((3, 2))}, {"time": 1.0})["settling_time_1mm"] is None


def _terms(V) -> LyapunovTerms:
    V = np.asarray(V, float)
    return LyapunovTerms(np.arange(V.size) * 1e-3, V, V[None, :], {"Vdot_1": np.zeros(V.size)},
                         {"alpha": 0.0, "dt": 1e-3})


def test_the_lyapunov_check_refuses_a_non_finite_v():
    assert check_nonincreasing(_terms([3.0, 2.0, 1.0])).passed
    for bad in ([3.0, NAN, 1.0], [NAN] * 3, [3.0, np.inf, 1.0]):
        check = check_nonincreasing(_terms(bad))
        assert not check.passed and "non-finite" in check.detail, bad


def test_a_study_counts_a_run_with_non_finite_samples_as_diverged(monkeypatch):
    import coopsym.study.execution as st
    from coopsym.study import study_from_dict

    study = study_from_dict({"study": {"name": "nan", "controllers": ["cac"], "draws": 1,
                                       "metrics": ["final_position_error"]}, "base": {"duration": 0.02},
                             "parameters": {"alpha": {"values": [0.0]}}})
    real = st.simulate

    def poisoned(setup):
        result = real(setup)
        return dataclasses.replace(result, summary=dict(result.summary, non_finite_samples=3))

    monkeypatch.setattr(st, "simulate", poisoned)
    row = st.execute(study.runs[0])
    assert row["status"] == "diverged" and "non-finite" in row["error"]
    monkeypatch.setattr(st, "simulate", real)
    assert st.execute(study.runs[0])["status"] == "ok"


def test_compiler_flags_that_would_blind_the_divergence_test_are_refused(monkeypatch):
    from coopsym.codegen import default_flags
    from coopsym.errors import ConfigError

    monkeypatch.setenv("COOPSYM_CFLAGS", "-O3 -march=native")
    assert default_flags()[:2] == ("-O3", "-march=native")
    for flag in ("-ffast-math", "-Ofast", "-ffinite-math-only"):
        monkeypatch.setenv("COOPSYM_CFLAGS", f"-O2 {flag}")
        with pytest.raises(ConfigError, match="assume no NaN or inf"):
            default_flags()
