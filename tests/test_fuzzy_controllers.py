"""AFC (Ch. 6) and HIC (Ch. 7) on the closed chain: short runs (the 30 s runs are in the report)."""
import numpy as np
import pytest

from coopsym.runs import make_config, compiled_loop, simulate


@pytest.fixture(scope="module")
def afc():
    return simulate(make_config("afc", duration=3.0))


@pytest.fixture(scope="module")
def hic():
    return simulate(make_config("hic", duration=3.0))


def test_afc_learns_and_reduces_the_error(afc):
    err = np.linalg.norm(afc["x_err"][:, :2], axis=1)
    assert err[-1] < 0.05 * err[0]
    norm = afc["theta_norm1"][:, 0]
    assert norm[0] == 0.0 and norm[-1] > 0.0
    assert np.abs(afc["U_fuzzy1"][-1]).max() > 1e-3  # N m: the fuzzy systems carry part of the torque


def test_afc_state_has_the_thesis_size():
    loop = compiled_loop(make_config("afc", duration=3.0))
    # three systems of 5^6 = 15,625 rules x 3 outputs per arm, plus the previous joint rates
    assert [s.size for s in loop.controller.initial_states] == [3 * 15625 * 3 + 3] * 2
    assert sum(s.size for s in loop.controller.initial_states) - 6 == 281250  # ~281,000 adapted parameters


def test_hic_fuzzy_offset_is_held_between_its_samples(hic):
    tau_f = hic["tau_fuzzy1"]
    assert np.abs(tau_f).max() > 0.0
    k = np.arange(tau_f.shape[0])
    changes = np.flatnonzero(np.any(np.diff(tau_f, axis=0) != 0, axis=1)) + 1
    assert np.all(k[changes] % 4 == 0)  # it only changes on the fuzzy part's samples (every 4th)


def test_hic_tracks(hic):
    err = np.linalg.norm(hic["x_err"][:, :2], axis=1)
    assert err[-1] < 0.05 * err[0]
    assert hic["phi_hat1"][-1, 0] > 0.5  # the CAC part's payload-mass estimate moves off 0


def test_frozen_afc_is_the_feedback_terms_only():
    frozen = simulate(make_config("afc", adapt=False, duration=1.0))
    assert np.all(frozen["theta_norm1"] == 0.0) and np.all(frozen["U_fuzzy1"] == 0.0)
