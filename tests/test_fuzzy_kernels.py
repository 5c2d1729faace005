"""The fuzzy controllers' in-place parameter kernels (coopsym.sim.split_loop) against the loop before them.

The reference tests/data/fuzzy_loop_a568ddb.npz was written by tests/data/make_fuzzy_loop_reference.py with the
whole-law loop of commit a568ddb: the exact mode must reproduce it bit for bit, the fast mode to 1e-9 relative,
and the sparse (thresholded) kernel must equal the dense thresholded basis to the same tolerance."""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from coopsym import runs as ex

from coopsym.thesis import gains as thesis_gains
from coopsym.errors import ConfigError
from coopsym.runs import setup as runs_setup
from coopsym.sim import split_loop

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
import make_fuzzy_loop_reference as R  # noqa: E402

REF = np.load(DATA / "fuzzy_loop_a568ddb.npz")
RTOL = 1e-9


def run(name: str, kernel: str, **changes):
    return R.run(R.RUNS[name], fuzzy_kernel=kernel, **changes)


def relative_error(a, b) -> float:
    """max |a - b| per log column over that column's largest |b|, taken as at least 1e-3: columns that stay
    near zero (the grasp-constraint residual g, ~1e-15, is rounding noise) are then held to 1e-12 absolute."""
    scale = np.maximum(np.abs(b).max(axis=0), 1e-3)
    return float((np.abs(a - b) / scale).max())


@pytest.mark.parametrize("name", [
    "afc_alpha0", pytest.param("afc_alpha1", marks=pytest.mark.slow), pytest.param("hic_alpha0", marks=pytest.mark.slow),
    "hic_alpha1", "afc_monitor", "hic_monitor"])
def test_exact_mode_reproduces_the_loop_before_it_bit_for_bit(name):
    loop, Zf, logs = run(name, "exact")
    assert loop.kernel == "exact"
    assert logs.tobytes() == REF[f"{name}_logs"].tobytes()
    assert Zf[R.small_mask(loop)].tobytes() == REF[f"{name}_final_small"].tobytes()
    assert R.digest(Zf) == str(REF[f"{name}_final_sha256"])  # the adapted parameters too, every bit


@pytest.mark.parametrize("name", ["afc_alpha1", "hic_alpha1", "afc_monitor", "hic_monitor"])
def test_fast_mode_agrees_with_exact_to_1e_9_and_the_bitwise_check_sees_it_differ(name):
    loop, Zf, logs = run(name, "fast")
    assert loop.kernel == "fast"
    ref = REF[f"{name}_logs"]
    assert relative_error(logs, ref) < RTOL
    # reassociated sums and FMA change the last bits: the exact comparison must notice
    assert logs.tobytes() != ref.tobytes()


@pytest.mark.parametrize("marked, perturbed, name", [
    # one Euler step rounded differently: c_j scaled by 1 + 2^-40 (the HIC's three-column exact kernel)
    ("p0[l] = v0 + x * c0;", "p0[l] = v0 + x * (c0 * (1 + 0x1p-40));", "hic_alpha1"),
    # the basis normalized by a reciprocal instead of a division (differs in the last bit, AFC)
    ("for (a = 0; a < len; ++a) xi[a] /= total;", "for (a = 0; a < len; ++a) xi[a] *= 1 / total;", "afc_monitor"),
])
def test_a_perturbed_kernel_is_caught(tmp_path, monkeypatch, marked, perturbed, name):
    source = split_loop._KERNEL_SOURCE.read_text()
    assert marked in source
    bad = tmp_path / "fuzzy_kernels.c"
    bad.write_text(source.replace(marked, perturbed))
    monkeypatch.setattr(split_loop, "_KERNEL_SOURCE", bad)
    monkeypatch.setattr(runs_setup, "_SETUPS", {})
    loop, Zf, logs = run(name, "exact")
    assert logs.tobytes() != REF[f"{name}_logs"].tobytes()
    assert R.digest(Zf) != str(REF[f"{name}_final_sha256"])


def test_sparse_firing_visits_few_rules_and_equals_the_dense_threshold():
    """Thresholded firing (w_r >= 1e-3, renormalized): the fast kernel's sparse walk against the exact mode's
    dense masked basis (CasADi), same run; and it visits a fraction of the 15,625 rules."""
    gains = dataclasses.replace(thesis_gains.THESIS_AFC_GAINS, firing_threshold=1e-3)
    cfg = dict(gains=gains, duration=0.5)
    _, Z_dense, dense = run("afc_alpha1", "exact", **cfg)
    loop, Z_sparse, sparse = run("afc_alpha1", "fast", **cfg)
    assert relative_error(sparse, dense) < RTOL
    fired, evaluations, visited = loop.runner.last_stats
    assert evaluations == 3 * 2 * 500  # three systems, two arms, every sample
    assert fired <= visited < 0.5 * 15625 * evaluations
    # the rows not visited kept their values: the final parameters agree with the dense run's
    np.testing.assert_allclose(Z_sparse, Z_dense, rtol=0, atol=RTOL * np.abs(Z_dense).max())


def test_hic_held_samples_run_no_kernel():
    loop, _, logs = run("hic_alpha1", "fast", duration=0.2)
    fired, evaluations, visited = loop.runner.last_stats
    assert evaluations == 2 * 2 * 200 / 4  # two bases, two arms, one sample in afc_every = 4
    assert fired == visited == 2 * (125 + 15625) * 200 / 4


def test_unknown_kernel_is_refused():
    with pytest.raises(ConfigError, match="fuzzy_kernel"):
        ex.compiled_loop(ex.make_config("afc", duration=0.01, fuzzy_kernel="turbo"))
