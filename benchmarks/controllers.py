"""Fuzzy controllers and the sweep: 30 s AFC and HIC runs at 1 kHz against their targets and the memory bound.

    .venv/bin/python benchmarks/controllers.py

Prints ONE JSON object (progress on stderr):

* ``afc_wall_s``, ``hic_wall_s``: one 30 s run each through the compiled loop (compile excluded, reported apart);
  targets 60 s and 10 s.
* ``afc_memory_bound_s``: the AFC must read and write its whole parameter state every sample (the Gaussian
  memberships make every rule fire): bytes per sample = 2 x 8 x (adapted parameters), times the samples, over the
  copy bandwidth measured here with numpy (``memory_bandwidth_GBps``, a large-array copy).
* ``sweep_wall_s`` with 1 and 2 processes for the same 4-run HIC sweep (30 s each), and the speed-up (a CAC
  run, 0.06 s, is shorter than starting a worker process, so a CAC sweep shows only the pool's overhead).
"""
from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time

import numpy as np


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def bandwidth_gbps() -> float:
    a = np.ones(64 * 2**20 // 8)  # 64 MiB, well above the caches
    b = np.empty_like(a)
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t)
    return 2 * a.nbytes / best / 1e9  # read + write


def main() -> int:
    from coopsym import experiments
    from coopsym import runs as ex

    out: dict = {"benchmark": "controllers", "duration_s": 30.0, "dt_s": 1e-3}
    for c in ("afc", "hic"):
        cfg = ex.make_config(c, duration=30.0)
        t = time.perf_counter()
        loop = ex.compiled_loop(cfg)
        out[f"{c}_build_and_compile_s"] = time.perf_counter() - t
        X0 = ex.initial_state(ex.setup_run(cfg))
        t = time.perf_counter()
        _, logs = loop.run(X0, 0.0)
        out[f"{c}_wall_s"] = time.perf_counter() - t
        out[f"{c}_state_doubles"] = int(sum(s.size for s in loop.controller.initial_states))
        log(f"{c}: {out[f'{c}_wall_s']:.2f} s for 30 s ({out[f'{c}_state_doubles']} controller-state doubles)")
    out["afc_target_s"], out["hic_target_s"] = 60.0, 10.0
    out["afc_over_hic"] = out["afc_wall_s"] / out["hic_wall_s"]
    bw = bandwidth_gbps()
    out["memory_bandwidth_GBps"] = bw
    bytes_per_sample = 2 * 8 * out["afc_state_doubles"]
    out["afc_memory_bound_s"] = bytes_per_sample * 30000 / (bw * 1e9)
    out["afc_wall_over_bound"] = out["afc_wall_s"] / out["afc_memory_bound_s"]
    log(f"memory bound {out['afc_memory_bound_s']:.2f} s at {bw:.1f} GB/s")

    alphas = np.linspace(0.0, 2.5, 4)
    jobs = experiments.sweep_jobs(("hic",), alphas)
    for procs in (1, 2):
        cache = tempfile.mkdtemp(prefix="coopsym_sweep_")
        ex.compiled_loop(ex.make_config("hic"))  # compiled once (on-disk cache) before timing
        t = time.perf_counter()
        ex.run_many(jobs, cache, processes=procs, progress=False)
        out[f"sweep_wall_s_{procs}proc"] = time.perf_counter() - t
        log(f"sweep of {len(jobs)} HIC runs with {procs} process(es): {out[f'sweep_wall_s_{procs}proc']:.2f} s")
    out["sweep_speedup_1_to_2"] = out["sweep_wall_s_1proc"] / out["sweep_wall_s_2proc"]
    out["machine"] = {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                      "python": platform.python_version()}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
