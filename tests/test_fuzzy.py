"""Fuzzy basis vectors (eq. 5.3) and the thesis's membership functions (Sec. 6.5, eq. 6.6)."""
from __future__ import annotations

import itertools
import math

import casadi as ca
import numpy as np
import pytest

from coopsym.symbolic.fuzzy import (
    FuzzySystem,
    Gaussian,
    Partition,
    Sigmoid,
    afc_rule_count,
    basis,
    basis_numpy,
    hic_rule_count,
    memberships,
    rule_count,
    thesis_partition,
)

GRID = np.linspace(-12.0, 12.0, 4801)  # step 0.005: contains -3, 0, 3 exactly


def _casadi_basis(parts, x_val, kind, **kw):
    n = len(x_val)
    x = getattr(ca, kind).sym("x", n)
    f = ca.Function("xi", [x], [basis(parts, x, **kw)])
    return np.asarray(f(x_val)).ravel()


# ----------------------------------------------------------------------------------------------------
# thesis partition
# ----------------------------------------------------------------------------------------------------
def test_thesis_partition_labels():
    p = thesis_partition()
    assert p.kappa == 5
    assert p.labels[0] == Sigmoid(-math.pi / 2, -1.0)
    assert p.labels[4] == Sigmoid(math.pi / 2, 1.0)
    assert p.labels[1:4] == (Gaussian(-3.0, 2.0), Gaussian(0.0, 2.0), Gaussian(3.0, 2.0))


def test_thesis_memberships_in_unit_interval_and_match_printed_formulas():
    M = thesis_partition().numpy(GRID)
    assert M.shape == (GRID.size, 5)
    assert np.all(M >= 0) and np.all(M <= 1)
    x = GRID
    expected = np.stack(
        [
            1 / (1 + np.exp(x + math.pi / 2)),
            np.exp(-(((x + 3) / 2) ** 2)),
            np.exp(-((x / 2) ** 2)),
            np.exp(-(((x - 3) / 2) ** 2)),
            1 / (1 + np.exp(-(x - math.pi / 2))),
        ],
        axis=1,
    )
    np.testing.assert_allclose(M, expected, rtol=0, atol=1e-15)


def test_thesis_label_peaks():
    M = thesis_partition().numpy(GRID)
    # Gaussians peak (value 1) at -3, 0, 3
    for col, c in zip((1, 2, 3), (-3.0, 0.0, 3.0)):
        assert GRID[np.argmax(M[:, col])] == pytest.approx(c, abs=1e-12)
        assert M[:, col].max() == pytest.approx(1.0, abs=1e-15)
    # shoulders: 1/2 at -/+ pi/2, saturate at 1 on their own side, vanish on the other
    p = thesis_partition()
    assert p.labels[0].numpy(-math.pi / 2) == pytest.approx(0.5)
    assert p.labels[4].numpy(math.pi / 2) == pytest.approx(0.5)
    assert M[0, 0] > 0.9999 and M[-1, 0] < 1e-4
    assert M[-1, 4] > 0.9999 and M[0, 4] < 1e-4
    # the dominant label moves left -> right: mu_1 at -8, mu_2 at -3, mu_3 at 0, mu_4 at 3, mu_5 at 8
    for x0, label in ((-8.0, 0), (-3.0, 1), (0.0, 2), (3.0, 3), (8.0, 4)):
        assert np.argmax(p.numpy([x0])[0]) == label


def test_thesis_shoulders_monotone():
    M = thesis_partition().numpy(GRID)
    assert np.all(np.diff(M[:, 0]) < 0)  # left shoulder strictly decreasing
    assert np.all(np.diff(M[:, 4]) > 0)  # right shoulder strictly increasing


def test_printed_gaussian_form_is_the_sign_slip():
    """The printed 1/e^{-((x+3)/2)^2} exceeds 1 away from its centre: not a membership function."""
    x = GRID[np.abs(GRID + 3) > 0.1]
    printed = 1 / np.exp(-(((x + 3) / 2) ** 2))
    assert np.all(printed > 1)
    assert printed.max() > 1e6
    corrected = thesis_partition().labels[1].numpy(x)
    assert np.all(corrected < 1)
    np.testing.assert_allclose(corrected * printed, 1.0, rtol=1e-12)  # corrected = 1 / printed


def test_memberships_casadi_matches_numpy():
    p = thesis_partition()
    for kind in ("SX", "MX"):
        x = getattr(ca, kind).sym("x")
        f = ca.Function("mu", [x], [memberships(p, x)])
        for x0 in (-7.3, -3.0, -0.4, 1.2, 9.0):
            np.testing.assert_allclose(np.asarray(f(x0)).ravel(), p.numpy([x0])[0], rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------------------------------
# basis vector
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 6])
def test_basis_normalized_nonnegative_and_casadi_equals_numpy(n):
    rng = np.random.default_rng(n)
    parts = [thesis_partition()] * n
    L = rule_count(parts)
    assert L == 5**n
    X = rng.uniform(-6, 6, size=(4, n))
    Xi = basis_numpy(parts, X)
    assert Xi.shape == (4, L)
    assert np.all(Xi >= 0)
    np.testing.assert_allclose(Xi.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    for kind in ("SX", "MX"):
        x = getattr(ca, kind).sym("x", n)
        xi = basis(parts, x)
        assert xi.shape == (L, 1)
        f = ca.Function("xi", [x], [xi])
        for row, x0 in zip(Xi[:2], X[:2]):  # two points per kind keep the n = 6 case quick
            np.testing.assert_allclose(np.asarray(f(x0)).ravel(), row, rtol=1e-12, atol=1e-15)


def test_basis_kronecker_order_matches_explicit_rule_loop():
    """Test-side reference only: rule r = (l_1, ..., l_n) in itertools.product order (input 1 slowest)."""
    rng = np.random.default_rng(7)
    parts = (
        thesis_partition(),
        Partition((Gaussian(-1.0, 1.0), Sigmoid(0.5, 3.0))),
        Partition((Gaussian(0.0, 1.5), Gaussian(2.0, 0.7), Sigmoid(-1.0, -2.0))),
    )
    assert rule_count(parts) == 5 * 2 * 3
    for x0 in rng.uniform(-4, 4, size=(5, 3)):
        w = np.array(
            [
                np.prod([parts[j].labels[l].numpy(x0[j]) for j, l in enumerate(rule)])
                for rule in itertools.product(*(range(p.kappa) for p in parts))
            ]
        )
        ref = w / w.sum()
        np.testing.assert_allclose(basis_numpy(parts, x0[None, :])[0], ref, rtol=1e-13, atol=0)
        for kind in ("SX", "MX"):
            np.testing.assert_allclose(_casadi_basis(parts, x0, kind), ref, rtol=1e-13, atol=0)


def test_shared_partition_and_partition_count_check():
    p = thesis_partition()
    X = np.array([[0.3, -1.1, 2.0]])
    np.testing.assert_array_equal(basis_numpy(p, X), basis_numpy([p, p, p], X))
    with pytest.raises(ValueError):
        basis_numpy([p, p], X)
    with pytest.raises(ValueError):
        basis([p, p], ca.SX.sym("x", 3))


# ----------------------------------------------------------------------------------------------------
# independent cross-check: scikit-fuzzy memberships, product t-norm, weighted average
# ----------------------------------------------------------------------------------------------------
def _skfuzzy_memberships(x):
    """The thesis's five labels through skfuzzy: gaussmf(x, c, sigma) = exp(-(x-c)^2 / (2 sigma^2)),
    so width w <-> sigma = w / sqrt(2); sigmf(x, b, c) = 1/(1+exp(-c (x - b)))."""
    mf = pytest.importorskip("skfuzzy.membership")
    x = np.atleast_1d(np.asarray(x, dtype=float))
    s = 2.0 / math.sqrt(2.0)
    return [
        mf.sigmf(x, -math.pi / 2, -1.0),
        mf.gaussmf(x, -3.0, s),
        mf.gaussmf(x, 0.0, s),
        mf.gaussmf(x, 3.0, s),
        mf.sigmf(x, math.pi / 2, 1.0),
    ]


def test_static_output_agrees_with_scikit_fuzzy():
    rng = np.random.default_rng(2024)
    parts = (thesis_partition(), thesis_partition())
    sys = FuzzySystem(parts, n_outputs=1)
    theta = rng.normal(size=(sys.n_rules, 1))
    X = np.vstack([rng.uniform(-8, 8, size=(200, 2)), [[-3.0, 3.0], [0.0, 0.0], [-math.pi / 2, math.pi / 2]]])

    m1 = _skfuzzy_memberships(X[:, 0])  # 5 arrays of shape (N,)
    m2 = _skfuzzy_memberships(X[:, 1])
    num = np.zeros(len(X))
    den = np.zeros(len(X))
    for r, (a, b) in enumerate(itertools.product(range(5), range(5))):
        w = m1[a] * m2[b]  # product t-norm
        num += w * theta[r, 0]
        den += w
    ref = num / den  # centre-average (weighted-average) defuzzification

    out = sys.output_numpy(theta, X)[:, 0]
    assert np.max(np.abs(out - ref)) < 1e-12

    x = ca.MX.sym("x", 2)
    f = ca.Function("U", [x], [sys.output(ca.DM(theta), x)])
    out_ca = np.array([float(f(x0)) for x0 in X])
    assert np.max(np.abs(out_ca - ref)) < 1e-12


def test_fuzzy_system_theta_shape_checked():
    sys = FuzzySystem((thesis_partition(), thesis_partition()), n_outputs=2)
    assert sys.n_inputs == 2 and sys.n_rules == 25
    with pytest.raises(ValueError):
        sys.output_numpy(np.zeros((24, 2)), np.zeros((1, 2)))
    out = sys.output_numpy(np.ones((25, 2)), np.random.default_rng(0).uniform(-5, 5, (3, 2)))
    np.testing.assert_allclose(out, 1.0, atol=1e-14)  # constant consequents -> constant output


# ----------------------------------------------------------------------------------------------------
# thresholded firing (Sec. 8.2)
# ----------------------------------------------------------------------------------------------------
def test_threshold_zero_leaves_basis_unchanged():
    rng = np.random.default_rng(3)
    parts = [thesis_partition()] * 3
    X = rng.uniform(-6, 6, size=(6, 3))
    np.testing.assert_allclose(basis_numpy(parts, X, firing_threshold=0.0), basis_numpy(parts, X), rtol=1e-13, atol=0)
    for kind in ("SX", "MX"):
        np.testing.assert_allclose(
            _casadi_basis(parts, X[0], kind, firing_threshold=0.0), basis_numpy(parts, X[:1])[0], rtol=1e-13, atol=0
        )


@pytest.mark.parametrize("thr", [1e-3, 1e-2, 0.05])
def test_positive_threshold_prunes_rules_and_stays_normalized(thr):
    rng = np.random.default_rng(4)
    parts = [thesis_partition()] * 3
    X = rng.uniform(-6, 6, size=(6, 3))
    full = basis_numpy(parts, X)
    cut = basis_numpy(parts, X, firing_threshold=thr)
    # unnormalized strengths, to know which rules must survive
    mus = [thesis_partition().numpy(X[:, j]) for j in range(3)]
    w = np.einsum("ni,nj,nk->nijk", *mus).reshape(len(X), -1)
    keep = w >= thr
    assert np.all((cut > 0) == keep)
    assert np.all(keep.sum(axis=1) < full.shape[1])  # fewer rules fire
    assert np.all(np.count_nonzero(cut, axis=1) < np.count_nonzero(full, axis=1))
    np.testing.assert_allclose(cut.sum(axis=1), 1.0, atol=1e-13)
    # survivors keep their relative weights
    for i in range(len(X)):
        np.testing.assert_allclose(cut[i, keep[i]], w[i, keep[i]] / w[i, keep[i]].sum(), rtol=1e-12)
    for kind in ("SX", "MX"):
        np.testing.assert_allclose(_casadi_basis(parts, X[1], kind, firing_threshold=thr), cut[1], rtol=1e-12, atol=1e-15)


def test_threshold_above_every_rule_falls_back_to_full_basis():
    parts = [thesis_partition()] * 2
    X = np.array([[0.4, -2.2]])
    np.testing.assert_allclose(basis_numpy(parts, X, firing_threshold=2.0), basis_numpy(parts, X), rtol=1e-15)
    np.testing.assert_allclose(_casadi_basis(parts, X[0], "SX", firing_threshold=2.0), basis_numpy(parts, X)[0], rtol=1e-14)


# ----------------------------------------------------------------------------------------------------
# rule counts (imported by thesis.audit)
# ----------------------------------------------------------------------------------------------------
def test_rule_counts_unchanged():
    assert afc_rule_count(5, 3) == 46875
    assert hic_rule_count(5, 3) == 16000
    assert afc_rule_count(5, 3, reduced=False) == 5**15
    assert hic_rule_count(5, 3, reduced=False) == 5**12
    assert rule_count([thesis_partition()] * 6) == 15625
