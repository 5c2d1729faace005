"""Monte-Carlo study throughput: the same batch of short CAC runs on 1 and 2 local processes and on a 2-worker Dask
LocalCluster (127.0.0.1, processes, 1 thread each).

    .venv/bin/python benchmarks/study.py [--runs 40] [--duration 5] [--quick]

Prints ONE JSON object (progress on stderr):

* ``runs_per_s``: {``pool_1`` (in this process), ``pool_2`` (2 worker processes: forked on Linux,
  :func:`coopsym.runs.runner.pool_context`), ``dask_2`` (LocalCluster)}: runs over the wall time of
  :func:`coopsym.study.run_study` (rows and CSV written as in a real study, no report). The pool's time includes
  starting its processes (a real study pays that too); the cluster is started, and its workers warmed by one run
  each, before the clock starts (a cluster outlives studies).
* ``cpu_s``: {``pool_1``, ``pool_2`` (this process and its workers together)}: the CPU time of the same calls.
* ``loop_cpu_s``: the compiled loop's CPU time for one run (the least of 7 calls, nothing around them).
* ``overhead_per_run_cpu_s``: {``pool_1``, ``pool_2``}: CPU time per run minus ``loop_cpu_s``: what the study
  adds to each run (initial state, packaging, summary, the row file and CSV line; for the pool, starting the
  workers and sending runs and rows between processes too). CPU time, so it holds under load.
* ``projected_speedup_2_over_1``: pool_1's CPU time over half pool_2's: the speed-up two idle cores would give
  (the load of the moment does not enter it). ``speedup_2_over_1``: the measured one (wall time; only
  meaningful on an otherwise idle machine: ``loadavg_1min_at_start`` says how busy it was).
* ``dask_over_pool``: pool_2 runs/s over dask_2 runs/s (> 1: Dask's per-task overhead costs that factor).
* ``run_s``: one run's wall time inside the study (from the rows: set-up lookup, loop, packaging, metrics).
* ``overhead_per_run_s``: pool_1's wall time per run minus ``run_s``: what recording a row adds in wall time.

``--no-dask`` leaves the Dask cluster out.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time

import numpy as np


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def batch(runs: int, duration: float) -> dict:
    return {"study": {"name": "bench", "controllers": ["cac"], "seed": 1, "draws": runs,
                      "metrics": ["final_position_error"]},
            "base": {"duration": duration},
            "parameters": {"payload_mass_scale": {"distribution": "uniform", "low": 0.5, "high": 2.0},
                           "alpha": {"distribution": "uniform", "low": 0.0, "high": 2.5}}}


def timed(study, **backend) -> tuple[float, float, list]:
    """(wall, CPU time of this process and of the children it reaped, rows) of one study."""
    from coopsym.study import run_study

    with tempfile.TemporaryDirectory() as out:
        start, cpu = time.perf_counter(), _cpu()
        outcome = run_study(study, out, progress=False, report=False, **backend)
        return time.perf_counter() - start, _cpu() - cpu, list(outcome.rows)


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def loop_cpu(study) -> float:
    """The compiled loop's CPU time for one run of ``study`` (the least of 7 calls: the load of other processes
    only ever adds to it)."""
    from coopsym.runs import initial_state, setup_run

    setup = setup_run(study.runs[0].config)
    X0, w = initial_state(setup), setup.parameter_vector()
    times = []
    for _ in range(7):
        c = time.process_time()
        setup.loop.run(X0, w)
        times.append(time.process_time() - c)
    return float(min(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--quick", action="store_true", help="4 runs of 0.2 s, no Dask")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.duration, args.no_dask = 4, 0.2, True
    from coopsym.study import study_from_dict

    study = study_from_dict(batch(args.runs, args.duration))
    log("warm-up (compile or load the loop)")
    timed(study_from_dict(batch(1, args.duration)), processes=1)
    out = {"benchmark": "study", "quick": args.quick, "runs": args.runs, "duration_s": args.duration,
           "cpu_count": os.cpu_count(), "loadavg_1min_at_start": os.getloadavg()[0], "platform": platform.platform(),
           "runs_per_s": {}, "cpu_s": {}, "overhead_per_run_cpu_s": {}}
    out["loop_cpu_s"] = loop_cpu(study)
    rows = {}
    for name, procs in (("pool_1", 1), ("pool_2", 2)):
        wall, cpu, rows[name] = timed(study, processes=procs)
        out["runs_per_s"][name] = args.runs / wall
        out["cpu_s"][name] = cpu
        out["overhead_per_run_cpu_s"][name] = cpu / args.runs - out["loop_cpu_s"]
        log(f"{name}: {wall:.2f} s wall, {cpu:.2f} s CPU")
    out["run_s"] = float(np.median([r["wall_time_s"] for r in rows["pool_1"]]))
    out["overhead_per_run_s"] = 1.0 / out["runs_per_s"]["pool_1"] - out["run_s"]
    out["speedup_2_over_1"] = out["runs_per_s"]["pool_2"] / out["runs_per_s"]["pool_1"]
    out["projected_speedup_2_over_1"] = out["cpu_s"]["pool_1"] / (out["cpu_s"]["pool_2"] / 2)
    if args.no_dask:
        print(json.dumps(out, indent=2))
        return
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        timed(study_from_dict(batch(4, args.duration)), client=client)  # each worker imports and loads the loop
        wall, _, _ = timed(study, client=client)
        out["runs_per_s"]["dask_2"] = args.runs / wall
        log(f"dask_2: {wall:.2f} s")
    out["dask_over_pool"] = out["runs_per_s"]["pool_2"] / out["runs_per_s"]["dask_2"]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
