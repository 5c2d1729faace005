"""Physics of the closed-chain plant as the simulator integrates it.

* (a) free motion (no controller, no friction, alpha = 0, rigid grasp) conserves energy up to RK4's error, which
  falls at 4th order in the step;
* (b) the grasp constraints drift by less than 1e-9 under the CAC at the default settings;
* (c) the compliant grasp tends to the rigid one as its stiffness grows (difference ~ 1/k_c);
* (d) at the thesis's k_c = 300 N/m the CAC's position and internal-force goals conflict at steady state
  (THESIS.md §7), which the rigid grasp does not show;
* (e) a diverging run raises SimulationDiverged with a finite partial result.

Every run goes through ``simulate`` / ``compiled_loop`` (one compiled C loop each); runs are shared through
module-scoped fixtures so the file stays quick (each distinct loop costs about 2 s to build and compile cold,
0.1 s to run 30 s).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from coopsym.errors import SimulationDiverged
from coopsym.thesis.gains import THESIS_CAC_GAINS
from coopsym.runs import SimulationConfig, make_config, compiled_loop, initial_state, package, setup_run, simulate
from coopsym.sim.results import SimResult

SUBSTEPS = (1, 2, 4)


def _orders(values):
    """Observed orders log2(e(h) / e(h/2)) of a sequence of errors at halving steps."""
    return [math.log2(a / b) for a, b in zip(values, values[1:])]


def _free(substeps: int, **kw) -> SimulationConfig:
    base = dict(controller="none", friction=False, start="moving", duration=2.0, dt=0.02, substeps=substeps)
    base.update(kw)
    return make_config(**base)


# ------------------------------------------------------------------------------------------------------ (a)
@pytest.fixture(scope="module")
def free_runs():
    return {s: simulate(_free(s)) for s in SUBSTEPS}


def test_free_motion_conserves_energy_at_rk4_order(free_runs):
    """Energy drift at h = 20, 10, 5 ms (default Baumgarte rate 50 rad/s), measured: 3.7e-8, 1.7e-9, 8.7e-11,
    orders 4.43 and 4.29.

    What dominates the error here is Baumgarte's term, not the free dynamics: the 'moving' start is slow (the
    trajectory's initial velocity, a few cm/s; T0 = 0.071 J), and with baumgarte=0 the same runs drift by only
    1.2e-13, 8.8e-15, 2e-15 (round-off from h = 10 ms on). With w_b h = 1 at h = 20 ms, the stabilization term
    -2 w_b gd - w_b^2 g, evaluated at RK4's intermediate stages (which leave the constraint manifold by O(h^2)),
    is what produces the error, and it still falls at 4th order. So the default rate is kept: it leaves the
    error well above round-off at these steps without spoiling the order. The free dynamics' own error is
    checked at order 4 in the next test, with a faster start.
    """
    drift = [free_runs[s].summary["energy_drift_rel"] for s in SUBSTEPS]
    assert all(d > 1e-13 for d in drift), f"drift {drift} at round-off: the order cannot be measured"
    assert drift[-1] < 1e-9, drift
    assert drift[0] < 1e-6, drift
    orders = _orders(drift)
    assert all(3.3 < p < 5.0 for p in orders), f"energy drift {drift}, observed orders {orders}"


def test_free_motion_keeps_the_grasp_constraints(free_runs):
    """Constraint drift at h = 20, 10, 5 ms: 6.7e-8, 2.9e-9, 1.5e-10 (orders 4.5, 4.3). At h = 20 ms it is
    above 1e-8 because Baumgarte's rate is as fast as the step (w_b h = 1); without it (baumgarte=0) the same run
    drifts by 7e-14. At the default 1 ms step the stabilization does help: the 30 s CAC run drifts by 1.1e-12
    with w_b = 50 rad/s against 1.8e-10 with none."""
    drift = [free_runs[s].summary["constraint_drift_max"] for s in SUBSTEPS]
    assert drift[0] < 1e-6, drift
    assert all(d < 1e-8 for d in drift[1:]), drift
    assert all(a > b for a, b in zip(drift, drift[1:])), drift


def test_free_motion_fast_start_rk4_order_without_baumgarte():
    """The free dynamics themselves: the 'moving' start with every velocity scaled by 10 (T0 = 7.1 J) and no
    Baumgarte term. Measured: energy drift 1.2e-5, 8.5e-7, 5.5e-8, orders 3.86 and 3.94; constraint drift
    1.3e-6, 7.9e-8, 5.0e-9. (With the default w_b = 50 rad/s the same runs give orders 5.0 and 4.6: at
    w_b h = 1 the step is pre-asymptotic for the stabilization term.)"""
    drift, gdrift = [], []
    for s in SUBSTEPS:
        config = _free(s, baumgarte=0.0)
        setup = setup_run(config)
        loop = setup.loop
        X0 = initial_state(setup)
        n_q = loop.plant.layout.n_q
        X0[n_q:] *= 10.0  # still consistent with the grasp: gd = J qd - xd0 is linear in the rates
        Z, logs = loop.run(X0, 0.0)
        result = package(setup, Z, logs, 0.0)
        assert result.diverged is None
        drift.append(result.summary["energy_drift_rel"])
        gdrift.append(result.summary["constraint_drift_max"])
    assert drift[-1] < 1e-6, drift
    orders = _orders(drift)
    assert all(3.5 < p < 4.5 for p in orders), f"energy drift {drift}, observed orders {orders}"
    assert all(3.3 < p < 5.0 for p in _orders(gdrift)), gdrift


# ------------------------------------------------------------------------------------------------------ (b)
@pytest.fixture(scope="module")
def cac_rigid_5s():
    return simulate(make_config(duration=5.0))


def test_cac_run_constraint_drift(cac_rigid_5s):
    """Measured: 6.9e-13 (5 s), 1.1e-12 (30 s)."""
    s = cac_rigid_5s.summary
    assert cac_rigid_5s.steps == 5000
    assert s["constraint_drift_max"] < 1e-9, s["constraint_drift_max"]
    assert np.isfinite(cac_rigid_5s["energy_T"]).all()


# ------------------------------------------------------------------------------------------------------ (c)
# (k_c, substeps): at dt = 1 ms, k_c = 1e5 N/m is beyond RK4's stability (the critically damped grasp damper,
# b_c = 2 sqrt(k_c m / 2) = 1.5e3 N s/m, acts on the light wrist and end effector, not on half the payload, so the
# mode is far faster than sqrt(2 k_c / m)): the run diverges at t = 8 ms with one substep (checked below in
# test_divergence_is_reported); with substeps=4 (h = 0.25 ms) it is stable and agrees with substeps=8 to 1e-9 m.
COMPLIANT = ((1e3, 1), (1e4, 1), (1e5, 4))
COMPLIANT_DURATION = 3.0


@pytest.fixture(scope="module")
def compliant_runs():
    return {k_c: simulate(make_config(duration=COMPLIANT_DURATION, grasp="compliant", k_c=k_c, substeps=s))
            for k_c, s in COMPLIANT}


def test_compliant_grasp_converges_to_rigid(compliant_runs, cac_rigid_5s):
    """max_t |x_compliant - x_rigid| over 3 s (CAC, alpha = 0), measured: 1.73e-2, 3.73e-3, 4.0e-4 (the
    orientation psi dominates, during the first 0.5 s): 4.6x over the first decade of k_c, 9.3x over the
    second. The steady grasp deflection (the squeeze held by the springs, over the last second) falls as 1/k_c
    closely: 5.8e-3, 8.3e-4, 8.6e-5 m."""
    n = int(round(COMPLIANT_DURATION / 1e-3))
    x_rigid = cac_rigid_5s["x"][:n]  # the same compiled loop's first n samples: the 3 s rigid run
    diff, deflection = [], []
    for k_c, _ in COMPLIANT:
        r = compliant_runs[k_c]
        assert r.diverged is None and r.steps == n
        diff.append(float(np.abs(r["x"] - x_rigid).max()))
        late = r.time >= COMPLIANT_DURATION - 1.0
        deflection.append(float(np.abs(r["grasp_mismatch"][late][..., :2]).max()))
    assert all(a > b for a, b in zip(diff, diff[1:])), f"max |x_c - x_r| = {diff} is not decreasing in k_c"
    ratios = [a / b for a, b in zip(diff, diff[1:])]
    assert all(r > 3.0 for r in ratios), f"max |x_c - x_r| = {diff}: ratios per decade of k_c {ratios}"
    assert diff[0] / diff[-1] > 20.0, diff  # two decades: ~1/k_c (measured 43x)
    assert diff[-1] < 1e-3, diff
    d_ratios = [a / b for a, b in zip(deflection, deflection[1:])]
    assert all(5.0 < r < 20.0 for r in d_ratios), f"steady deflection {deflection}, ratios {d_ratios}"


# ------------------------------------------------------------------------------------------------------ (d)
@pytest.fixture(scope="module")
def thesis_30s():
    return simulate(make_config()), simulate(make_config(grasp="compliant"))


def _steady(result: SimResult, window: float = 5.0):
    last = result.time >= result.time[-1] - window + 1e-12
    pos = np.linalg.norm(result["x_err"][last, :2], axis=1)
    force = np.max([np.linalg.norm(result[f"f_err{i}"][last, :2], axis=1) for i in (1, 2)], axis=0)
    return pos, force


def test_thesis_compliant_grasp_goals_conflict_at_steady_state(thesis_30s):
    """CAC, alpha = 0, 30 s, last 5 s. Measured:

    * rigid: position error 0.52-1.1 um, internal-force error 0.08-0.16 mN (both still falling);
    * compliant, k_c = 300 N/m: position error 4.96-5.12 mm and orientation 0.012 rad, internal-force error
      6.23 N (|f_1| = 3.77 N against the desired 10 N squeeze), flat over the window: a standing offset, not a
      slow transient. Each arm's own view phi_i(q_i) misses x_d too (arm 1 by (3.5, 6.6) mm, arm 2 by (-9.3,
      -15.0) mm), and the two payload-mass estimates part ways (34.3 and -7.5 kg; 11.2 kg true).
    """
    rigid, compliant = thesis_30s
    assert compliant.meta["plant"]["compliance"]["k_c"] == 300.0
    pos_r, force_r = _steady(rigid)
    pos_c, force_c = _steady(compliant)
    # the rigid grasp meets both goals
    assert pos_r.max() < 1e-5 and force_r.max() < 1e-3, (pos_r.max(), force_r.max())
    # the compliant one meets neither, and persistently: the minimum over the window is far from zero
    assert pos_c.min() > 1e-3, pos_c.min()
    assert force_c.min() > 1.0, force_c.min()
    assert pos_c.min() > 1e3 * pos_r.max()
    assert force_c.min() > 1e3 * force_r.max()
    # steady: the errors move by less than 5 % over the last 5 s
    assert np.ptp(pos_c) < 0.05 * pos_c.mean() and np.ptp(force_c) < 0.05 * force_c.mean()
    assert compliant.summary["final_orientation_error"] > 1e-3 > 1e-5 > rigid.summary["final_orientation_error"]


# ------------------------------------------------------------------------------------------------------ (e)
DIVERGING = {
    # alpha is a run-time input: this reuses the 5 s CAC loop; measured: diverges at t = 26 ms
    "huge_alpha": (make_config(duration=5.0, alpha=1e4), 0.026),
    # absurd damping gain: the sampled velocity feedback is unstable at once; measured: t = 1 ms
    "absurd_K_s": (make_config(duration=0.05, gains=dataclasses.replace(THESIS_CAC_GAINS, K_s=(1e7,) * 3)),
                   0.001),
    # a grasp too stiff for one RK4 step per 1 ms sample (see COMPLIANT); measured: t = 8 ms
    "stiff_grasp": (make_config(duration=COMPLIANT_DURATION, grasp="compliant", k_c=1e5), 0.008),
}


@pytest.mark.parametrize("case", sorted(DIVERGING))
def test_divergence_is_reported(case, cac_rigid_5s):
    config, t_div = DIVERGING[case]
    with pytest.raises(SimulationDiverged) as info:
        simulate(config)
    err = info.value
    assert err.time > 0
    assert err.time == pytest.approx(t_div, abs=5e-3)
    assert err.last_state is not None and np.isfinite(err.last_state).all()
    result = err.result
    assert isinstance(result, SimResult)
    assert result.diverged is not None and result.diverged["time"] == err.time
    assert 1 <= result.steps < config.run.n_steps
    assert result.time[-1] < err.time
    for name, values in result.signals.items():
        assert len(values) == result.steps, name
        assert np.isfinite(values).all(), name
    assert all(np.isfinite(v) for k, v in result.summary.items() if isinstance(v, float)), result.summary
    # the last state reported is the last one in the partial result
    loop = compiled_loop(config)
    L = loop.plant.layout
    np.testing.assert_array_equal(np.asarray(err.last_state)[L.x_slice], result["x"][-1])


def test_divergence_keeps_the_last_finite_state():
    """The engine freezes the loop state at the last finite X_n (the step from it produced the bad state); the
    partial result keeps samples 0..n, ``last_state`` is X_n and ``time`` is t_(n+1), when the bad state arose."""
    config = DIVERGING["huge_alpha"][0]
    setup = setup_run(config)
    loop = setup.loop
    Z_final, logs = loop.run(initial_state(setup), config.alpha)
    n_x = loop.layout.n_x
    n = int(np.argmax(logs[:, loop.layout.log_slices()["diverged"]][:, 0] > 0))
    assert n > 0 and np.isfinite(logs[n]).all()
    last_good = Z_final[:n_x]  # frozen: X_n
    np.testing.assert_array_equal(last_good, logs[n, loop.layout.log_slices()["X"]])
    with pytest.raises(SimulationDiverged) as info:
        simulate(config)
    err = info.value
    assert err.time == pytest.approx((n + 1) * loop.dt)
    np.testing.assert_array_equal(np.asarray(err.last_state), last_good)
    assert err.result.time[-1] == pytest.approx(n * loop.dt) == err.result.diverged["last_good_time"]
