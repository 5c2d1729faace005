"""Thresholded firing in the AFC (beyond the thesis; its Sec. 8.2 suggests evaluating only the rules that fire):
speed and tracking cost of each threshold, measured in one run.

    .venv/bin/python benchmarks/firing_threshold.py [--duration 5]

Prints ONE JSON object: per threshold, the wall time of the compiled run, the rules that fire (mean over samples
of the count of rules above the threshold, computed from the logged states) and the final errors.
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
    from coopsym.symbolic.fuzzy import thesis_partition

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration", type=float, default=5.0)
    args = p.parse_args()
    out = {"benchmark": "firing_threshold", "duration_s": args.duration, "runs": []}
    part = thesis_partition()
    for thr in (None, 1e-4, 1e-3, 1e-2):
        gains = dataclasses.replace(ex.THESIS_AFC_GAINS, firing_threshold=thr)
        cfg = ex.make_config("afc", duration=args.duration, gains=gains)
        setup = ex.setup_run(cfg)
        loop = setup.loop
        X0 = ex.initial_state(setup)
        t = time.perf_counter()
        Zf, logs = loop.run(X0, 0.0)
        wall = time.perf_counter() - t
        res = ex.package(setup, Zf, logs, wall)
        # rules firing in U^1(q, qd) of arm 1 at 100 sampled instants (unnormalized product above threshold)
        k = np.linspace(0, res.steps - 1, 100).astype(int)
        x = np.hstack([res["q1"][k], res["qd1"][k]])
        mus = [part.numpy(x[:, j]) for j in range(x.shape[1])]  # each (100, 5)
        w = mus[0]
        for m in mus[1:]:
            w = (w[:, :, None] * m[:, None, :]).reshape(w.shape[0], -1)
        firing = float(np.mean(np.sum(w >= (thr or 0.0), axis=1)))
        out["runs"].append({"threshold": thr, "wall_s": wall, "rules_firing_mean": firing,
                            "final_position_error": res.summary["final_position_error"],
                            "final_force_error": res.summary["final_force_error"]})
        print(f"threshold {thr}: {wall:.2f} s, {firing:.0f} of {w.shape[1]} rules fire, "
              f"position error {res.summary['final_position_error']:.3g} m", file=sys.stderr)
    out["note"] = ("the laws are dense CasADi MX (every rule evaluated, then masked), so a threshold changes what "
                   "is adapted but not the arithmetic done; a speed gain needs a sparse evaluation")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
