"""Task-space feedback linearization (Sec. 4.2.3, Figs. 4.2-4.5) on the rigid closed chain, alpha = 0.

What the runs show (30 s at 1 kHz, w = 3.6 rad/s, 10 equal position steps of 3 s):

* Experiment 1 (exact model): the payload's position settles on every step (|error| ~ 8e-6 m at each step's end,
  the PD transient's e^(-w T)(1 + w T) residue of a 34 mm step), as the thesis says. The internal force, though,
  *does* track f_d (|f - f_d| < 1e-7 N throughout) when the law carries the -J^T f_d_i term: with the exact
  decentralized model the squeeze is commanded open-loop and the rigid chain delivers it. The thesis's claim
  (Fig. 4.2: FL does not track the internal force) is reproduced only by the law without that term, which leaves
  f = 0, i.e. |f - f_d| = 10 N, constant (not "increasingly" wrong).
* Experiment 2 (D^, C^, G^, friction^ = 1.01 x nominal): no instability in 30 s (nor at 1.5 x); the position
  errors at the step ends stay ~8e-6 m and the force error below 1e-2 N. The thesis's Fig. 4.4 (errors growing
  until instability) does not reproduce with this law on this plant.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from coopsym import ConfigError
from coopsym.control.feedback_linearization import fl_controller, stepped_reference
from coopsym.models.thesis import DISTURBANCE, thesis_system
from coopsym.runs import THESIS_TRAJECTORY, make_config, initial_state, package, setup_of_loop
from coopsym.sim.engine import build_loop
from coopsym.symbolic.closed_chain import build_plant
from coopsym.symbolic.cooperative import derive_cooperative

DT, DURATION, STEPS = 1e-3, 30.0, 10
SEG = int(round(DURATION / STEPS / DT))  # samples per step segment


@pytest.fixture(scope="module")
def system():
    model = derive_cooperative(thesis_system())
    return model, build_plant(model, disturbance=DISTURBANCE)


def _run(system, **kw):
    model, plant = system
    ctrl = fl_controller(model, THESIS_TRAJECTORY, DT, duration=DURATION, steps=STEPS, **kw)
    loop = build_loop(plant, ctrl, int(round(DURATION / DT)))
    config = make_config("fl", duration=DURATION, dt=DT, adapt=False)
    setup = setup_of_loop(config, loop, THESIS_TRAJECTORY)
    Z, logs = loop.run(initial_state(setup), 0.0)
    return package(setup, Z, logs, 0.0)


@pytest.fixture(scope="module")
def exp1(system):
    return _run(system, force="desired")


@pytest.fixture(scope="module")
def exp1_no_force_term(system):
    return _run(system, force="none")


@pytest.fixture(scope="module")
def exp2(system):
    return _run(system, model_scale=1.01, force="desired")


def _staircase(time):
    """The 'equal' staircase, numerically: level k = x_d(0) + (k + 1)/10 (x_d(T) - x_d(0)) over [k T/10, (k+1) T/10)."""
    start, end = THESIS_TRAJECTORY(0.0)[:2], THESIS_TRAJECTORY(DURATION)[:2]
    k = np.clip(np.floor(time / (DURATION / STEPS) + 1e-9), 0, STEPS - 1)
    return start + (k[:, None] + 1) / STEPS * (end - start)


def _segment_end_errors(r):
    """|position error vs the staircase| (payload pose x0, from the logged state) at the last sample of each step."""
    err = r["x"][:, :2] - _staircase(r.time)
    return np.array([np.linalg.norm(err[(k + 1) * SEG - 1]) for k in range(STEPS)])


def test_stepped_reference_levels():
    t = ca.SX.sym("t")
    for mode in ("equal", "sampled"):
        x, xd, xdd = stepped_reference(THESIS_TRAJECTORY, t, steps=STEPS, duration=DURATION, staircase=mode)
        f = ca.Function("ref", [t], [x, xd, xdd])
        for k in range(STEPS):
            for tk in (3.0 * k + 1e-6, 3.0 * k + 1.5, 3.0 * k + 3.0 - 1e-6):
                xv, xdv, xddv = (np.asarray(a).ravel() for a in f(tk))
                if mode == "equal":
                    want = _staircase(np.array([tk]))[0]
                else:
                    want = THESIS_TRAJECTORY(3.0 * k)[:2]
                assert xv[:2] == pytest.approx(want, abs=1e-12)
                assert xv[2] == pytest.approx(np.pi / 3)       # orientation not stepped
                assert np.all(xdv == 0) and np.all(xddv == 0)  # steps: no velocity / acceleration feedforward
        # past the run the last level is held; before 0 the first
        assert np.asarray(f(40.0)[0]).ravel()[:2] == pytest.approx(np.asarray(f(29.9)[0]).ravel()[:2])
    equal = ca.Function("r", [t], [stepped_reference(THESIS_TRAJECTORY, t)[0]])
    assert np.asarray(equal(29.0)).ravel()[:2] == pytest.approx(THESIS_TRAJECTORY(30.0)[:2], abs=1e-12)


def test_bad_settings_are_config_errors(system):
    model, _ = system
    for kw in ({"omega": 0.0}, {"model_scale": -1.0}, {"steps": 0}, {"staircase": "smooth"}, {"duration": 0.0}):
        with pytest.raises(ConfigError):
            fl_controller(model, THESIS_TRAJECTORY, DT, **kw)


def test_exp1_tracks_the_stepped_position(exp1):
    r = exp1
    assert r.diverged is None and r.summary["steps"] == 30000
    assert r.summary["constraint_drift_max"] < 1e-9
    # the logged reference is the staircase, and arm 1's own error is against it
    assert r["x_ref1"][:, :2] == pytest.approx(_staircase(r.time), abs=1e-12)
    own = r["x"] - r["x_ref1"]
    assert own == pytest.approx(r["x_err_view1"], abs=1e-9)   # arm 1's view = payload pose (rigid grasp)
    ends = _segment_end_errors(r)
    assert np.all(ends < 1e-4)                                  # observed ~8e-6 m, first step 2e-5 m
    # each new step kicks the error up to the step size (~34 mm), then it settles (Fig. 4.2)
    step = np.linalg.norm(THESIS_TRAJECTORY(DURATION)[:2] - THESIS_TRAJECTORY(0.0)[:2]) / STEPS
    for k in range(1, STEPS):
        peak = np.linalg.norm(own[k * SEG: (k + 1) * SEG, :2], axis=1).max()
        assert peak == pytest.approx(step, rel=1e-2)
    # orientation (not stepped, psi_d = pi/3 from pi/3 - 0.1) settles; the ~1e-3 rad residue at the end is
    # Coulomb friction's sign(qd) chattering at rest under the zero-order hold (it vanishes without friction)
    assert abs(own[0, 2] + 0.1) < 1e-9
    assert np.abs(own[3 * SEG:, 2]).max() < 2e-3
    # package's x_err is against the smooth THESIS_TRAJECTORY, not the staircase: large mid-run
    for k in (0, 4500, 9000, 29999):
        assert r["x_d"][k] == pytest.approx(THESIS_TRAJECTORY(r.time[k]), abs=1e-12)
    assert r["x_err"] == pytest.approx(r["x"] - r["x_d"], abs=1e-12)
    assert np.linalg.norm(r["x_err"][9000, :2]) > 0.1
    assert np.linalg.norm(r["x_err"][-1, :2]) < 1e-4          # the staircase ends at x_d(30)


def test_exp1_internal_force_follows_f_d_when_commanded(exp1):
    # Finding: with the -J^T f_d term and the exact model, f_i = f_d_i at every sample (the thesis's Fig. 4.2
    # claim that FL does not track the internal force does not reproduce with this law)
    r = exp1
    for i in (1, 2):
        assert np.abs(r[f"f_err{i}"]).max() < 1e-6
        assert np.linalg.norm(r[f"f_d{i}"][:, :2], axis=1) == pytest.approx(10.0)
    psi = r["x"][-1, 2]
    assert r["f1"][-1, :2] == pytest.approx(-10.0 * np.array([np.cos(psi), np.sin(psi)]), abs=1e-6)


def test_exp1_without_force_term_leaves_internal_force_uncontrolled(exp1, exp1_no_force_term):
    # The law with no internal-force term (f_i^ = 0): same position tracking, f = 0, |f - f_d| = 10 N throughout
    r = exp1_no_force_term
    assert r.diverged is None
    assert _segment_end_errors(r) == pytest.approx(_segment_end_errors(exp1), rel=0.05, abs=1e-6)
    for i in (1, 2):
        assert np.abs(r[f"f{i}"]).max() < 1e-6
        f_err = np.linalg.norm(r[f"f_err{i}"][:, :2], axis=1)
        assert f_err == pytest.approx(10.0, abs=1e-6)           # constant, not growing


def test_exp2_model_times_1_01_stays_stable(exp1, exp2):
    # Finding: the thesis's Fig. 4.4 (errors grow until instability) does not reproduce: 30 s, no divergence,
    # step-end errors as small as with the exact model and not growing, force error < 1e-2 N
    r = exp2
    assert r.diverged is None and r.summary["steps"] == 30000
    ends = _segment_end_errors(r)
    assert np.all(ends < 5e-5)                                  # observed 7.5e-6 .. 2e-5 m (first step)
    assert ends[-1] < 2 * ends[1]
    assert np.abs(r["x_err_view1"][3 * SEG:, 2]).max() < 2e-3
    f_err = max(np.abs(r[f"f_err{i}"]).max() for i in (1, 2))
    assert 1e-4 < f_err < 2e-2                                  # observed 8e-3 N: nonzero, bounded
    assert r.meta["controller"]["model_scale"] == 1.01 and exp1.meta["controller"]["model_scale"] == 1.0


# ------------------------------------------------------------------ the law as printed: (4.5) with the measured f_i
@pytest.fixture(scope="module")
def printed_exact(system):
    return _run(system, force="measured")


def _force_at_step_ends(r):
    f = np.linalg.norm(r["f1"][:, :2], axis=1)
    return np.array([f[(k + 1) * SEG - 1] for k in range(STEPS)])


def test_printed_law_tracks_position_not_force(printed_exact, exp1):
    # Fig. 4.2-4.3: the position settles on every step as with the variant; the -J^T f_i term cancels whatever
    # internal force there is, so nothing drives it to f_d: |f1| stays at the ~0.2 N of the first read (observed
    # 0.22 -> 0.25 N at the step ends, creeping up), |f - f_d| ~ 10 N throughout
    r = printed_exact
    assert r.diverged is None and r.meta["controller"]["force"] == "measured"
    assert np.all(_segment_end_errors(r) < 1e-4)
    ends = _force_at_step_ends(r)
    assert np.all((0.1 < ends) & (ends < 0.5))
    assert ends[-1] > ends[0]
    f_err = np.linalg.norm(r["f_err1"][SEG:, :2], axis=1)
    assert f_err.min() > 9.0
    assert np.abs(exp1["f_err1"]).max() < 1e-6   # the f_d-feedforward variant does track it


def test_printed_law_model_1_01_force_grows(system):
    # Fig. 4.4-4.5 (the force term unscaled): the internal force at each step's end grows monotonically
    # (observed 6.4, 7.8, 9.6, ... 39 N at 30 s); the position still settles on each step
    r = _run(system, force="measured", model_scale=1.01)
    assert r.diverged is None
    ends = _force_at_step_ends(r)
    assert np.all(np.diff(ends) > 0) and ends[0] > 3.0 and ends[-1] > 30.0
    assert np.all(_segment_end_errors(r) < 1e-4)


def test_printed_law_model_1_01_force_scaled_diverges(system):
    # The other reading, tau = 1.01 (... - J^T f_i): the measured force is fed back with gain 1.01 > 1 through the
    # rigid constraint, and the run diverges within 2 s (observed t = 1.794 s)
    r = _run(system, force="measured", model_scale=1.01, force_scaled=True)
    assert r.diverged is not None and 1.0 < r.diverged["time"] < 3.0


def test_force_settings_checked(system):
    model, _ = system
    for kw in ({"force": "sensed"}, {"staircase_duration": -1.0}):
        with pytest.raises(ConfigError):
            fl_controller(model, THESIS_TRAJECTORY, DT, **kw)


def test_the_sensor_reads_the_wrench_at_the_sample_instant_with_the_held_torque(system):
    # The loop state carries F_ce(X_k, tau_(k-1)): after N samples it must equal the plant's own wrench at the
    # final state with the last logged torque (and a CAC loop has no sensor block at all)
    model, plant = system
    ctrl = fl_controller(model, THESIS_TRAJECTORY, DT, duration=DURATION, force="measured")
    loop = build_loop(plant, ctrl, 50)
    assert loop.layout.n_sensor == 6
    setup = setup_of_loop(make_config("fl", duration=0.05, dt=DT, adapt=False), loop, THESIS_TRAJECTORY)
    Z, logs = loop.run(initial_state(setup), 0.0)
    sl = loop.layout.log_slices()
    X_N, tau_last = Z[: loop.layout.n_x], logs[-1, sl["tau"]]
    F = np.asarray(plant.ode(X_N, tau_last, 50 * DT, plant.parameter_vector())[1]).reshape(-1, order="F")
    read = Z[loop.layout.n_x: loop.layout.n_x + 6]
    assert read == pytest.approx(F, rel=1e-9, abs=1e-9)
    F_now = np.asarray(plant.ode(X_N, np.zeros(6), 50 * DT, plant.parameter_vector())[1]).reshape(-1, order="F")
    assert np.abs(read - F_now).max() > 1e-3   # the held torque matters: a read at tau = 0 would differ
