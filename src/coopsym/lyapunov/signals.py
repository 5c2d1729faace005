"""The signals every Lyapunov term is made of, along one run: per arm the sliding variable s, the pose error
x~, J_phi s, the regressor Y, D, F_v, qr_ddot and the full model's reference torque U* (3.15), evaluated on the
run's logged states with the run's own setup (model, trajectory, gains: nothing is rebuilt from metadata).

This stage owns reading a run for the analysis (:class:`RunContext`, :func:`arm_signals`); the terms, the Theta*
fit and the checks read what it returns.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..codegen import numeric
from ..control.cac import sliding_reference
from ..errors import ConfigError, SimulationDiverged
from ..runs.setup import RunSetup
from ..sim.results import SimResult
from ..symbolic.regressor import regressor

_FUNCS: dict = {}


@dataclass(frozen=True)
class RunContext:
    """What the analysis of one run reads from its setup: the model, per-arm gain tables (as the controller
    reports them), the unknown parameters phi, the load shares c_i (m, k0), the sample times (N,) [s], the
    numeric backend and the controller's name."""

    setup: RunSetup
    gains: tuple[dict, ...]
    unknown: tuple[str, ...]
    load: np.ndarray
    time: np.ndarray
    backend: str

    @property
    def model(self):
        return self.setup.model

    @property
    def controller(self) -> str:
        return self.setup.config.controller

    @property
    def config(self):
        return self.setup.config


def run_context(setup: RunSetup, res: SimResult, *, backend: str | None = None) -> RunContext:
    """The :class:`RunContext` of the run ``res`` made with ``setup``."""
    ctrl = setup.controller.config
    gains = ctrl.get("gains")
    gains = [gains] if isinstance(gains, dict) else list(gains)
    m = setup.model.m
    if len(gains) == 1 and m > 1:
        gains = gains * m
    if len(gains) != m:
        raise ConfigError(f"Lyapunov terms: {len(gains)} gain sets for {m} arms")
    time = np.asarray(res.time, float)
    if time.size < 3 and res.diverged is not None:
        err = SimulationDiverged(f"the run diverged at t = {res.diverged['time']:.4f} s ({res.diverged['reason']}) "
                                 f"after {time.size} sample(s): too few for its Lyapunov terms (3 needed)")
        err.result = res
        raise err
    if time.size < 3:
        raise ConfigError("Lyapunov terms: need at least 3 samples")
    return RunContext(setup, tuple(dict(g) for g in gains), tuple(ctrl.get("unknown", ["payload.mass"])),
                      np.asarray(setup.description.load_distribution, float), time,
                      backend or setup.config.run.backend)


def sliding_gains(g: dict) -> dict:
    """gamma, K_i, K_s, squeeze of the sliding surface (the HIC keeps them in its CAC part)."""
    return g["cac"] if "cac" in g else g


def arm_function(dm, gamma: float, K_i, squeeze: float, c_value, unknown: tuple[str, ...], backend: str,
                  trajectory):
    """(q, qd, t) -> (x_err, s, Js, Y, D, F_v, qr_ddot, U_ref) for arm ``dm.index`` with nominal parameters along
    ``trajectory``; U_ref = Y phi* + Y_known = U* (3.15), the full model's reference torque; memoized."""
    key = (id(dm), float(gamma), tuple(map(float, K_i)), float(squeeze), tuple(map(float, c_value)), unknown,
           backend, trajectory.components)
    if key in _FUNCS:
        return _FUNCS[key]
    q, qd = dm.q, dm.qd
    t = ca.SX.sym("t")
    x_err, s, qr_dot, qr_ddot, _, _ = sliding_reference(dm, trajectory, gamma, K_i, squeeze)(q, qd, t)
    c = ca.SX(np.asarray(c_value, float))
    Y, Y_known = regressor(dm, unknown).function()(q, qd, qr_dot, qr_ddot, c)
    U_ref = ca.substitute(dm.nominal(dm.reference_torque(qr_dot, qr_ddot)), dm.c, c)
    J = dm.nominal(dm.J_phi)
    D = ca.substitute(dm.nominal(dm.D), dm.c, c)
    F_v = dm.nominal(dm.arm.F_v)
    fn = ca.Function(f"lyapunov_arm{dm.index + 1}", [q, qd, t],
                     [x_err, s, ca.mtimes(J, s), Y, D, F_v, qr_ddot, U_ref],
                     ["q", "qd", "t"], ["x_err", "s", "Js", "Y", "D", "F_v", "qr_ddot", "U_ref"])
    _FUNCS[key] = numeric(fn, backend=backend)
    return _FUNCS[key]


@dataclass(frozen=True)
class ArmSignals:
    """What every controller's terms share, for one arm along a run."""

    x_err: np.ndarray
    s: np.ndarray
    Js: np.ndarray
    Y: np.ndarray
    D: np.ndarray
    F_v: np.ndarray
    qr_ddot: np.ndarray
    U_ref: np.ndarray
    tau_d: np.ndarray
    f_err: np.ndarray


def arm_signals(ctx: RunContext, res: SimResult) -> list[ArmSignals]:
    """Every arm's :class:`ArmSignals` along ``res``."""
    out = []
    N = ctx.time.size
    for i, (dm, g) in enumerate(zip(ctx.model.arms, ctx.gains)):
        k = str(i + 1)
        sg = sliding_gains(g)
        fn = arm_function(dm, float(sg["gamma"]), np.asarray(sg["K_i"], float), float(sg["squeeze"]), ctx.load[i],
                          ctx.unknown, ctx.backend, ctx.setup.trajectory)
        x_err, s, Js, Y, D, F_v, qr_ddot, U_ref = fn.batch(np.asarray(res["q" + k]), np.asarray(res["qd" + k]),
                                                           ctx.time)
        out.append(ArmSignals(x_err, s, Js, Y.reshape(N, dm.dof, len(ctx.unknown)), D,
                              np.asarray(F_v).reshape(N, dm.dof, dm.dof), np.asarray(qr_ddot).reshape(N, dm.dof),
                              np.asarray(U_ref).reshape(N, dm.dof), np.asarray(res["tau_d" + k], float),
                              np.asarray(res["f_err" + k], float)))
    return out


def phi_star(model, unknown) -> np.ndarray:
    if all(u.startswith("payload.") for u in unknown):
        return np.asarray(model.payload.params.nominal)[model.payload.params.indices(unknown)]
    params = model.arms[0].params
    return np.asarray(params.nominal)[params.indices(unknown)]


def forward_rate(x: np.ndarray, time: np.ndarray) -> np.ndarray:
    """(x_(k+1) - x_k) / dt: the explicit-Euler rate the controller applied over [t_k, t_(k+1)); last repeated."""
    out = np.empty_like(x)
    out[:-1] = np.diff(x, axis=0) / np.diff(time).reshape(-1, *([1] * (x.ndim - 1)))
    out[-1] = out[-2]
    return out


