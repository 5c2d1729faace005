"""The commands behind ``coopsym <command>``: each reads its arguments, calls its stage and prints or writes
the result.

Each command imports its stage on its first line, not at the top: importing every stage costs 2.7 s (measured:
coopsym.thesis.experiments, coopsym.study, coopsym.report.figures, coopsym.thesis.audit), which ``coopsym --help`` and a
``coopsym check`` should not pay.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from ..errors import ConfigError, CoopsymError
from ..io import FIGURE_SUFFIXES, atomic_write, check_directory, check_file_destination
from .options import refuse_options_that_do_not_apply, run_title

BUILTIN_MODELS = ("thesis",)
MAX_RANGE = 10_000
"""The most values a START:STOP:STEP range may hold."""


def _load_model(spec: str, args: argparse.Namespace | None = None):
    from ..models import thesis
    from ..models.files import load_arm

    links = {k: getattr(args, k) for k in ("base_link", "tip_link") if getattr(args, k, None)}
    if links and not spec.lower().endswith(".urdf"):
        raise ConfigError(f"--{' and --'.join(k.replace('_', '-') for k in links)} choose the chain of a .urdf "
                          f"robot; {spec!r} is not one")
    if spec == "thesis":
        return thesis.thesis_arm(1)
    if spec.lower().endswith(".urdf"):  # untrusted XML: hardened parser, names sanitized, chain chosen automatically
        from ..models.urdf import load_urdf

        return load_urdf(spec, **links)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_arm(spec)
    raise CoopsymError(f"unknown model {spec!r}: expected one of {', '.join(BUILTIN_MODELS)} or a path to a "
                       f".toml or .urdf model file")


def _cmd_audit(args: argparse.Namespace) -> int:
    from ..io import atomic_write_text
    from ..thesis.audit import audit_thesis
    from ..report.figures import thesis_configuration_figure
    from ..report.markdown import audit_markdown

    from ..progress import Stage

    if args.out:
        check_directory(args.out)
    # Told as it goes when it writes files (make demo): with a cold compile cache the audit takes ~15 s.
    with Stage("audit", 1, enabled=bool(args.out), expected_s=15.0) as stage:
        stage.start("the printed model of Sec. 3.5 against the derivation")
        report = audit_thesis(samples=args.samples, seed=args.seed)
        stage.advance("the audit")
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
    """Save atomically (:func:`coopsym.io.atomic_write`) and close the figure; a PNG without metadata (the same
    bytes each time, :data:`coopsym.report.figures.PNG_METADATA`)."""
    import matplotlib.pyplot as plt

    from ..report.figures import PNG_METADATA

    png = {"metadata": PNG_METADATA} if Path(path).suffix.lower() == ".png" else {}
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, **png))
    finally:
        plt.close(fig)


def _cmd_check(args: argparse.Namespace) -> int:
    from ..checks import arm_checks
    from ..symbolic.lagrange import derive_arm

    if args.model.endswith(".toml"):
        from ..models.system_file import is_system_file

        if is_system_file(args.model):
            if args.base_link or args.tip_link:
                raise ConfigError("--base-link and --tip-link choose the chain of a .urdf robot; in a system file "
                                  "give base_link and tip_link in the arm's [[system.arms]] entry")
            return _check_system(args)
    model = derive_arm(_load_model(args.model, args))
    report = arm_checks(model, samples=args.samples, seed=args.seed)
    if args.model != "thesis":
        print(report.to_json(indent=2) if args.json else report.table())
        return 0 if report.passed else 1
    # The thesis: arm 1's checks and the cooperative system's, in one report; a failed finding (the thesis's
    # printed (3.13)) is reported as such and leaves the exit status at 0.
    from ..checks import CheckReport
    from ..coop_checks import cooperative_checks
    from ..models.thesis import thesis_system
    from ..symbolic.cooperative import derive_cooperative

    coop = cooperative_checks(derive_cooperative(thesis_system()), samples=args.samples, seed=args.seed)
    report = CheckReport(f"{report.title}; {coop.title}", report.checks + coop.checks,
                         {"arm": report.meta, "cooperative": coop.meta})
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if report.passed else 1


def _check_system(args: argparse.Namespace) -> int:
    """A cooperative system file: every arm's checks (ids arm1.*, arm2.*, ...) and the cooperative ones."""
    from ..checks import CheckReport, arm_checks
    from ..coop_checks import cooperative_checks
    from ..models.system_file import load_system
    from ..symbolic.cooperative import derive_cooperative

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
    return 0 if report.passed else 1


def _cmd_derive(args: argparse.Namespace) -> int:
    import time

    from ..codegen import generate_source
    from ..io import atomic_write_text
    from ..symbolic.lagrange import derive_arm
    from ..symbolic.regressor import base_parameters

    if args.c_source:
        check_directory(args.c_source, "--c-source folder")
    start = time.perf_counter()
    model = derive_arm(_load_model(args.model, args), inertial=args.inertial, method=args.method)
    derive_s = time.perf_counter() - start
    bp = base_parameters(model)
    summary = {
        "model": model.name,
        "dof": model.dof,
        "inertial": model.inertial,
        "method": model.method,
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
    from ..control.registry import controller_spec
    from ..errors import SimulationDiverged
    from ..runs import make_config, simulate, with_gains, with_scenario

    refuse_options_that_do_not_apply(args)
    if args.out:  # where the results go is checked before the run
        _check_run_destination(args.out, force=getattr(args, "force", False))
    if args.plot:
        check_file_destination(args.plot, "--plot", FIGURE_SUFFIXES)
    fl = {} if args.fl_model_scale is None else {"fl_model_scale": args.fl_model_scale}
    k_c = {} if args.k_c is None else {"k_c": args.k_c}
    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt,
                         substeps=args.substeps, grasp=args.plant, friction=not args.no_friction,
                         start=controller_spec(args.controller).start, **k_c,
                         adapt=not args.frozen, backend=args.backend, **fl,
                         arm_gamma=tuple(_parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None,
                         model=args.model)
    config = with_scenario(config)
    if args.gain:
        config = with_gains(config, dict(_split_assignment(a) for a in args.gain))
    status = 0
    try:
        result = simulate(config)
    except SimulationDiverged as err:
        result, status = err.result, 1
        print(f"coopsym: {err}", file=sys.stderr)
    if args.out:
        npz, side = result.save(args.out)
        print(f"wrote {npz} and {side}", file=sys.stderr)
    if args.plot:
        from ..report.figures import simulation_figure

        _save_figure(simulation_figure(result, title=_title(args)), Path(args.plot))
        print(f"wrote {args.plot}", file=sys.stderr)
    summary = dict(result.summary, diverged=result.diverged and {k: v for k, v in result.diverged.items()
                                                                    if k != "last_state"})
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print("\n".join(summary_lines(summary)))
    return status


def _check_run_destination(out: str, *, force: bool) -> None:
    """``--out RUN.npz`` names the two files written: RUN.npz and its sidecar RUN.json. Refused before the run: another
    suffix (``--out mine.json`` would write mine.npz and replace mine.json), and an existing file that coopsym did
    not write, unless ``force``."""
    from ..sim.run_file import written_by_coopsym

    path = Path(out)
    if path.suffix.lower() not in (".npz", ""):
        raise ConfigError(f"--out {out}: names the run file, RUN.npz (its sidecar RUN.json is written beside it); got "
                          f"the extension {path.suffix!r}: give e.g. --out {path.with_suffix('.npz')}")
    npz = path.with_suffix(".npz")
    for target, what in ((npz, "--out"), (npz.with_suffix(".json"), "--out's sidecar")):
        check_file_destination(target, what)
        if target.exists() and not force and not written_by_coopsym(target):
            raise ConfigError(f"{what} {target}: exists and is not a run file coopsym wrote; it is not replaced "
                              f"(choose another --out, or add --force to replace it)")


SUMMARY_UNITS = {"final_position_error": "m", "final_orientation_error": "rad", "final_force_error": "N",
                 "final_moment_error": "N m", "max_abs_position_error_last_5s": "m",
                 "max_abs_force_error_last_5s": "N", "effort_per_joint": "N^2 m^2 s", "effort_per_arm": "N^2 m^2 s",
                 "effort_total": "N^2 m^2 s", "constraint_drift_max": "m or rad", "settling_time_1mm": "s",
                 "wall_time_s": "s", "compile_s": "s", "build_s": "s", "dt": "s", "steps": "samples",
                 "energy_drift_rel": "of the initial energy", "non_finite_samples": "values"}
"""The units of a run's summary (:func:`coopsym.sim.results.summarize`) as ``simulate`` prints them."""


def summary_lines(summary: dict) -> list[str]:
    """A run's summary for people: 4 significant digits and the unit; a run that did not diverge says so."""
    def number(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = []
    for key, value in summary.items():
        unit = SUMMARY_UNITS.get(key, "")
        if key == "diverged":
            text = ("no" if not value else f"at t = {value['time']:.4g} s: {value.get('reason', '')}"
                    + (f" (signal {value['signal']})" if value.get("signal") else ""))
        elif key == "settling_time_1mm" and value is None:
            text = "never (the position error does not stay below 1 mm)"
        elif isinstance(value, dict):
            text = "; ".join(f"{k} " + (f"({', '.join(number(x) for x in v)})" if isinstance(v, (list, tuple))
                                        else number(v)) for k, v in value.items()) + (f" [{unit}]" if unit else "")
        else:
            text = number(value) + (f" {unit}" if unit else "")
        lines.append(f"{key:34s} {text}")
    return lines


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..progress import Stage

    with Stage("reproduce: start-up", 1, enabled=not args.no_progress, expected_s=5.0) as stage:
        stage.start("importing every stage")  # 2.7 s of CPU: seconds to a minute on a loaded machine
        from ..thesis.experiments import reproduce
        stage.advance("importing every stage")

    only = [x.strip() for x in args.only.split(",")] if args.only else None
    check_directory(args.out)
    from ..io import open_user_file

    for option in ("best_fit",):  # read after every run: a missing one is refused first
        if getattr(args, option, None):
            open_user_file(getattr(args, option), f"--{option.replace('_', '-')}").close()
    reproduce(args.out, quick=args.quick, processes=args.jobs, progress=not args.no_progress, only=only,
              best_fit=args.best_fit)
    return 0


def _parse_range(text: str, option: str = "--alpha") -> list[float]:
    """'0:2.5:0.1' -> [0, 0.1, ..., 2.5]; '0,1,2' -> [0, 1, 2]."""

    try:
        if ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (a, b, step)) or step <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / step))
            if n + 1 > MAX_RANGE:
                raise ConfigError(f"{option} {text}: {n + 1:.4g} values; at most {MAX_RANGE} (a run each): raise "
                                  f"the step")
            return [round(a + k * step, 12) for k in range(n + 1)]
        values = [float(v) for v in text.split(",")]
        if not all(math.isfinite(v) for v in values):
            raise ValueError
        return values
    except ValueError:
        raise ConfigError(f"{option}: expected START:STOP:STEP (e.g. 0:2.5:0.1) or a comma list of finite numbers, "
                          f"got {text!r}") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    import csv
    import io

    from ..thesis.experiments import sweep_jobs
    from ..runs import CONTROLLERS, run_many
    from ..io import atomic_write_text
    from ..report.figures import plt
    from ..thesis.report import _sweep_figure

    controllers = [c.strip() for c in args.controller.split(",") if c.strip()]
    bad = [c for c in controllers if c not in CONTROLLERS]
    if not controllers:
        raise ConfigError(f"--controller: expected a comma list of {', '.join(CONTROLLERS)}, got {args.controller!r}")
    if bad:
        raise ConfigError(f"--controller: unknown {', '.join(bad)}; valid: {', '.join(CONTROLLERS)}")
    alphas = _parse_range(args.alpha)
    check_directory(args.out)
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
    from ..runs import make_config, with_gains, with_scenario
    from ..lyapunov import analyse
    from ..report.figures import lyapunov_figure

    refuse_options_that_do_not_apply(args)
    _check_region_options(args)
    check_directory(args.out)
    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt, model=args.model,
                         arm_gamma=tuple(_parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None)
    config = with_scenario(config)
    assignments = dict(_split_assignment(a) for a in (args.gain or []))
    if args.labels is not None:
        assignments["labels"] = str(args.labels)
    if assignments:
        config = with_gains(config, assignments)
    problems = config.problems()
    if problems:
        raise ConfigError("invalid configuration:\n" + "\n".join(f"  - {p}" for p in problems))
    note = getattr(config.spec.lyapunov_spec, "note", None)
    if note:
        print(f"coopsym: {args.controller.upper()}: {note}", file=sys.stderr)
    analysis = analyse(config, **({} if args.n_fit is None else {"n_fit": args.n_fit}))
    if analysis.result.diverged is not None:
        print(f"coopsym: the run diverged at t = {analysis.result.diverged['time']:.4f} s; analysing the partial run",
              file=sys.stderr)
    out = Path(args.out)
    # The name says what was analysed: a short or coarser analysis never overwrites the full one.
    stem = (f"lyapunov_{args.controller}_alpha{args.alpha:g}" + (f"_labels{args.labels}" if args.labels else "")
            + (f"_{args.duration:g}s" if args.duration != 30.0 else ""))
    figure = out / f"{stem}.png"
    _save_figure(lyapunov_figure(analysis.terms, title=f"{_title(args)}: V, dV/dt terms and eps_i"), figure)
    from ..io import atomic_write_text

    atomic_write_text(out / f"{stem}.json", analysis.report.to_json(indent=2))
    print(f"wrote {figure} and {out / (stem + '.json')}", file=sys.stderr)
    if not args.region:
        print(analysis.report.to_json(indent=2) if args.json else analysis.report.table())
        return 0 if analysis.report.passed else 1
    from ..lyapunov.region import region_analysis

    print(f"coopsym: proof steps over the run's envelope x {args.widen:g}"
          + (" with certificates" if args.certify else ""), file=sys.stderr)
    regional = region_analysis(analysis, widen=args.widen, certify=args.certify, samples=args.region_samples)
    atomic_write_text(out / f"{stem}_region.json", json.dumps(regional.as_dict(), indent=2, default=float))
    if args.json:
        print(json.dumps({**json.loads(analysis.report.to_json()), **regional.as_dict()}, indent=2, default=float))
    else:
        print(analysis.report.table())
        print(regional.table())
    return 0 if analysis.report.passed and not regional.unexpected else 1


def _check_region_options(args: argparse.Namespace) -> None:
    problems = []
    if not args.region:
        given = [f"--{k.replace('_', '-')}" for k, dflt in (("certify", False), ("widen", 1.5), ("region_samples", 100_000))
                 if getattr(args, k) != dflt]
        if given:
            problems.append(f"{', '.join(given)} apply with --region only")
    if not (math.isfinite(args.widen) and args.widen > 0):
        problems.append(f"--widen must be a finite factor > 0, got {args.widen}")
    if problems:
        raise ConfigError("lyapunov: " + "; ".join(problems))


def _split_assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise ConfigError(f"--gain {text!r}: expected NAME=VALUE, e.g. K_s=30,30,5")
    name, value = text.split("=", 1)
    return name.strip(), value.strip()


def _cmd_study(args: argparse.Namespace) -> int:
    from ..study import load_study, report_from_disk, run_study

    study = load_study(args.study)
    out = check_directory(Path(args.out) if args.out else Path("coopsym-out") / "study" / study.name)
    if args.report_only:
        outcome = report_from_disk(study, out)
        print(f"report of {len(outcome.rows)} of {len(study.runs)} runs: {out / 'STUDY.md'}", file=sys.stderr)
        return 0
    outcome = run_study(study, out, processes=args.jobs, scheduler=args.scheduler, fresh=args.fresh,
                        save_runs=args.save_runs, progress=not args.no_progress, retries=args.retries)
    if outcome.damaged:
        print(f"coopsym: {len(outcome.damaged)} damaged row file(s) moved to {out / 'rows' / 'damaged'} and their runs "
              f"done again: {'; '.join(outcome.damaged[:5])}" + (" ..." if len(outcome.damaged) > 5 else ""),
              file=sys.stderr)
    failed = sum(1 for r in outcome.rows if r["status"] != "ok")
    print(f"{len(outcome.rows)} runs in {out / 'results.csv'} ({outcome.ran} now, {outcome.skipped} done before; "
          f"{failed} diverged or failed); report {out / 'STUDY.md'}", file=sys.stderr)
    if outcome.rows and failed == len(outcome.rows):
        print("coopsym: every run of the study diverged or failed (see the error column of results.csv)",
              file=sys.stderr)
        return 1
    return 0


def _title(args: argparse.Namespace) -> str:
    from .parser import build_parser

    return run_title(args, vars(build_parser().parse_args([args.command])))


MAX_FRAMES = 10_000
"""The most frames an animation may have (a 30 s run at 15 fps has 450)."""


def _cmd_animate(args: argparse.Namespace) -> int:
    from ..report.animation import animate, scene
    from ..runs import setup_run
    from ..runs.config import config_from_dict

    check_file_destination(args.out, "--out", (".gif", ".mp4"))
    if not 0.1 <= args.fps <= 240:
        raise ConfigError(f"--fps: expected 0.1 to 240 frames per second, got {args.fps:g}")
    if not 1e-6 <= args.speed <= 1e6:
        raise ConfigError(f"--speed: expected a factor in [1e-6, 1e6], got {args.speed:g}")
    result = _load_run(args.run, ("x", "x_d"))
    frames = (result.time[-1] - result.time[0]) * args.fps / args.speed + 1
    if frames > MAX_FRAMES:
        raise ConfigError(f"the animation would have {frames:.3g} frames, more than {MAX_FRAMES}: lower --fps or "
                          f"raise --speed")
    # A saved run records the configuration that made it: the system is set up again from it, here at the top.
    try:
        config = config_from_dict(result.meta.get("config"))
    except CoopsymError as err:
        raise ConfigError(f"{args.run}: its sidecar's meta.config: {err}") from None
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise ConfigError(f"{args.run}: its sidecar's meta.config is not a run configuration "
                          f"({type(err).__name__}: {str(err)[:160]})") from None
    setup = setup_run(config)
    _check_run_signals(args.run, result, setup.model)
    cfg = setup.config  # the title says what ran, not which file it was saved in
    title = (f"{cfg.controller.upper()}, alpha = {cfg.alpha:g}, {cfg.plant.grasp} grasp"
             + (f", {cfg.model}" if cfg.model else ""))
    sc = scene(setup.model, result, fps=args.fps, speed=args.speed, title=title)
    path = animate(sc, args.out, fps=args.fps)
    print(f"wrote {path} ({sc.frames} frames)", file=sys.stderr)
    return 0


def _check_run_signals(path: str, result, model) -> None:
    """The signals an animation draws, shaped as the run's system has them and finite: every problem at once."""
    import numpy as np

    n = result.time.size
    coords = model.description.payload.k0
    want = {f"q{i + 1}": dm.arm.dof for i, dm in enumerate(model.arms)}
    want.update({"x": coords, "x_d": coords})
    problems = []
    for name, width in want.items():
        arr = result.signals.get(name)
        if arr is None:
            problems.append(f"missing signal {name!r}")
        elif arr.ndim != 2 or arr.shape[0] != n or (width is not None and arr.shape[1] != width):
            problems.append(f"{name}: expected shape ({n}, {width if width is not None else 'k'}), got {arr.shape}")
        elif not np.all(np.isfinite(arr)):
            problems.append(f"{name}: holds NaN or inf")
    if problems:
        raise ConfigError(f"{path}: not a run of the system its sidecar names:\n"
                          + "\n".join(f"  - {p}" for p in problems))


def _cmd_linearize(args: argparse.Namespace) -> int:
    from ..linear.closed_loop import linearize
    from ..linear.design import design_gains
    from ..linear.responses import responses
    from ..runs import make_config, setup_run, with_gains, with_scenario

    config = with_scenario(make_config(args.controller, alpha=args.alpha, duration=args.duration, model=args.model))
    if args.gain:
        config = with_gains(config, dict(_split_assignment(a) for a in args.gain))
    design = None
    if args.design_pole is not None:
        design = design_gains(config, dominant=args.design_pole)
        config = dataclasses.replace(config, gains=design.gains)
    hold = {"held": True, "running": False, None: None}[args.adaptation]
    lin = linearize(setup_run(config), at=args.at, hold_adaptation=hold)
    sys_ = lin.to_statespace()
    out = {"controller": config.controller, "at": args.at, "time_s": lin.time, "dt_s": lin.dt,
           "adaptation_held": lin.adaptation_held, "shapes": lin.shapes(),
           "states": list(lin.states), "inputs": list(lin.inputs), "outputs": list(lin.outputs),
           "poles": [m.to_dict() for m in lin.modes()], "dominant": lin.dominant().to_dict(),
           "gains": dataclasses.asdict(config.gains)}
    if design is not None:
        out["design"] = {"dominant_target": design.target, "k": design.k,
                         "dominant_reached": [design.dominant.real, design.dominant.imag]}
    if args.plot:
        from ..report.figures import linear_response_figure

        _save_figure(linear_response_figure(responses(lin), title=f"{config.controller.upper()} linearized at "
                                                                   f"{args.at} (t = {lin.time:g} s)"), Path(args.plot))
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{config.controller.upper()} closed loop linearized at {args.at} (t = {lin.time:g} s, dt = {lin.dt:g} s): "
          f"{sys_.nstates} states, {sys_.ninputs} inputs (joint-torque disturbances), {sys_.noutputs} outputs "
          f"(pose and internal-force errors); adaptation {'held' if lin.adaptation_held else 'running'}")
    if design is not None:
        print(f"gains designed for a dominant pole at {design.target:g} 1/s (k = {design.k:.4g}; at rest it is at "
              f"{design.dominant.real:.4g} {design.dominant.imag:+.4g}j 1/s): " + _gains_text(design.gains))
    print(f"{'s [1/s]':>24s}  {'damping':>8s}  {'tau [s]':>9s}  kind")
    for m in lin.modes():
        print(mode_line(m))
    return 0


def mode_line(m) -> str:
    """One row of ``linearize``'s table; a mode at s = 0 (an integrator, e.g. an adapted parameter) has no damping
    ratio and does not decay: '-' and 'no decay', not nan and inf."""
    damping = f"{m.damping:8.3f}" if math.isfinite(m.damping) else f"{'-':>8s}"
    tau = f"{m.time_constant:9.4g}" if math.isfinite(m.time_constant) else "no decay"
    return f"{m.s.real:11.4g} {m.s.imag:+11.4g}j  {damping}  {tau:>9s}  {m.kind}"


def _gains_text(gains) -> str:
    parts = []
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if isinstance(v, (tuple, list)) and all(isinstance(x, (int, float)) for x in v):
            parts.append(f"{f.name} = ({', '.join(f'{x:.4g}' for x in v)})")
        elif isinstance(v, float):
            parts.append(f"{f.name} = {v:.4g}")
    return ", ".join(parts)


def _load_run(path: str, required: tuple[str, ...] = ()):
    """A run saved by ``simulate --out``, through the guarded reader (:mod:`coopsym.sim.run_file`); a file that is
    not one (damaged, truncated, another program's, a FIFO or a device) is a ConfigError naming it."""
    from ..sim.results import SimResult

    return SimResult.load(path, required=required)
