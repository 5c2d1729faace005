"""A Lyapunov specification of one's own over a region: each :class:`~coopsym.lyapunov.spec.Claim` of a
:class:`~coopsym.lyapunov.spec.LyapunovSpec` as a :class:`~coopsym.region.RegionClaim` over the arms' free signals.

The signals are the ones V_i and the terms are written in (:class:`~coopsym.lyapunov.spec.ArmSymbols`): per arm
k, ``q{k}``, ``qd{k}``, ``qdd{k}``, ``state{k}`` (the controller's), ``f{k}`` (the internal force), ``tau_d{k}``,
and the time ``t``; the box is the run's envelope of each, widened about its centre by ``widen`` (with a floor:
0.05 rad, 0.05 rad/s, 1 N, ...). The claims, relative as along the run (``scale``: the sum of |term| over every
term and arm of the split at that state):

* ``"<= 0"``: sum_k T_k - tol * scale <= 0; ``"bounded by" B``: sum_k (T_k - B_k) - tol * scale <= 0;
  ``"== 0"``: |sum_k T_k| <= tol * scale. The arms' signals are free of one another: a claim proven here holds
  for every arm state in the box, closed chain or not;
* ``"cancels across arms"``: the sum over the arms vanishes *when the arms hold one payload*, so it is checked on
  the closed chain: arm 1's (q1, qd1) give the payload's pose x = phi_1(q1) and rate xdot = J_1 qd1; arm k >= 2's
  joint angles are ``NEWTON_STEPS`` Newton steps on phi_k(q) = x from the box's q{k}, its rates qd_k = J_k^+
  xdot, and the internal forces f_k = F_k - c_k sum_j F_j (3.11) of free contact wrenches F_k. A companion claim
  ``lyap.region.closes_chain`` checks that those Newton steps close the chain (|phi_k(q_k) - x| <= 1e-9) on the
  same box: where it is falsified, the cancellation's samples there were off the chain;
* ``lyap.region.V_nonnegative``: V = sum_k V_k >= 0, which every Lyapunov argument needs.

Nothing here knows a controller: the claims come from the specification, the geometry from the cooperative
model.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..region import Region, RegionClaim, Signal, envelope
from .spec import Claim, LyapunovSpec, arm_symbols, run_samples

NEWTON_STEPS = 8
ATOL = 1e-12  # identities: an absolute floor for rounding where every term vanishes [W]
CHAIN_TOL = 1e-9  # the closed chain's position residual accepted after the Newton steps [m, rad]
_FLOORS = {"q": 0.05, "qd": 0.05, "qdd": 0.5, "state": 0.1, "f": 1.0, "tau_d": 0.1}
_UNITS = {"q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "state": "(controller state)", "f": "N, N m",
          "tau_d": "N m", "t": "s", "F": "N, N m"}


def _symbols(spec: LyapunovSpec, setup):
    """Per arm (raw symbols, V, terms, bounds), with one shared time symbol."""
    t = ca.SX.sym("t")
    return [arm_symbols(spec, setup, i, ca.SX, t=t)[1:] for i in range(setup.model.m)]


def _function(name: str, outputs, arms, extra=()) -> ca.Function:
    """A Function of the free symbols ``outputs`` depend on (in a fixed order), named after the region's signals;
    ``extra``: further (name, symbol) pairs."""
    named = list(extra)
    for k, (raw, *_) in enumerate(arms, start=1):
        named += [(f"{key}{k}", raw[key]) for key in ("q", "qd", "qdd", "state", "f", "tau_d")]
    named.append(("t", arms[0][0]["t"]))
    keep = [(n, s) for n, s in named if s.numel() and any(ca.depends_on(o, s) for o in outputs)]
    return ca.Function(name, [s for _, s in keep], list(outputs), [n for n, _ in keep],
                       [f"out{j}" for j in range(len(outputs))])


def _pose_error(x, phi):
    """x - phi with the orientation rows (planar psi; spatial roll, pitch, yaw) wrapped to (-pi, pi]."""
    k0 = x.numel()
    angular = (2,) if k0 == 3 else tuple(range(3, k0))
    e = x - phi
    return ca.vertcat(*[ca.atan2(ca.sin(e[r]), ca.cos(e[r])) if r in angular else e[r] for r in range(k0)])


def _kinematics(dm) -> ca.Function:
    """q -> (phi, J_phi) of arm ``dm``: the payload's pose as the arm holds it, and its Jacobian (nominal)."""
    return ca.Function(f"kinematics{dm.index + 1}", [dm.q], [dm.nominal(dm.phi), dm.nominal(dm.J_phi)])


def _newton(dm, q_start, x):
    """``NEWTON_STEPS`` Newton steps on phi(q) = x from ``q_start``; minimum-norm steps J^T (J J^T)^-1 e for
    redundant arms. Returns the last q and the arm's kinematics Function."""
    kin = _kinematics(dm)
    q = q_start
    for _ in range(NEWTON_STEPS):
        phi, J = kin(q)
        e = _pose_error(x, phi)
        q = q + (ca.solve(J, e) if J.shape[0] == J.shape[1] else ca.mtimes(J.T, ca.solve(ca.mtimes(J, J.T), e)))
    return q, kin


def _closed_chain(setup, arms):
    """(substitutions per arm, the chain residual sum_k |phi_k(q_k) - x|^2, the contact wrenches F_k) for the
    closed-chain claims."""
    model = setup.model
    raw1 = arms[0][0]
    x, J1 = _kinematics(model.arms[0])(raw1["q"])
    xdot = ca.mtimes(J1, raw1["qd"])
    Fs = [ca.SX.sym(f"F{k + 1}", model.k0) for k in range(model.m)]
    total = sum(Fs[1:], Fs[0])
    subs, residual = [], 0
    for k, (dm, (raw, *_)) in enumerate(zip(model.arms, arms)):
        c = ca.DM(np.asarray(model.description.load_distribution[k], float))
        f = Fs[k] - ca.mtimes(ca.diag(c), total)                                        # (3.11)
        if k == 0:
            subs.append(([raw["f"]], [f]))
            continue
        q, kin = _newton(dm, raw["q"], x)
        phi, J = kin(q)
        Jp = ca.mtimes(J.T, ca.inv(ca.mtimes(J, J.T)))
        subs.append(([raw["q"], raw["qd"], raw["f"]], [q, ca.mtimes(Jp, xdot), f]))
        residual = residual + ca.sumsqr(_pose_error(x, phi))
    return subs, residual, Fs


def _on_chain(expr, subs):
    for old, new in subs:
        expr = ca.substitute(expr, ca.vertcat(*old), ca.vertcat(*new))
    return expr


def _claim(c: Claim, arms, scale, chain) -> RegionClaim:
    rid = "lyap.region." + c.check_id[len("lyap."):]
    text = c.text or f"{c.term} {c.kind}" + (f" {c.bound}" if c.bound else "")
    total = sum(terms[c.term] for _, _, terms, _ in arms)
    if c.kind == "cancels across arms":
        subs, _, Fs = chain
        res = _on_chain(total, subs)
        sc = _on_chain(sum(ca.fabs(terms[c.term]) for _, _, terms, _ in arms), subs)
        fn = _function(c.check_id[5:], [res, sc], arms, extra=[(f"F{k + 1}", F) for k, F in enumerate(Fs)])
        return RegionClaim(rid, f"{text} (on the closed chain)", "identity", fn, tolerance=c.tolerance, atol=ATOL,
                           expected="holds on the closed chain", along=c.check_id)
    if c.kind == "== 0":
        fn = _function(c.check_id[5:], [total, scale], arms)
        return RegionClaim(rid, text, "identity", fn, tolerance=c.tolerance, atol=ATOL, expected="holds everywhere",
                           along=c.check_id)
    value = total if c.kind == "<= 0" else total - sum(bounds[c.bound] for *_, bounds in arms)
    fn = _function(c.check_id[5:], [value - c.tolerance * scale], arms)
    return RegionClaim(rid, text, "nonpositive", fn, expected="holds everywhere", along=c.check_id)


def spec_region_claims(spec: LyapunovSpec, setup) -> list[RegionClaim]:
    """Every claim of ``spec`` as a region claim (see the module docstring), V >= 0 first."""
    arms = _symbols(spec, setup)
    problems = spec.problems(list(arms[0][2]))
    if problems:
        raise ConfigError("Lyapunov spec:\n" + "\n".join(f"  - {p}" for p in problems))
    scale = sum(ca.fabs(e) for _, _, terms, _ in arms for e in terms.values())
    V = sum(v for _, v, _, _ in arms)
    claims = [RegionClaim("lyap.region.V_nonnegative", "V = sum_i V_i >= 0", "nonpositive",
                          _function("V_nonnegative", [-V], arms), expected="holds everywhere")]
    chain = None
    if any(c.kind == "cancels across arms" for c in spec.claims) and setup.model.m > 1:
        chain = _closed_chain(setup, arms)
        subs, residual, Fs = chain
        claims.append(RegionClaim(
            "lyap.region.closes_chain", f"{NEWTON_STEPS} Newton steps put every arm on arm 1's payload pose "
            f"(|phi_k(q_k) - phi_1(q_1)| <= {CHAIN_TOL:g})", "nonpositive",
            _function("closes_chain", [residual - CHAIN_TOL ** 2], arms), expected="holds everywhere",
            note="the parametrization of the closed chain the cancellation claims are checked on"))
    claims += [_claim(c, arms, scale, chain) for c in spec.claims]
    return claims


def spec_region(spec: LyapunovSpec, setup, res, *, widen: float = 1.5) -> Region:
    """The run's envelope of every free signal, widened by ``widen`` (the contact wrenches F_k: the internal
    forces' envelope widened twice as much)."""
    samples = run_samples(spec, setup, res)
    signals = []
    for k, smp in enumerate(samples, start=1):
        for key in ("q", "qd", "qdd", "state", "f", "tau_d"):
            if smp[key].shape[1]:
                signals.append(Signal(f"{key}{k}", *envelope(smp[key], widen, _FLOORS[key]), _UNITS[key],
                                      angle=key == "q"))
        signals.append(Signal(f"F{k}", *envelope(smp["f"], 2 * widen, 1.0), _UNITS["F"]))
    t_end = float(samples[0]["t"][-1, 0])
    signals.insert(0, Signal("t", (0.0,), (t_end,), _UNITS["t"]))
    return Region(tuple(signals), f"the run's envelope ({t_end:g} s), widened x {widen:g} about its centre")


def spec_region_plan(spec: LyapunovSpec, analysis, *, widen: float = 1.5):
    """The :class:`~coopsym.lyapunov.region.RegionPlan` of ``spec`` on ``analysis``'s run (no residual set: the
    specification states no ultimate bound)."""
    from .region import RegionPlan

    setup = analysis.setup
    return RegionPlan(spec_region(spec, setup, analysis.result, widen=widen), tuple(spec_region_claims(spec, setup)))
