"""The steps of the CAC's, AFC's and HIC's Lyapunov proofs (Theorems 4.3.1, 6.4.1, 7.4.1) as claims over a region
of the closed loop's signals (:mod:`coopsym.region`), and the default region a run suggests.

With V_i = 1/2 s_i^T D_i s_i + 1/2 x~^T K_i x~ + (parameter-error terms), the proofs use, per arm i:

* ``skew``: v^T (Ddot_i - 2 C_i) v = 0 for every q_i, qd_i, v (3.13), constant c_i;          holds everywhere
* ``internal_force_cancel``: sum_i (J_i s_i)^T (f_i - f_d_i) = 0 when the arms hold one payload (their
  velocities qd_i = J_i^+ xdot map to its velocity, x~ is its pose error) and f_i are internal forces
  (3.7)-(3.11) of any contact wrenches F_i; the gammas equal;                                 holds everywhere
* ``adaptation_vanish`` (CAC): phi~^T Gamma phi~dot + s^T Y phi~ = 0 with phi~dot the law's own rate (4.20);
  Gamma is taken as the inverse of the 1/Gamma the law stores (the same real number to one ulp), so the step
  is checked on the implemented law;                                                           holds everywhere
* ``dissipation``: -sum_i (s_i^T (K_s + F_v) s_i + gamma x~^T K_i x~) <= 0;                    holds everywhere
* ``vdot``: the derivative left after those steps, dissipation + sum_i s_i^T eps_i, <= 0, with eps_i the
  unmodelled torque: the disturbance (3.16)-(3.17) for the CAC, the fuzzy systems' approximation error (bounded
  by what the run measured, widened) for the AFC and HIC. It holds at alpha = 0 for the CAC; otherwise only
  outside a residual set (UUB), which :func:`residual_set` estimates.

The fuzzy adaptation steps (tr(Theta~^T ...) = 0, 15,625-rule bases) are checked along the run only.

The thesis's Lyapunov specifications (:mod:`coopsym.thesis.lyapunov`) hand these steps to the generic region stage
through :func:`region_plan` (:meth:`region_plan` of each specification), as a user's specification would.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..region import Region, RegionClaim, Signal, envelope
from ..control.cac import CACGains, cac_law
from ..control.reference import desired_internal_force, sliding_reference
from ..lyapunov.region import RegionPlan
from ..symbolic.regressor import regressor

FUZZY = ("afc", "hic")
# identities: |residual| <= 1e-9 * (size of the cancelling terms) + ATOL [W]; the floor is for rounding where the
# terms themselves vanish (states at the origin of s or phi~)
ATOL = 1e-12


@dataclass(frozen=True)
class ProofGains:
    """What the proof steps read of one arm's gains (the HIC's CAC part for the HIC)."""

    gamma: float
    K_s: tuple[float, ...]
    K_i: tuple[float, ...]
    Gamma: tuple[float, ...]
    squeeze: float
    fd_frame: str
    fd_angle: float


def proof_gains(setup) -> list[ProofGains]:
    gains = setup.controller.config.get("gains")
    gains = [gains] if isinstance(gains, dict) else list(gains)
    if len(gains) == 1:
        gains = gains * setup.model.m
    out = []
    for g in gains:
        g = g.get("cac", g)
        out.append(ProofGains(float(g["gamma"]), tuple(g["K_s"]), tuple(g["K_i"]), tuple(g.get("Gamma", (1.0,))),
                              float(g.get("squeeze", 0.0)), g.get("fd_frame", "grasp_line"),
                              float(g.get("fd_angle", 0.0))))
    return out


def _pinv(J):
    return ca.mtimes(J.T, ca.inv(ca.mtimes(J, J.T)))


def skew_claim(dm, c_value) -> RegionClaim:
    i = dm.index + 1
    q, qd = ca.SX.sym(f"q{i}", dm.dof), ca.SX.sym(f"qd{i}", dm.dof)
    v = ca.SX.sym(f"v{i}", dm.dof)
    c = ca.DM(list(c_value))
    D, D_dot, C, _, _ = dm.function("dynamics")(q, qd, c, ca.DM.zeros(len(c_value)))
    res = ca.mtimes(v.T, ca.mtimes(D_dot - 2 * C, v))
    scale = ca.sumsqr(v) * (ca.norm_fro(D_dot) + 2 * ca.norm_fro(C))
    # the same residual with the arm's and payload's parameters free (the exact certificate's)
    D_dot_p = ca.reshape(ca.jtimes(ca.reshape(dm.D, -1, 1), dm.q, dm.qd), dm.dof, dm.dof)
    res_p = ca.substitute(ca.mtimes(v.T, ca.mtimes(D_dot_p - 2 * dm.C, v)), dm.c, c)
    res_p = ca.substitute(res_p, ca.vertcat(dm.q, dm.qd), ca.vertcat(q, qd))
    exact = ca.Function(f"skew_arm{i}_exact", [q, qd, v, dm.params.symbols], [res_p],
                        [f"q{i}", f"qd{i}", f"v{i}", "parameters"], ["residual"])
    return RegionClaim(f"lyap.region.skew_arm{i}", f"v^T (Ddot_{i} - 2 C_{i}) v = 0 (3.13)", "identity",
                       ca.Function(f"skew_arm{i}", [q, qd, v], [res, scale], [f"q{i}", f"qd{i}", f"v{i}"],
                                   ["residual", "scale"]), tolerance=1e-9, atol=ATOL, expected="holds everywhere",
                       exact=exact, along="lyap.skew_along_trajectory")


def internal_force_claim(model, gains: list[ProofGains]) -> RegionClaim:
    k0 = model.k0
    x, x_d, xd_d, xdot = (ca.SX.sym(n, k0) for n in ("x", "x_d", "xd_d", "xdot"))
    qs = [ca.SX.sym(f"q{dm.index + 1}", dm.dof) for dm in model.arms]
    Fs = [ca.SX.sym(f"F{dm.index + 1}", k0) for dm in model.arms]
    c = [np.asarray(ci, float) for ci in model.description.load_distribution]
    total_F = sum(Fs[1:], Fs[0])
    terms = []
    for dm, q, F, g, ci in zip(model.arms, qs, Fs, gains, c):
        J = ca.substitute(dm.nominal(dm.J_phi), dm.q, q)
        Jp = _pinv(J)
        x_err = x - x_d
        s = ca.mtimes(Jp, xdot) - ca.mtimes(Jp, xd_d - g.gamma * x_err)   # qd_i = J_i^+ xdot (one payload)
        f = F - ca.mtimes(ca.diag(ca.DM(ci)), total_F)                      # (3.11)
        f_d = desired_internal_force(dm.grasp, x, g.squeeze, g.fd_frame, g.fd_angle)
        terms.append(ca.mtimes(ca.mtimes(J, s).T, f - f_d))
    res = sum(terms[1:], terms[0])
    scale = sum((ca.fabs(t) for t in terms[1:]), ca.fabs(terms[0]))
    names = ["x", "x_d", "xd_d", "xdot", *[f"q{dm.index + 1}" for dm in model.arms],
             *[f"F{dm.index + 1}" for dm in model.arms]]
    note = "" if len({g.gamma for g in gains}) == 1 else "unequal gammas: the theorem does not apply"
    return RegionClaim("lyap.region.internal_force_cancel", "sum_i (J_i s_i)^T (f_i - f_d_i) = 0", "identity",
                       ca.Function("internal_force_cancel", [x, x_d, xd_d, xdot, *qs, *Fs], [res, scale], names,
                                   ["residual", "scale"]), tolerance=1e-9, atol=ATOL, note=note,
                       expected="holds everywhere", along="lyap.internal_force_terms_cancel")


def adaptation_claim(dm, setup, g: ProofGains, c_value) -> RegionClaim:
    """The CAC's Vdot_3 = 0 on its own law: phi~dot = (phi^_next - phi^) / dt from the law Function."""
    i = dm.index + 1
    unknown = tuple(setup.controller.config.get("unknown", ["payload.mass"]))
    dt = float(setup.controller.dt)
    law, _ = cac_law(dm, setup.trajectory, CACGains(g.gamma, g.K_s, g.K_i, g.Gamma, g.squeeze, g.fd_frame,
                                                    g.fd_angle), c_value, dt, unknown=unknown)
    q, qd, t = ca.SX.sym(f"q{i}", dm.dof), ca.SX.sym(f"qd{i}", dm.dof), ca.SX.sym("t")
    phi_t = ca.SX.sym(f"phi_err{i}", len(unknown))
    from ..lyapunov.signals import phi_star as phi_star_of

    phi_star = ca.DM(phi_star_of(setup.model, unknown))
    phi_hat = phi_star + phi_t
    _, phi_next, log = law(q, qd, t, phi_hat)
    _, s, qr_dot, qr_ddot, _, _ = sliding_reference(dm, setup.trajectory, g.gamma, g.K_i, g.squeeze,
                                                    fd_frame=g.fd_frame, fd_angle=g.fd_angle)(q, qd, t)
    Y, _ = regressor(dm, unknown).function()(q, qd, qr_dot, qr_ddot, ca.DM(list(c_value)))
    Gamma = ca.DM(list(g.Gamma))
    part_a = ca.mtimes(phi_t.T, Gamma * (phi_next - phi_hat) / dt)      # the law's own Euler rate
    part_b = ca.mtimes(s.T, ca.mtimes(Y, phi_t))
    # the exact certificate: (4.20) as stated, phi~dot = -Gamma^-1 Y^T s with Gamma free and the law's s and Y
    # (the law stores dt Gamma^-1 as one rounded constant, so its step is (4.20) to rounding: sampled above)
    Gamma_free = ca.SX.sym("Gamma", len(unknown))
    s_law = log[dm.payload.k0:dm.payload.k0 + dm.dof]
    rate = -ca.mtimes(ca.diag(1 / Gamma_free), ca.mtimes(Y.T, s_law))
    exact = ca.Function(f"adaptation_arm{i}_exact", [q, qd, t, phi_t, Gamma_free],
                        [ca.mtimes(phi_t.T, Gamma_free * rate) + ca.mtimes(s_law.T, ca.mtimes(Y, phi_t))],
                        [f"q{i}", f"qd{i}", "t", f"phi_err{i}", "Gamma"], ["residual"])
    return RegionClaim(f"lyap.region.adaptation_vanish_arm{i}",
                       f"phi~^T Gamma phi~dot + s^T Y phi~ = 0 on arm {i}'s law (4.20)", "identity",
                       ca.Function(f"adaptation_arm{i}", [q, qd, t, phi_t],
                                   [part_a + part_b, ca.fabs(part_a) + ca.fabs(part_b)],
                                   [f"q{i}", f"qd{i}", "t", f"phi_err{i}"], ["residual", "scale"]),
                       tolerance=1e-9, atol=ATOL, expected="holds everywhere", exact=exact,
                       along="lyap.adaptation_terms_vanish")


def _dissipation(model, gains, x_err, ss):
    total = 0
    for dm, g, s in zip(model.arms, gains, ss):
        K = ca.diag(ca.DM(list(g.K_s))) + dm.nominal(dm.arm.F_v)
        total = total - ca.mtimes(s.T, ca.mtimes(K, s)) - g.gamma * ca.mtimes(x_err.T, ca.mtimes(
            ca.diag(ca.DM(list(g.K_i))), x_err))
    return total


def dissipation_claim(model, gains) -> RegionClaim:
    x_err = ca.SX.sym("x_err", model.k0)
    ss = [ca.SX.sym(f"s{dm.index + 1}", dm.dof) for dm in model.arms]
    names = ["x_err", *[f"s{dm.index + 1}" for dm in model.arms]]
    return RegionClaim("lyap.region.dissipation", "-sum_i (s_i^T (K_s + F_v) s_i + gamma x~^T K_i x~) <= 0",
                       "nonpositive", ca.Function("dissipation", [x_err, *ss], [_dissipation(model, gains, x_err, ss)],
                                                  names, ["value"]),
                       splits=tuple(names), expected="holds everywhere")


def _vdot(model, gains, setup, controller: str, alpha: float):
    """(inputs, names, Vdot) of the derivative left after the cancelling steps."""
    x_err = ca.SX.sym("x_err", model.k0)
    ss = [ca.SX.sym(f"s{dm.index + 1}", dm.dof) for dm in model.arms]
    total = _dissipation(model, gains, x_err, ss)
    inputs, names = [x_err, *ss], ["x_err", *[f"s{dm.index + 1}" for dm in model.arms]]
    if controller in FUZZY:
        for dm, s in zip(model.arms, ss):
            eps = ca.SX.sym(f"eps{dm.index + 1}", dm.dof)
            inputs.append(eps)
            names.append(f"eps{dm.index + 1}")
            total = total + ca.mtimes(s.T, eps)
        return inputs, names, total
    dist = setup.disturbance
    if dist is not None and alpha != 0:
        t = ca.SX.sym("t")
        inputs.append(t)
        names.append("t")
        for dm, s in zip(model.arms, ss):
            qd = ca.SX.sym(f"qd{dm.index + 1}", dm.dof)
            inputs.append(qd)
            names.append(f"qd{dm.index + 1}")
            sign = float(dist.signs[dm.index])
            tau_d = alpha * sign * (ca.DM(list(dist.friction)) * qd + ca.DM(list(dist.rho)) * ca.sin(dist.omega * t)
                                    + ca.DM(list(dist.lam)))                                  # (3.16)-(3.17)
            total = total + ca.mtimes(s.T, tau_d)
    return inputs, names, total


def vdot_claim(model, gains, setup, controller: str, alpha: float) -> RegionClaim:
    inputs, names, total = _vdot(model, gains, setup, controller, alpha)
    what = "the approximation error eps_i" if controller in FUZZY else f"the disturbance at alpha = {alpha:g}"
    expected = ("holds everywhere" if controller not in FUZZY and alpha == 0
                else "holds only outside a residual set (UUB)")
    return RegionClaim(f"lyap.region.vdot_alpha{alpha:g}",
                       f"dV/dt = dissipation + sum_i s_i^T eps_i <= 0 (eps_i: {what})", "nonpositive",
                       ca.Function("vdot", inputs, [total], names, ["value"]), expected=expected,
                       along="lyap.nonincreasing",
                       splits=("x_err", *[f"s{dm.index + 1}" for dm in model.arms]))


def proof_claims(setup, *, alpha: float | None = None) -> list[RegionClaim]:
    """Every region claim of the controller's proof (see the module docstring)."""
    controller = setup.config.controller
    if controller not in ("cac", *FUZZY):
        raise ConfigError(f"region checks: the proof steps are stated for cac, afc and hic, not {controller!r}")
    model = setup.model
    gains = proof_gains(setup)
    alpha = setup.config.alpha if alpha is None else alpha
    loads = model.description.load_distribution
    claims = [skew_claim(dm, c) for dm, c in zip(model.arms, loads)]
    claims.append(internal_force_claim(model, gains))
    if controller == "cac":
        claims += [adaptation_claim(dm, setup, g, c) for dm, g, c in zip(model.arms, gains, loads)]
    claims.append(dissipation_claim(model, gains))
    claims.append(vdot_claim(model, gains, setup, controller, alpha))
    return claims


def default_region(setup, res, *, widen: float = 1.5, eps: dict | None = None) -> Region:
    """The run's envelope of every signal the claims read, each widened about its centre by ``widen`` (at least
    a floor per unit: 0.05 rad, 0.05 rad/s, 1 mm, 1 N); sliding variables and pose errors always include 0.
    ``eps``: arm index (1-based) -> (N, k_i) approximation errors measured along the run (AFC, HIC)."""
    from ..lyapunov.signals import phi_star, run_context
    from .lyapunov.signals import arm_signals

    model = setup.model
    ctx = run_context(setup, res)
    sig = arm_signals(ctx, res)
    time = np.asarray(res.time, float)
    signals = []
    x_err = sig[0].x_err
    ref = _reference(setup, time)
    signals.append(Signal("x_err", *envelope(x_err, widen, 1e-3, include_zero=True), "m, rad"))
    signals.append(Signal("x", *envelope(ref[0] + x_err, widen, 1e-3), "m, rad", angle=True))
    signals.append(Signal("x_d", *envelope(ref[0], widen, 1e-3), "m, rad"))
    signals.append(Signal("xd_d", *envelope(ref[1], widen, 1e-3), "m/s, rad/s"))
    signals.append(Signal("xdot", *envelope(_object_rate(setup, res), widen, 1e-3), "m/s, rad/s"))
    signals.append(Signal("t", (0.0,), (float(time[-1]),), "s"))
    for i, (dm, a) in enumerate(zip(model.arms, sig)):
        k = i + 1
        signals.append(Signal(f"q{k}", *envelope(np.asarray(res[f"q{k}"]), widen, 0.05), "rad", angle=True))
        signals.append(Signal(f"qd{k}", *envelope(np.asarray(res[f"qd{k}"]), widen, 0.05), "rad/s"))
        signals.append(Signal(f"s{k}", *envelope(a.s, widen, 1e-3, include_zero=True), "rad/s"))
        signals.append(Signal(f"v{k}", (-1.0,) * dm.dof, (1.0,) * dm.dof, "(any vector)"))
        F = a.f_err + 0.0
        signals.append(Signal(f"F{k}", *envelope(F, widen * 2, 1.0), "N, N m"))
        phi_hat = np.asarray(res[f"phi_hat{k}"], float) if f"phi_hat{k}" in res.signals else None
        p = len(ctx.unknown)
        if phi_hat is not None:
            err = phi_hat.reshape(time.size, -1) - phi_star(model, ctx.unknown)
            signals.append(Signal(f"phi_err{k}", *envelope(err, widen, 0.1, include_zero=True), "kg"))
        else:
            signals.append(Signal(f"phi_err{k}", (-1.0,) * p, (1.0,) * p, "kg"))
        if eps is not None and k in eps:
            e = np.asarray(eps[k], float)
            bound = np.max(np.abs(e), axis=0) * widen
            signals.append(Signal(f"eps{k}", tuple(-bound), tuple(bound), "N m"))
    return Region(tuple(signals), f"the run's envelope ({time[-1]:g} s), widened x {widen:g} about its centre")


def _reference(setup, time):
    t = ca.SX.sym("t")
    x, xd, xdd = setup.trajectory.expressions(t)
    fn = ca.Function("ref", [t], [x, xd])
    out = [np.asarray(o) for o in fn.map(time.size)(time.reshape(1, -1))]
    return out[0].T, out[1].T


def _object_rate(setup, res, every: int = 10):
    """xdot = J_phi_1 qd_1 at every ``every``-th logged state (arm 1's view of the payload's rate)."""
    dm = setup.model.arms[0]
    fn = ca.Function("object_rate", [dm.q, dm.qd], [ca.mtimes(dm.nominal(dm.J_phi), dm.qd)])
    q, qd = (np.asarray(res[k], float)[::every] for k in ("q1", "qd1"))
    return np.asarray(fn.map(q.shape[0])(q.T, qd.T)).T


def residual_set(setup, gains=None, region: Region | None = None, *, controller: str, alpha: float,
                 res=None, seeds=(), **options) -> dict:
    """The ultimate bound where Vdot <= 0 fails near the origin: c = max V_s over {Vdot >= 0} on the region, with
    V_s = sum_i 1/2 s_i^T D_i s_i + 1/2 x~^T K_i x~ (the parameter errors do not enter Vdot after the
    cancellations); then ||x~|| <= sqrt(2 c / min K_i) on the level set. Compared with the run's settled error
    (max ||x~|| over its last quarter) when ``res`` is given."""
    from ..region import residual_level

    model = setup.model
    gains = gains or proof_gains(setup)
    inputs, names, vdot = _vdot(model, gains, setup, controller, alpha)
    x_err, ss = inputs[0], inputs[1:1 + model.m]
    qs = [ca.SX.sym(f"q{dm.index + 1}", dm.dof) for dm in model.arms]
    V = 0
    for dm, s, q, g, c in zip(model.arms, ss, qs, gains, model.description.load_distribution):
        D = dm.function("dynamics")(q, ca.DM.zeros(dm.dof), ca.DM(list(c)), ca.DM.zeros(len(c)))[0]
        V = V + 0.5 * ca.mtimes(s.T, ca.mtimes(D, s))
    V = V + 0.5 * ca.mtimes(x_err.T, ca.mtimes(ca.diag(ca.DM(list(gains[0].K_i))), x_err))
    Vfn = ca.Function("V_s", [x_err, *ss, *qs], [V], ["x_err", *names[1:1 + model.m],
                                                      *[f"q{dm.index + 1}" for dm in model.arms]], ["V"])
    Vdfn = ca.Function("Vdot", inputs, [vdot], names, ["Vdot"])
    out = residual_level(Vfn, Vdfn, region, seeds=seeds, **options)
    k_min = float(min(gains[0].K_i))
    out["x_err_bound"] = float(np.sqrt(2 * out["level"] / k_min)) if out["level"] > 0 else 0.0
    if res is not None:
        from ..lyapunov.signals import run_context
        from .lyapunov.signals import arm_signals

        sig = arm_signals(run_context(setup, res), res)
        n = sig[0].x_err.shape[0]
        tail = slice(3 * n // 4, n)
        x_t = sig[0].x_err[tail]
        V_run = 0.5 * np.einsum("ni,i,ni->n", x_t, np.asarray(gains[0].K_i, float), x_t)
        for a in sig:
            V_run = V_run + 0.5 * np.einsum("ni,nij,nj->n", a.s[tail], a.D[tail], a.s[tail])
        out["run_settled_x_err"] = float(np.max(np.linalg.norm(x_t, axis=1)))
        out["run_settled_V_s"] = float(np.max(V_run))
        out["run_window"] = [float(res.time[3 * n // 4]), float(res.time[-1])]
    return out


def region_plan(analysis, *, widen: float = 1.5) -> RegionPlan:
    """The thesis's proof of ``analysis``'s controller over the run's envelope widened by ``widen``, with the
    residual set estimated where V-dot <= 0 is falsified (:class:`~coopsym.lyapunov.region.RegionPlan`)."""
    setup, res, terms = analysis.setup, analysis.result, analysis.terms
    eps = {i + 1: terms.terms[f"eps_arm{i + 1}"] for i in range(terms.m) if f"eps_arm{i + 1}" in terms.terms}
    region = default_region(setup, res, widen=widen, eps=eps)

    def residual(checks, *, samples: int, starts: int, seed: int):
        vdot = [c for c in checks if c.id.startswith("lyap.region.vdot")]
        if not vdot or vdot[0].verdict != "falsified":
            return None
        out = residual_set(setup, region=region, controller=setup.config.controller,
                           alpha=float(setup.config.alpha), res=res, seeds=[vdot[0].worst_state],
                           samples=min(samples, 50_000), starts=starts, seed=seed)
        out["vdot_counterexample_norms"] = {name: float(np.linalg.norm(vals))
                                            for name, vals in vdot[0].worst_state.items()
                                            if name.startswith(("s", "x_err"))}
        return out

    return RegionPlan(region, tuple(proof_claims(setup)), residual)
