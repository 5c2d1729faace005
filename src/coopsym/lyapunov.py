"""The thesis's Lyapunov functions along simulated trajectories, and checks of every step of their proofs.

CAC (the analogue of Thm 4.3.1), AFC (Thm 6.4.1, (6.17)) and HIC (Thm 7.4.1, (7.32)-(7.34)) share

    V_i = 1/2 s_i^T D_i(q_i) s_i + 1/2 x~_i^T K_i x~_i + (parameter-error part),        V = sum_i V_i

with the parameter-error part 1/2 phi~^T Gamma phi~ (CAC: phi~ = phi^ - phi*, phi* the true payload mass),
1/2 sum_k Gamma^k ||Theta^k - Theta^k*||_F^2 (AFC, three systems) and both (HIC: the partial model's phi~ and the
two fuzzy systems). Along the closed loop on the plant D s_dot + (C + F_v) s = tau - U* + J^T f + tau_d, where
U* = D qr_ddot + C qr_dot + G + F_v qr_dot + F_c sgn(qd) is the full model's reference torque (3.15) and
(Ddot - 2C) is skew for constant c_i, the derivative splits as the thesis does:

    Vdot_i1 = -s^T (K_s + F_v) s - gamma_i x~^T K_i x~     (F_v: viscous friction, in the thesis's Q_i)
    Vdot_i2 = (J_phi s)^T f~_i = (x~dot + gamma_i x~)^T f~_i   (4.18); sum_i = 0 when all gamma_i are equal
    Vdot_i3 = phi~^T Gamma phi~dot + s^T Y phi~              CAC, and the HIC's partial model Y* = 0.5 Y (7.32)
            = sum_k [Gamma^k tr(Theta~^k^T Theta^k_dot) + s^T Theta~^k^T xi^k]          AFC (6.17)
    Vdot_i4 = Gamma^1 tr(Theta~^1^T Theta^1_dot) + s^T (tau^(f,1) - U^1*)             HIC (7.33): U^1 = sum_j U^1_j qr_ddot_j
    Vdot_i5 = Gamma^2 tr(Theta~^2^T Theta^2_dot) + s^T (tau^(f,2) - U^2*)             HIC (7.34)
    Vdot_i6 = s^T eps_i                                       eps_i: what the controller's structure cannot explain

eps_i is tau_d for the CAC (its model is exact) and, for the fuzzy controllers, the minimum approximation error
w_i of (6.11) / (7.24): eps_i = U^*(Theta*) - (U* - tau_d) (AFC), U^(f)(Theta*) - ((1 - 0.5) U* - tau_d) (HIC).

Theta* is not known: :func:`fit_theta_star` estimates it by ridge regression of the fuzzy systems' output on the
function they approximate, sampled along a run of the controller (so the fit is where the trajectory goes). The
penalty is the Lyapunov function's own metric sum_k Gamma^k ||Theta^k||^2, and the fit is solved in its dual
form: with the product t-norm on the full rule grid, xi(a)^T xi(b) = prod_inputs mubar(a_j)^T mubar(b_j)
(:func:`coopsym.symbolic.fuzzy.basis_gram`), so the N x N Gram matrix costs O(N^2 n kappa), not O(N^2 L), and
Theta^k* = rate_k sum_n xi^k(x_n) alpha_n^T (the same form as the adaptation law's Theta). The ridge weight is
chosen on held-out samples; the fit's quality is reported as w_i relative to the torque it approximates.

V needs ||Theta - Theta*||^2 at every sample, which cannot be rebuilt from a small log without re-deriving Theta
from the adaptation law (which would make the check circular). So the analysis runs the controller a second time
with ``monitor`` on: Theta* rides in the controller state, and the loop logs ||Theta^k - Theta^k*||^2 and
tr(Theta~^k^T (Theta^k_next - Theta^k)) / dt, the rate the controller really applied. The law is unchanged
(the monitored run's trajectory equals the plain one's; the analysis reports the difference).

Sampling. Every signal is read at the controller's instants t_k (state at the start of the sample).
``Vdot_numeric`` = np.gradient(V, t); it differs from the analytic sum by the zero-order hold and the plant's RK4
step, O(dt). The HIC's fuzzy part runs every ``afc_every`` samples and holds its torque in between, so Vdot_4 and
Vdot_5 vanish only summed over each fuzzy period (the law's Euler step jumps Theta once per period): the check
compares those period sums.

Scope: rigid grasp (Assumption 3.1.1), c_i constant (so cdot_i = 0 and eta_i of (3.14) is 0). On the compliant
plant the decentralized model (3.12) no longer holds and the derivative and cancellation checks report it.

Checks (ids ``lyap.*``): ``derivative_consistency``, ``internal_force_terms_cancel``, ``adaptation_terms_vanish``,
``approximation_error`` (eps_i = 0, (6.16) / (7.25); for the CAC eps_i = tau_d), ``nonincreasing`` (total rise of
V relative to max V, with the rise intervals and the term dominating each), ``gain_condition`` (K_s_i > eta_i),
``skew_along_trajectory`` ((3.13): Ddot_i - 2 C_i skew at every logged state).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .checks import CheckReport, CheckResult, result
from .codegen import numeric
from .errors import ConfigError, SimulationDiverged

TERMS = ("Vdot_1", "Vdot_2", "Vdot_3", "Vdot_6")
CONTROLLER_TERMS = {"cac": TERMS, "afc": TERMS, "hic": ("Vdot_1", "Vdot_2", "Vdot_3", "Vdot_4", "Vdot_5", "Vdot_6")}
THEOREMS = {"cac": "CAC Lyapunov function (Theorem 4.3.1)", "afc": "AFC Lyapunov function (Theorem 6.4.1, (6.17))",
            "hic": "HIC Lyapunov function (Theorem 7.4.1, (7.32)-(7.34))"}


@dataclass(frozen=True)
class LyapunovTerms:
    """V and its derivative's parts along one run.

    time (N,) [s]; V (N,) [J]; V_i (m, N); terms: name -> (N,) [W]: ``Vdot_1`` ... (summed over arms; the
    controller's list is ``info["terms"]``), ``Vdot_<k>_arm<i>`` (per arm, 1-based), the parts ``Vdot_<k>a``
    (parameter-rate part) and ``Vdot_<k>b`` (s^T x error-output part) of the adaptation terms, ``Vdot_sum`` (the
    analytic total), ``Vdot_numeric`` (np.gradient of V); ``eps_arm<i>`` (N, k_i) [N m] and ``target_arm<i>``
    (the torque the controller's adaptive part approximates). ``info``: controller, gains, gammas, dt, fit.
    """

    time: np.ndarray
    V: np.ndarray
    V_i: np.ndarray
    terms: dict
    info: dict

    @property
    def m(self) -> int:
        return int(self.V_i.shape[0])

    @property
    def term_names(self) -> tuple[str, ...]:
        return tuple(self.info.get("terms", TERMS))


_MODELS: dict = {}
_FUNCS: dict = {}


def _model(friction: bool, model_file: str | None = None):
    key = (friction, model_file)
    if key not in _MODELS:
        from .experiments import thesis_system
        from .symbolic.cooperative import derive_cooperative

        _MODELS[key] = derive_cooperative(thesis_system(friction=friction, model=model_file))
    return _MODELS[key]


def _arm_function(dm, gamma: float, K_i, squeeze: float, c_value, unknown: tuple[str, ...], backend: str,
                  trajectory):
    """(q, qd, t) -> (x_err, s, Js, Y, D, F_v, qr_ddot, U_ref) for arm ``dm.index`` with nominal parameters along
    ``trajectory``; U_ref = Y phi* + Y_known = U* (3.15), the full model's reference torque; memoized."""
    from .control.cac import sliding_reference
    from .symbolic.regressor import regressor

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


def _controller(res) -> str:
    return (res.meta.get("controller") or {}).get("controller") or "cac"


def _gains(res) -> list[dict]:
    ctrl = res.meta.get("controller") or {}
    name = ctrl.get("controller") or "cac"
    gains = ctrl.get("gains")
    if gains is None:
        from dataclasses import asdict

        from .experiments import GAIN_FIELDS, SimulationConfig

        m = len(res.meta.get("system", {}).get("load_distribution", [[0.5] * 3] * 2))
        gains = [asdict(getattr(SimulationConfig(), GAIN_FIELDS[name]))] * m
    if isinstance(gains, dict):
        gains = [gains]
    return [dict(g) for g in gains]


def _sliding_gains(g: dict) -> dict:
    """gamma, K_i, K_s, squeeze of the sliding surface (the HIC keeps them in its CAC part)."""
    return g["cac"] if "cac" in g else g


@dataclass(frozen=True)
class _ArmSignals:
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


def _context(res, backend=None):
    meta = res.meta or {}
    cfg = meta.get("config", {})
    backend = backend or cfg.get("backend", "c")
    model = _model(bool(cfg.get("friction", True)), cfg.get("model"))
    gains = _gains(res)
    m = model.m
    if len(gains) == 1 and m > 1:
        gains = gains * m
    if len(gains) != m:
        raise ConfigError(f"Lyapunov terms: {len(gains)} gain sets for {m} arms")
    unknown = tuple(meta.get("controller", {}).get("unknown", ["payload.mass"]))
    load = np.asarray(meta.get("system", {}).get("load_distribution", model.description.load_distribution), float)
    time = np.asarray(res.time, float)
    if time.size < 3:
        raise ConfigError("Lyapunov terms: need at least 3 samples")
    return model, gains, unknown, load, time, backend, cfg


def _arm_signals(res, model, gains, unknown, load, time, backend) -> list[_ArmSignals]:
    from .experiments import trajectory_for

    trajectory = trajectory_for((res.meta or {}).get("config", {}).get("model"))
    out = []
    N = time.size
    for i, (dm, g) in enumerate(zip(model.arms, gains)):
        k = str(i + 1)
        sg = _sliding_gains(g)
        fn = _arm_function(dm, float(sg["gamma"]), np.asarray(sg["K_i"], float), float(sg.get("squeeze", 10.0)),
                           load[i], unknown, backend, trajectory)
        x_err, s, Js, Y, D, F_v, qr_ddot, U_ref = fn.batch(np.asarray(res["q" + k]), np.asarray(res["qd" + k]), time)
        out.append(_ArmSignals(x_err, s, Js, Y.reshape(N, dm.dof, len(unknown)), D,
                               np.asarray(F_v).reshape(N, dm.dof, dm.dof), np.asarray(qr_ddot).reshape(N, dm.dof),
                               np.asarray(U_ref).reshape(N, dm.dof), np.asarray(res["tau_d" + k], float),
                               np.asarray(res["f_err" + k], float)))
    return out


def _phi_star(model, unknown) -> np.ndarray:
    if all(u.startswith("payload.") for u in unknown):
        return np.asarray(model.payload.params.nominal)[model.payload.params.indices(unknown)]
    params = model.arms[0].params
    return np.asarray(params.nominal)[params.indices(unknown)]


def _forward_rate(x: np.ndarray, time: np.ndarray) -> np.ndarray:
    """(x_(k+1) - x_k) / dt: the explicit-Euler rate the controller applied over [t_k, t_(k+1)); last repeated."""
    out = np.empty_like(x)
    out[:-1] = np.diff(x, axis=0) / np.diff(time).reshape(-1, *([1] * (x.ndim - 1)))
    out[-1] = out[-2]
    return out


def _common_terms(a: _ArmSignals, g: dict) -> tuple[np.ndarray, dict]:
    """The s^T D s + x~^T K x~ part of V_i and the terms Vdot_1, Vdot_2 (every controller)."""
    sg = _sliding_gains(g)
    gamma, K_i, K_s = float(sg["gamma"]), np.asarray(sg["K_i"], float), np.asarray(sg["K_s"], float)
    V = 0.5 * np.einsum("ni,nij,nj->n", a.s, a.D, a.s) + 0.5 * np.einsum("ni,i,ni->n", a.x_err, K_i, a.x_err)
    terms = {
        "Vdot_1": (-np.einsum("ni,i,ni->n", a.s, K_s, a.s) - np.einsum("ni,nij,nj->n", a.s, a.F_v, a.s)
                   - gamma * np.einsum("ni,i,ni->n", a.x_err, K_i, a.x_err)),
        "Vdot_2": np.einsum("ni,ni->n", a.Js, a.f_err),
    }
    return V, terms


def _phi_terms(a: _ArmSignals, phi_hat, phi_star, Gamma, time, scale: float = 1.0) -> tuple[np.ndarray, dict]:
    """1/2 phi~^T Gamma phi~ and Vdot_3 = phi~^T Gamma phi~dot + s^T (scale Y) phi~ with its two parts."""
    phi_t = phi_hat - phi_star
    phi_dot = _forward_rate(phi_hat, time)
    part_a = np.einsum("np,p,np->n", phi_t, Gamma, phi_dot)
    part_b = scale * np.einsum("ni,nip,np->n", a.s, a.Y, phi_t)
    return 0.5 * np.einsum("np,p,np->n", phi_t, Gamma, phi_t), {"Vdot_3": part_a + part_b, "Vdot_3a": part_a,
                                                                 "Vdot_3b": part_b}


def _assemble(time, V_i, per_arm: list[dict], eps: list, targets: list, info: dict) -> LyapunovTerms:
    terms: dict = {}
    for i, arm in enumerate(per_arm):
        for name, val in arm.items():
            terms[f"{name}_arm{i + 1}"] = val
            terms[name] = terms.get(name, 0.0) + val
        terms[f"eps_arm{i + 1}"] = eps[i]
        terms[f"target_arm{i + 1}"] = targets[i]
    V = V_i.sum(axis=0)
    terms["Vdot_sum"] = sum(terms[n] for n in info["terms"])
    terms["Vdot_numeric"] = np.gradient(V, time)
    return LyapunovTerms(time, V, V_i, terms, info)


def cac_lyapunov_terms(res, *, backend: str | None = None) -> LyapunovTerms:
    """V, V_i and the derivative terms of the CAC's Lyapunov function along the run ``res`` (a SimResult)."""
    if _controller(res) != "cac":
        raise ConfigError(f"cac_lyapunov_terms: the run's controller is {_controller(res)!r}, not 'cac'; the AFC "
                          f"and HIC need a Theta* fit and a monitored run: use analyse (or fuzzy_lyapunov_terms)")
    model, gains, unknown, load, time, backend, cfg = _context(res, backend)
    phi_star = _phi_star(model, unknown)
    arms = _arm_signals(res, model, gains, unknown, load, time, backend)
    V_i = np.zeros((model.m, time.size))
    per_arm, eps, targets = [], [], []
    for i, (a, g) in enumerate(zip(arms, gains)):
        V_c, t_c = _common_terms(a, g)
        phi_hat = np.asarray(res[f"phi_hat{i + 1}"], float).reshape(time.size, -1)
        V_p, t_p = _phi_terms(a, phi_hat, phi_star, np.asarray(g["Gamma"], float), time)
        V_i[i] = V_c + V_p
        per_arm.append({**t_c, **t_p, "Vdot_6": np.einsum("ni,ni->n", a.s, a.tau_d)})
        eps.append(a.tau_d)  # the CAC's model is exact: all it cannot explain is the disturbance
        targets.append(a.U_ref - a.tau_d)
    info = {"controller": "cac", "terms": list(TERMS), "gains": gains,
            "gammas": [float(g["gamma"]) for g in gains], "phi_star": phi_star.tolist(), "unknown": list(unknown),
            "dt": float(np.median(np.diff(time))), "alpha": cfg.get("alpha"), "load_distribution": load.tolist(),
            "K_s": [list(map(float, g["K_s"])) for g in gains]}
    return _assemble(time, V_i, per_arm, eps, targets, info)


# ------------------------------------------------------------------------------------------ Theta*: the fit
@dataclass(frozen=True)
class FuzzyFit:
    """Theta* of every arm's fuzzy systems, fitted along a run (see the module docstring).

    ``theta_star[i]``: arm i's matrices, one per system in the controller's state order (AFC: Theta^1, Theta^2,
    Theta^3, each L x k_i; HIC: Theta^1_1 ... Theta^1_k (125 x k each), Theta^2). ``points[i]``: the fit samples'
    inputs per system and ``alpha[i]`` (N_fit, k_i) the dual weights, so U^(Theta*)(x) = sum_sys rate K(x, X) alpha.
    ``quality``: per arm, relative rms of w on the fit samples and on all samples, max |w|, and the ridge weight.
    """

    controller: str
    labels: int
    rates: tuple[tuple[float, ...], ...]
    fit_index: np.ndarray
    points: tuple
    alpha: tuple[np.ndarray, ...]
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


def _grams(controller: str, part, rates, A: tuple, B: tuple) -> list[np.ndarray]:
    """rate_k xi^k(A) xi^k(B)^T per system (HIC system 1: times qr_ddot(A) . qr_ddot(B))."""
    from .symbolic.fuzzy import basis_gram

    if controller == "afc":
        return [r * basis_gram(part, a, b) for r, a, b in zip(rates, A, B)]
    (qa, wa), (qb, wb) = A[0], B[0]
    return [rates[0] * basis_gram(part, qa, qb) * (wa @ wb.T), rates[1] * basis_gram(part, A[1], B[1])]


def _take(inputs: tuple, idx) -> tuple:
    return tuple(tuple(x[idx] for x in sysin) if isinstance(sysin, tuple) else sysin[idx] for sysin in inputs)


def _predict(controller: str, part, rates, inputs: tuple, points: tuple, alpha: np.ndarray) -> list[np.ndarray]:
    """Each system's output with Theta* at every sample of ``inputs``, through the Gram matrix with the fit
    samples ``points`` (chunks of 4000 samples keep the N x N_fit matrices small)."""
    n = (inputs[0][0] if isinstance(inputs[0], tuple) else inputs[0]).shape[0]
    chunks = [_grams(controller, part, rates, _take(inputs, slice(c0, c0 + 4000)), points) for c0 in range(0, n, 4000)]
    return [np.vstack([c[k] @ alpha for c in chunks]) for k in range(len(chunks[0]))]


def _targets(controller: str, a: _ArmSignals, model_scale: float) -> np.ndarray:
    """The torque the adaptive fuzzy part stands for: U* - tau_d (AFC), (1 - scale) U* - tau_d (HIC)."""
    return (a.U_ref if controller == "afc" else (1.0 - model_scale) * a.U_ref) - a.tau_d


def fit_theta_star(res, *, n_fit: int = 1500, ridge: float = 1e-4, backend: str | None = None) -> FuzzyFit:
    """Theta* for an AFC or HIC run by dual ridge regression on ``n_fit`` evenly spaced samples.

    The ridge weight (relative to the Gram matrix's mean diagonal) is fixed, not fitted to the data: along one
    trajectory that never crosses itself any signal of time, rho(t) = sin(10 t) included, is some function of the
    fuzzy inputs, and a weight chosen by held-out error keeps shrinking to follow it with an ever larger
    ||Theta*|| (measured: 10-100 times the parameter energy at alpha = 1). A fixed weight is a fixed budget on
    the Lyapunov metric sum_k Gamma^k ||Theta^k||^2, so w_i is comparable between runs; the fit reports the
    error on the samples half-way between the fit samples and the energy 1/2 sum_k Gamma^k ||Theta^k*||^2.
    """
    from .symbolic.fuzzy import basis_numpy, partition

    controller = _controller(res)
    if controller not in ("afc", "hic"):
        raise ConfigError(f"fit_theta_star: only the AFC and HIC have fuzzy systems, the run's controller is "
                          f"{controller!r}")
    if not ridge > 0:
        raise ConfigError(f"fit_theta_star: ridge must be > 0, got {ridge}")
    model, gains, unknown, load, time, backend, cfg = _context(res, backend)
    rules = (res.meta.get("controller") or {}).get("rules") or {}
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
    arms = _arm_signals(res, model, gains, unknown, load, time, backend)
    points, alphas, thetas, quality, rates_all = [], [], [], [], []
    scale = float(gains[0].get("model_scale", 1.0)) if controller == "hic" else 1.0
    for i, (a, g, dm) in enumerate(zip(arms, gains, model.arms)):
        n = dm.dof
        rates = tuple(float(r) for r in g["rates"])
        rates_all.append(rates)
        inputs = _fuzzy_inputs(controller, np.asarray(res[f"q{i + 1}"]), np.asarray(res[f"qd{i + 1}"]), a.qr_ddot,
                               dt)
        U = _targets(controller, a, scale)
        P = _take(inputs, fit_idx)
        K = sum(_grams(controller, part, rates, P, P))
        al = np.linalg.solve(K + ridge * float(np.mean(np.diag(K))) * np.eye(K.shape[0]), U[fit_idx])
        # Theta^k* = rate_k sum_n phi^k(x_n) alpha_n^T, in chunks (the bases are N x L)
        mats = []
        sys_inputs = P if controller == "afc" else (P[0][0], P[1])
        for k, X in enumerate(sys_inputs):
            L = part.kappa ** X.shape[1]
            if controller == "hic" and k == 0:
                th = [np.zeros((L, n)) for _ in range(n)]
            else:
                th = np.zeros((L, n))
            for c0 in range(0, X.shape[0], 200):
                xi = basis_numpy(part, X[c0 : c0 + 200])
                if controller == "hic" and k == 0:
                    w = P[0][1][c0 : c0 + 200]
                    for j in range(n):
                        th[j] += rates[0] * xi.T @ (w[:, j : j + 1] * al[c0 : c0 + 200])
                else:
                    th += rates[k] * xi.T @ al[c0 : c0 + 200]
            mats.extend(th if isinstance(th, list) else [th])
        w = sum(_predict(controller, part, rates, inputs, P, al)) - U
        rms_U = float(np.sqrt(np.mean(U**2)))
        quality.append({"arm": i + 1, "ridge": ridge, "n_fit": int(fit_idx.size),
                        "w_rms_rel_fit": float(np.sqrt(np.mean(w[fit_idx] ** 2)) / rms_U),
                        "w_rms_rel_between": float(np.sqrt(np.mean(w[val_idx] ** 2)) / rms_U),
                        "w_rms_rel": float(np.sqrt(np.mean(w**2)) / rms_U), "w_max": float(np.abs(w).max()),
                        "target_rms": rms_U,
                        "theta_star_energy": _energy(mats, rates, controller, n)})
        points.append(P)
        alphas.append(al)
        thetas.append(tuple(mats))
    return FuzzyFit(controller, labels, tuple(rates_all), fit_idx, tuple(points), tuple(alphas), tuple(thetas),
                    tuple(quality), scale)


def _energy(mats, rates, controller: str, n: int) -> float:
    """1/2 sum_k Gamma^k ||Theta^k*||^2 [J] (HIC: the first n matrices are system 1's)."""
    gam = [1.0 / r for r in rates]
    if controller == "afc":
        return float(sum(0.5 * g * np.sum(m**2) for g, m in zip(gam, mats)))
    return float(0.5 * gam[0] * sum(np.sum(m**2) for m in mats[:n]) + 0.5 * gam[1] * np.sum(mats[n] ** 2))


def fit_prediction(fit: FuzzyFit, res, i: int, *, backend: str | None = None, arm=None) -> list[np.ndarray]:
    """Arm i's (0-based) fuzzy outputs with Theta*, per system, at every sample of ``res`` (through the Gram
    matrix with the fit samples; equal to Theta*^T xi(x), which the tests check against the explicit bases).
    ``arm``: the arm's signals along ``res`` when already evaluated."""
    from .symbolic.fuzzy import partition

    if arm is None:
        model, gains, unknown, load, time, backend, cfg = _context(res, backend)
        arm = _arm_signals(res, model, gains, unknown, load, time, backend)[i]
    dt = float(np.median(np.diff(np.asarray(res.time, float))))
    inputs = _fuzzy_inputs(fit.controller, np.asarray(res[f"q{i + 1}"]), np.asarray(res[f"qd{i + 1}"]), arm.qr_ddot,
                           dt)
    return _predict(fit.controller, partition(fit.labels), fit.rates[i], inputs, fit.points[i], fit.alpha[i])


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


def fuzzy_lyapunov_terms(res, fit: FuzzyFit, *, backend: str | None = None) -> LyapunovTerms:
    """V, V_i and (6.17) / (7.32)-(7.34) along a ``monitor`` run of the AFC or HIC with Theta* = ``fit``."""
    controller = _controller(res)
    if controller != fit.controller:
        raise ConfigError(f"fuzzy_lyapunov_terms: the run's controller is {controller!r}, the fit's "
                          f"{fit.controller!r}")
    if "theta_err_sq1" not in res.signals:
        raise ConfigError("fuzzy_lyapunov_terms: the run was not monitored (simulate with monitor=True and the "
                          "Theta* states of monitored_states)")
    model, gains, unknown, load, time, backend, cfg = _context(res, backend)
    arms = _arm_signals(res, model, gains, unknown, load, time, backend)
    phi_star = _phi_star(model, unknown)
    V_i = np.zeros((model.m, time.size))
    per_arm, eps, targets = [], [], []
    for i, (a, g) in enumerate(zip(arms, gains)):
        k = str(i + 1)
        V_c, t = _common_terms(a, g)
        Gam = 1.0 / np.asarray(fit.rates[i], float)
        sq, rate = np.asarray(res["theta_err_sq" + k]), np.asarray(res["theta_err_rate" + k])
        preds = fit_prediction(fit, res, i, arm=a)
        U = _targets(controller, a, fit.model_scale)
        U_star = sum(preds)
        V_i[i] = V_c + 0.5 * sq @ Gam
        if controller == "afc":
            part_a = rate @ Gam
            part_b = np.einsum("ni,ni->n", a.s, np.asarray(res["U_fuzzy" + k]) - U_star)
            t.update({"Vdot_3": part_a + part_b, "Vdot_3a": part_a, "Vdot_3b": part_b})
        else:
            phi_hat = np.asarray(res["phi_hat" + k], float).reshape(time.size, -1)
            V_p, t_p = _phi_terms(a, phi_hat, phi_star, np.asarray(g["cac"]["Gamma"], float), time,
                                  scale=fit.model_scale)
            V_i[i] += V_p
            t.update(t_p)
            for j, (name, applied) in enumerate((("Vdot_4", "tau_fuzzy_a"), ("Vdot_5", "tau_fuzzy_b"))):
                pa = Gam[j] * rate[:, j]
                pb = np.einsum("ni,ni->n", a.s, np.asarray(res[applied + k]) - preds[j])
                t.update({name: pa + pb, name + "a": pa, name + "b": pb})
        w = U_star - U
        t["Vdot_6"] = np.einsum("ni,ni->n", a.s, w)
        per_arm.append(t)
        eps.append(w)
        targets.append(U)
    sliding = [_sliding_gains(g) for g in gains]
    info = {"controller": controller, "terms": list(CONTROLLER_TERMS[controller]), "gains": gains,
            "gammas": [float(g["gamma"]) for g in sliding], "phi_star": phi_star.tolist(), "unknown": list(unknown),
            "dt": float(np.median(np.diff(time))), "alpha": cfg.get("alpha"), "load_distribution": load.tolist(),
            "K_s": [list(map(float, g["K_s"])) for g in sliding], "fit": [dict(q) for q in fit.quality],
            "labels": fit.labels, "afc_every": int(gains[0].get("afc_every", 1)) if controller == "hic" else 1}
    return _assemble(time, V_i, per_arm, eps, targets, info)


@dataclass(frozen=True)
class LyapunovAnalysis:
    """A run's Lyapunov analysis: the (monitored) run, its terms and checks, the fit (AFC/HIC) and the plain run."""

    result: object
    terms: LyapunovTerms
    report: CheckReport
    fit: FuzzyFit | None = None
    plain: object = None


def _simulate_partial(config, **kw):
    from .experiments import simulate

    try:
        return simulate(config, **kw)
    except SimulationDiverged as err:
        return err.result


def analyse(config, *, n_fit: int = 1500, plain=None, **tolerances) -> LyapunovAnalysis:
    """Simulate ``config`` (a SimulationConfig) and check its Lyapunov function. For the AFC and HIC: the plain
    run (``plain``, or simulated here) gives Theta*, then the monitored run gives V and its terms; the largest
    state difference between the two runs is reported (``info["monitor_trajectory_diff"]``)."""
    from .experiments import compiled_loop

    if config.controller == "cac":
        res = _simulate_partial(config)
        terms = cac_lyapunov_terms(res)
        return LyapunovAnalysis(res, terms, lyapunov_checks(terms, res, **tolerances))
    if config.controller not in ("afc", "hic"):
        raise ConfigError(f"Lyapunov analysis: controller {config.controller!r} has no Lyapunov function here; "
                          f"valid: cac, afc, hic")
    if config.controller == "hic":
        from .experiments import hic_structure

        structure = hic_structure(config, _model(config.friction, config.model))
        if structure != "full":
            raise ConfigError(f"Lyapunov analysis: this system's HIC uses {structure!r} fuzzy systems; the analysis "
                              f"(Theta* fit and monitor) is built for the thesis's full rule grid (arms of up to 3 "
                              f"joints). Analyse its CAC instead (--controller cac)")
    plain = plain if plain is not None else _simulate_partial(dataclasses.replace(config, monitor=False))
    fit = fit_theta_star(plain, n_fit=n_fit)
    mon_config = dataclasses.replace(config, monitor=True)
    states = monitored_states(compiled_loop(mon_config).controller, fit)
    res = _simulate_partial(mon_config, controller_states=states)
    terms = fuzzy_lyapunov_terms(res, fit)
    n = min(res.time.size, plain.time.size)
    diff = max(float(np.max(np.abs(np.asarray(res[f"q{i + 1}"])[:n] - np.asarray(plain[f"q{i + 1}"])[:n])))
               for i in range(terms.m))
    terms.info["monitor_trajectory_diff"] = diff
    return LyapunovAnalysis(res, terms, lyapunov_checks(terms, res, **tolerances), fit, plain)


# ----------------------------------------------------------------------------------------------------- checks
def rise_intervals(lt: LyapunovTerms) -> list[dict]:
    """Contiguous runs of samples where V rises: start, end [s], rise [J], and the term whose integral over the
    interval is the largest positive one (the dominant cause; ``"discretization"`` when none is positive)."""
    dV = np.diff(lt.V)
    up = dV > 0
    out = []
    k, n = 0, dV.size
    dtv = np.diff(lt.time)
    names = lt.term_names
    while k < n:
        if not up[k]:
            k += 1
            continue
        j = k
        while j < n and up[j]:
            j += 1
        contrib = {name: float(np.sum(0.5 * (lt.terms[name][k:j] + lt.terms[name][k + 1:j + 1]) * dtv[k:j]))
                   for name in names}
        best = max(contrib, key=contrib.get)
        # a rise that no analytic term explains (every contribution <= 0) is the sampling's, not a term's
        dominant = best if contrib[best] > 0 else "discretization"
        out.append({"start": float(lt.time[k]), "end": float(lt.time[j]), "rise": float(dV[k:j].sum()),
                    "dominant": dominant, "contributions": contrib})
        k = j
    return out


def dominant_terms(intervals: list[dict]) -> dict:
    """Total rise [J] per dominant term over ``intervals`` (from :func:`rise_intervals`), largest first."""
    dom: dict = {}
    for x in intervals:
        dom[x["dominant"]] = dom.get(x["dominant"], 0.0) + x["rise"]
    return dict(sorted(dom.items(), key=lambda kv: -kv[1]))


def _rel(num: np.ndarray, den: float) -> float:
    return float(np.max(np.abs(num)) / den) if den > 0 else (0.0 if np.max(np.abs(num)) == 0 else np.inf)


def check_derivative_consistency(lt: LyapunovTerms, *, tolerance: float = 0.02) -> CheckResult:
    """max |Vdot_sum - gradient(V)| / max |gradient(V)|; interior samples (np.gradient is one-sided at the ends).
    For the HIC, whose Theta jumps once per fuzzy period, the comparison is per period: (V(t + P) - V(t)) / P
    against the mean of Vdot_sum over the period (P = afc_every dt)."""
    every = int(lt.info.get("afc_every", 1))
    if every == 1:
        a, b = lt.terms["Vdot_sum"][1:-1], lt.terms["Vdot_numeric"][1:-1]
        how = "np.gradient(V)"
    else:
        n = ((lt.V.size - 1) // every) * every
        P = lt.time[every] - lt.time[0]
        b = (lt.V[every : n + 1 : every] - lt.V[0 : n : every]) / P
        a = lt.terms["Vdot_sum"][:n].reshape(-1, every).mean(axis=1)
        how = f"V's increment over each fuzzy period of {every} samples"
    r = _rel(a - b, float(np.max(np.abs(b))))
    names = ", ".join(n.replace("Vdot_", "") for n in lt.term_names)
    return result("lyap.derivative_consistency", r, tolerance,
                  f"sum of Vdot_{names} vs {how} at dt = {lt.info['dt']:.3g} s, relative to max |Vdot|; "
                  f"the gap is the zero-order hold and RK4 step, O(dt)", a.size,
                  "V's analytic derivative matches its numerical one")


def check_internal_force_terms_cancel(lt: LyapunovTerms, *, tolerance: float = 0.02) -> CheckResult:
    """max_t |sum_i Vdot_i2| / max_(t,i) |Vdot_i2|: the internal-force powers cancel when the gammas are equal."""
    per = np.array([lt.terms[f"Vdot_2_arm{i + 1}"] for i in range(lt.m)])
    r = _rel(per.sum(axis=0), float(np.max(np.abs(per))))
    g = lt.info["gammas"]
    return result("lyap.internal_force_terms_cancel", r, tolerance,
                  f"sum_i (x~dot + gamma_i x~)^T f~_i relative to max_i |.|; gammas {g}"
                  + ("" if len(set(g)) == 1 else " (unequal: the theorem does not apply)"), per.shape[1],
                  "sum_i Vdot_i2 = 0")


def _period_sums(x: np.ndarray, every: int) -> np.ndarray:
    """Sums over consecutive blocks of ``every`` samples from sample 0 (the HIC's fuzzy periods); the last,
    incomplete block and the last sample (whose forward rate is repeated) are dropped."""
    n = ((x.size - 1) // every) * every
    return x[:n].reshape(-1, every).sum(axis=1)


def check_adaptation_terms_vanish(lt: LyapunovTerms, *, tolerance: float = 1e-6) -> CheckResult:
    """max over arms and adaptation terms of |Vdot_ik| / max(|rate part|, |output part|): Vdot_3 (CAC, AFC, the
    HIC's phi*), and for the HIC Vdot_4, Vdot_5 summed over each fuzzy period (their law steps once per period).
    With the HIC's fuzzy torque held over afc_every > 1 samples the cancellation is exact only to O(afc_every dt):
    the proof assumes the continuous law; the residual measures what the multi-rate implementation leaves."""
    hic = lt.info.get("controller") == "hic"
    every = int(lt.info.get("afc_every", 1))
    worst, where = 0.0, ""
    for i in range(lt.m):
        k = str(i + 1)
        for name in ("Vdot_3", "Vdot_4", "Vdot_5"):
            if f"{name}_arm{k}" not in lt.terms:
                continue
            blocks = every if name != "Vdot_3" else 1
            tot, pa, pb = (_period_sums(lt.terms[f"{name}{x}_arm{k}"], blocks) for x in ("", "a", "b"))
            r = _rel(tot, max(float(np.max(np.abs(pa))), float(np.max(np.abs(pb)))))
            if r >= worst:
                worst, where = r, f"{name} of arm {k}"
    detail = ("parameter-rate part + output-error part relative to the larger of the two (rates: forward "
              "differences of the logged estimates, or the monitored controller's measured tr(Theta~^T dTheta)/dt)"
              + (f"; Vdot_4, Vdot_5 summed over each fuzzy period of {every} samples (tau^(f) held in between: "
                 f"exact only to O({every} dt))" if hic else "")
              + f"; worst: {where}")
    return result("lyap.adaptation_terms_vanish", worst, tolerance, detail, lt.time.size - 1,
                  "the adaptation terms vanish by the adaptation laws")


def check_approximation_error(lt: LyapunovTerms, *, tolerance: float = 0.01) -> CheckResult:
    """eps_i = 0 ((6.16), (7.25)): max over arms of rms(eps_i) / rms(U_i), U_i the torque the adaptive part stands
    for (CAC: the full model's; AFC: U* - tau_d; HIC: what its half model leaves). The thesis calls eps_i
    "practically zero"; the tolerance reads that generously as 1 % of the torque. The detail adds
    int |Vdot_6| dt / int |Vdot_1| dt (the neglected power against the dissipation) and the fit."""
    ratios = []
    for i in range(lt.m):
        e, u = lt.terms[f"eps_arm{i + 1}"], lt.terms[f"target_arm{i + 1}"]
        ru = float(np.sqrt(np.mean(u**2)))
        ratios.append(float(np.sqrt(np.mean(e**2))) / ru if ru > 0 else float(np.sqrt(np.mean(e**2))))
    d6, d1 = float(np.sum(np.abs(lt.terms["Vdot_6"]))), float(np.sum(np.abs(lt.terms["Vdot_1"])))
    weight = d6 / d1 if d1 > 0 else (0.0 if d6 == 0 else float("inf"))
    what = ("eps_i = tau_d (the CAC's model is exact)" if lt.info.get("controller") == "cac" else
            f"eps_i = w_i, the fuzzy systems with the fitted Theta* ({lt.info.get('labels')} labels per input) "
            f"minus the torque they approximate")
    fit = lt.info.get("fit")
    fit_txt = ("; fit: " + ", ".join(f"arm {q['arm']} on {q['n_fit']} samples, ridge {q['ridge']:g}, "
                                    f"1/2 Gamma |Theta*|^2 = {q['theta_star_energy']:.3g} J" for q in fit)) if fit else ""
    return result("lyap.approximation_error", max(ratios), tolerance,
                  f"{what}: rms(eps_i)/rms(U_i) per arm {[float(f'{r:.3g}') for r in ratios]}; int|Vdot_6| / "
                  f"int|Vdot_1| = {weight:.3g}" + fit_txt, lt.time.size, "eps_i is negligible")


def check_nonincreasing(lt: LyapunovTerms, *, tolerance: float = 1e-5) -> CheckResult:
    """Total rise of V over the run relative to V's range (max V - min V); the detail lists the largest rise intervals and their
    dominant term (Vdot_6, the disturbance, when alpha > 0)."""
    iv = rise_intervals(lt)
    total = sum(x["rise"] for x in iv)
    span = float(np.max(lt.V) - np.min(lt.V))  # not max V: the fuzzy controllers' V carries 1/2 Gamma |Theta*|^2
    r = total / span if span > 0 else 0.0
    dom = dominant_terms(iv)
    top = sorted(iv, key=lambda x: -x["rise"])[:3]
    shown = "; ".join(f"[{x['start']:.3f}, {x['end']:.3f}] s +{x['rise']:.3g} J ({x['dominant']})" for x in top)
    by = ", ".join(f"{k} {v:.3g} J" for k, v in dom.items())
    detail = (f"alpha = {lt.info.get('alpha')}: {len(iv)} rise interval(s), total rise {total:.3g} J against "
              f"V's range {span:.3g} J (max V {float(np.max(lt.V)):.3g} J)" + (f"; rise by dominant term: {by}; largest: {shown}" if iv else ""))
    return result("lyap.nonincreasing", r, tolerance, detail, lt.time.size, "V is non-increasing")


def check_gain_condition(lt: LyapunovTerms, *, c_dot=None) -> CheckResult:
    """K_s_i > eta_i I with eta_i = max ||cdot_i Q0 / 2||; eta_i = 0 for the constant load shares used here
    (``c_dot`` other than None/0 is not supported: it needs Q0 along the run). Residual: max_i (eta_i - min K_s_i),
    passing when < 0."""
    if c_dot is not None and np.any(np.asarray(c_dot) != 0):
        raise ConfigError("check_gain_condition: only constant load shares (c_dot = 0) are supported")
    K_s = lt.info["K_s"]
    r = max(0.0 - float(np.min(k)) for k in K_s)
    return result("lyap.gain_condition", r, 0.0,
                  f"min K_s per arm {[float(np.min(k)) for k in K_s]} against eta_i = 0 (c_i constant)", lt.m,
                  "K_s_i > eta_i", passed=bool(r < 0))


def skew_residuals(res, *, include_viscous: bool = False, every: int = 10, backend: str | None = None) -> np.ndarray:
    """max over arms of ||N + N^T||_F / max_t ||Ddot_i||_F, N = Ddot_i - 2 C_i, at every ``every``-th logged state
    (constant c_i). ``include_viscous`` folds viscous friction into C_i, as the thesis's Q_i does."""
    model, gains, unknown, load, time, backend, cfg = _context(res, backend)
    out = np.zeros(time[::every].size)
    for i, dm in enumerate(model.arms):
        fn = numeric(dm.function("dynamics"), backend=backend)
        q, qd = np.asarray(res[f"q{i + 1}"])[::every], np.asarray(res[f"qd{i + 1}"])[::every]
        c = np.broadcast_to(load[i], (q.shape[0], load.shape[1]))
        D, D_dot, C, G, M0 = fn.batch(q, qd, c, np.zeros_like(c))
        n = dm.dof
        D_dot, C = np.asarray(D_dot).reshape(-1, n, n), np.asarray(C).reshape(-1, n, n)
        if include_viscous:
            C = C + np.asarray(numeric(ca.Function("F_v", [dm.q], [dm.nominal(dm.arm.F_v)]),
                                       backend="vm").batch(q)).reshape(-1, n, n)
        N_ = D_dot - 2 * C
        scale = float(np.max(np.linalg.norm(D_dot, axis=(1, 2)))) or 1.0
        out = np.maximum(out, np.linalg.norm(N_ + N_.transpose(0, 2, 1), axis=(1, 2)) / scale)
    return out


def check_skew_along_trajectory(res, *, tolerance: float = 1e-10, include_viscous: bool = False) -> CheckResult:
    """(3.13) with constant c_i at the run's states: Ddot_i - 2 C_i skew, relative to max ||Ddot_i||."""
    r = skew_residuals(res, include_viscous=include_viscous)
    return result("lyap.skew_along_trajectory", float(np.max(r)), tolerance,
                  "||(Ddot - 2C) + (Ddot - 2C)^T||_F / max ||Ddot||_F at every 10th logged state of every arm"
                  + (" (viscous friction folded into C, as the thesis's Q_i)" if include_viscous else ""), r.size,
                  "Ddot_i - 2 C_i is skew-symmetric along the run")


_CHECKS = {"derivative_consistency": check_derivative_consistency,
           "internal_force_terms_cancel": check_internal_force_terms_cancel,
           "adaptation_terms_vanish": check_adaptation_terms_vanish,
           "approximation_error": check_approximation_error, "nonincreasing": check_nonincreasing}


def lyapunov_checks(terms: LyapunovTerms, res=None, **tolerances) -> CheckReport:
    """Every Lyapunov check on ``terms``; ``res`` (the run) adds ``lyap.skew_along_trajectory``. ``tolerances``:
    keyword per check name (``derivative_consistency``, ``internal_force_terms_cancel``, ``adaptation_terms_vanish``,
    ``approximation_error``, ``nonincreasing``)."""
    unknown = set(tolerances) - set(_CHECKS)
    if unknown:
        raise ConfigError(f"Lyapunov checks: unknown tolerance(s) {sorted(unknown)}; valid: {', '.join(_CHECKS)}")
    checks = tuple(fn(terms, **({"tolerance": tolerances[k]} if k in tolerances else {})) for k, fn in _CHECKS.items())
    checks += (check_gain_condition(terms),)
    if res is not None:
        checks += (check_skew_along_trajectory(res),)
    ctrl = terms.info.get("controller", "cac")
    return CheckReport(THEOREMS[ctrl], checks,
                       {"controller": ctrl, "dt": terms.info["dt"], "alpha": terms.info.get("alpha"),
                        "gammas": terms.info["gammas"], "fit": terms.info.get("fit"),
                        "monitor_trajectory_diff": terms.info.get("monitor_trajectory_diff"),
                        "rise_intervals": rise_intervals(terms)[:20]})


def cac_lyapunov_checks(res_or_terms, **tolerances) -> CheckReport:
    """Every Lyapunov check on a CAC run (a SimResult, with the skew check, or its LyapunovTerms)."""
    if isinstance(res_or_terms, LyapunovTerms):
        return lyapunov_checks(res_or_terms, **tolerances)
    return lyapunov_checks(cac_lyapunov_terms(res_or_terms), res_or_terms, **tolerances)
