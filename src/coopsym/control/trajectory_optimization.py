"""Optimal control on coopsym's models: a minimum-effort point-to-point motion of one arm, solved with
``casadi.Opti`` and ipopt on the generated (compiled) inverse dynamics.

The transcription is inverse-dynamics based: the decision variables are q_k, qd_k at N + 1 nodes and a piecewise
constant qdd_k on N intervals of length h = T / N, with the exact double-integrator step

    q_{k+1} = q_k + h qd_k + h^2 / 2 qdd_k,    qd_{k+1} = qd_k + h qdd_k,

and tau_k = M(q_k) qdd_k + C(q_k, qd_k) qd_k + G(q_k) + F(qd_k) the model's inverse dynamics (one call of the
function per node, so a compiled function must carry its derivatives: ``compile_function(..., derivatives=2)``).
The cost is sum_k h |tau_k|^2 (the effort beta of Tables 6.1/7.1 in discrete form); q and qd are fixed at both
ends (at rest).

Coulomb friction: with ``sign(qd)`` the torque jumps wherever a joint velocity crosses zero, the problem is
nonsmooth and ipopt may stall; derive the arm with ``coulomb_smoothing`` (tanh(qd / eps)) for optimal control
(``benchmarks/optimal_control.py`` measures the difference).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class PointToPoint:
    """The solution of :func:`point_to_point`: node values (rows are nodes), the cost and ipopt's record.

    ``q``, ``qd``: (N + 1, n) [rad, rad/s]; ``qdd``, ``tau``: (N, n) [rad/s^2, N m]; ``effort``: sum h |tau|^2
    [N^2 m^2 s]; ``iterations``: ipopt's iteration count; ``status``: ipopt's return status; ``success``.
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    effort: float
    iterations: int
    status: str
    success: bool


def point_to_point(inverse_dynamics, q_start, q_goal, *, duration: float = 1.0, intervals: int = 20,
                   max_iter: int = 500, print_level: int = 0) -> PointToPoint:
    """Minimum-effort motion from rest at ``q_start`` to rest at ``q_goal`` in ``duration`` seconds.

    Parameters
    ----------
    inverse_dynamics : casadi.Function or NumericFunction
        (q, qd, qdd) -> tau, e.g. ``model.function("inverse_dynamics")`` or its compiled form; a
        :class:`~coopsym.codegen.NumericFunction` is used through its ``.function`` (compile it with
        ``derivatives=2`` for ipopt's exact Hessian).
    q_start, q_goal : 1-D arrays with shape (n,)
    duration : float, seconds; intervals : int, N
    """
    fn = getattr(inverse_dynamics, "function", inverse_dynamics)
    n = fn.size1_in(0)
    q_start, q_goal = (np.asarray(v, float).reshape(-1) for v in (q_start, q_goal))
    problems = []
    if q_start.size != n or q_goal.size != n:
        problems.append(f"q_start and q_goal: expected {n} values each, got {q_start.size} and {q_goal.size}")
    if not (duration > 0 and np.isfinite(duration)):
        problems.append(f"duration: expected a positive number of seconds, got {duration!r}")
    if intervals < 1:
        problems.append(f"intervals: expected >= 1, got {intervals!r}")
    if problems:
        raise ConfigError("point_to_point:\n" + "\n".join(f"  - {p}" for p in problems))
    h = duration / intervals
    opti = ca.Opti()
    q = opti.variable(n, intervals + 1)
    qd = opti.variable(n, intervals + 1)
    qdd = opti.variable(n, intervals)
    taus, cost = [], 0
    for k in range(intervals):
        opti.subject_to(q[:, k + 1] == q[:, k] + h * qd[:, k] + h ** 2 / 2 * qdd[:, k])
        opti.subject_to(qd[:, k + 1] == qd[:, k] + h * qdd[:, k])
        tau_k = fn(q[:, k], qd[:, k], qdd[:, k])
        taus.append(tau_k)
        cost += h * ca.sumsqr(tau_k)
    opti.subject_to(q[:, 0] == q_start)
    opti.subject_to(q[:, -1] == q_goal)
    opti.subject_to(qd[:, 0] == 0)
    opti.subject_to(qd[:, -1] == 0)
    for k in range(intervals + 1):  # a straight line in joint space as the initial guess
        opti.set_initial(q[:, k], q_start + (q_goal - q_start) * k / intervals)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": print_level, "max_iter": max_iter, "sb": "yes"})
    try:
        sol = opti.solve()
        stats, value = sol.stats(), sol.value
    except RuntimeError as err:
        if "Derivatives cannot be calculated" in str(err):
            raise ConfigError("point_to_point: the inverse dynamics has no derivatives (a compiled function without "
                              "them); compile it with compile_function(fn, derivatives=2), or pass the symbolic "
                              "casadi.Function") from None
        stats, value = opti.stats(), opti.debug.value  # not converged: the last iterate, with ipopt's status
    tau = np.array([np.asarray(value(t)).reshape(-1) for t in taus])
    return PointToPoint(time=np.linspace(0.0, duration, intervals + 1), q=np.asarray(value(q)).T.reshape(-1, n),
                        qd=np.asarray(value(qd)).T.reshape(-1, n), qdd=np.asarray(value(qdd)).T.reshape(-1, n),
                        tau=tau, effort=float(value(cost)), iterations=int(stats["iter_count"]),
                        status=str(stats["return_status"]), success=bool(stats["success"]))
