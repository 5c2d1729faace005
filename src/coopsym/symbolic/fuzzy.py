"""Fuzzy systems of the thesis's adaptive controllers (Ch. 5-7): memberships, basis vectors, rule counts.

Canonical form (zero-order Sugeno, product t-norm, centre-average defuzzification).  For an input
x in R^n, input j has kappa_j labels with membership functions mu_{j,l}(x_j).  Rule r = (l_1, ..., l_n)
fires with strength

    w_r(x) = prod_j mu_{j,l_j}(x_j),

and the normalized fuzzy basis vector, eq. (5.3), is

    xi_r(x) = w_r(x) / sum_r w_r(x),            r = 1, ..., L,   L = prod_j kappa_j  (= kappa^n),

so that the system's output is U = Theta^T xi(x) with Theta in R^{L x p} (p outputs).

Rule ordering is the Kronecker order: xi is (up to normalization) the Kronecker product
mu_1(x_1) (x) mu_2(x_2) (x) ... (x) mu_n(x_n) of the per-input membership vectors, so input 1 varies
slowest and input n fastest (the order of ``itertools.product`` over the labels).

Sec. 6.5, eq. (6.6), uses five labels per input:

    mu_1(x) = 1 / (1 + exp(x + pi/2))            left sigmoid shoulder   = Sigmoid(-pi/2, -1)
    mu_2(x) = exp(-((x + 3)/2)^2)                                        = Gaussian(-3, 2)
    mu_3(x) = exp(-(x/2)^2)                                              = Gaussian(0, 2)
    mu_4(x) = exp(-((x - 3)/2)^2)                                        = Gaussian(3, 2)
    mu_5(x) = 1 / (1 + exp(-(x - pi/2)))         right sigmoid shoulder  = Sigmoid(pi/2, 1)

Sign-slip correction: the thesis prints the Gaussian labels as 1/e^{-(...)^2} = e^{+(...)^2}, which is
>= 1 everywhere (and unbounded), so it is no membership function; the intended e^{-(...)^2} is used here.

Optional thresholded firing (suggested in Sec. 8.2 to cut the cost of the 15,625-rule systems): rules
whose *unnormalized* strength w_r is below a threshold are zeroed before normalization.

Rule counts of the controllers are kept here too (``afc_rule_count``, ``hic_rule_count``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import casadi as ca
import numpy as np
from scipy.special import expit

Sym = Union[ca.SX, ca.MX]


# ----------------------------------------------------------------------------------------------------
# membership functions
# ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Gaussian:
    """mu(x) = exp(-((x - centre)/width)^2); peak 1 at ``centre``."""

    centre: float
    width: float

    def __post_init__(self) -> None:
        if not self.width > 0:
            raise ValueError(f"Gaussian width must be positive, got {self.width}")

    def sx(self, x: Sym) -> Sym:
        return ca.exp(-(((x - self.centre) / self.width) ** 2))

    def numpy(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.exp(-(((x - self.centre) / self.width) ** 2))


@dataclass(frozen=True)
class Sigmoid:
    """mu(x) = 1 / (1 + exp(-slope (x - centre))); 1/2 at ``centre``, opening right for slope > 0."""

    centre: float
    slope: float

    def __post_init__(self) -> None:
        if self.slope == 0:
            raise ValueError("Sigmoid slope must be nonzero")

    def sx(self, x: Sym) -> Sym:
        return 1 / (1 + ca.exp(-self.slope * (x - self.centre)))

    def numpy(self, x: np.ndarray) -> np.ndarray:
        # expit = 1/(1+exp(-z)) without overflow warnings for large |z|
        return expit(self.slope * (np.asarray(x, dtype=float) - self.centre))


Membership = Union[Gaussian, Sigmoid]


@dataclass(frozen=True)
class Partition:
    """The labels (membership functions) of one input."""

    labels: tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple(self.labels))
        if not self.labels:
            raise ValueError("a partition needs at least one label")

    @property
    def kappa(self) -> int:
        return len(self.labels)

    def numpy(self, x: np.ndarray) -> np.ndarray:
        """Memberships of a batch of scalars x (N,) -> (N, kappa)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        return np.stack([lab.numpy(x) for lab in self.labels], axis=1)


def thesis_partition() -> Partition:
    """The five labels of Sec. 6.5, eq. (6.6), with the Gaussian sign slip corrected (see module doc)."""
    half_pi = math.pi / 2
    return Partition(
        (
            Sigmoid(-half_pi, -1.0),  # mu_1 = 1/(1+exp(x + pi/2))
            Gaussian(-3.0, 2.0),  # mu_2
            Gaussian(0.0, 2.0),  # mu_3
            Gaussian(3.0, 2.0),  # mu_4
            Sigmoid(half_pi, 1.0),  # mu_5 = 1/(1+exp(-(x - pi/2)))
        )
    )


def partition(kappa: int = 5) -> Partition:
    """The thesis's five labels (``kappa`` = 5), or a coarser partition of the same range for studying what a
    poorer fuzzy system leaves unexplained (the minimum approximation error w_i of (6.11)): 3 labels keep the two
    shoulders and the centre Gaussian, 2 keep the shoulders only, and 1 (the centre Gaussian alone) makes every
    normalized basis function 1: each fuzzy system is then a constant, the coarsest partition there is."""
    full = thesis_partition().labels
    picks = {5: full, 3: (full[0], full[2], full[4]), 2: (full[0], full[4]), 1: (full[2],)}
    if kappa not in picks:
        raise ValueError(f"fuzzy labels per input: expected one of {sorted(picks)}, got {kappa!r}")
    return Partition(picks[kappa])


def normalized_memberships(partition: Partition, x: np.ndarray) -> np.ndarray:
    """Per-input memberships divided by their sum, x (N,) -> (N, kappa). With the product t-norm on the full
    rule grid, xi(x) is the Kronecker product of these (the normalization factorizes), so the Gram matrix of two
    batches of bases is the elementwise product over inputs of these small Gram matrices."""
    mu = partition.numpy(x)
    return mu / mu.sum(axis=1, keepdims=True)


def basis_gram(partitions: Union[Partition, Sequence[Partition]], A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """xi(A) xi(B)^T, (N_a, N_b), without forming the (N, L) bases: prod_j mubar_j(A_j) mubar_j(B_j)^T."""
    A, B = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float))
    parts = _as_partitions(partitions, A.shape[1])
    K = np.ones((A.shape[0], B.shape[0]))
    for j, p in enumerate(parts):
        K *= normalized_memberships(p, A[:, j]) @ normalized_memberships(p, B[:, j]).T
    return K


# ----------------------------------------------------------------------------------------------------
# basis vectors
# ----------------------------------------------------------------------------------------------------
def _as_partitions(partitions: Union[Partition, Sequence[Partition]], n: int) -> tuple:
    """A single Partition is shared by all n inputs; otherwise one per input is required."""
    if isinstance(partitions, Partition):
        return (partitions,) * n
    partitions = tuple(partitions)
    if len(partitions) != n:
        raise ValueError(f"{len(partitions)} partitions for {n} inputs")
    return partitions


def rule_count(partitions: Sequence[Partition]) -> int:
    """L = prod_j kappa_j (= kappa^n for equal partitions)."""
    return math.prod(p.kappa for p in partitions)


def memberships(partition: Partition, x: Sym) -> Sym:
    """(kappa, 1) vector of the label memberships of a scalar casadi expression x."""
    return ca.vertcat(*[lab.sx(x) for lab in partition.labels])


def basis(
    partitions: Union[Partition, Sequence[Partition]],
    x: Sym,
    *,
    firing_threshold: float | None = None,
) -> Sym:
    """Normalized fuzzy basis vector xi(x), eq. (5.3), as an (L, 1) casadi expression (SX or MX).

    x is an (n, 1) SX/MX vector; ``partitions`` is one Partition per input (or one shared by all).
    The unnormalized strengths are the Kronecker product of the per-input membership vectors (input 1
    slowest), built with casadi.kron -- there is no loop over the L rules.

    firing_threshold: if given, rules whose unnormalized strength w_r is below it are zeroed before
    normalization (Sec. 8.2).  Should no rule survive (threshold above max_r w_r), the unthresholded
    basis is returned, so xi always sums to 1.
    """
    x = ca.vec(x)
    n = x.shape[0]
    parts = _as_partitions(partitions, n)
    mus = [memberships(p, x[j]) for j, p in enumerate(parts)]

    w = mus[0]
    for m in mus[1:]:  # n - 1 Kronecker products, one per input (not per rule)
        w = ca.kron(w, m)

    # sum_r w_r = sum over a Kronecker product = product of the per-input membership sums,
    # so the normalization costs n sums of kappa terms instead of one sum of L terms.
    total = 1
    for m in mus:
        total = total * ca.sum1(m)
    xi = w / total

    if firing_threshold is None:
        return xi
    mask = w >= firing_threshold  # 0/1 per rule; the product w_r is the unnormalized strength
    wt = w * mask
    st = ca.sum1(wt)  # after masking the sum no longer factorizes
    return ca.if_else(st > 0, wt / st, xi)


def basis_numpy(
    partitions: Union[Partition, Sequence[Partition]],
    X: np.ndarray,
    *,
    firing_threshold: float | None = None,
) -> np.ndarray:
    """Batch version of ``basis``: X (N, n) -> xi (N, L), same Kronecker rule order (input 1 slowest)."""
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[None, :]
    N, n = X.shape
    parts = _as_partitions(partitions, n)
    mus = [p.numpy(X[:, j]) for j, p in enumerate(parts)]  # each (N, kappa_j)

    w = mus[0]
    for m in mus[1:]:  # row-wise Kronecker product
        w = (w[:, :, None] * m[:, None, :]).reshape(N, -1)
    # sum over rules of a Kronecker product = product of the per-input sums
    total = np.prod(np.stack([m.sum(axis=1) for m in mus], axis=1), axis=1)
    xi = w / total[:, None]

    if firing_threshold is None:
        return xi
    wt = np.where(w >= firing_threshold, w, 0.0)
    st = wt.sum(axis=1)
    ok = st > 0
    out = xi.copy()
    out[ok] = wt[ok] / st[ok, None]
    return out


@dataclass(frozen=True)
class FuzzySystem:
    """Zero-order Sugeno system U = Theta^T xi(x), Theta in R^{L x n_outputs}."""

    partitions: tuple
    n_outputs: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "partitions", tuple(self.partitions))
        if self.n_outputs < 1:
            raise ValueError("n_outputs must be >= 1")

    @property
    def n_inputs(self) -> int:
        return len(self.partitions)

    @property
    def n_rules(self) -> int:
        return rule_count(self.partitions)

    def _check_theta(self, theta) -> None:
        if tuple(theta.shape) != (self.n_rules, self.n_outputs):
            raise ValueError(f"theta has shape {tuple(theta.shape)}, expected {(self.n_rules, self.n_outputs)}")

    def basis(self, x: Sym, *, firing_threshold: float | None = None) -> Sym:
        return basis(self.partitions, x, firing_threshold=firing_threshold)

    def output(self, theta: Sym, x: Sym, *, firing_threshold: float | None = None) -> Sym:
        """Casadi output (p, 1) = Theta^T xi(x)."""
        self._check_theta(theta)
        return ca.mtimes(theta.T, self.basis(x, firing_threshold=firing_threshold))

    def output_numpy(
        self, theta: np.ndarray, X: np.ndarray, *, firing_threshold: float | None = None
    ) -> np.ndarray:
        """Batch output (N, p) = basis_numpy(X) @ Theta."""
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 1:
            theta = theta[:, None]
        self._check_theta(theta)
        return basis_numpy(self.partitions, X, firing_threshold=firing_threshold) @ theta


# ----------------------------------------------------------------------------------------------------
# rule counts of the controllers
# ----------------------------------------------------------------------------------------------------
def afc_rule_count(kappa: int, k: int, *, reduced: bool = True) -> int:
    """Rules fired per arm by the AFC: kappa^(5k) on the full input (q, qd, qdd, qr_dot, qr_ddot) (Sec. 6.2),
    3 kappa^(2k) after the reduction of Sec. 6.3 (three systems of 2k inputs each)."""
    return 3 * kappa ** (2 * k) if reduced else kappa ** (5 * k)


def hic_rule_count(kappa: int, k: int, *, reduced: bool = True) -> int:
    """Rules fired per arm by the HIC's fuzzy part: kappa^(4k) on (q, qd, qr_dot, qr_ddot) (Sec. 7.3),
    k kappa^k + kappa^(2k) after its reduction (7.13): one system of q per joint plus one of (q, qd)."""
    return k * kappa**k + kappa ** (2 * k) if reduced else kappa ** (4 * k)
