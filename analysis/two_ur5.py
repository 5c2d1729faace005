"""Two UR5 arms carrying a box along a spatial trajectory with the decentralized CAC and the HIC (Sec. 4.3,
Ch. 7) on the rigid-grasp closed chain: the thesis's controllers on real 6-joint robots and a 6-DOF payload.

    .venv/bin/python analysis/two_ur5.py [--out reports/] [--duration 8] [--controllers cac,hic]

The system is ``coopsym/models/data/two_ur5.toml`` (example-robot-data's UR5 URDF twice, a 2 kg box
0.4 x 0.2 x 0.2 m held by its end faces; pose (p, roll, pitch, yaw)). The desired trajectory moves every pose
coordinate from x_s to x_f with x_d = x_f + (x_s - x_f)(2 e^(-t/1 s) - e^(-t/0.5 s)) (the two-exponential
form of (4.26), here starting at rest), 6 cm to 10 cm in position and 0.08 to 0.15 rad in attitude; the payload
starts 1 to 2 cm and 0.03 rad off x_d(0). Before simulating, the path is checked: numeric IK per grasp at 41
points of x_d, every solution checked against Assumption 4.3.1 (``check_nonsingular``), the smallest
sigma_min / sigma_max of J_phi reported. Initial joint angles by numeric IK per grasp.

Writes reports/two_ur5_<controller>.png (pose error, internal wrench error, grasp-constraint drift),
reports/two_ur5.json and reports/TWO_UR5.md (the measured numbers).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from coopsym.io import atomic_write_text
from coopsym.report.figures import plt
from coopsym.runs import SimulationConfig, make_config, ik_for_grasps, setup_run, simulate, with_scenario
from coopsym.symbolic.ik import check_nonsingular, sigma_ratio

SYSTEM = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data" / "two_ur5.toml"


def config(controller: str, duration: float, dt: float) -> SimulationConfig:
    """The run the system file's scenario describes (trajectory, initial pose, IK start, CAC and HIC gains)."""
    return with_scenario(make_config(controller, duration=duration, dt=dt, model=str(SYSTEM)))


def check_path(setup, samples: int = 41, duration: float = 8.0) -> dict:
    """IK per grasp along x_d (continuation from the previous point), Assumption 4.3.1 at every point."""
    worst = math.inf
    model = setup.model
    guesses = [np.asarray(g) for g in setup.scenario.ik_guess]
    for t in np.linspace(0.0, duration, samples):
        qs = ik_for_grasps(model, setup.trajectory(t), guesses)
        for i, (dm, q) in enumerate(zip(model.arms, qs)):
            check_nonsingular(dm.arm, q, arm_label=f"arm {i + 1} at t = {t:.2f} s")
            worst = min(worst, sigma_ratio(dm.arm, q))
        guesses = qs
    return {"points": samples, "min_sigma_ratio_J_analytic": worst}


def run(controller: str, duration: float, dt: float) -> dict:
    t0 = time.perf_counter()
    setup = setup_run(config(controller, duration, dt))
    build = time.perf_counter() - t0
    res = simulate(setup)
    loop = setup.loop
    return {"result": res, "build_s": build - loop.compile_s, "compile_s": loop.compile_s,
            "run_s": res.summary["wall_time_s"], "steps": loop.n_steps}


def figure(res, title: str):
    t = res.time
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 10.0), sharex=True)
    err = res["x_err"]
    for j, lab in enumerate(("x", "y", "z")):
        axes[0].plot(t, err[:, j] * 1e3, label=f"{lab} error [mm]")
    axes[0].set_ylabel("payload position\nerror [mm]")
    for j, lab in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(t, err[:, 3 + j] * 1e3, label=f"{lab} error [mrad]")
    axes[1].set_ylabel("payload attitude\nerror [mrad]")
    for i in range(2):
        f_err = res[f"f_err{i + 1}"]
        axes[2].plot(t, np.linalg.norm(f_err[:, :3], axis=1), label=f"arm {i + 1}: |force error| [N]")
        axes[2].plot(t, np.linalg.norm(f_err[:, 3:], axis=1), "--", label=f"arm {i + 1}: |moment error| [N m]")
    axes[2].set_ylabel("internal wrench error\n[N, N m]")
    axes[2].set_yscale("log")
    g = res["grasp_mismatch"]
    for i in range(2):
        axes[3].semilogy(t, np.maximum(np.linalg.norm(g[:, i, :3], axis=1), 1e-18), label=f"arm {i + 1}: position [m]")
        axes[3].semilogy(t, np.maximum(np.linalg.norm(g[:, i, 3:], axis=1), 1e-18), "--",
                         label=f"arm {i + 1}: attitude [rad]")
    axes[3].set_ylabel("grasp-constraint drift\n|phi_i(q_i) - x0|")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.005, "Beyond the thesis: the layout of its Fig. 4.8 / 7.4 (pose and internal-force errors) for "
             "two UR5s and a 6-DOF payload,\nand the drift of the rigid grasp (Baumgarte 50 rad/s).", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    return fig


def markdown(report: dict) -> str:
    traj = report["trajectory"]
    start = [round(a + b + c, 12) for a, b, _, c, _ in traj]
    final = [a for a, *_ in traj]
    offset = [round(p - s0, 12) for p, s0 in zip(report["initial_pose"], start)]
    lines = ["## Two UR5 arms carrying a box (spatial payload, k0 = 6)", "",
             "System `coopsym/models/data/two_ur5.toml`: two UR5s (example-robot-data URDF) 1.3 m apart, a 2 kg box "
             "0.4 x 0.2 x 0.2 m held by its end faces, pose (p, roll, pitch, yaw) (ZYX Euler angles, singular only "
             "at pitch = +-90 deg). Rigid-grasp closed chain (Baumgarte 50 rad/s), RK4 at 1 kHz, controllers at "
             f"1 kHz, {report['duration']:g} s. Desired trajectory: x_d = x_f + (x_s - x_f)(2 e^(-t) - e^(-2t)), "
             f"x_s = {start}, x_f = {final}; the payload starts {offset} off "
             "x_d(0).", "",
             f"Path check (Assumption 4.3.1): IK per grasp at {report['path']['points']} points of x_d, all "
             f"nonsingular; smallest sigma_min / sigma_max of the arms' J_phi: "
             f"{report['path']['min_sigma_ratio_J_analytic']:.3f}.", "",
             f"Set-up of the first run (system file, both arms' decentralized models, plant, controller, "
             f"loop): {report['setup_s']:.2f} s.", "",
             "| controller | final position error [mm] | final attitude error [mrad] | final internal force error [N] "
             "| final internal moment error [N m] | max grasp drift (pos) [m] | max grasp drift (att) [rad] "
             "| build [s] | C compile [s] | run [s] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in report["runs"].items():
        s = r["summary"]
        lines.append(f"| {name.upper()} | {s['final_position_error'] * 1e3:.3g} | "
                     f"{s['final_orientation_error'] * 1e3:.3g} | {s['final_force_error']:.3g} | "
                     f"{s['final_moment_error']:.3g} | {r['drift_position']:.2g} | {r['drift_attitude']:.2g} | "
                     f"{r['build_s']:.1f} | {r['compile_s']:.1f} | {r['run_s']:.2f} |")
    lines += ["", "CAC gains: gamma = 3 1/s, K_s = diag(60, 60, 30, 6, 6, 3), K_i = diag(200, 200, 200, 20, 20, 20), "
              "Gamma = 2e-3 (payload mass unknown, phi^(0) = 0), squeeze 10 N along each grasp's offset. HIC: the "
              "same CAC part on the half model (D* = D/2, ...) plus per-joint fuzzy systems (5 rules on q_l, 25 on "
              "(q_l, qd_l) per joint; the thesis's full grid would need 5^12 rules), rates 1000 (Gamma^k = 1e-3), "
              "fuzzy part every 4 samples. The internal wrench is in generalized coordinates (force; T^T moment).",
              "", "The HIC tracks (its per-joint fuzzy terms learn what the half model misses, as far as s_i sees "
              "it) but holds an internal wrench error of a few newtons: a torque mismatch that only squeezes the "
              "payload moves nothing, so neither s_i nor the fuzzy laws see it; the CAC's model is exact once the "
              "mass is adapted, so its internal wrench follows f_d.",
              "", "Run time is the one compiled call of the whole loop (plant: KKT through the Schur complement, "
              "4 RK4 stages per sample; both arms' laws). Wall times on this machine (2 shared cores).", ""]
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="reports", help="output folder, created if missing (default reports/)")
    p.add_argument("--duration", type=float, default=8.0)
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--controllers", default="cac,hic")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.controllers.split(",")
    start = time.perf_counter()
    first = setup_run(config(names[0], args.duration, args.dt))
    setup_s = time.perf_counter() - start
    path = check_path(first, duration=args.duration)
    report = {"duration": args.duration, "dt": args.dt, "setup_s": setup_s, "path": path, "runs": {},
              "trajectory": [list(r) for r in first.scenario.trajectory],
              "initial_pose": list(first.scenario.initial_pose)}
    for name in names:
        r = run(name, args.duration, args.dt)
        res = r.pop("result")
        if res.diverged is not None:
            print(f"{name}: diverged at t = {res.diverged['time']:.3f} s", file=sys.stderr)
        g = res["grasp_mismatch"]
        keys = ("final_position_error", "final_orientation_error", "final_force_error", "final_moment_error",
                "max_abs_position_error_last_5s", "settling_time_1mm", "effort_total")
        report["runs"][name] = {**r, "summary": {k: res.summary[k] for k in keys},
                                "diverged": res.diverged is not None,
                                "drift_position": float(np.abs(g[..., :3]).max()),
                                "drift_attitude": float(np.abs(g[..., 3:]).max())}
        fig = figure(res, f"Two UR5s, 2 kg box, {name.upper()} (alpha = 0, rigid grasp)")
        fig.savefig(out / f"two_ur5_{name}.png", dpi=90)
        plt.close(fig)
        print(json.dumps({name: report["runs"][name]}, indent=1, default=float), file=sys.stderr)
    atomic_write_text(out / "two_ur5.json", json.dumps(report, indent=2, default=float) + "\n")
    atomic_write_text(out / "TWO_UR5.md", markdown(report) + "\n")
    print(f"wrote {out / 'TWO_UR5.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
