"""The CAC's Lyapunov function along a simulated trajectory, and checks of its derivative (Thm 4.3.1 analogue).

The thesis proves Theorem 6.4.1 (AFC) with the function below; the CAC's Theorem 4.3.1 uses the same with the
fuzzy weights Theta~ replaced by the parameter error phi~ = phi^ - phi* (phi* the true payload mass):

    V_i = 1/2 s_i^T D_i(q_i) s_i + 1/2 x~_i^T K_i x~_i + 1/2 phi~_i^T Gamma_i phi~_i,     V = sum_i V_i

Along the closed loop, with the plant D s_dot + (C + F_v) s = Y phi~ - K_s s - J^T K_i x~ + J^T f~ + tau_d (the
regressor cancels gravity, Coulomb friction and the nominal part exactly; c_i constant, so cdot = 0 and
s^T (Ddot - 2C) s = 0), the derivative splits as in (6.17):

    Vdot_i1 = -s^T (K_s + F_v) s - gamma_i x~^T K_i x~       (F_v: the arm's viscous friction, in the thesis's Q_i)
    Vdot_i2 = (x~dot + gamma_i x~)^T f~_i = (J_phi s)^T f~_i    (4.18); sum_i = 0 when all gamma_i are equal
    Vdot_i3 = phi~^T Gamma phi~dot + s^T Y phi~               = 0 under phi^dot = -Gamma^-1 Y^T s (4.20)
    Vdot_i6 = s^T eps_i,  eps_i = tau_d_i                      (the disturbance; 0 at alpha = 0)

Sampling. Every signal is read at the controller's instants t_k (state at the start of the sample). phi~dot is the
forward difference (phi^_(k+1) - phi^_k) / dt, which is exactly the explicit-Euler rate the controller applied over
[t_k, t_(k+1)); Y is rebuilt from (q, qd, qr_dot, qr_ddot, c) with the CAC's own sliding_reference, so Vdot_3
vanishes to round-off. ``Vdot_numeric`` = np.gradient(V, t); it differs from the analytic sum by the zero-order
hold (the torque is held over a sample while s, q move) and the plant's RK4 step: O(dt), checked by halving dt.

Scope: the CAC on the rigid grasp (Assumption 3.1.1), c_i constant. On the compliant plant each arm's view x_i
differs from the payload's pose, the decentralized model (3.12) no longer holds, and the checks report it (the
derivative and cancellation checks fail there).

Checks (:func:`cac_lyapunov_checks`, ids ``lyap.*``): ``derivative_consistency``, ``internal_force_terms_cancel``,
``adaptation_terms_vanish``, ``nonincreasing`` (total rise of V relative to max V, with the rise intervals and the
term dominating each), ``gain_condition`` (K_s_i > eta_i = max ||cdot_i Q0 / 2|| = 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .checks import CheckReport, CheckResult, result
from .codegen import numeric
from .errors import ConfigError

TERMS = ("Vdot_1", "Vdot_2", "Vdot_3", "Vdot_6")


@dataclass(frozen=True)
class LyapunovTerms:
    """V and its derivative's parts along one run.

    time (N,) [s]; V (N,) [J]; V_i (m, N); terms: name -> (N,) [W]: ``Vdot_1``, ``Vdot_2``, ``Vdot_3``,
    ``Vdot_6`` (summed over arms), ``Vdot_<k>_arm<i>`` (per arm, 1-based), ``Vdot_sum`` (the analytic total),
    ``Vdot_numeric`` (np.gradient of V). ``info``: gains, gammas, phi*, dt.
    """

    time: np.ndarray
    V: np.ndarray
    V_i: np.ndarray
    terms: dict
    info: dict

    @property
    def m(self) -> int:
        return int(self.V_i.shape[0])


_MODELS: dict = {}
_FUNCS: dict = {}


def _model(friction: bool):
    if friction not in _MODELS:
        from .experiments import thesis_system
        from .symbolic.cooperative import derive_cooperative

        _MODELS[friction] = derive_cooperative(thesis_system(friction=friction))
    return _MODELS[friction]


def _arm_function(dm, gamma: float, K_i, squeeze: float, c_value, unknown: tuple[str, ...], backend: str):
    """(q, qd, t) -> (x_err, s, Js, Y, D, F_v) for arm ``dm.index``, nominal parameters; memoized."""
    from .control.cac import sliding_reference
    from .experiments import THESIS_TRAJECTORY
    from .symbolic.regressor import regressor

    key = (id(dm), float(gamma), tuple(map(float, K_i)), float(squeeze), tuple(map(float, c_value)), unknown,
           backend)
    if key in _FUNCS:
        return _FUNCS[key]
    q, qd = dm.q, dm.qd
    t = ca.SX.sym("t")
    x_err, s, qr_dot, qr_ddot, _, _ = sliding_reference(dm, THESIS_TRAJECTORY, gamma, K_i, squeeze)(q, qd, t)
    c = ca.SX(np.asarray(c_value, float))
    Y, _ = regressor(dm, unknown).function()(q, qd, qr_dot, qr_ddot, c)
    J = dm.nominal(dm.J_phi)
    D = ca.substitute(dm.nominal(dm.D), dm.c, c)
    F_v = dm.nominal(dm.arm.F_v)
    fn = ca.Function(f"lyapunov_arm{dm.index + 1}", [q, qd, t], [x_err, s, ca.mtimes(J, s), Y, D, F_v],
                     ["q", "qd", "t"], ["x_err", "s", "Js", "Y", "D", "F_v"])
    _FUNCS[key] = numeric(fn, backend=backend)
    return _FUNCS[key]


def _gains(res) -> list[dict]:
    ctrl = res.meta.get("controller") or {}
    if ctrl.get("controller") not in (None, "cac"):
        raise ConfigError(f"cac_lyapunov_terms: the run's controller is {ctrl.get('controller')!r}, not 'cac'")
    gains = ctrl.get("gains")
    if gains is None:
        from dataclasses import asdict

        from .experiments import THESIS_CAC_GAINS

        m = len(res.meta.get("system", {}).get("load_distribution", [[0.5] * 3] * 2))
        gains = [asdict(THESIS_CAC_GAINS)] * m
    if isinstance(gains, dict):
        gains = [gains]
    return [dict(g) for g in gains]


def cac_lyapunov_terms(res, *, backend: str | None = None) -> LyapunovTerms:
    """V, V_i and the derivative terms of the CAC's Lyapunov function along the run ``res`` (a SimResult)."""
    gains = _gains(res)
    meta = res.meta or {}
    cfg = meta.get("config", {})
    backend = backend or cfg.get("backend", "c")
    model = _model(bool(cfg.get("friction", True)))
    m = model.m
    if len(gains) == 1 and m > 1:
        gains = gains * m
    if len(gains) != m:
        raise ConfigError(f"cac_lyapunov_terms: {len(gains)} gain sets for {m} arms")
    unknown = tuple(meta.get("controller", {}).get("unknown", ["payload.mass"]))
    load = np.asarray(meta.get("system", {}).get("load_distribution", model.description.load_distribution), float)
    p_idx = model.payload.params.indices(unknown) if all(u.startswith("payload.") for u in unknown) else None
    if p_idx is None:
        params = model.arms[0].params
        phi_star = np.asarray(params.nominal)[params.indices(unknown)]
    else:
        phi_star = np.asarray(model.payload.params.nominal)[p_idx]
    time = np.asarray(res.time, float)
    N = time.size
    if N < 3:
        raise ConfigError("cac_lyapunov_terms: need at least 3 samples")
    dt = float(np.median(np.diff(time)))
    V_i = np.zeros((m, N))
    terms: dict = {}
    for i, (dm, g) in enumerate(zip(model.arms, gains)):
        k = str(i + 1)
        gamma, K_i, K_s, Gamma = (float(g["gamma"]), np.asarray(g["K_i"], float), np.asarray(g["K_s"], float),
                                  np.asarray(g["Gamma"], float))
        fn = _arm_function(dm, gamma, K_i, float(g.get("squeeze", 10.0)), load[i], unknown, backend)
        q, qd = np.asarray(res["q" + k]), np.asarray(res["qd" + k])
        x_err, s, Js, Y, D, F_v = fn.batch(q, qd, time)
        Y = Y.reshape(N, dm.dof, len(unknown))
        F_v = np.asarray(F_v).reshape(N, dm.dof, dm.dof)
        phi_hat = np.asarray(res["phi_hat" + k], float).reshape(N, -1)
        phi_t = phi_hat - phi_star
        phi_dot = np.empty_like(phi_hat)
        phi_dot[:-1] = np.diff(phi_hat, axis=0) / np.diff(time)[:, None]
        phi_dot[-1] = phi_dot[-2]
        f_err = np.asarray(res["f_err" + k], float)
        tau_d = np.asarray(res["tau_d" + k], float)
        V_i[i] = (0.5 * np.einsum("ni,nij,nj->n", s, D, s) + 0.5 * np.einsum("ni,i,ni->n", x_err, K_i, x_err)
                  + 0.5 * np.einsum("np,p,np->n", phi_t, Gamma, phi_t))
        arm = {
            "Vdot_1": (-np.einsum("ni,i,ni->n", s, K_s, s) - np.einsum("ni,nij,nj->n", s, F_v, s)
                       - gamma * np.einsum("ni,i,ni->n", x_err, K_i, x_err)),
            "Vdot_2": np.einsum("ni,ni->n", Js, f_err),
            "Vdot_3": (np.einsum("np,p,np->n", phi_t, Gamma, phi_dot) + np.einsum("ni,nip,np->n", s, Y, phi_t)),
            "Vdot_6": np.einsum("ni,ni->n", s, tau_d),
        }
        # the two parts of Vdot_3, kept for the adaptation check's scale
        arm["Vdot_3a"] = np.einsum("np,p,np->n", phi_t, Gamma, phi_dot)
        arm["Vdot_3b"] = np.einsum("ni,nip,np->n", s, Y, phi_t)
        for name, val in arm.items():
            terms[f"{name}_arm{k}"] = val
            terms[name] = terms.get(name, 0.0) + val
    V = V_i.sum(axis=0)
    terms["Vdot_sum"] = sum(terms[n] for n in TERMS)
    terms["Vdot_numeric"] = np.gradient(V, time)
    info = {"gains": gains, "gammas": [float(g["gamma"]) for g in gains], "phi_star": phi_star.tolist(),
            "unknown": list(unknown), "dt": dt, "alpha": cfg.get("alpha"), "load_distribution": load.tolist()}
    return LyapunovTerms(time, V, V_i, terms, info)


# ----------------------------------------------------------------------------------------------------- checks
def rise_intervals(lt: LyapunovTerms) -> list[dict]:
    """Contiguous runs of samples where V rises: start, end [s], rise [J], and the term whose integral over the
    interval is the largest positive one (the dominant cause; ``"discretization"`` when none is positive)."""
    dV = np.diff(lt.V)
    up = dV > 0
    out = []
    k, n = 0, dV.size
    dtv = np.diff(lt.time)
    while k < n:
        if not up[k]:
            k += 1
            continue
        j = k
        while j < n and up[j]:
            j += 1
        contrib = {name: float(np.sum(0.5 * (lt.terms[name][k:j] + lt.terms[name][k + 1:j + 1]) * dtv[k:j]))
                   for name in TERMS}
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
    """max |Vdot_sum - gradient(V)| / max |gradient(V)|; interior samples (np.gradient is one-sided at the ends)."""
    a, b = lt.terms["Vdot_sum"][1:-1], lt.terms["Vdot_numeric"][1:-1]
    r = _rel(a - b, float(np.max(np.abs(b))))
    return result("lyap.derivative_consistency", r, tolerance,
                  f"sum of Vdot_1,2,3,6 vs np.gradient(V) at dt = {lt.info['dt']:.3g} s, relative to max |Vdot|; "
                  f"the gap is the zero-order hold and RK4 step, O(dt)", a.size,
                  "V's analytic derivative matches its numerical one")


def check_internal_force_terms_cancel(lt: LyapunovTerms, *, tolerance: float = 0.02) -> CheckResult:
    """max_t |sum_i Vdot_i2| / max_(t,i) |Vdot_i2|: the internal-force powers cancel when the gammas are equal."""
    per = np.array([lt.terms[f"Vdot_2_arm{i + 1}"] for i in range(lt.m)])
    r = _rel(per.sum(axis=0), float(np.max(np.abs(per))))
    g = lt.info["gammas"]
    return result("lyap.internal_force_terms_cancel", r, tolerance,
                  f"sum_i (x~dot + gamma_i x~)^T f~_i relative to max_i |.|; gammas {g}"
                  + ("" if len(set(g)) == 1 else " (unequal: Theorem 4.3.1 does not apply)"), per.shape[1],
                  "sum_i Vdot_i2 = 0")


def check_adaptation_terms_vanish(lt: LyapunovTerms, *, tolerance: float = 1e-6) -> CheckResult:
    """max |Vdot_i3| / max(|phi~^T Gamma phi~dot|, |s^T Y phi~|), over arms."""
    worst = 0.0
    for i in range(lt.m):
        k = str(i + 1)
        scale = max(float(np.max(np.abs(lt.terms[f"Vdot_3a_arm{k}"]))),
                    float(np.max(np.abs(lt.terms[f"Vdot_3b_arm{k}"]))))
        worst = max(worst, _rel(lt.terms[f"Vdot_3_arm{k}"][:-1], scale))
    return result("lyap.adaptation_terms_vanish", worst, tolerance,
                  "phi~^T Gamma phi~dot + s^T Y phi~ relative to its two parts (phi~dot: forward difference of the "
                  "logged phi^, the controller's Euler step)", lt.time.size - 1, "Vdot_i3 = 0 by the adaptation law")


def check_nonincreasing(lt: LyapunovTerms, *, tolerance: float = 1e-5) -> CheckResult:
    """Total rise of V over the run relative to max V; the detail lists the largest rise intervals and their
    dominant term (Vdot_6, the disturbance, when alpha > 0)."""
    iv = rise_intervals(lt)
    total = sum(x["rise"] for x in iv)
    r = total / float(np.max(lt.V)) if np.max(lt.V) > 0 else 0.0
    dom = dominant_terms(iv)
    top = sorted(iv, key=lambda x: -x["rise"])[:3]
    shown = "; ".join(f"[{x['start']:.3f}, {x['end']:.3f}] s +{x['rise']:.3g} J ({x['dominant']})" for x in top)
    by = ", ".join(f"{k} {v:.3g} J" for k, v in dom.items())
    detail = (f"alpha = {lt.info.get('alpha')}: {len(iv)} rise interval(s), total rise {total:.3g} J of max V "
              f"{float(np.max(lt.V)):.3g} J" + (f"; rise by dominant term: {by}; largest: {shown}" if iv else ""))
    return result("lyap.nonincreasing", r, tolerance, detail, lt.time.size, "V is non-increasing")


def check_gain_condition(lt: LyapunovTerms, *, c_dot=None) -> CheckResult:
    """K_s_i > eta_i I with eta_i = max ||cdot_i Q0 / 2||; eta_i = 0 for the constant load shares used here
    (``c_dot`` other than None/0 is not supported: it needs Q0 along the run). Residual: max_i (eta_i - min K_s_i),
    passing when < 0."""
    if c_dot is not None and np.any(np.asarray(c_dot) != 0):
        raise ConfigError("check_gain_condition: only constant load shares (c_dot = 0) are supported")
    margins = [0.0 - float(np.min(g["K_s"])) for g in lt.info["gains"]]
    r = max(margins)
    return result("lyap.gain_condition", r, 0.0,
                  f"min K_s per arm {[float(np.min(g['K_s'])) for g in lt.info['gains']]} against eta_i = 0 "
                  f"(c_i constant)", lt.m, "K_s_i > eta_i", passed=bool(r < 0))


def cac_lyapunov_checks(res_or_terms, **tolerances) -> CheckReport:
    """Every Lyapunov check on a CAC run (a SimResult, or its LyapunovTerms). ``tolerances``: keyword
    ``derivative_consistency``, ``internal_force_terms_cancel``, ``adaptation_terms_vanish``, ``nonincreasing``."""
    lt = res_or_terms if isinstance(res_or_terms, LyapunovTerms) else cac_lyapunov_terms(res_or_terms)
    fns = {"derivative_consistency": check_derivative_consistency,
           "internal_force_terms_cancel": check_internal_force_terms_cancel,
           "adaptation_terms_vanish": check_adaptation_terms_vanish, "nonincreasing": check_nonincreasing}
    unknown = set(tolerances) - set(fns)
    if unknown:
        raise ConfigError(f"cac_lyapunov_checks: unknown tolerance(s) {sorted(unknown)}; valid: {', '.join(fns)}")
    checks = tuple(fn(lt, **({"tolerance": tolerances[k]} if k in tolerances else {})) for k, fn in fns.items())
    checks += (check_gain_condition(lt),)
    return CheckReport("CAC Lyapunov function (Theorem 4.3.1)", checks,
                       {"dt": lt.info["dt"], "alpha": lt.info.get("alpha"), "gammas": lt.info["gammas"],
                        "rise_intervals": rise_intervals(lt)[:20]})
