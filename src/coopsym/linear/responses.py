"""Responses of a linearized closed loop from the joint-torque disturbance to the errors: step responses (a unit
torque step on one joint) and the frequency response's gain, computed with python-control, as plain arrays a
figure or a table can use."""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from .statespace import Linearization


@dataclass(frozen=True)
class Responses:
    """``time`` (N,) [s]; ``step`` (n_out, n_in, N): outputs after a unit step on each input [m, rad, N per N m];
    ``omega`` (F,) [rad/s] and ``gain`` (n_out, n_in, F): |G(e^(j omega dt))|; the signal names."""

    time: np.ndarray
    step: np.ndarray
    omega: np.ndarray
    gain: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def peak(self) -> dict:
        """The largest |step response| of each output over the inputs, by output name."""
        return {name: float(np.abs(self.step[k]).max()) for k, name in enumerate(self.outputs)}


def responses(lin: Linearization, *, duration: float = 3.0, points: int = 200) -> Responses:
    """Step responses over ``duration`` seconds and the gain at ``points`` frequencies up to the Nyquist rate."""
    sys = lin.to_statespace()
    n = int(round(duration / lin.dt))
    step = control.step_response(sys, T=np.arange(n) * lin.dt)
    outs = np.asarray(step.outputs).reshape(len(lin.outputs), len(lin.inputs), -1)
    omega = np.logspace(-1, np.log10(np.pi / lin.dt) - 1e-9, points)
    fr = control.frequency_response(sys, omega)
    gain = np.abs(np.asarray(fr.complex)).reshape(len(lin.outputs), len(lin.inputs), -1)
    return Responses(np.asarray(step.time), outs, omega, gain, lin.inputs, lin.outputs)
