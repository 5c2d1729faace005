"""``coopsym sweep``: the robustness sweep over alpha (Fig. 6.10/7.10), its CSV and plot; it reuses the thesis's
sweep jobs and figure (:mod:`coopsym.thesis.experiments`, :mod:`coopsym.thesis.report`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError
from ..io import check_directory
from .common import parse_range, save_figure
from .options import parallel_options
from .values import positive_float


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="robustness sweep over alpha, in parallel (CSV + plot)",
                       description="Run each controller at each alpha over local processes; write OUT/sweep.csv "
                                   "and OUT/sweep.png (Fig. 6.10/7.10 style).")
    p.add_argument("--controller", default="cac,afc,hic", help="comma list (default cac,afc,hic)")
    p.add_argument("--alpha", default="0:2.5:0.5", help="START:STOP:STEP or a comma list (default 0:2.5:0.5)")
    p.add_argument("--duration", type=positive_float, default=30.0, help="simulated time per run [s]")
    p.add_argument("--out", default="coopsym-out", help="output folder (default coopsym-out/)")
    parallel_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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
    alphas = parse_range(args.alpha)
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
    save_figure(fig, out / "sweep.png")
    plt.close("all")
    print(f"wrote {out / 'sweep.csv'} and {out / 'sweep.png'}", file=sys.stderr)
    return 0
