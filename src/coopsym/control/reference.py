"""Desired payload trajectories as symbolic functions of time, with their derivatives.

``ExponentialTrajectory``: each component is ``a + b exp(-t / tau_b) + c exp(-t / tau_c)`` — the form of the
thesis's desired trajectory (Sec. 3.5).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class ExponentialTrajectory:
    """Components ``(a, b, tau_b, c, tau_c)``: x_d = a + b e^(-t/tau_b) + c e^(-t/tau_c)."""

    components: tuple[tuple[float, float, float, float, float], ...]

    @property
    def k0(self) -> int:
        return len(self.components)

    def expressions(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(x_d, xd_d, xdd_d) as SX (k0, 1) in the symbol ``t``."""
        x = ca.vertcat(*[a + b * ca.exp(-t / tb) + c * ca.exp(-t / tc) for a, b, tb, c, tc in self.components])
        xd = ca.jacobian(x, t)
        return x, xd, ca.jacobian(xd, t)

    def __call__(self, t: float) -> np.ndarray:
        """x_d(t), numerically."""
        return np.array([a + b * math.exp(-t / tb) + c * math.exp(-t / tc) for a, b, tb, c, tc in self.components])

    def velocity(self, t: float) -> np.ndarray:
        return np.array([-b / tb * math.exp(-t / tb) - c / tc * math.exp(-t / tc)
                         for a, b, tb, c, tc in self.components])
