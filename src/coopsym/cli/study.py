"""``coopsym study STUDY.toml``: a study file's runs on local processes or a Dask cluster (:mod:`coopsym.study`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..io import check_directory
from .options import parallel_options
from .values import nonnegative_int


def add_parser(sub) -> None:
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
    p.add_argument("--retries", type=nonnegative_int, default=2,
                   help="times a run is retried after its worker died (default 2)")
    parallel_options(p)
    p.set_defaults(func=run, fresh=False)


def run(args: argparse.Namespace) -> int:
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
