"""What every controller hands the simulation engine.

A decentralized controller is one CasADi Function per arm,

    law_i: (q, qd, t, state) -> (tau, state_next, log)

evaluated once per sample (period ``dt``); ``tau`` is held over the sample (zero-order hold) and ``state`` carries
what the controller integrates at its own rate (adapted parameters, ...). ``log`` is a vector of the signals named
in ``log_signals`` (name, size, unit), recorded at every sample.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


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
