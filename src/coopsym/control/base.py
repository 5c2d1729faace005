"""What every controller hands the simulation engine.

A decentralized controller is one CasADi Function per arm,

    law_i: (q, qd, t, state) -> (tau, state_next, log)

evaluated once per sample (period ``dt``); ``tau`` is held over the sample (zero-order hold) and ``state`` carries
what the controller integrates at its own rate (adapted parameters, ...). ``log`` is a vector of the signals named
in ``log_signals`` (name, size, unit), recorded at every sample.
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


@dataclass(frozen=True)
class DecentralizedController:
    """Per-arm control laws with their initial states, log layout, sample period and configuration."""

    name: str
    laws: tuple[ca.Function, ...]
    initial_states: tuple[np.ndarray, ...]
    log_signals: tuple[tuple[tuple[str, int, str], ...], ...]
    dt: float
    config: dict = field(default_factory=dict)

    @property
    def m(self) -> int:
        return len(self.laws)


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
