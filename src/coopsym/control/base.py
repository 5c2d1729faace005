"""What every controller hands the simulation engine.

A decentralized controller is one CasADi Function per arm,

    law_i: (q, qd, t, state) -> (tau, state_next, log)

evaluated once per sample (period ``dt``); ``tau`` is held over the sample (zero-order hold) and ``state`` carries
what the controller integrates at its own rate (adapted parameters, ...). ``log`` is a vector of the signals named
in ``log_signals`` (name, size, unit), recorded at every sample.

The fuzzy controllers also hand over a :class:`SplitLaw` per arm: the same law cut around its adapted parameters
Theta, so that the loop keeps Theta in place and updates it with a C kernel (:mod:`coopsym.sim.split_loop`)
while CasADi generates everything else.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np


class TheoremConditionWarning(UserWarning):
    """Gains that violate a condition of the thesis's theorems: allowed (studying that is part of the point)."""


def per_arm(gains, m: int) -> tuple:
    """One gains object per arm: ``gains`` itself if it is already a tuple of m, else m copies."""
    if isinstance(gains, tuple):
        if len(gains) != m:
            from ..errors import ConfigError

            raise ConfigError(f"expected gains for each of the {m} arms, got {len(gains)}")
        return gains
    return (gains,) * m


def check_theorem_conditions(gammas, K_s_list, eta=0.0) -> list[str]:
    """Warn (TheoremConditionWarning) where the gains break a condition of Theorems 4.3.1, 6.4.1, 7.4.1:
    unequal gamma_i (then sum_i V_i2 no longer cancels), or a K_s entry not above eta_i of (3.14). With a constant
    load distribution c_i, cdot_i = 0 and eta_i = 0. Returns the messages."""
    msgs = []
    if len(set(gammas)) > 1:
        msgs.append(f"unequal gamma_i {list(gammas)}: the internal-force terms sum_i V_i2 of the Lyapunov derivative "
                    f"no longer cancel (Thm 6.4.1 / 7.4.1 assume one gamma for all arms)")
    for i, K_s in enumerate(K_s_list):
        if min(K_s) <= eta:
            msgs.append(f"arm {i + 1}: K_s = {list(K_s)} has an entry <= eta_i = {eta:g} of (3.14)")
    for msg in msgs:
        warnings.warn(msg, TheoremConditionWarning, stacklevel=3)
    return msgs


def robust_term(W, s):
    """W sgn(s), W = diag(``W``): what the robust terms (6.24) of the AFC and (7.35) of the HIC subtract."""
    return ca.mtimes(ca.diag(ca.DM(list(W))), ca.sign(s))


@dataclass(frozen=True)
class DecentralizedController:
    """Per-arm control laws with their initial states, log layout, sample period and configuration."""

    name: str
    laws: tuple[ca.Function, ...]
    initial_states: tuple[np.ndarray, ...]
    log_signals: tuple[tuple[tuple[str, int, str], ...], ...]
    dt: float
    config: dict = field(default_factory=dict)
    split: tuple["SplitLaw", ...] | None = None  # the laws cut around Theta (fuzzy controllers), else None

    @property
    def m(self) -> int:
        return len(self.laws)


@dataclass(frozen=True)
class ParameterBlock:
    """An adapted matrix Theta (rows x cols, column-major at ``offset`` of the arm's state), kept in place.

    Per sample the kernel forms the block's output U = Theta^T xi (xi: the split law's basis ``basis``) and,
    when the law adapts, takes the Euler step Theta <- Theta + xi c^T (c: coefficient vector ``coefficient``,
    e.g. c = -dt Gamma^-1 s for (6.7)). Accumulators (indices into the law's ``acc`` vector, -1 for none), each
    a sum over the block in column-major order, continued from the block before when two share one:
    ``norm`` ||Theta||_F^2; with a constant Theta* at ``star``: ``err_sq`` ||Theta - Theta*||^2, ``err_rate``
    tr((Theta - Theta*)^T (Theta_next - Theta)) and ``err_sq_next`` ||Theta_next - Theta*||^2."""

    offset: int
    rows: int
    cols: int
    basis: int
    coefficient: int
    norm: int = -1
    star: int = -1
    err_sq: int = -1
    err_rate: int = -1
    err_sq_next: int = -1


@dataclass(frozen=True)
class SplitLaw:
    """One arm's law cut around its parameter blocks (same arithmetic as the whole law, in the same order).

    ``pre``: (q, qd, t, small) -> (active, c_0, ..., carry); ``bases``: (q, qd, t, small) -> (xi_0, ...) and
    ``memberships``: the same with each basis replaced by its inputs' label memberships (inputs x kappa, input 1
    first), from which the kernel forms xi itself; the loop evaluates either only when ``active`` (else U = 0 and
    Theta is held: the HIC's held samples). ``post``: (q, qd, t, small, carry, U_0, ..., acc) -> (tau,
    small_next, log). ``small``: the (offset, size) segments of the arm's state other than the blocks and
    Theta*, concatenated in this order as the ``small`` input. ``bases_shape``: (inputs, kappa) of each basis.
    ``threshold``: the firing threshold of the rules (None: every rule)."""

    pre: ca.Function
    bases: ca.Function
    memberships: ca.Function
    post: ca.Function
    small: tuple[tuple[int, int], ...]
    blocks: tuple[ParameterBlock, ...]
    bases_shape: tuple[tuple[int, int], ...]
    n_acc: int
    adapt: bool
    threshold: float | None = None

    @property
    def n_coefficients(self) -> int:
        return 1 + max(b.coefficient for b in self.blocks)


def split_functions(name: str, q, qd, t, small, *, active, inputs, partitions, coefficients, carry,
                    post_outputs, post_symbols, firing_threshold: float | None = None
                    ) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """(pre, bases, memberships, post) of a :class:`SplitLaw` from MX expressions: ``inputs[b]`` (the fuzzy
    system's input vector, one Partition per entry of ``partitions``), ``post_outputs`` (tau, small_next, log)
    in ``post_symbols`` = (carry, U_0, ..., acc) besides (q, qd, t, small)."""
    from ..symbolic.fuzzy import basis, memberships

    xis = [ca.densify(basis(p, x, firing_threshold=firing_threshold)) for p, x in zip(partitions, inputs)]
    mus = [ca.densify(ca.vertcat(*[memberships(p, x[j]) for j in range(x.shape[0])])) for p, x in zip(partitions, inputs)]
    rest = [ca.densify(c) for c in coefficients] + [ca.densify(carry)]
    ins, names = [q, qd, t, small], ["q", "qd", "t", "small"]
    pre = ca.Function(f"{name}_pre", ins, [active, *rest])
    bases = ca.Function(f"{name}_bases", ins, xis)
    mu = ca.Function(f"{name}_memberships", ins, mus)
    post = ca.Function(f"{name}_post", ins + list(post_symbols), [ca.densify(o) for o in post_outputs],
                       names + [f"in{k}" for k in range(len(post_symbols))], ["tau", "small_next", "log"])
    return pre, bases, mu, post


def zero_controller(dofs: tuple[int, ...], dt: float) -> DecentralizedController:
    """tau = 0 for every arm (the plant's sanity check: ``coopsym simulate --controller none``)."""
    laws = []
    for i, n in enumerate(dofs):
        q, qd, t = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("t")
        state = ca.SX.sym("state", 0)
        laws.append(ca.Function(f"none_arm{i + 1}", [q, qd, t, state], [ca.SX.zeros(n), state, ca.SX(0, 1)],
                                ["q", "qd", "t", "state"], ["tau", "state_next", "log"]))
    return DecentralizedController("none", tuple(laws), tuple(np.zeros(0) for _ in dofs),
                                   tuple(() for _ in dofs), dt, {"controller": "none"})
