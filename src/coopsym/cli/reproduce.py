"""``coopsym reproduce``: every experiment of the thesis and reports/REPORT.md (:mod:`coopsym.thesis.experiments`);
thesis-specific by nature."""
from __future__ import annotations

import argparse

from ..io import check_directory
from .options import parallel_options


def add_parser(sub) -> None:
    p = sub.add_parser("reproduce", help="run every experiment of the thesis and write reports/REPORT.md",
                       description="Run (or load from the cache under OUT/runs) every experiment of Chapters 4, 6 "
                                   "and 7, the ablations and the compliant repeats, and write OUT/REPORT.md with "
                                   "figures, the effort tables beside the thesis's, rule counts and CPU times.")
    p.add_argument("--out", default="reports", help="output folder (default reports/)")
    p.add_argument("--quick", action="store_true", help="5 s runs and a 3-point sweep (says so in the report)")
    p.add_argument("--only", metavar="ID,...", help="run only these experiments (ids as in the report's Runs table) "
                                                    "and skip the report")
    p.add_argument("--best-fit", metavar="calibration.json", help="also run the adaptive controllers and the sweep "
                                                                 "under this calibration's best-fit setup (the "
                                                                 "claims table's second column)")
    parallel_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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
