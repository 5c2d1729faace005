"""Jacobians of one sample of a compiled loop (the engine's ``io_step``: plant state X, controller states S, time
t, run-time plant parameters w, joint-torque disturbance d -> next state and log), evaluated at an operating point
by forward-mode directional derivatives: one direction per state and input, in one call. CasADi's full-Jacobian
construction is not used: through the fuzzy laws' switch and their 10^4-wide products it exhausted 23 GB for the
HIC; the directional derivatives take ~0.1 GB."""
from __future__ import annotations

import casadi as ca
import numpy as np


def sample_jacobians(loop, X: np.ndarray, S: np.ndarray, t: float, w: np.ndarray, *, hold_adaptation: bool):
    """(A, B, JF, DF, G) at (X, S, t, w, d = 0): A = d state_next / d state, B = d state_next / d d, JF and DF the
    same for the contact wrenches F_ce (stacked arm by arm), G (n_g, n_x) the rigid grasp constraints and their rate
    on X (empty for a compliant grasp, whose g is the springs' stretch). The state is X, or (X, S) when the
    adaptation is not held."""
    L = loop.plant.layout
    n_x, n_s, n_d = L.size, int(S.size), int(sum(L.dofs))
    Xs, ds = ca.MX.sym("X", n_x), ca.MX.sym("d", n_d)
    Ss = ca.DM(S) if hold_adaptation else ca.MX.sym("S", n_s)
    Z_next, log = loop.io_step(Xs, Ss, float(t), ca.DM(w), ds)
    sl = loop.layout.log_slices()
    state = Xs if hold_adaptation else ca.vertcat(Xs, Ss)
    n = n_x if hold_adaptation else n_x + n_s
    sample = ca.Function("sample", [state, ds], [Z_next[:n], log[sl["F_ce"].start: sl["F_ce"].stop]])
    x0, d0 = (X if hold_adaptation else np.concatenate([X, S])), np.zeros(n_d)
    y0 = sample(x0, d0)
    seeds = np.eye(n + n_d)
    dx, dF = (np.asarray(v, float) for v in sample.forward(n + n_d)(x0, d0, *y0, seeds[:n], seeds[n:]))
    Xg = ca.SX.sym("X", n_x)
    G_x = ca.jacobian(ca.vec(loop.plant.constraint(Xg)), Xg)  # g depends on positions only: its rate is G_q qd
    G_expr = (ca.vertcat(G_x, ca.jacobian(ca.mtimes(G_x[:, :L.n_q], Xg[L.n_q:]), Xg)) if loop.plant.grasp == "rigid"
              else ca.SX(0, n_x))
    G = np.asarray(ca.Function("constraint", [Xg], [G_expr])(X), float).reshape(-1, n_x)
    return dx[:, :n], dx[:, n:], dF[:, :n], dF[:, n:], G


def disturbed_run(loop, X: np.ndarray, S: np.ndarray, t0: float, w: np.ndarray, d: np.ndarray,
                  steps: int) -> np.ndarray:
    """``steps`` samples of ``loop`` from (X, S) at t0 with the constant joint-torque disturbance ``d`` added to the
    laws' torques (the engine's ``io_step`` under one ``mapaccum`` call, on CasADi's VM): the log, (n_log, steps)."""
    n_x, n_s, n_d = loop.layout.n_x, int(S.size), int(np.size(d))
    Xs, Ss, ts, ds = ca.MX.sym("X", n_x), ca.MX.sym("S", n_s), ca.MX.sym("t"), ca.MX.sym("d", n_d)
    Z_next, log = loop.io_step(Xs, Ss, ts, ca.DM(w), ds)
    run = ca.Function("sample", [ca.vertcat(Xs, Ss), ts, ds], [Z_next[:n_x + n_s], log]).mapaccum("run", steps)
    times = (t0 + loop.dt * np.arange(steps)).reshape(1, -1)
    return np.asarray(run(np.concatenate([X, S]), times, np.tile(np.reshape(d, (-1, 1)), (1, steps)))[1])
