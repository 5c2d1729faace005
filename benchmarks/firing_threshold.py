"""Thresholded firing in the AFC (beyond the thesis; its Sec. 8.2 suggests evaluating only the rules that fire):
speed and tracking cost of each threshold, measured in one run.

    .venv/bin/python benchmarks/firing_threshold.py [--duration 5] [--kernel fast|exact] [--quick]

Prints ONE JSON object: per threshold, the wall and CPU time of the compiled run, the rules that fire and the
parameter rows the kernel visits per fuzzy system and sample (counted by the kernel itself), the final errors,
and what the threshold costs against the unthresholded (dense) run: ``max_rel_log_diff_vs_dense`` (the largest
difference of a logged signal over that signal's largest magnitude, at least 1e-3, as tests/test_fuzzy_kernels.py
measures) and the change of the final position and force errors. With the fast kernel (the default) the firing
is sparse: only the rules that fire are found and visited (:mod:`coopsym.sim.split_loop`); the exact kernel
evaluates the dense masked basis, as before. ``--quick``: 0.2 s runs at thresholds None and 1e-3 (seconds).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np


def main() -> int:
    from coopsym import runs as ex
    from coopsym.thesis import gains as thesis_gains

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--kernel", choices=("fast", "exact"), default="fast")
    p.add_argument("--quick", action="store_true", help="0.2 s runs at thresholds 0 and 1e-3 only")
    args = p.parse_args()
    if args.quick:
        args.duration = 0.2
    thresholds = (None, 1e-3) if args.quick else (None, 1e-6, 1e-3, 1e-2)
    out = {"benchmark": "firing_threshold", "quick": args.quick, "duration_s": args.duration, "kernel": args.kernel, "runs": []}
    for thr in thresholds:
        gains = dataclasses.replace(thesis_gains.THESIS_AFC_GAINS, firing_threshold=thr)
        cfg = ex.make_config("afc", duration=args.duration, gains=gains, fuzzy_kernel=args.kernel)
        setup = ex.setup_run(cfg)
        loop = setup.loop
        X0 = ex.initial_state(setup)
        t, c = time.perf_counter(), time.process_time()
        Zf, logs = loop.run(X0, 0.0)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        fired, evaluations, visited = loop.runner.last_stats
        res = ex.package(setup, Zf, logs, wall)
        if thr is None:
            dense = (logs, res.summary)
        scale = np.maximum(np.abs(dense[0]).max(axis=0), 1e-3)
        out["runs"].append({"threshold": thr, "wall_s": wall, "cpu_s": cpu,
                            "rules_fired_per_system_sample": fired / evaluations,
                            "rows_visited_per_system_sample": visited / evaluations,
                            "final_position_error": res.summary["final_position_error"],
                            "final_force_error": res.summary["final_force_error"],
                            "max_rel_log_diff_vs_dense": float((np.abs(logs - dense[0]) / scale).max()),
                            "final_position_error_change_vs_dense":
                                res.summary["final_position_error"] - dense[1]["final_position_error"],
                            "final_force_error_change_vs_dense":
                                res.summary["final_force_error"] - dense[1]["final_force_error"]})
        print(f"threshold {thr}: {wall:.2f} s wall, {cpu:.2f} s CPU, {fired / evaluations:.0f} of 15625 rules fire "
              f"({visited / evaluations:.0f} rows visited), position error {res.summary['final_position_error']:.3g} m",
              file=sys.stderr)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
