"""Three arms of the thesis's type holding one payload (m = 3) with the decentralized CAC: the thesis's claim that
its model and controllers hold for any number of arms, tried.

    .venv/bin/python analysis/three_arms.py [--out reports/] [--duration 30]

Writes reports/three_arms.png (payload pose errors, internal-force errors, torques) and reports/three_arms.json.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from coopsym.io import atomic_write_text
from coopsym.models import thesis as th
from coopsym.report.figures import plt, simulation_figure
from coopsym.runs import make_config, simulate


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="reports", help="output folder, created if missing (default reports/)")
    p.add_argument("--duration", type=float, default=30.0, help="simulated time [s] (default 30)")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the built-in system "three_arms" (coopsym.runs.setup.BUILTIN_SYSTEMS): the thesis's trajectory and CAC
    res = simulate(make_config(duration=args.duration, model="three_arms"))
    fig = simulation_figure(res, title="Three thesis arms, one payload, decentralized CAC (alpha = 0)")
    fig.savefig(out / "three_arms.png", dpi=100)
    plt.close(fig)
    keys = ("final_position_error", "final_orientation_error", "final_force_error", "constraint_drift_max",
            "effort_total", "settling_time_1mm")
    summary = {k: res.summary[k] for k in keys}
    atomic_write_text(out / "three_arms.json", json.dumps({"bases": th.THREE_ARM_BASES, "summary": summary},
                                                          indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    print(f"wrote {out / 'three_arms.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
