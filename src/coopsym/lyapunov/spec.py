"""A Lyapunov function of one's own, as a specification: V_i and the named terms of its derivative as CasADi
expressions of arm i's closed-loop signals (:class:`ArmSymbols`), with a claim per term (:class:`Claim`).

coopsym then derives dV/dt itself along the compiled closed loop,

    dV_i/dt = dV_i/dq qd + dV_i/dqd qdd + dV_i/dt + (V_i(state_next) - V_i(state)) / dt

(the chain rule through the plant's state derivative, qdd from the plant's ODE at the sample's state and held
torque; for the controller's discrete state the per-sample difference), and checks

* ``lyap.terms_sum``: that the terms sum to that derivative at every sample of the run (the exact chain rule, no
  numerical differentiation: this checks the algebra of the split);
* ``lyap.derivative_consistency``: that their sum matches np.gradient(V) along the run (the sampling, O(dt));
* every claim: ``"<= 0"``, ``"== 0"``, ``"cancels across arms"`` (sum over the arms vanishes), ``"bounded by"``
  (a term never above a named bound, :attr:`LyapunovSpec.bounds`), each relative to the largest term;
* ``lyap.nonincreasing``: V's total rise against its range, with the rise intervals and the term responsible.

The report is the same :class:`~coopsym.checks.CheckReport` the thesis's analyses give. The controller's state
along the run is its own laws stepped again on the run's logged (q, qd, t) from its initial state (one mapped
CasADi call per arm): nothing is rebuilt from metadata.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

from ..checks import CheckReport, CheckResult, result
from ..errors import ConfigError
from .checks import check_derivative_consistency, check_nonincreasing, rise_intervals
from .terms import LyapunovTerms, assemble_terms

CLAIM_KINDS = ("<= 0", "== 0", "cancels across arms", "bounded by")


@dataclass(frozen=True)
class Claim:
    """What a term of dV/dt is claimed to do along the run: ``kind`` one of :data:`CLAIM_KINDS`; ``bound`` the
    name of a bound (:attr:`LyapunovSpec.bounds`) for ``"bounded by"``; ``tolerance`` relative to the largest
    |term|; ``id``: the check's id after ``lyap.`` (default: the term's name and the kind)."""

    term: str
    kind: str
    bound: str | None = None
    tolerance: float = 1e-6
    id: str | None = None
    text: str = ""

    @property
    def check_id(self) -> str:
        slug = {"<= 0": "nonpositive", "== 0": "vanishes", "cancels across arms": "cancels",
                "bounded by": f"bounded_by_{self.bound}"}.get(self.kind, "claim")
        return "lyap." + (self.id or f"{self.term}_{slug}")


@dataclass(frozen=True)
class ArmSymbols:
    """Arm i's closed-loop signals, as CasADi MX symbols and expressions, that V_i and its terms are written in.

    ``q``, ``qd``, ``qdd`` (n,) [rad, rad/s, rad/s^2]: joint angles, rates and accelerations (the plant's);
    ``t``: time [s]; ``state``, ``state_next``: the controller's state and its next value; ``tau`` (n,): the
    law's torque; ``log``: the law's logged signals by name; ``f`` (k0,): the internal force on the arm (3.7)-
    (3.11); ``tau_d`` (n,): the disturbance torque; ``D``, ``F_v`` (n, n): the decentralized model's inertia
    (with the arm's load share) and viscous friction, ``J`` (k0, n): J_phi, all nominal; ``model``: the arm's
    :class:`~coopsym.symbolic.cooperative.DecentralizedModel`; ``gains``, ``dt``, ``trajectory``, ``index``
    (0-based) and ``load`` (c_i)."""

    index: int
    q: Any
    qd: Any
    qdd: Any
    t: Any
    state: Any
    state_next: Any
    tau: Any
    log: dict
    f: Any
    tau_d: Any
    D: Any
    F_v: Any
    J: Any
    model: Any
    gains: Any
    dt: float
    trajectory: Any
    load: Any


@dataclass(frozen=True)
class LyapunovSpec:
    """A controller's Lyapunov function: ``V(arm) -> V_i`` and ``terms(arm) -> {name: term}`` (CasADi
    expressions of :class:`ArmSymbols`; the terms sum to dV_i/dt), ``claims`` about the terms (summed over the
    arms, or per arm for ``"cancels across arms"``), optional ``bounds(arm) -> {name: expression}`` for
    ``"bounded by"`` claims, and the ``theorem`` the report is titled with. ``terms_sum_tolerance``: the
    relative residual the split may leave (the plant's constraint drift, rounding)."""

    V: Callable
    terms: Callable
    claims: tuple[Claim, ...] = ()
    bounds: Callable | None = None
    theorem: str = "Lyapunov function"
    terms_sum_tolerance: float = 1e-6
    per_run = True
    fits = False
    note = None

    def problems(self, names) -> list[str]:
        out = []
        for c in self.claims:
            if c.kind not in CLAIM_KINDS:
                out.append(f"claim on {c.term!r}: kind {c.kind!r}; valid: {', '.join(map(repr, CLAIM_KINDS))}")
            if c.term not in names:
                out.append(f"claim on {c.term!r}: no such term; terms: {', '.join(names)}")
            if c.kind == "bounded by" and not c.bound:
                out.append(f"claim on {c.term!r}: 'bounded by' needs bound=<name of a bound>")
            if c.id is not None and not re.fullmatch(r"[A-Za-z0-9_]+", c.id):
                out.append(f"claim id {c.id!r}: letters, digits and '_' only")
        return out

    def terms_along(self, setup, res) -> LyapunovTerms:
        """V, V_i and the terms along the run ``res`` made with ``setup`` (see the module docstring)."""
        return expression_terms(self, setup, res)

    def check_run(self, setup, res, **tolerances) -> CheckReport:
        """Every check of this specification on the run ``res`` made with ``setup``."""
        return check_terms(self, self.terms_along(setup, res), **tolerances)

    def region_plan(self, analysis, *, widen: float = 1.5):
        """Every claim of this specification over the run's envelope widened by ``widen``
        (:mod:`coopsym.lyapunov.spec_region`; ``coopsym lyapunov --region``)."""
        from .spec_region import spec_region_plan

        return spec_region_plan(self, analysis, widen=widen)

    def analyse(self, config, **options):
        """Simulate ``config`` and check this Lyapunov function along the run (options: tolerances by check id
        without ``lyap.``, e.g. ``derivative_consistency=0.05``)."""
        from ..runs.setup import setup_run
        from ..runs.simulate import simulate_partial
        from .analysis import LyapunovAnalysis

        options.pop("n_fit", None)
        options.pop("plain", None)
        setup = setup_run(config)
        res = simulate_partial(setup)
        terms = self.terms_along(setup, res)
        return LyapunovAnalysis(setup, res, terms, check_terms(self, terms, **options))


def arm_symbols(spec: LyapunovSpec, setup, i: int, sym=ca.MX, *, t=None):
    """Arm i's :class:`ArmSymbols` as ``sym`` (MX along the run; SX for the region claims, the law expanded),
    with the spec's V_i, terms and bounds: ``(signals, raw, V, terms, bounds)``; ``raw`` names the free symbols
    (``q``, ``qd``, ``qdd``, ``t``, ``state``, ``f``, ``tau_d``); ``t``: a time symbol to use (one for every
    arm), else a new one."""
    ctrl, model = setup.controller, setup.model
    dm = model.arms[i]
    n, k0, k = dm.dof, dm.payload.k0, i + 1
    law = ctrl.laws[i]
    if sym is ca.SX and law.is_a("MXFunction"):
        law = law.expand()
    ns = int(np.size(ctrl.initial_states[i]))
    raw = {"q": sym.sym(f"q{k}", n), "qd": sym.sym(f"qd{k}", n), "qdd": sym.sym(f"qdd{k}", n), "t": sym.sym("t") if t is None else t,
           "state": sym.sym(f"state{k}", ns), "f": sym.sym(f"f{k}", k0), "tau_d": sym.sym(f"tau_d{k}", n)}
    q, qd, t, state, f = raw["q"], raw["qd"], raw["t"], raw["state"], raw["f"]
    outs = law(q, qd, t, state, *((f,) if law.n_in() == 5 else ()))
    tau, state_next, log = outs[0], outs[1], outs[2]
    named, j = {}, 0
    for name, size, _ in ctrl.log_signals[i]:
        named[name] = log[j : j + size]
        j += size
    c = np.asarray(model.description.load_distribution[i], float)
    D = ca.substitute(dm.nominal(dm.D), dm.c, ca.SX(c))
    geo = ca.Function("geometry", [dm.q], [D, dm.nominal(dm.J_phi), dm.nominal(dm.arm.F_v)])(q)
    sig = ArmSymbols(i, q, qd, raw["qdd"], t, state, state_next, tau, named, f, raw["tau_d"], geo[0], geo[2],
                     geo[1], dm, setup.config.gains, ctrl.dt, setup.trajectory, c)
    V = spec.V(sig)
    terms = dict(spec.terms(sig))
    bounds = dict(spec.bounds(sig)) if spec.bounds is not None else {}
    return sig, raw, V, terms, bounds


def _arm_functions(spec: LyapunovSpec, setup, i: int):
    """(step, evaluate) for arm i: the law's state update (for stepping the state along the run) and
    (q, qd, t, state, qdd, f, tau_d) -> (V_i, dV_i/dt by the chain rule, the terms..., the bounds...)."""
    sig, raw, V, terms, bounds = arm_symbols(spec, setup, i)
    q, qd, qdd, t, state, f = (raw[k] for k in ("q", "qd", "qdd", "t", "state", "f"))
    bad = [name for name in ("qdd", "f", "tau_d") if ca.depends_on(V, raw[name])]
    if bad:
        raise ConfigError(f"Lyapunov spec: V_{i + 1} depends on {', '.join(bad)}; V is a function of q, qd, t and "
                          f"the controller's state only")
    cont = ca.mtimes(ca.jacobian(V, q), qd) + ca.mtimes(ca.jacobian(V, qd), qdd) + ca.jacobian(V, t)
    jump = (ca.substitute(V, state, sig.state_next) - V) / setup.controller.dt if state.numel() else 0
    vdot = cont + jump
    ins = [q, qd, t, state, qdd, f, raw["tau_d"]]
    evaluate = ca.Function(f"lyapunov_arm{i + 1}", ins, [V, vdot, *terms.values(), *bounds.values()])
    step = ca.Function(f"state_step{i + 1}", [state, ca.vertcat(q, qd, t, f)], [sig.state_next])
    return step, evaluate, list(terms), list(bounds)


def run_samples(spec: LyapunovSpec, setup, res, steps=None) -> list[dict]:
    """Per arm, the inputs of its Lyapunov functions at every sample of the run ``res`` (made with ``setup``):
    ``q``, ``qd``, ``t``, ``state`` (the law stepped again on the logged (q, qd, t, f) from its initial state),
    ``qdd`` (the plant's ODE at the sample's state and held torque), ``f``, ``tau_d``, each (N, size).
    ``steps``: each arm's state update (:func:`_arm_functions`), when the caller has them already."""
    time = np.asarray(res.time, float)
    N = time.size
    if N < 3:
        raise ConfigError("Lyapunov terms: need at least 3 samples")
    plant, ctrl = setup.plant, setup.controller
    L = plant.layout
    m = len(L.dofs)
    X = np.zeros((N, L.size))
    for i in range(m):
        X[:, L.q_slices[i]] = res.arm(i + 1).q
        X[:, L.qd_slices[i]] = res.arm(i + 1).qd
    X[:, L.x_slice] = res["x"]
    X[:, L.xd_slice] = res["xd"]
    tau = np.hstack([res.arm(i + 1).tau for i in range(m)])
    w = np.asarray(setup.parameter_vector()).reshape(-1, 1)
    Xdot = np.asarray(plant.ode.map(N)(X.T, tau.T, time.reshape(1, -1), np.tile(w, (1, N)))[0]).T
    out = []
    for i in range(m):
        arm = res.arm(i + 1)
        f = np.asarray(arm.f, float)
        x0 = np.asarray(ctrl.initial_states[i], float).reshape(-1, 1)
        if x0.size:
            step = steps[i] if steps is not None else _arm_functions(spec, setup, i)[0]
            inputs = np.hstack([arm.q, arm.qd, time.reshape(-1, 1), f])
            S = np.hstack([x0, np.asarray(step.mapaccum(N - 1)(x0, inputs[:-1].T))]).T
        else:
            S = np.zeros((N, 0))
        out.append({"q": np.asarray(arm.q, float), "qd": np.asarray(arm.qd, float), "t": time.reshape(-1, 1),
                    "state": S, "qdd": Xdot[:, L.qd_slices[i]], "f": f,
                    "tau_d": np.asarray(arm.tau_d, float).reshape(N, -1)})
    return out


def expression_terms(spec: LyapunovSpec, setup, res) -> LyapunovTerms:
    """The :class:`LyapunovTerms` of ``spec`` along the run ``res`` (made with ``setup``): V_i and the terms
    evaluated at every sample, plus ``dVdt_chain`` (the exact chain-rule derivative, summed over arms)."""
    time = np.asarray(res.time, float)
    fns = [_arm_functions(spec, setup, i) for i in range(setup.model.m)]
    samples = run_samples(spec, setup, res, steps=[fn[0] for fn in fns])
    N, m = time.size, len(samples)
    V_i, per_arm, chain, chains = np.zeros((m, N)), [], np.zeros(N), []
    names: list[str] = []
    bound_values: dict = {}
    for i, smp in enumerate(samples):
        _, evaluate, names, bnames = fns[i]
        problems = spec.problems(names)
        if problems:
            raise ConfigError("Lyapunov spec:\n" + "\n".join(f"  - {p}" for p in problems))
        out = evaluate.map(N)(*(smp[k].T for k in ("q", "qd", "t", "state", "qdd", "f", "tau_d")))
        vals = [np.asarray(o).ravel() for o in out]
        V_i[i], chain = vals[0], chain + vals[1]
        chains.append(vals[1])
        per_arm.append(dict(zip(names, vals[2 : 2 + len(names)])))
        for name, v in zip(bnames, vals[2 + len(names):]):
            bound_values[name] = bound_values.get(name, 0.0) + v
            bound_values[f"{name}_arm{i + 1}"] = v
    config = setup.config
    info = {"controller": config.controller, "theorem": spec.theorem, "terms": names,
            "dt": float(np.median(np.diff(time))), "alpha": config.alpha, "claims": [c.check_id for c in spec.claims]}
    lt = assemble_terms(time, V_i, per_arm, None, None, info)
    lt.terms["dVdt_chain"] = chain
    for i, c in enumerate(chains):
        lt.terms[f"dVdt_chain_arm{i + 1}"] = c
    for name, v in bound_values.items():
        lt.terms["bound_" + name] = v
    return lt


def _rel(num, den: float) -> float:
    num = np.asarray(num, float)
    peak = float(np.max(np.abs(num))) if num.size else 0.0
    return peak / den if den > 0 else (0.0 if peak == 0 else np.inf)


def check_claim(claim: Claim, lt: LyapunovTerms) -> CheckResult:
    """One claim along the run, relative to the largest |term| of the split (its residual: how far the claim
    is from holding)."""
    names = lt.term_names
    scale = max((float(np.max(np.abs(lt.terms[n]))) for n in names), default=0.0)
    x = lt.terms[claim.term]
    text = claim.text or f"{claim.term} {claim.kind}" + (f" {claim.bound}" if claim.bound else "")
    if claim.kind == "<= 0":
        r = max(float(np.max(x)), 0.0) / scale if scale > 0 else 0.0
        detail = f"max {claim.term} = {float(np.max(x)):.3g} W against the largest |term| {scale:.3g} W"
    elif claim.kind == "== 0":
        r = _rel(x, scale)
        detail = f"max |{claim.term}| = {float(np.max(np.abs(x))):.3g} W against the largest |term| {scale:.3g} W"
    elif claim.kind == "cancels across arms":
        per = np.array([lt.terms[f"{claim.term}_arm{i + 1}"] for i in range(lt.m)])
        r = _rel(per.sum(axis=0), float(np.max(np.abs(per))))
        detail = f"max_t |sum_i {claim.term}_i| relative to max_(t,i) |{claim.term}_i| over {lt.m} arms"
    else:
        b = lt.terms.get("bound_" + str(claim.bound))
        if b is None:
            raise ConfigError(f"claim {claim.check_id}: no bound {claim.bound!r} (LyapunovSpec.bounds)")
        excess = np.maximum(x - b, 0.0)
        r = float(np.max(excess)) / scale if scale > 0 else 0.0
        detail = f"max ({claim.term} - {claim.bound}) = {float(np.max(x - b)):.3g} W against {scale:.3g} W"
    return result(claim.check_id, r, claim.tolerance, detail, lt.time.size, text)


def check_terms_sum(lt: LyapunovTerms, *, tolerance: float = 1e-6) -> CheckResult:
    """Per arm, max |sum of arm i's terms - dV_i/dt by the chain rule| over the run, relative to max_(t,i)
    |dV_i/dt| (per arm: a term that cancels across the arms cannot go missing unseen)."""
    gaps, peaks = [], []
    for i in range(lt.m):
        chain = lt.terms[f"dVdt_chain_arm{i + 1}"]
        total = sum(lt.terms[f"{n}_arm{i + 1}"] for n in lt.term_names)
        gaps.append(float(np.max(np.abs(total - chain))))
        peaks.append(float(np.max(np.abs(chain))))
    r = _rel(np.array(gaps), max(peaks))
    return result("lyap.terms_sum", r, tolerance,
                  f"per arm, the sum of {', '.join(lt.term_names)} vs dV_i/dt by the chain rule through the plant's "
                  f"ODE (and the controller state's per-sample difference), relative to max |dV_i/dt|",
                  lt.time.size, "the terms sum to dV/dt")


def check_terms(spec: LyapunovSpec, lt: LyapunovTerms, **tolerances) -> CheckReport:
    """Every check of ``spec`` on its terms ``lt``: the split's sum, its consistency with V's numerical
    derivative, each claim, and V's non-increase (tolerances by id without ``lyap.``)."""
    ids = {"terms_sum", "derivative_consistency", "nonincreasing", *(c.check_id[5:] for c in spec.claims)}
    unknown = set(tolerances) - ids
    if unknown:
        raise ConfigError(f"Lyapunov checks: unknown tolerance(s) {sorted(unknown)}; valid: {', '.join(sorted(ids))}")
    tol = lambda k, d: {"tolerance": tolerances.get(k, d)}  # noqa: E731
    checks = [check_terms_sum(lt, **tol("terms_sum", spec.terms_sum_tolerance)),
              check_derivative_consistency(lt, **tol("derivative_consistency", 0.02))]
    for c in spec.claims:
        res = check_claim(c, lt)
        if c.check_id[5:] in tolerances:
            res = check_claim(Claim(c.term, c.kind, c.bound, tolerances[c.check_id[5:]], c.id, c.text), lt)
        checks.append(res)
    checks.append(check_nonincreasing(lt, **tol("nonincreasing", 1e-5)))
    return CheckReport(spec.theorem, tuple(checks), {"controller": lt.info.get("controller"), "dt": lt.info["dt"],
                                                      "alpha": lt.info.get("alpha"),
                                                      "rise_intervals": rise_intervals(lt)[:20]})
