"""``coopsym lyapunov``: the Lyapunov function's derivative terms along a run, each proof step checked
(:func:`coopsym.lyapunov.analyse`), optionally over a region about the run."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..control.registry import DEFAULT_CONTROLLER
from ..errors import ConfigError
from ..io import check_directory
from .common import parse_range, parsed_defaults, save_figure, split_assignment
from .options import controller_argument, controller_help, refuse_options_that_do_not_apply, run_options, run_title
from .values import positive_int


def add_parser(sub) -> None:
    p = sub.add_parser("lyapunov", help="the Lyapunov function's derivative terms along a run, checked",
                       description="Simulate, evaluate V and each term of its derivative along the trajectory "
                                   "(CAC: the analogue of Theorem 4.3.1; AFC: Theorem 6.4.1, (6.17); HIC: Theorem "
                                   "7.4.1, (7.32)-(7.34)) and check each proof step: derivative consistency, "
                                   "cancellation of the internal-force terms, vanishing adaptation terms, the "
                                   "neglected term eps_i, non-increase of V (with the term responsible for any "
                                   "rise), the gain condition and skew symmetry along the run. For the AFC and HIC "
                                   "Theta* is fitted along a first run and carried by a second, monitored one. "
                                   "Writes a plot and the JSON report to OUT. Exit status 1 when a check fails.")
    p.add_argument("--controller", type=controller_argument(lyapunov=True), default=DEFAULT_CONTROLLER,
                   metavar="NAME", help=controller_help(lyapunov=True))
    run_options(p)
    p.add_argument("--labels", type=int, choices=(1, 2, 3, 5),
                   help="AFC/HIC: fuzzy labels per input (5: the thesis; 3, 2: coarser; 1: every fuzzy system a "
                        "constant, the coarsest partition)")
    p.add_argument("--n-fit", type=positive_int, help="AFC/HIC: samples the Theta* fit uses (default 1500)")
    p.add_argument("--out", default="coopsym-out", help="folder for the plot and JSON (default coopsym-out/; the "
                                                        "tracked reports/ is written by reproduce only)")
    p.add_argument("--json", action="store_true", help='print {"checks": [...]} as JSON')
    p.add_argument("--region", action="store_true",
                   help="also check every proof step over a region (the run's envelope, widened): counterexample "
                        "search by sampling and ipopt; JSON key region_checks")
    p.add_argument("--certify", action="store_true",
                   help="with --region: certify identities (exact arithmetic) and sign conditions (interval "
                        "branch-and-bound); verdicts proven / falsified / undecided")
    p.add_argument("--widen", type=float, default=1.5, help="with --region: widen the run's envelope about its "
                                                            "centre by this factor (default 1.5)")
    p.add_argument("--region-samples", type=positive_int, default=100_000,
                   help="with --region: samples per claim (default 100000)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..runs import make_config, with_gains, with_scenario
    from ..lyapunov import analyse
    from ..report.figures import lyapunov_figure

    refuse_options_that_do_not_apply(args)
    _check_region_options(args)
    check_directory(args.out)
    config = make_config(args.controller, alpha=args.alpha, duration=args.duration, dt=args.dt, model=args.model,
                         arm_gamma=tuple(parse_range(args.arm_gamma, "--arm-gamma")) if args.arm_gamma else None)
    config = with_scenario(config)
    assignments = dict(split_assignment(a) for a in (args.gain or []))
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
    save_figure(lyapunov_figure(analysis.terms, title=f"{_title(args)}: V, dV/dt terms and eps_i"), figure)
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


def _title(args: argparse.Namespace) -> str:
    return run_title(args, parsed_defaults(add_parser, args.command))
