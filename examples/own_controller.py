"""A controller of one's own, with its own Lyapunov function, through coopsym's public names only.

The controller: a PD + feedforward law on the sliding reference of Sec. 4.3, for arm i

    s = qd - qr_dot,  x~ = x_i - x_d                                         (the reference of (4.13)-(4.16))
    tau = U*(q, qd, qr_dot, qr_ddot) - K_d s - J^T (K_i x~ + f_d)            (U*: the full model's feedforward)

i.e. the CAC of (4.19) with the model known instead of adapted (no state). Its Lyapunov function

    V_i = 1/2 s^T D(q) s + 1/2 x~^T K_i x~

has, along the closed loop D s_dot + (C + F_v) s = tau - U* + J^T f + tau_d,

    dV_i/dt = -s^T (K_d + F_v) s - gamma x~^T K_i x~   (dissipation: <= 0)
              + (J s)^T (f_i - f_d_i)                  (internal force: cancels across the arms)
              + s^T tau_d                              (disturbance: bounded by |s| |tau_d|)

coopsym derives dV/dt itself (chain rule through the plant) and checks that these three terms sum to it, and
each claim, along the run.

    python examples/own_controller.py --json            # 10 s on the thesis pair, its claims, a 4-run study
    python examples/own_controller.py --region --json   # ... and each claim over the run's envelope x 1.5
    coopsym simulate --controller examples/own_controller.py:SPEC --duration 2 --out run.npz
    coopsym lyapunov --controller examples/own_controller.py:SPEC --duration 5
"""
from __future__ import annotations

import argparse
import json
import tempfile
from dataclasses import dataclass

import casadi as ca
import numpy as np

import coopsym


@dataclass(frozen=True)
class PDFFGains:
    """gamma [1/s] of the sliding surface, K_d (N m s/rad) and K_i (N/m, N/m, N m/rad) diagonals, squeeze [N]."""

    gamma: float = 2.0
    K_d: tuple[float, ...] = (20.0, 20.0, 5.0)
    K_i: tuple[float, ...] = (100.0, 100.0, 10.0)
    squeeze: float = 10.0


def arm_law(ctx: coopsym.ControllerContext, i: int) -> coopsym.ArmLaw:
    """Arm i's law (q, qd, t, state) -> (tau, state_next, log); no state."""
    g = ctx.arm_gains[i]
    n = ctx.model.arms[i].dof
    q, qd, t = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("t")
    state = ca.SX.sym("state", 0)
    x_err, s, qr_dot, qr_ddot, coupling, f_d = ctx.sliding_reference(i, g.gamma, g.K_i, g.squeeze)(q, qd, t)
    U = ctx.reference_torque(i)(q, qd, qr_dot, qr_ddot)
    tau = U - ca.mtimes(ca.diag(ca.SX(list(g.K_d))), s) - coupling
    law = ca.Function(f"pdff_arm{i + 1}", [q, qd, t, state], [tau, state, ca.vertcat(x_err, s, f_d)],
                      ["q", "qd", "t", "state"], ["tau", "state_next", "log"])
    k0 = ctx.model.arms[i].payload.k0
    return coopsym.ArmLaw(law, (("x_err_view", k0, "m, m, rad"), ("s", n, "rad/s"), ("f_d", k0, "N, N, N m")),
                          np.zeros(0))


def V(arm):
    K_i = ca.diag(ca.DM(list(arm.gains.K_i)))
    s, x = arm.log["s"], arm.log["x_err_view"]
    return 0.5 * ca.mtimes([s.T, arm.D, s]) + 0.5 * ca.mtimes([x.T, K_i, x])


def terms(arm):
    g = arm.gains
    K_d, K_i = ca.diag(ca.DM(list(g.K_d))), ca.diag(ca.DM(list(g.K_i)))
    s, x, f_d = arm.log["s"], arm.log["x_err_view"], arm.log["f_d"]
    return {"dissipation": -ca.mtimes([s.T, K_d + arm.F_v, s]) - g.gamma * ca.mtimes([x.T, K_i, x]),
            "internal_force": ca.dot(ca.mtimes(arm.J, s), arm.f - f_d),
            "disturbance": ca.dot(s, arm.tau_d)}


def bounds(arm):
    return {"s_times_tau_d": ca.norm_2(arm.log["s"]) * ca.norm_2(arm.tau_d)}


LYAPUNOV = coopsym.LyapunovSpec(
    V=V, terms=terms, bounds=bounds, theorem="PD + feedforward Lyapunov function (V = sum 1/2 s^T D s + 1/2 x~^T K_i x~)",
    terms_sum_tolerance=1e-6,
    claims=(coopsym.Claim("dissipation", "<= 0", tolerance=1e-9, text="the dissipation never adds energy"),
            coopsym.Claim("internal_force", "cancels across arms", tolerance=1e-6,
                          text="the internal-force powers cancel (equal gammas)"),
            coopsym.Claim("disturbance", "bounded by", bound="s_times_tau_d", tolerance=1e-9,
                          text="|s^T tau_d| <= |s| |tau_d|")))

SPEC = coopsym.register_controller(coopsym.ControllerSpec(
    "pdff", PDFFGains, PDFFGains(), arm_law=arm_law, signals=("x_err_view", "s", "f_d"), lyapunov=LYAPUNOV,
    description="PD + feedforward on the sliding reference (examples/own_controller.py)",
    set_gamma=lambda g, v: PDFFGains(v, g.K_d, g.K_i, g.squeeze)), replace=True)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--region", action="store_true",
                        help="also check each claim over the run's envelope x 1.5 (region_checks: id -> verdict)")
    args = parser.parse_args(argv)

    config = coopsym.config("pdff", duration=args.duration)
    analysis = coopsym.analyse(config)  # simulate, derive dV/dt, check the split and every claim
    report = analysis.report
    study = coopsym.study_from_dict({
        "study": {"name": "pdff_alpha", "controllers": ["pdff"], "metrics": ["effort_total", "lyap.nonincreasing"]},
        "base": {"duration": 2.0},
        "parameters": {"alpha": {"values": [0.0, 0.5, 1.0, 1.5]}}})
    with tempfile.TemporaryDirectory() as out:
        outcome = coopsym.run_study(study, out, processes=1, progress=False)
        rows = [{k: r[k] for k in ("id", "alpha", "status", "final_position_error", "lyap.nonincreasing")}
                for r in outcome.rows]
    out = {"controller": config.controller,
           "final_position_error": analysis.result.summary["final_position_error"],
           "terms_sum_residual": report["lyap.terms_sum"].max_residual,
           "claims": {c.id: c.passed for c in report.checks},
           "study_rows": rows}
    if args.region:  # each claim over a region, not one run (the cancellation on the closed chain)
        regional = coopsym.region_analysis(analysis, samples=20_000)
        out["region_checks"] = {c.id: c.verdict for c in regional.checks}
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        print(report.table())
        print(f"study: {len(rows)} runs, statuses {[r['status'] for r in rows]}")
        if args.region:
            print(regional.table())
    return out


if __name__ == "__main__":
    main()
