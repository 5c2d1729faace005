"""Theta*, the fuzzy systems' optimal parameters, fitted along a run: dual ridge regression of the fuzzy
systems' output on the torque they approximate (see :mod:`coopsym.lyapunov`), and the monitored controller's
initial states that carry it (see :mod:`coopsym.thesis.lyapunov`).

This stage owns :class:`FuzzyFit` (Theta* per arm and system, the fit's samples, dual weights and quality).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError
from ...lyapunov.signals import run_context
from ...runs.setup import RunSetup
from ...sim.results import SimResult
from ...symbolic.fuzzy import normalized_memberships, partition
from .signals import ArmSignals, arm_signals

PREDICT_ROWS = 64  # samples per block of the prediction's Gram matrix (64 x 1500 doubles: 0.8 MB, in L2)

@dataclass(frozen=True)
class FuzzyFit:
    """Theta* of every arm's fuzzy systems, fitted along a run (see the module docstring).

    ``theta_star[i]``: arm i's matrices, one per system in the controller's state order (AFC: Theta^1, Theta^2,
    Theta^3, each L x k_i; HIC: Theta^1_1 ... Theta^1_k (125 x k each), Theta^2). ``points[i]``: the fit samples'
    inputs per system and ``dual_weights[i]`` (N_fit, k_i) the dual ridge weights a_n, so
    U^(Theta*)(x) = sum_sys rate_k K^k(x, X) a.
    ``quality``: per arm, relative rms of w on the fit samples and on all samples, max |w|, and the ridge weight.
    """

    controller: str
    labels: int
    rates: tuple[tuple[float, ...], ...]
    fit_index: np.ndarray
    points: tuple
    dual_weights: tuple[np.ndarray, ...]
    theta_star: tuple[tuple[np.ndarray, ...], ...]
    quality: tuple[dict, ...]
    model_scale: float = 1.0


def _fuzzy_inputs(controller: str, q, qd, qr_ddot, dt: float) -> tuple:
    """Inputs of each fuzzy system at every sample, in the controller's order; the HIC's system 1 also carries its
    qr_ddot weights. AFC's U^2 reads qdd as the backward difference of qd (qd_prev = 0 at the start)."""
    if controller == "afc":
        qd_prev = np.vstack([np.zeros((1, qd.shape[1])), qd[:-1]])
        return (np.hstack([q, qd]), np.hstack([q, (qd - qd_prev) / dt]), np.hstack([q, qr_ddot]))
    return ((q, qr_ddot), np.hstack([q, qd]))


def _take(inputs: tuple, idx) -> tuple:
    return tuple(tuple(x[idx] for x in sysin) if isinstance(sysin, tuple) else sysin[idx] for sysin in inputs)


def _memberships(controller: str, part, inputs: tuple) -> list[tuple]:
    """Per system: the normalized memberships of each of its inputs at every sample ((N, kappa) each: the Gram
    matrix of two batches is their product over the inputs, :func:`coopsym.symbolic.fuzzy.basis_gram`), and the
    HIC's system 1 its qr_ddot weights."""
    def of(X):
        return [normalized_memberships(part, X[:, j]) for j in range(X.shape[1])]

    if controller == "afc":
        return [(of(X), None) for X in inputs]
    (q, w), X = inputs
    return [(of(q), w), (of(X), None)]


def _shared(ma: list, mb: list) -> list[int]:
    """Per system, how many of its first inputs it shares with system 1 on both sides (the joint angles q lead
    every system's inputs): the partial Gram product over them is system 1's, the same numbers."""
    out = []
    for a, b in zip(ma, mb):
        j = 0
        while (j < min(len(a[0]), len(ma[0][0])) and np.array_equal(a[0][j], ma[0][0][j])
               and np.array_equal(b[0][j], mb[0][0][j])):
            j += 1
        out.append(j)
    return out


def _gram_blocks(rates, ma: list, mb: list, rows: int):
    """(slice, [rate_k K^k]) for blocks of ``rows`` samples of ``ma`` against all of ``mb``: rate_k xi^k(A)
    xi^k(B)^T with the arithmetic of :func:`coopsym.symbolic.fuzzy.basis_gram` (the product over inputs of the
    memberships' Gram matrices, left to right; the HIC's system 1 times qr_ddot(A) qr_ddot(B)^T), each block small
    enough to stay in cache, the product over the inputs shared with system 1 formed once."""
    n, shared = ma[0][0][0].shape[0], _shared(ma, mb)
    for c0 in range(0, n, rows):
        c = slice(c0, c0 + rows)
        prefix, out = {}, []
        for k, ((a, wa), (b, wb)) in enumerate(zip(ma, mb)):
            K = None
            for j, (aj, bj) in enumerate(zip(a, b)):
                if j < shared[k] and (j + 1) in prefix:
                    K = prefix[j + 1]
                    continue
                K = aj[c] @ bj.T if K is None else K * (aj[c] @ bj.T)  # = ones * ...: the first product exactly
                if k == 0:
                    prefix[j + 1] = K
            out.append(rates[k] * K if wa is None else rates[k] * K * (wa[c] @ wb.T))
        yield c, out


def _predict(controller: str, part, rates, inputs: tuple, points: tuple, weights: np.ndarray,
             rows: int = PREDICT_ROWS) -> list[np.ndarray]:
    """Each system's output with Theta* at every sample of ``inputs``, through the Gram matrix with the fit
    samples ``points`` (:func:`_gram_blocks`: 64-sample blocks; the 4000-sample chunks before streamed N x N_fit
    matrices through memory, 9 of a 30 s AFC fit's 14 s of CPU)."""
    ma, mb = _memberships(controller, part, inputs), _memberships(controller, part, points)
    n = ma[0][0][0].shape[0]
    outs = [np.empty((n, weights.shape[1])) for _ in ma]
    for c, Ks in _gram_blocks(rates, ma, mb, rows):
        for k, K in enumerate(Ks):
            outs[k][c] = K @ weights
    return outs


def _fit_gram(controller: str, part, rates, P: tuple) -> np.ndarray:
    """sum_k rate_k K^k(P, P), the fit's Gram matrix."""
    m = _memberships(controller, part, P)
    n = m[0][0][0].shape[0]
    K = np.empty((n, n))
    for c, Ks in _gram_blocks(rates, m, m, PREDICT_ROWS):
        K[c] = sum(Ks)
    return K


def _scaled_bases_T(part, X: np.ndarray, rate: float, rows: int = 16) -> np.ndarray:
    """(rate * basis_numpy(part, X)).T, the same numbers (each Kronecker stage the same products, a label of
    the new input at a time so that numpy's inner loops run over the long axis, not over kappa), built ``rows``
    samples at a time in cache (the 200 x 15,625 bases went through memory six times)."""
    N, n = X.shape
    kappa = part.kappa
    mus = [part.numpy(X[:, j]) for j in range(n)]
    total = np.prod(np.stack([m.sum(axis=1) for m in mus], axis=1), axis=1)
    out = np.empty((N, kappa ** n))
    stages = [np.empty((rows, kappa ** (j + 1))) for j in range(1, n)]
    for r0 in range(0, N, rows):
        r = slice(r0, r0 + rows)
        w = mus[0][r]
        for m, buf in zip(mus[1:], stages):  # row-wise Kronecker product: w_next[:, a kappa + l] = w[:, a] m[:, l]
            nxt = buf[: w.shape[0]].reshape(w.shape[0], -1, kappa)
            for l in range(kappa):
                np.multiply(w, m[r][:, l : l + 1], out=nxt[:, :, l])
            w = nxt.reshape(w.shape[0], -1)
        np.divide(w, total[r, None], out=out[r])
        np.multiply(rate, out[r], out=out[r])
    return out.T


def targets_of(controller: str, a: ArmSignals, model_scale: float) -> np.ndarray:
    """The torque the adaptive fuzzy part stands for: U* - tau_d (AFC), (1 - scale) U* - tau_d (HIC)."""
    return (a.U_ref if controller == "afc" else (1.0 - model_scale) * a.U_ref) - a.tau_d


def fit_theta_star(setup: RunSetup, res: SimResult, *, n_fit: int = 1500, ridge: float = 1e-4,
                   backend: str | None = None) -> FuzzyFit:
    """Theta* for an AFC or HIC run ``res`` (made with ``setup``) by dual ridge regression on ``n_fit`` evenly
    spaced samples.

    The ridge weight (relative to the Gram matrix's mean diagonal) is fixed, not fitted to the data: along one
    trajectory that never crosses itself any signal of time, rho(t) = sin(10 t) included, is some function of the
    fuzzy inputs, and a weight chosen by held-out error keeps shrinking to follow it with an ever larger
    ||Theta*|| (measured: 10-100 times the parameter energy at alpha = 1). A fixed weight is a fixed budget on
    the Lyapunov metric sum_k Gamma^k ||Theta^k||^2, so w_i is comparable between runs; the fit reports the
    error on the samples half-way between the fit samples and the energy 1/2 sum_k Gamma^k ||Theta^k*||^2.
    """
    controller = setup.config.controller
    if controller not in ("afc", "hic"):
        raise ConfigError(f"fit_theta_star: only the AFC and HIC have fuzzy systems, the run's controller is "
                          f"{controller!r}")
    if not ridge > 0:
        raise ConfigError(f"fit_theta_star: ridge must be > 0, got {ridge}")
    ctx = run_context(setup, res, backend=backend)
    model, gains, time = ctx.model, ctx.gains, ctx.time
    rules = setup.controller.config.get("rules") or {}
    if rules.get("structure", "full") != "full":
        raise ConfigError(f"fit_theta_star: the run's HIC uses {rules['structure']!r} fuzzy systems; the fit is built "
                          f"for the full rule grid")
    if any(g.get("firing_threshold") is not None for g in gains):
        raise ConfigError("fit_theta_star: thresholded firing breaks the factorized Gram matrix; analyse runs "
                          "without firing_threshold")
    labels = int(gains[0].get("labels", 5))
    part = partition(labels)
    dt = float(np.median(np.diff(time)))
    N = time.size
    n_fit = min(n_fit, N // 2)
    fit_idx = np.unique(np.linspace(0, N - 2, n_fit).round().astype(int))
    val_idx = np.minimum(fit_idx + max(1, (N // n_fit) // 2), N - 1)
    arms = arm_signals(ctx, res)
    points, weights, thetas, quality, rates_all = [], [], [], [], []
    scale = float(gains[0].get("model_scale", 1.0)) if controller == "hic" else 1.0
    for i, (a, g, dm) in enumerate(zip(arms, gains, model.arms)):
        n = dm.dof
        rates = tuple(float(r) for r in g["rates"])
        rates_all.append(rates)
        inputs = _fuzzy_inputs(controller, np.asarray(res.arm(i + 1).q), np.asarray(res.arm(i + 1).qd), a.qr_ddot,
                               dt)
        U = targets_of(controller, a, scale)
        P = _take(inputs, fit_idx)
        K = _fit_gram(controller, part, rates, P)
        a_dual = np.linalg.solve(K + ridge * float(np.mean(np.diag(K))) * np.eye(K.shape[0]), U[fit_idx])
        # Theta^k* = rate_k sum_n phi^k(x_n) a_n^T, in chunks (the bases are N x L)
        mats = []
        sys_inputs = P if controller == "afc" else (P[0][0], P[1])
        for k, X in enumerate(sys_inputs):
            L = part.kappa ** X.shape[1]
            if controller == "hic" and k == 0:
                th = [np.zeros((L, n)) for _ in range(n)]
            else:
                th = np.zeros((L, n))
            for c0 in range(0, X.shape[0], 200):
                xiT = _scaled_bases_T(part, X[c0 : c0 + 200], rates[k])  # rate_k xi^T
                if controller == "hic" and k == 0:
                    w = P[0][1][c0 : c0 + 200]
                    for j in range(n):
                        th[j] += xiT @ (w[:, j : j + 1] * a_dual[c0 : c0 + 200])
                else:
                    th += xiT @ a_dual[c0 : c0 + 200]
            mats.extend(th if isinstance(th, list) else [th])
        w = sum(_predict(controller, part, rates, inputs, P, a_dual)) - U
        rms_U = float(np.sqrt(np.mean(U**2)))
        quality.append({"arm": i + 1, "ridge": ridge, "n_fit": int(fit_idx.size),
                        "w_rms_rel_fit": float(np.sqrt(np.mean(w[fit_idx] ** 2)) / rms_U),
                        "w_rms_rel_between": float(np.sqrt(np.mean(w[val_idx] ** 2)) / rms_U),
                        "w_rms_rel": float(np.sqrt(np.mean(w**2)) / rms_U), "w_max": float(np.abs(w).max()),
                        "target_rms": rms_U,
                        "theta_star_energy": _energy(mats, rates, controller, n)})
        points.append(P)
        weights.append(a_dual)
        thetas.append(tuple(mats))
    return FuzzyFit(controller, labels, tuple(rates_all), fit_idx, tuple(points), tuple(weights), tuple(thetas),
                    tuple(quality), scale)


def _energy(mats, rates, controller: str, n: int) -> float:
    """1/2 sum_k Gamma^k ||Theta^k*||^2 [J] (HIC: the first n matrices are system 1's)."""
    gam = [1.0 / r for r in rates]
    if controller == "afc":
        return float(sum(0.5 * g * np.sum(m**2) for g, m in zip(gam, mats)))
    return float(0.5 * gam[0] * sum(np.sum(m**2) for m in mats[:n]) + 0.5 * gam[1] * np.sum(mats[n] ** 2))


def fit_prediction(fit: FuzzyFit, res: SimResult, i: int, arm: ArmSignals) -> list[np.ndarray]:
    """Arm i's (0-based) fuzzy outputs with Theta*, per system, at every sample of ``res`` (through the Gram
    matrix with the fit samples; equal to Theta*^T xi(x), which the tests check against the explicit bases).
    ``arm``: the arm's signals along ``res`` (:func:`coopsym.lyapunov.signals.arm_signals`)."""
    dt = float(np.median(np.diff(np.asarray(res.time, float))))
    inputs = _fuzzy_inputs(fit.controller, np.asarray(res.arm(i + 1).q), np.asarray(res.arm(i + 1).qd), arm.qr_ddot,
                           dt)
    return _predict(fit.controller, partition(fit.labels), fit.rates[i], inputs, fit.points[i], fit.dual_weights[i])


def monitored_states(controller, fit: FuzzyFit) -> tuple[np.ndarray, ...]:
    """Initial states of a ``monitor`` controller (Theta(0) = 0, phi^(0) = 0) with the Theta* blocks filled."""
    if not controller.config.get("monitor"):
        raise ConfigError(f"monitored_states: controller {controller.name!r} has no Theta* blocks: build it with "
                          f"monitor=True (SimulationConfig(monitor=True))")
    out = []
    for st, mats in zip(controller.initial_states, fit.theta_star):
        star = np.concatenate([np.asarray(m).ravel(order="F") for m in mats])  # casadi's vec is column-major
        st = np.array(st, float)
        if star.size >= st.size:
            raise ConfigError(f"monitored_states: Theta* has {star.size} entries, the controller state only "
                              f"{st.size}: the fit is not for this controller")
        st[st.size - star.size :] = star
        out.append(st)
    return tuple(out)


