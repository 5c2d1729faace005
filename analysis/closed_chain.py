"""The closed chain with the CAC (Sec. 4.3): the thesis's two CAC experiments, the compliant grasp's effect on
the steady state, and the compliant plant's convergence to the rigid one as the grasp stiffens.

    .venv/bin/python analysis/closed_chain.py [--out reports/] [--quick]

Writes reports/CLOSED_CHAIN.md, reports/closed_chain.json and the figures it shows.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

if __name__ == "__main__":  # importing coopsym (CasADi, matplotlib) takes seconds: say so first
    print("analysis/closed_chain.py: importing coopsym", file=sys.stderr, flush=True)

import numpy as np

from coopsym import __version__
from coopsym.errors import SimulationDiverged
from coopsym.runs import SimulationConfig, make_config, simulate, thesis_compliance
from coopsym.thesis.gains import THESIS_CAC_GAINS
from coopsym.io import atomic_write_text
from coopsym.progress import Stage
from coopsym.thesis.claims import convergence_row, margin_text, neither_row, verdict
from coopsym.report.figures import plt, report_style, save_png, simulation_figure
from coopsym.thesis.verdicts import judge

KEYS = ("final_position_error", "final_orientation_error", "final_force_error", "max_abs_position_error_last_5s",
        "max_abs_force_error_last_5s", "effort_total", "constraint_drift_max", "wall_time_s")


RUNS = 8
"""The simulations main() makes (the progress count)."""


def run(config: SimulationConfig, stage: Stage, what: str):
    stage.start(what)
    try:
        return _run(config)
    finally:
        stage.advance(what)


def _run(config: SimulationConfig):
    try:
        return simulate(config), None
    except SimulationDiverged as err:
        return err.result, err.time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="reports", help="output folder (default reports/)")
    parser.add_argument("--quick", action="store_true", help="10 s runs instead of 30 s (says so in the report)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    duration = 10.0 if args.quick else 30.0
    data: dict = {"duration_s": duration, "gains": THESIS_CAC_GAINS.__dict__}
    with report_style(), Stage("closed-chain runs", RUNS, prefix="analysis/closed_chain.py") as stage:
        simulate_all(data, duration, out, stage)
    atomic_write_text(out / "closed_chain.json", json.dumps(data, indent=2) + "\n")
    atomic_write_text(out / "CLOSED_CHAIN.md", markdown(data, args.quick))
    print(f"wrote {out / 'CLOSED_CHAIN.md'}", file=sys.stderr)
    return 0


def simulate_all(data: dict, duration: float, out: Path, stage: Stage) -> None:
    runs = {}
    for alpha in (0.0, 1.0):
        res, _ = run(make_config(alpha=alpha, duration=duration), stage, f"CAC alpha = {alpha:g}")
        runs[alpha] = res
        fig = simulation_figure(res, title=f"CAC, alpha = {alpha:g}, rigid grasp (cf. Fig. 4.8-4.11)")
        save_png(fig, out / f"cac_alpha{alpha:g}.png", dpi=110)
        data[f"cac_alpha{alpha:g}"] = {k: res.summary[k] for k in KEYS} | {"criterion": judge(res)}
        print(f"CAC alpha={alpha:g}: " + ", ".join(f"{k}={res.summary[k]:.3g}" for k in KEYS), file=sys.stderr)

    # Late bumps in the rigid run's force error: joint velocities crossing zero under sign(qd) Coulomb friction?
    res0 = runs[0.0]
    crossings = []
    for i in (1, 2):
        qd = res0[f"qd{i}"]
        for j in range(qd.shape[1]):
            idx = np.flatnonzero(np.diff(np.sign(qd[:, j])) != 0)
            crossings += [(i, j + 1, float(res0.time[k])) for k in idx if res0.time[k] > 5.0]
    bare, _ = run(make_config(alpha=0.0, duration=duration, friction=False), stage, "CAC without friction")
    late = res0.time > 5.0
    data["coulomb_note"] = {
        "velocity_sign_changes_after_5s": crossings,
        "max_force_error_after_5s_N": float(np.abs(res0["f_err1"][late, :2]).max()),
        "max_force_error_after_5s_without_friction_N": float(np.abs(bare["f_err1"][late, :2]).max()),
    }

    compliant, t_div = run(make_config(grasp="compliant", duration=duration), stage, "CAC, compliant grasp")
    data["compliant_kc300"] = {k: compliant.summary.get(k) for k in KEYS} | {"diverged_at": t_div,
                                                                             "criterion": judge(compliant)}
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.5), sharex=True)
    for res, lab in ((runs[0.0], "rigid grasp"), (compliant, "compliant grasp, k_c = 300 N/m")):
        axes[0].plot(res.time, np.linalg.norm(res["x_err"][:, :2], axis=1), label=lab)
        axes[1].plot(res.time, np.linalg.norm(res["f_err1"][:, :2], axis=1), label=lab)
    axes[0].set_ylabel("|position error| [m]")
    axes[1].set_ylabel("|internal force error|, arm 1 [N]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("CAC, alpha = 0: rigid vs compliant grasp (k_c of Table 3.1)", fontsize=10)
    fig.tight_layout()
    save_png(fig, out / "cac_compliant_vs_rigid.png", dpi=110)

    conv_T = 3.0
    rigid_short, _ = run(make_config(duration=conv_T), stage, f"rigid, {conv_T:g} s")
    convergence = []
    for k_c in (1e3, 1e4, 1e5):
        res, t_div = run(make_config(grasp="compliant", k_c=k_c, duration=conv_T, substeps=4), stage,
                         f"compliant, k_c = {k_c:g} N/m")
        n = min(res.steps, rigid_short.steps)
        diff = float(np.abs(res["x"][:n, :2] - rigid_short["x"][:n, :2]).max())
        convergence.append({"k_c": k_c, "max_position_difference_m": diff, "diverged_at": t_div})
        print(f"k_c={k_c:g}: max |x_compliant - x_rigid| = {diff:.3g} m", file=sys.stderr)
    data["compliant_convergence"] = convergence


def markdown(data: dict, quick: bool) -> str:
    g = data["gains"]
    c0, c1, cc = data["cac_alpha0"], data["cac_alpha1"], data["compliant_kc300"]
    comp = thesis_compliance()

    def row(name, d):
        j = d["criterion"]
        return (f"| {name} | {j['position']:.3g} | {j['orientation']:.3g} | {j['force']:.3g} | {j['moment']:.3g} | "
                f"{d['effort_total']:.1f} | {d['constraint_drift_max']:.2g} | {d['wall_time_s']:.3f} |")

    claims = [convergence_row("cac_alpha0", "CAC, alpha = 0: position/orientation and internal-force errors -> 0",
                              c0["criterion"]),
              neither_row("cac_alpha1", "CAC, alpha = 1: neither the position nor the force error converges",
                          c1["criterion"])]

    lines = [
        "# The closed chain and the CAC (Sec. 4.3)",
        "",
        f"Generated by `analysis/closed_chain.py` (coopsym {__version__})."
        + (" **Quick mode: 10 s runs instead of 30 s.**" if quick else ""),
        "",
        "The plant is the two thesis arms and the payload as one constrained multibody system (rigid grasp: the",
        "constraint wrenches solved exactly at every evaluation, Baumgarte-stabilized), the CAC runs at 1 kHz with",
        "zero-order hold, and each run is one call of a compiled loop.",
        "",
        f"CAC gains (the thesis gives none): gamma = {g['gamma']} 1/s, K_s = diag{tuple(g['K_s'])}, "
        f"K_i = diag{tuple(g['K_i'])}, Gamma = {g['Gamma'][0]:g}, f_d squeeze {g['squeeze']} N; only the payload "
        f"mass is unknown (so its inertia too), phi^(0) = 0.",
        "",
        f"| run ({data['duration_s']:g} s) | max position error, last 5 s [m] | max orientation error, last 5 s "
        f"[rad] | max internal-force error, last 5 s [N] | max internal-moment error, last 5 s [N m] | effort beta "
        f"[N^2 m^2 s] | max grasp drift | wall time [s] |",
        "|---|---|---|---|---|---|---|---|",
        row("CAC, alpha = 0, rigid", c0),
        row("CAC, alpha = 1, rigid", c1),
        row("CAC, alpha = 0, compliant k_c = 300 N/m", cc),
        "",
        "## What the thesis claims, and what we measured",
        "",
        "The criterion and the verdicts of REPORT.md's claims table (`coopsym.thesis.verdicts`, `coopsym.thesis.claims`): "
        "the errors are the maxima over the last 5 s, each against its line.",
        "",
        "| thesis says (Fig. 4.8-4.11) | we measured | measure and line (deciding part) | margin | holds? |",
        "|---|---|---|---|---|",
        *[f"| {r['claim']} | {r['measured']} | {r['deciding']} | {margin_text(r)} | {verdict(r)} |" for r in claims],
        "",
        "![CAC alpha = 0](cac_alpha0.png)",
        "",
        "*CAC at alpha = 0 on the rigid plant: payload pose errors, internal-force errors (f_i - f_d_i), joint "
        "torques (cf. Fig. 4.8-4.9).*",
        "",
        coulomb_text(data["coulomb_note"]),
        "",
        "![CAC alpha = 1](cac_alpha1.png)",
        "",
        "*CAC at alpha = 1 (disturbances (3.16)-(3.17)): the errors settle to a non-zero band (cf. Fig. 4.10-4.11).*",
        "",
        "## The grasp stiffness k_c",
        "",
        "Table 3.1's k_c = 300 N/m, read as a compliant grasp: each end effector is tied to the payload by a "
        f"spring-damper on the pose mismatch, k_c on (x, y), k_r = k_c (d/2)^2 = {comp.k_r:.3g} N m/rad on psi, "
        f"damping b_c = {comp.b_c:.3g} N s/m, b_r = {comp.b_r:.3g} N m s/rad (damping ratio 1 against half the "
        "payload). The CAC's goals then conflict (THESIS.md §7): each arm regulates the payload pose it sees "
        "through its own kinematics, phi_i(q_i), and the squeeze f_d needs a spring deflection of |f_d| / k_c = "
        f"{10.0 / 300.0 * 1000:.0f} mm, so the arms' views and the real payload cannot all sit at x_d.",
        "",
        f"Compliant, alpha = 0: max position error over the last 5 s {cc['max_abs_position_error_last_5s']:.3g} m "
        f"(rigid: {c0['max_abs_position_error_last_5s']:.2g} m), internal-force error "
        f"{cc['max_abs_force_error_last_5s']:.3g} N (rigid: {c0['max_abs_force_error_last_5s']:.2g} N)"
        + (f"; the run diverged at t = {cc['diverged_at']:.3f} s." if cc.get("diverged_at") else "."),
        "",
        "![compliant vs rigid](cac_compliant_vs_rigid.png)",
        "",
        "As the grasp stiffens the compliant plant converges to the rigid one (CAC, alpha = 0, 3 s, RK4 with 4 "
        "substeps per 1 ms sample):",
        "",
        "| k_c [N/m] | max over the run of \\|x_compliant - x_rigid\\| [m] |",
        "|---|---|",
    ]
    for c in data["compliant_convergence"]:
        note = f" (diverged at t = {c['diverged_at']:.3f} s)" if c["diverged_at"] else ""
        lines.append(f"| {c['k_c']:g} | {c['max_position_difference_m']:.3g}{note} |")
    lines += [
        "",
        "## The decentralized model's notation",
        "",
        "The thesis writes C_i = Q_i + c_i (Mdot_0(q_i) + Q_0(q_i, qd_i)). The form that makes the property (3.13) "
        "hold is Mdot_0(q_i) = J^T M0 Jdot (not the full time derivative of J^T M0 J), and the term that (3.13) "
        "must remove from Ddot_i is cdot_i J^T M0 J, where the thesis prints cdot_i Q_0(q_i, qd_i); the two agree "
        "only when c_i is constant (as in every experiment of the thesis). `coopsym check thesis` measures both "
        "(`coop.mdot0_notation`, `coop.skew`, `coop.skew.printed_form`).",
        "",
    ]
    return "\n".join(lines)


def coulomb_text(note: dict) -> str:
    times = ", ".join(f"arm {i} joint {j} at {t:.2f} s" for i, j, t in note["velocity_sign_changes_after_5s"])
    return (f"After the transient, the internal-force error shows short bumps (max "
            f"{note['max_force_error_after_5s_N']:.2g} N after 5 s). They coincide with joint velocities changing "
            f"sign ({times or 'none'}), where the Coulomb term VS sign(qd) switches. Without friction the same run "
            f"stays below {note['max_force_error_after_5s_without_friction_N']:.2g} N.")


if __name__ == "__main__":
    sys.exit(main())
