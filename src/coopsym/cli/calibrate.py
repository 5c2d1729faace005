"""``coopsym calibrate TARGETS.toml``: fit the thesis's open choices to published numbers (:mod:`coopsym.thesis.calibration`);
thesis-specific by nature."""
from __future__ import annotations

import argparse
import dataclasses
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="fit the open choices (held ends, elbows, f_d frame, squeeze sign, run "
                                         "length, gains) to published efforts; writes CALIBRATION.md and "
                                         "calibration.json",
                       description="Search the choices the thesis leaves open to match the efforts of a targets "
                                   "file (default: the thesis's Tables 6.1/7.1). Writes OUT/CALIBRATION.md and "
                                   "OUT/calibration.json (default OUT: coopsym-out/calibration, not the tracked reports/).")
    p.add_argument("targets", nargs="?", metavar="TARGETS.toml", help="targets file (default: the thesis's tables, "
                                                                     "coopsym/thesis/calibration/thesis_efforts.toml)")
    p.add_argument("--out", default="coopsym-out/calibration", metavar="DIR",
                   help="output folder (default coopsym-out/calibration)")
    p.add_argument("--max-evals", type=int, default=24, help="cost evaluations of the gain search (default 24; "
                                                            "0: discrete choices only)")
    p.add_argument("--durations", metavar="T1,T2,...", help="run lengths [s] to try (default: the file's)")
    p.add_argument("--no-evaluate", action="store_true", help="do not run the AFC and HIC at the best fit")
    p.add_argument("--no-progress", action="store_true", help="no line per run")
    p.add_argument("--json", action="store_true", help="print the fit's summary as JSON (free_choices, targets, "
                                                       "at_bound, the within-25 %% counts, "
                                                       "controller_difference_reproduced, the printed-setup fit)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..thesis.calibration import calibrate, load_targets, write_calibration
    from ..thesis.calibration.journal import JOURNAL, Journal
    from ..io import make_directory

    targets = load_targets(args.targets)
    if args.durations:
        targets = dataclasses.replace(targets, durations=tuple(float(x) for x in args.durations.split(",")))
    out = make_directory(args.out)  # before the search: a file there is refused now, not after an hour
    journal = Journal(out / JOURNAL, targets)  # each evaluation saved as it is made; an interrupted search resumes
    if journal.resumed:
        print(f"calibrate: {journal.resumed} evaluations of an earlier search read from {journal.path}",
              file=sys.stderr)
    cal = calibrate(targets, max_evals=args.max_evals, **({"evaluate": ()} if args.no_evaluate else {}),
                    progress=not args.no_progress, journal=journal)
    path = write_calibration(cal, out)
    if args.json:
        import json

        from ..thesis.calibration.render import summary
        print(json.dumps(summary(cal), indent=2, default=str))
    else:
        print(f"best fit: {cal.best.label()} (cost {cal.cost:.4g}; default {cal.default['cost']:.4g})")
    print(f"wrote {path}", file=sys.stderr)
    return 0
