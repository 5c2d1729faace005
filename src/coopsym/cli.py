"""The ``coopsym`` command line.

    coopsym audit thesis [--json] [--out DIR]      compare the thesis's printed model with the derivation
    coopsym check MODEL [--json]                    property checks of an arm (MODEL: 'thesis', .toml or .urdf)
    coopsym derive MODEL [--json] [--c-source DIR]  derive an arm: parameters, base parameters, generated C
    coopsym lyapunov --controller cac --alpha A [--json]  Lyapunov terms along a run, checked
    coopsym simulate [--controller fl|cac|afc|hic|none] [--alpha A] [--duration T] [--out run.npz] [--json] ...
    coopsym study STUDY.toml [--out DIR] [--jobs N] [--scheduler tcp://HOST:PORT] [--fresh] [--save-runs]

Errors in the input are reported in one message, with exit status 2 and no traceback.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .errors import ConfigError, CoopsymError
from .io import atomic_write

BUILTIN_MODELS = ("thesis",)


def _load_model(spec: str):
    from .models import thesis
    from .models.files import load_arm

    if spec == "thesis":
        return thesis.thesis_arm(1)
    if spec.lower().endswith(".urdf"):  # untrusted XML: hardened parser, names sanitized, chain chosen automatically
        from .models.urdf import load_urdf

        return load_urdf(spec)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_arm(spec)
    raise CoopsymError(f"unknown model {spec!r}: expected one of {', '.join(BUILTIN_MODELS)} or a path to a "
                       f".toml or .urdf model file")


def _cmd_audit(args: argparse.Namespace) -> int:
    from .io import atomic_write_text
    from .models.audit import audit_thesis
    from .report.figures import thesis_configuration_figure
    from .report.markdown import audit_markdown

    report = audit_thesis(samples=args.samples, seed=args.seed)
    if args.out:
        out = Path(args.out)
        atomic_write_text(out / "audit.json", report.to_json(indent=2) + "\n")
        atomic_write_text(out / "AUDIT.md", audit_markdown(report))
        _save_figure(thesis_configuration_figure(report.meta["initial_configuration"]),
                     out / "thesis_configuration.png")
        print(f"wrote {out / 'AUDIT.md'}, {out / 'audit.json'} and {out / 'thesis_configuration.png'}",
              file=sys.stderr)
    print(report.to_json(indent=2) if args.json else report.table())
    return 0


def _save_figure(fig, path: Path) -> None:
    """Save atomically (:func:`coopsym.io.atomic_write`) and close the figure."""
    import matplotlib.pyplot as plt

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120))
    finally:
        plt.close(fig)


def _cmd_check(args: argparse.Namespace) -> int:
    from .checks import arm_checks
    from .symbolic.lagrange import derive_arm

    if args.model.endswith(".toml"):
        from .models.system_file import is_system_file

        if is_system_file(args.model):
            return _check_system(args)
    model = derive_arm(_load_model(args.model))
    report = arm_checks(model, samples=args.samples, seed=args.seed)
    if args.model != "thesis":
        print(report.to_json(indent=2) if args.json else report.table())
        return 0 if report.all_passed else 1
    # The thesis: arm 1's checks and the cooperative system's, in one report; a '*.printed_form' failure is a
    # finding about the thesis's text and leaves the exit status at 0.
    from .checks import CheckReport
    from .coop_checks import cooperative_checks, required_checks_passed
    from .models.thesis import thesis_system
    from .symbolic.cooperative import derive_cooperative

    coop = cooperative_checks(derive_cooperative(thesis_system()), samples=args.samples, seed=args.seed)
    report = CheckReport(f"{report.title}; {coop.title}", report.checks + coop.checks,
                         {"arm": report.meta, "cooperative": coop.meta})
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if required_checks_passed(report) else 1


def _check_system(args: argparse.Namespace) -> int:
    """A cooperative system file: every arm's checks (ids arm1.*, arm2.*, ...) and the cooperative ones."""
    from .checks import CheckReport, arm_checks
    from .coop_checks import cooperative_checks, required_checks_passed
    from .models.system_file import load_system
    from .symbolic.cooperative import derive_cooperative

    model = derive_cooperative(load_system(args.model))
    checks, meta = (), {}
    for i, dm in enumerate(model.arms):
        rep = arm_checks(dm.arm, samples=args.samples, seed=args.seed, prefix=f"arm{i + 1}")
        checks += rep.checks
        meta[f"arm{i + 1}"] = rep.meta
    coop = cooperative_checks(model, samples=args.samples, seed=args.seed)
    report = CheckReport(f"checks of the {model.m}-arm system {args.model}", checks + coop.checks,
                         {**meta, "cooperative": coop.meta})
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if required_checks_passed(report) else 1


def _cmd_derive(args: argparse.Namespace) -> int:
    import time

    from .codegen import generate_source
    from .io import atomic_write_text
    from .symbolic.lagrange import derive_arm
    from .symbolic.regressor import base_parameters

    start = time.perf_counter()
    model = derive_arm(_load_model(args.model), inertial=args.inertial)
    derive_s = time.perf_counter() - start
    bp = base_parameters(model)
    summary = {
        "model": model.name,
        "dof": model.dof,
        "inertial": model.inertial,
        "pose": model.pose_kind,
        "derive_s": derive_s,
        "parameters": model.params.as_dict(),
        "base_parameters": {"rank": bp.rank, "regrouping": bp.regrouping(), "no_effect": list(bp.no_effect)},
    }
    if args.c_source:
        names = ("fk", "jacobian", "jacobian_dot", "mass_matrix", "coriolis", "gravity", "inverse_dynamics")
        written = []
        for name in names:
            fn = model.function(name)
            written.append(str(atomic_write_text(Path(args.c_source) / f"{fn.name()}.c", generate_source(fn))))
        summary["c_source"] = written
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{model.name}: {model.dof} DOF, {model.pose_kind} pose, derived in {derive_s * 1e3:.1f} ms")
        print(f"parameters ({model.inertial}): " + ", ".join(f"{k}={v:g}" for k, v in summary["parameters"].items()))
        print(f"base parameters (rank {bp.rank}):")
        for line in bp.regrouping():
            print(f"  {line}")
        if bp.no_effect:
            print(f"no effect on the dynamics: {', '.join(bp.no_effect)}")
        for path in summary.get("c_source", []):
            print(f"wrote {path}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .errors import SimulationDiverged
    from .runs import make_config, simulate, with_gains, with_scenario

    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt,
                         substeps=args.substeps, grasp=args.plant, friction=not args.no_friction,
                         start="moving" if args.controller == "none" else "thesis", k_c=args.k_c,
                         adapt=not args.frozen, backend=args.backend, fl_model_scale=args.fl_model_scale,
                         arm_gamma=tuple(_parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None,
                         model=args.model)
    config = with_scenario(config)
    if args.gain:
        config = with_gains(config, dict(_split_assignment(a) for a in args.gain))
    status = 0
    try:
        result = simulate(config)
    except SimulationDiverged as err:
        result, status = err.result, 3
        print(f"coopsym: {err}", file=sys.stderr)
    if args.out:
        npz, side = result.save(args.out)
        print(f"wrote {npz} and {side}", file=sys.stderr)
    if args.plot:
        from .report.figures import simulation_figure

        _save_figure(simulation_figure(result), Path(args.plot))
        print(f"wrote {args.plot}", file=sys.stderr)
    summary = dict(result.summary, diverged=result.diverged and {k: v for k, v in result.diverged.items()
                                                                    if k != "last_state"})
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            print(f"{key:34s} {value}")
    return status


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments import reproduce

    only = [x.strip() for x in args.only.split(",")] if args.only else None
    reproduce(args.out, quick=args.quick, processes=args.jobs, progress=not args.no_progress, only=only)
    return 0


def _parse_range(text: str, option: str = "--alpha") -> list[float]:
    """'0:2.5:0.1' -> [0, 0.1, ..., 2.5]; '0,1,2' -> [0, 1, 2]."""

    try:
        if ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            if step <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / step))
            return [round(a + k * step, 12) for k in range(n + 1)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{option}: expected START:STOP:STEP (e.g. 0:2.5:0.1) or a comma list, got {text!r}") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    import csv
    import io

    from .experiments import sweep_jobs
    from .runs import CONTROLLERS, run_many
    from .io import atomic_write_text
    from .report.figures import plt
    from .report.reproduce import _sweep_figure

    controllers = [c.strip() for c in args.controller.split(",") if c.strip()]
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad:
        raise ConfigError(f"--controller: unknown {', '.join(bad)}; valid: {', '.join(CONTROLLERS)}")
    alphas = _parse_range(args.alpha)
    jobs = sweep_jobs(controllers, alphas, duration=args.duration)
    out = Path(args.out)
    res = run_many(jobs, str(out / "runs"), processes=args.jobs, progress=not args.no_progress)
    buf = io.StringIO()
    keys = ("final_position_error", "final_force_error", "max_abs_position_error_last_5s",
            "max_abs_force_error_last_5s", "effort_total", "wall_time_s")
    writer = csv.writer(buf)
    writer.writerow(["controller", "alpha", *keys, "diverged_at"])
    rows = []
    for cfg, name in jobs:
        summary, diverged = res[name]
        writer.writerow([cfg.controller, cfg.alpha, *[summary.get(k) for k in keys],
                         diverged["time"] if diverged else ""])
        rows.append((cfg.controller, cfg.alpha, summary, diverged))
    atomic_write_text(out / "sweep.csv", buf.getvalue())
    fig = _sweep_figure(rows)
    _save_figure(fig, out / "sweep.png")
    plt.close("all")
    print(f"wrote {out / 'sweep.csv'} and {out / 'sweep.png'}", file=sys.stderr)
    return 0


def _cmd_lyapunov(args: argparse.Namespace) -> int:
    from .runs import make_config, with_gains, with_scenario
    from .lyapunov import analyse
    from .report.figures import lyapunov_figure

    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt, model=args.model,
                         arm_gamma=tuple(_parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None)
    config = with_scenario(config)
    assignments = dict(_split_assignment(a) for a in (args.gain or []))
    if args.labels is not None:
        if args.controller == "cac":
            raise ConfigError("--labels: the CAC has no fuzzy systems (use --controller afc or hic)")
        assignments["labels"] = str(args.labels)
    if assignments:
        config = with_gains(config, assignments)
    problems = config.problems()
    if problems:
        raise ConfigError("invalid configuration:\n" + "\n".join(f"  - {p}" for p in problems))
    if args.controller != "cac":
        print(f"coopsym: {args.controller.upper()}: a run to fit Theta*, then a monitored run that carries it",
              file=sys.stderr)
    analysis = analyse(config, n_fit=args.n_fit)
    if analysis.result.diverged is not None:
        print(f"coopsym: the run diverged at t = {analysis.result.diverged['time']:.4f} s; analysing the partial run",
              file=sys.stderr)
    out = Path(args.out)
    stem = f"lyapunov_{args.controller}_alpha{args.alpha:g}"
    figure = out / f"{stem}.png"
    _save_figure(lyapunov_figure(analysis.terms, title=f"{args.controller.upper()}, alpha = {args.alpha:g}: V, "
                                                     f"dV/dt terms and eps_i"), figure)
    from .io import atomic_write_text

    atomic_write_text(out / f"{stem}.json", analysis.report.to_json(indent=2))
    print(f"wrote {figure} and {out / (stem + '.json')}", file=sys.stderr)
    print(analysis.report.to_json(indent=2) if args.json else analysis.report.table())
    return 0


def _split_assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise ConfigError(f"--gain {text!r}: expected NAME=VALUE, e.g. K_s=30,30,5")
    name, value = text.split("=", 1)
    return name.strip(), value.strip()


def _run_options(p: argparse.ArgumentParser) -> None:
    """The options that say which run to make, shared by simulate and lyapunov."""
    p.add_argument("--model", metavar="SYSTEM.toml",
                   help="a cooperative-system file instead of the thesis's system (its [system.scenario] gives the "
                        "trajectory, initial pose and gains, else the thesis's; joint angles by IK per grasp)")
    p.add_argument("--alpha", type=float, default=0.0, help="disturbance amplitude alpha of (3.16)-(3.17)")
    p.add_argument("--duration", type=float, default=30.0, help="simulated time [s] (default 30)")
    p.add_argument("--dt", type=float, default=1e-3, help="controller sample period [s] (default 0.001)")
    p.add_argument("--arm-gamma", metavar="G1,G2", help="a gamma per arm (unequal gammas break the theorems' "
                                                        "cancellation: allowed, with a warning)")
    p.add_argument("--gain", action="append", metavar="NAME=VALUE",
                   help="change a gain of the chosen controller, e.g. --gain K_s=30,30,5 --gain gamma=3 "
                        "(HIC: cac.K_s=... for its CAC part, afc_every=1; AFC/HIC: labels=3); repeatable")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--samples", type=int, default=20, help="random states per numeric check (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")


def _parallel(p: argparse.ArgumentParser) -> None:
    """Options of the commands that run many simulations over local processes."""
    p.add_argument("--jobs", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopsym",
        description="Symbolic models, compiled simulation and proof-term checks for cooperative manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"coopsym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("audit", help="compare what the thesis printed with the model derived from physics",
                       description="Audit the thesis's printed model (Sec. 3.5) against the derivation. Each "
                                   "finding is a check with a stable id; exit status 0 when the audit ran.")
    p.add_argument("target", choices=BUILTIN_MODELS, help="what to audit")
    p.add_argument("--out", metavar="DIR", help="also write DIR/AUDIT.md and DIR/audit.json")
    _common(p)
    p.set_defaults(func=_cmd_audit)

    p = sub.add_parser("check", help="property checks of an arm (M SPD, skew symmetry, Y phi, Jacobians)",
                       description="Derive an arm and run its property checks at seeded random states. Exit "
                                   "status 1 if a check fails.")
    p.add_argument("model", help="'thesis', or a path to a .toml arm file, a .toml cooperative-system file "
                                 "([system] table) or a .urdf robot")
    _common(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("derive", help="derive an arm: parameters, base parameters, generated C",
                       description="Derive an arm's kinematics and dynamics and summarize them.")
    p.add_argument("model", help="'thesis', or a path to a .toml model file or a .urdf robot")
    p.add_argument("--inertial", choices=("physical", "barycentric"), default="physical",
                   help="inertial parameterization (default physical)")
    p.add_argument("--c-source", metavar="DIR", help="write the generated C of the main functions to DIR")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_derive)

    p = sub.add_parser("simulate", help="simulate the thesis system (closed chain, compiled loop)",
                       description="Simulate the two thesis arms (or the system of --model) carrying the payload "
                                   "along the desired trajectory of Sec. 3.5 (or the file's scenario), in one compiled "
                                   "call. Prints the summary; exit status 3 "
                                   "if the run diverged (the partial result is still saved).")
    p.add_argument("--controller", choices=("fl", "cac", "afc", "hic", "none"), default="cac",
                   help="fl (Sec. 4.2), cac (Sec. 4.3), afc (Ch. 6), hic (Ch. 7), or none (zero torque, chain "
                        "started moving: the plant's sanity check)")
    _run_options(p)
    p.add_argument("--fl-model-scale", type=float, default=1.0,
                   help="FL's model D^, C^, G^ = scale x nominal (experiment 2 of Sec. 4.2: 1.01)")
    p.add_argument("--substeps", type=int, default=1, help="RK4 steps of the plant per sample (default 1)")
    p.add_argument("--plant", choices=("rigid", "compliant"), default="rigid", help="grasp model (default rigid)")
    p.add_argument("--k-c", dest="k_c", type=float, default=300.0, help="compliant grasp stiffness [N/m]")
    p.add_argument("--no-friction", action="store_true", help="remove the arms' viscous and Coulomb friction")
    p.add_argument("--frozen", action="store_true", help="freeze the adaptation at phi^(0) (ablation)")
    p.add_argument("--backend", choices=("c", "vm"), default="c", help="compiled C (default) or the CasADi VM")
    p.add_argument("--out", metavar="RUN.npz", help="save the result (.npz plus a .json sidecar)")
    p.add_argument("--plot", metavar="FIG.png", help="plot pose errors, internal-force errors and torques")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("reproduce", help="run every experiment of the thesis and write reports/REPORT.md",
                       description="Run (or load from the cache under OUT/runs) every experiment of Chapters 4, 6 "
                                   "and 7, the ablations and the compliant repeats, and write OUT/REPORT.md with "
                                   "figures, the effort tables beside the thesis's, rule counts and CPU times.")
    p.add_argument("--out", default="reports", help="output folder (default reports/)")
    p.add_argument("--quick", action="store_true", help="5 s runs and a 3-point sweep (says so in the report)")
    p.add_argument("--only", metavar="ID,...", help="run only these experiments (ids as in the report's Runs table) "
                                                    "and skip the report")
    _parallel(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("lyapunov", help="the Lyapunov function's derivative terms along a run, checked",
                       description="Simulate, evaluate V and each term of its derivative along the trajectory "
                                   "(CAC: the analogue of Theorem 4.3.1; AFC: Theorem 6.4.1, (6.17); HIC: Theorem "
                                   "7.4.1, (7.32)-(7.34)) and check each proof step: derivative consistency, "
                                   "cancellation of the internal-force terms, vanishing adaptation terms, the "
                                   "neglected term eps_i, non-increase of V (with the term responsible for any "
                                   "rise), the gain condition and skew symmetry along the run. For the AFC and HIC "
                                   "Theta* is fitted along a first run and carried by a second, monitored one. "
                                   "Writes a plot and the JSON report to OUT.")
    p.add_argument("--controller", choices=("cac", "afc", "hic"), default="cac", help="the controller (default cac)")
    _run_options(p)
    p.add_argument("--labels", type=int, choices=(1, 2, 3, 5),
                   help="AFC/HIC: fuzzy labels per input (5: the thesis; 3, 2: coarser; 1: every fuzzy system a "
                        "constant, the coarsest partition)")
    p.add_argument("--n-fit", type=int, default=1500, help="AFC/HIC: samples the Theta* fit uses (default 1500)")
    p.add_argument("--out", default="reports", help="folder for the plot and JSON (default reports/)")
    p.add_argument("--json", action="store_true", help='print {"checks": [...]} as JSON')
    p.set_defaults(func=_cmd_lyapunov)

    p = sub.add_parser("sweep", help="robustness sweep over alpha, in parallel (CSV + plot)",
                       description="Run each controller at each alpha over local processes; write OUT/sweep.csv "
                                   "and OUT/sweep.png (Fig. 6.10/7.10 style).")
    p.add_argument("--controller", default="cac,afc,hic", help="comma list (default cac,afc,hic)")
    p.add_argument("--alpha", default="0:2.5:0.5", help="START:STOP:STEP or a comma list (default 0:2.5:0.5)")
    p.add_argument("--duration", type=float, default=30.0, help="simulated time per run [s]")
    p.add_argument("--out", default="reports", help="output folder (default reports/)")
    _parallel(p)
    p.set_defaults(func=_cmd_sweep)

    _add_study(sub)
    return parser


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import load_study, report_from_disk, run_study

    study = load_study(args.study)
    out = Path(args.out) if args.out else Path("reports") / "study" / study.name
    if args.report_only:
        outcome = report_from_disk(study, out)
        print(f"report of {len(outcome.rows)} of {len(study.runs)} runs: {out / 'STUDY.md'}", file=sys.stderr)
        return 0
    outcome = run_study(study, out, processes=args.jobs, scheduler=args.scheduler, fresh=args.fresh,
                        save_runs=args.save_runs, progress=not args.no_progress, retries=args.retries)
    failed = sum(1 for r in outcome.rows if r["status"] != "ok")
    print(f"{len(outcome.rows)} runs in {out / 'results.csv'} ({outcome.ran} now, {outcome.skipped} done before; "
          f"{failed} diverged or failed); report {out / 'STUDY.md'}", file=sys.stderr)
    return 0


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="Monte-Carlo study over uncertain plant parameters (local pool or Dask)",
                       description="Run a study file's runs (every controller x grid point x random draw) on local "
                                   "processes or a Dask cluster. Every finished run is written at once "
                                   "(OUT/rows/<id>.json and OUT/results.csv); running it again resumes. At the end: "
                                   "OUT/summary.json, summary.md, figures and STUDY.md.")
    p.add_argument("study", metavar="STUDY.toml", help="the study file (format: coopsym.study, README)")
    p.add_argument("--out", metavar="DIR", help="output folder (default reports/study/<name>)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask scheduler's workers instead of "
                                                                  "local processes")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", dest="fresh", action="store_false", help="skip the runs already in OUT (default)")
    mode.add_argument("--fresh", dest="fresh", action="store_true", help="discard OUT's runs and start over")
    p.add_argument("--save-runs", action="store_true", help="also save each run's result (OUT/runs/<id>.npz)")
    p.add_argument("--report-only", action="store_true", help="write the report from the runs in OUT, run nothing "
                                                              "(e.g. of a partial study)")
    p.add_argument("--retries", type=int, default=2, help="times a run is retried after its worker died (default 2)")
    _parallel(p)
    p.set_defaults(func=_cmd_study, fresh=False)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "samples", 1) < 1:
        parser.error("--samples must be at least 1")
    try:
        return args.func(args)
    except CoopsymError as err:
        print(f"coopsym: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
