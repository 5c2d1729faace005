"""The closed loop's linearization: exact Jacobians of the sample map (checked against finite differences of the
nonlinear map), the modes it classifies, and its step response against a small-amplitude nonlinear run."""
import control
import numpy as np
import pytest

from coopsym.errors import ConfigError
from coopsym.runs import initial_state, make_config, setup_run
from coopsym.linear.statespace import linearize_loop


@pytest.fixture(scope="module")
def operating_point():
    setup = setup_run(make_config("cac", duration=30.0))
    loop = setup.loop
    w = setup.parameter_vector()
    Z, _ = loop.run(initial_state(setup), w)
    n_x = loop.layout.n_x
    return loop, Z[:n_x], Z[n_x:-1], 30.0, w


def test_io_step_is_the_loop_step_without_disturbance(operating_point):
    loop, X, S, t, w = operating_point
    Z = np.concatenate([X, S, [0.0]])
    a, la = loop.step(Z, t, w)
    b, lb = loop.io_step(X, S, t, w, np.zeros(6))
    assert np.array_equal(np.asarray(a), np.asarray(b)) and np.array_equal(np.asarray(la), np.asarray(lb))


def test_jacobians_match_finite_differences_of_the_nonlinear_sample(operating_point):
    loop, X, S, t, w = operating_point
    lin = linearize_loop(loop, X, S, t, w, hold_adaptation=False)
    x0 = np.concatenate([X, S])
    n_x = X.size

    def f(x, d):
        return np.asarray(loop.io_step(x[:n_x], x[n_x:], t, w, d)[0]).ravel()[:x0.size]

    h = 1e-6
    A_fd = np.column_stack([(f(x0 + h * e, np.zeros(6)) - f(x0 - h * e, np.zeros(6))) / (2 * h)
                            for e in np.eye(x0.size)])
    B_fd = np.column_stack([(f(x0, h * e) - f(x0, -h * e)) / (2 * h) for e in np.eye(6)])
    assert np.abs(lin.A - A_fd).max() < 1e-6 * np.abs(lin.A).max()
    assert np.abs(lin.B - B_fd).max() < 1e-6 * np.abs(lin.B).max()
    assert np.abs(lin.B).max() > 0  # the disturbance does reach the state


def test_modes_poles_and_names(operating_point):
    loop, X, S, t, w = operating_point
    held = linearize_loop(loop, X, S, t, w)
    running = linearize_loop(loop, X, S, t, w, hold_adaptation=False)
    kinds = [m.kind for m in held.modes()]
    assert kinds.count("physical") == 6 and kinds.count("constraint") == 12 and "adaptation" not in kinds
    # adaptation adds one mode per arm's phi_hat, at s = 0, and leaves the physical ones where they were
    assert [m.kind for m in running.modes()].count("adaptation") == 2
    assert np.allclose(np.sort_complex(held.poles("physical")), np.sort_complex(running.poles("physical")),
                       atol=1e-6)
    # the Baumgarte modes sit at -baumgarte
    assert np.allclose(held.poles("constraint").real, -loop.plant.baumgarte, rtol=1e-3)
    assert held.dominant().s.real < 0 and all(m.s.real < 0 for m in held.modes())
    sys = held.to_statespace()
    assert isinstance(sys, control.StateSpace) and sys.dt == pytest.approx(1e-3)
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (6, 9, 18)
    assert sys.input_labels[0] == "d1_q1" and sys.output_labels[:3] == ["x_err_x", "x_err_y", "x_err_psi"]
    assert np.allclose(np.sort_complex(np.log(control.poles(sys)) / sys.dt), np.sort_complex(held.poles()))


def test_step_response_matches_a_small_amplitude_nonlinear_run():
    from coopsym.linear.study import step_check

    check = step_check(setup_run(make_config("cac", duration=30.0)), joint=1, amplitude=1e-3, duration=2.0)
    assert check["linear_peak_per_Nm"] > 1e-3  # the step moves the payload
    assert check["relative_deviation"] < 0.02  # measured 0.6 %
    # a large step is no longer linear: the same check must see the difference grow
    big = step_check(setup_run(make_config("cac", duration=30.0)), joint=1, amplitude=5.0, duration=2.0)
    assert big["relative_deviation"] > 2 * check["relative_deviation"]


def test_an_operating_point_of_the_wrong_size_is_refused(operating_point):
    loop, X, S, t, w = operating_point
    with pytest.raises(ConfigError, match="operating point"):
        linearize_loop(loop, X[:-1], S, t, w)


def test_cli_linearize_json_prints_poles_and_shapes(capsys):
    import json

    from coopsym.cli import main

    assert main(["linearize", "--controller", "cac", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["shapes"] == {"A": [20, 20], "B": [20, 6], "C": [9, 20], "D": [9, 6]}  # adaptation running
    physical = sorted(p["s_real"] for p in data["poles"] if p["kind"] == "physical")
    assert len(physical) == 6 and all(s < 0 for s in physical)
    assert data["dominant"]["s_real"] == pytest.approx(max(physical))
    assert main(["linearize", "--controller", "cac", "--adaptation", "held", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["shapes"]["A"] == [18, 18]


def test_designed_gains_put_the_dominant_pole_where_asked_also_at_the_end_of_a_real_run():
    from coopsym.linear.closed_loop import linearize
    from coopsym.linear.design import design_gains

    design = design_gains(make_config("cac"), dominant=-5.0)
    assert design.dominant.real == pytest.approx(-5.0, abs=1e-3)
    assert design.k > 1 and design.gains.K_i[0] == pytest.approx(100.0 * design.k ** 2)
    # independent of the design's operating point (rest, phi_hat = 0): a 30 s run with the designed gains
    # (compiled), linearized at its end with adaptation running
    import dataclasses

    end = linearize(setup_run(dataclasses.replace(make_config("cac", duration=30.0), gains=design.gains)))
    before = linearize(setup_run(make_config("cac", duration=30.0)))
    # measured: -4.07 (the run's end has phi_hat ~ 7 kg adapted and a slightly different pose): the design at rest
    # moves the real loop most of the way, not exactly
    assert end.dominant().s.real == pytest.approx(-5.0, rel=0.25)
    assert end.dominant().s.real < 1.5 * before.dominant().s.real


def test_design_refuses_what_scaling_cannot_reach():
    from coopsym.linear.design import design_gains

    with pytest.raises(ConfigError, match="out of reach"):
        design_gains(make_config("cac"), dominant=-1e4)
    with pytest.raises(ConfigError, match="negative pole"):
        design_gains(make_config("cac"), dominant=1.0)


@pytest.mark.slow
def test_the_report_section_shows_the_study():
    from coopsym.linear.study import linear_study
    from coopsym.report.linear import linear_markdown

    data = linear_study(duration=5.0, designed_poles=(-5.0,))
    text = "\n".join(linear_markdown(data))
    assert text.startswith("## Linear analysis of the closed loop") and "How the gains were chosen" in text
    for c in ("CAC", "AFC", "HIC"):
        assert f"| {c} | " in text
    assert "| as given | 1 (2) |" in text and "| -5 | " in text
    designed = data["design"][1]
    assert designed["gains"]["gamma"] > 2.0 and designed["alpha0"]["settling_time_1mm"] is not None
    assert 0 < data["step_check"]["relative_deviation"] < 0.05
