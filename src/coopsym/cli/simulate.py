"""``coopsym simulate``: one run of the compiled closed loop, its summary, and optionally the saved run and a
plot."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..control.registry import DEFAULT_CONTROLLER
from ..io import FIGURE_SUFFIXES, check_file_destination
from .common import check_run_destination, parse_range, parsed_defaults, save_figure, split_assignment
from .options import controller_argument, controller_help, refuse_options_that_do_not_apply, run_options, run_title
from .values import finite_float, positive_float, positive_int


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="simulate the thesis system (closed chain, compiled loop)",
                       description="Simulate the two thesis arms (or the system of --model) carrying the payload "
                                   "along the desired trajectory of Sec. 3.5 (or the file's scenario), in one compiled "
                                   "call. Prints the summary; exit status 1 "
                                   "if the run diverged (the message names the time and the cause; the partial "
                                   "result is still saved).")
    p.add_argument("--controller", type=controller_argument(), default=DEFAULT_CONTROLLER, metavar="NAME",
                   help=controller_help())
    run_options(p)
    p.add_argument("--fl-model-scale", type=finite_float,
                   help="FL only: its model D^, C^, G^ = scale x nominal (experiment 2 of Sec. 4.2: 1.01; default 1)")
    p.add_argument("--substeps", type=positive_int, default=1, help="RK4 steps of the plant per sample (default 1)")
    p.add_argument("--plant", choices=("rigid", "compliant"), default="rigid", help="grasp model (default rigid)")
    p.add_argument("--k-c", dest="k_c", type=positive_float,
                   help="compliant grasp stiffness [N/m] (with --plant compliant; "
                        "default 300, Table 3.1)")
    p.add_argument("--no-friction", action="store_true", help="remove the arms' viscous and Coulomb friction")
    p.add_argument("--frozen", action="store_true", help="cac, afc, hic: freeze the adaptation at its initial "
                                                         "value (ablation)")
    p.add_argument("--backend", choices=("c", "vm"), default="c", help="compiled C (default) or the CasADi VM")
    p.add_argument("--out", metavar="RUN.npz", help="save the result: writes exactly RUN.npz (the signals) and "
                                                    "RUN.json (its sidecar), as one run; a file of those names that "
                                                    "coopsym did not write is not replaced (see --force)")
    p.add_argument("--force", action="store_true", help="with --out: replace RUN.npz / RUN.json even when coopsym "
                                                        "did not write them")
    p.add_argument("--plot", metavar="FIG.png", help="plot pose errors, internal-force errors and torques")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..control.registry import controller_spec
    from ..errors import SimulationDiverged
    from ..runs import make_config, simulate, with_gains, with_scenario

    refuse_options_that_do_not_apply(args)
    if args.out:  # where the results go is checked before the run
        check_run_destination(args.out, force=getattr(args, "force", False))
    if args.plot:
        check_file_destination(args.plot, "--plot", FIGURE_SUFFIXES)
    fl = {} if args.fl_model_scale is None else {"fl_model_scale": args.fl_model_scale}
    k_c = {} if args.k_c is None else {"k_c": args.k_c}
    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt,
                         substeps=args.substeps, grasp=args.plant, friction=not args.no_friction,
                         start=controller_spec(args.controller).start, **k_c,
                         adapt=not args.frozen, backend=args.backend, **fl,
                         arm_gamma=tuple(parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None,
                         model=args.model)
    config = with_scenario(config)
    if args.gain:
        config = with_gains(config, dict(split_assignment(a) for a in args.gain))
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

        save_figure(simulation_figure(result, title=_title(args)), Path(args.plot))
        print(f"wrote {args.plot}", file=sys.stderr)
    summary = dict(result.summary, diverged=result.diverged and {k: v for k, v in result.diverged.items()
                                                                    if k != "last_state"})
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print("\n".join(summary_lines(summary)))
    return status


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


def _title(args: argparse.Namespace) -> str:
    return run_title(args, parsed_defaults(add_parser, args.command))
