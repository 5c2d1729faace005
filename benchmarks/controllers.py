"""The fuzzy controllers at the machine's limit: 30 s AFC, HIC and CAC runs at 1 kHz, before and after the in-place
parameter kernels (coopsym.sim.split_loop), thresholded firing, and the measured compute bound.

    .venv/bin/python benchmarks/controllers.py [--json] [--reps 3] [--duration 30] [--quick]

Prints ONE JSON object on stdout (progress on stderr). Every number is measured in this run, on this machine,
``--reps`` repetitions each: the best is reported and the range [min, max] beside it. Wall time is what a user
waits; CPU time (``time.process_time``) is what the run itself costs, less sensitive to other load on a shared
machine. Modes: ``casadi`` (the whole-law loop, as before the kernels), ``exact`` (in place, bit for bit the same
results), ``fast`` (in place, vectorized, -O3 -march=native; what the headline numbers use).

The interface the checks read: ``afc_wall_s``, ``hic_wall_s`` (fast mode, exact firing), ``afc_sparse_wall_s``
(fast, firing threshold 1e-3), ``afc_sparse_final_error_change`` (relative change of the final payload position
error against threshold 0), ``afc_wall_over_bound``, ``controller_cpu_us`` (per controller and mode: run CPU
minus the plant-only run's, per sample), ``afc_over_hic_cpu``, ``exact_mode_bitwise_equal`` (the exact mode
against the stored runs of the loop before the kernels, tests/data/fuzzy_loop_a568ddb.npz). ``--quick``: 0.1 s
runs, one repetition, the fast mode only for HIC and AFC, thresholds 0 and 1e-3, one pass of the bound's loops,
and no bitwise comparison (``exact_mode_bitwise_equal`` is then null); the same keys.

Compute bound: the AFC's kernel must, per sample and adapted parameter, multiply-add it into U, square-add it into
||Theta||^2 and step it (6 flops), and read and write it once (16 bytes); ``flop_rate_Gflops`` is measured with a
register-resident multiply-add loop and ``inplace_bandwidth_GBps`` with an in-place multiply-add over a buffer the
size of the AFC's parameters, both C compiled here with the fast mode's flags. The bound per sample is the larger
of flops / rate and bytes / bandwidth (the two overlap).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
THRESHOLDS = (0.0, 1e-6, 1e-3, 1e-2)
THESIS_AFC_OVER_HIC = 11.0

_BOUND_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char** argv) {
  long n = atol(argv[1]), reps = atol(argv[2]), i, r;
  double* a = malloc(sizeof(double) * n), best_bw = 0, best_fl = 0, acc[32] = {0}, x = 1.0000001, y = 1e-9;
  for (i = 0; i < n; ++i) a[i] = 1.0 / (i + 1);
  for (r = 0; r < reps; ++r) {             /* in-place stream: read, multiply-add, write back */
    double t = now(), s = 0.999999;
    for (i = 0; i < n; ++i) a[i] = a[i] * s + y;
    t = now() - t;
    if (16.0 * n / t > best_bw) best_bw = 16.0 * n / t;
  }
  for (r = 0; r < reps; ++r) {             /* multiply-adds on 32 independent registers' worth of chains */
    long k, m = 20000000;
    double t = now();
    for (k = 0; k < m; ++k)
      for (i = 0; i < 32; ++i) acc[i] = acc[i] * x + y;
    t = now() - t;
    if (2.0 * 32 * m / t > best_fl) best_fl = 2.0 * 32 * m / t;
  }
  for (i = 1; i < 32; ++i) acc[0] += acc[i];
  printf("%.6e %.6e %.3e\n", best_fl, best_bw, acc[0] + a[n / 2]);
  return 0;
}
"""


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def ratio(a: float, b: float) -> float | None:
    """a / b, or None when b is not positive (a run too short to separate the controller from the plant)."""
    return a / b if b > 0 else None


def stat(values) -> dict:
    return {"best": float(min(values)), "range": [float(min(values)), float(max(values))]}


def measured_bound(n_params: int, reps: int = 7) -> tuple[float, float]:
    """(flop rate [flop/s], in-place bandwidth [byte/s]) of this machine, C compiled with the fast flags: the best
    of ``reps`` passes of each loop (a flop pass is 1.3 Gflop)."""
    from coopsym.codegen import find_compiler
    from coopsym.sim.split_loop import FAST_FLAGS

    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp) / "bound.c", Path(tmp) / "bound"
        src.write_text(_BOUND_C)
        flags = [f for f in FAST_FLAGS if f not in ("-fPIC", "-shared")]
        subprocess.run([find_compiler(), *flags, "-o", str(exe), str(src)], check=True)
        out = subprocess.run([str(exe), str(n_params), str(reps)], capture_output=True, text=True, check=True).stdout
    fl, bw, _ = out.split()
    return float(fl), float(bw)


def timed_runs(loop, X0, reps: int, alpha: float = 0.0):
    walls, cpus, out = [], [], None
    for _ in range(reps):
        c, w = time.process_time(), time.perf_counter()
        out = loop.run(X0, alpha)
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return walls, cpus, out


def exact_mode_bitwise_equal() -> bool:
    sys.path.insert(0, str(ROOT / "tests" / "data"))
    import make_fuzzy_loop_reference as R

    ref = np.load(ROOT / "tests" / "data" / "fuzzy_loop_a568ddb.npz")
    equal = True
    for name, spec in R.RUNS.items():
        loop, Zf, logs = R.run(spec, fuzzy_kernel="exact")
        same = logs.tobytes() == ref[f"{name}_logs"].tobytes() and R.digest(Zf) == str(ref[f"{name}_final_sha256"])
        log(f"exact mode, {name}: {'bit for bit equal' if same else 'DIFFERENT'}")
        equal = equal and same
    return equal


def main() -> int:
    from coopsym import runs as ex
    from coopsym.thesis import gains as thesis_gains

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="JSON only on stdout (the default output is JSON too)")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--quick", action="store_true", help="0.1 s, 1 repetition, fast mode only, 2 thresholds")
    args = p.parse_args()
    if args.quick:
        args.duration, args.reps = 0.1, 1
    fuzzy_modes = ("fast",) if args.quick else ("casadi", "exact", "fast")
    thresholds = (0.0, 1e-3) if args.quick else THRESHOLDS
    T, reps = args.duration, args.reps
    out: dict = {"benchmark": "controllers", "quick": args.quick, "duration_s": T, "dt_s": 1e-3, "repetitions": reps,
                 "report_mode": "fast", "modes": {}}

    X0 = None
    cpu_per_sample: dict = {}
    for c, modes in (("none", ("casadi",)), ("cac", ("casadi",)), ("hic", fuzzy_modes), ("afc", fuzzy_modes)):
        for mode in modes:
            cfg = ex.make_config(c, duration=T, fuzzy_kernel=mode)
            t = time.perf_counter()
            setup = ex.setup_run(cfg)
            loop = setup.loop
            build = time.perf_counter() - t
            X0 = ex.initial_state(setup)
            walls, cpus, _ = timed_runs(loop, X0, reps)
            key = f"{c}_{mode}"
            out["modes"][key] = {"wall_s": stat(walls), "cpu_s": stat(cpus), "build_and_compile_s": build,
                                 "kernel": loop.kernel}
            cpu_per_sample[key] = min(cpus) / loop.n_steps
            log(f"{key}: wall {min(walls):.3f}-{max(walls):.3f} s, CPU {min(cpus):.3f}-{max(cpus):.3f} s "
                f"for {T:g} s (built in {build:.1f} s)")
    plant = cpu_per_sample.pop("none_casadi")
    out["plant_only_cpu_us"] = plant * 1e6
    out["controller_cpu_us"] = {k: max(v - plant, 0.0) * 1e6 for k, v in cpu_per_sample.items()}
    out["afc_wall_s"] = out["modes"]["afc_fast"]["wall_s"]["best"]
    out["hic_wall_s"] = out["modes"]["hic_fast"]["wall_s"]["best"]
    out["cac_real_time_factor"] = T / out["modes"]["cac_casadi"]["wall_s"]["best"]
    out["cac_real_time_factor_cpu"] = T / out["modes"]["cac_casadi"]["cpu_s"]["best"]
    cu = out["controller_cpu_us"]
    out["afc_over_hic_cpu"] = ratio(cu["afc_fast"], cu["hic_fast"])
    out["afc_over_hic_cpu_by_mode"] = {m: ratio(cu[f"afc_{m}"], cu[f"hic_{m}"]) for m in fuzzy_modes}
    out["thesis_afc_over_hic"] = THESIS_AFC_OVER_HIC
    out["afc_speedup_cpu"] = {m: out["modes"]["afc_casadi"]["cpu_s"]["best"] / out["modes"][f"afc_{m}"]["cpu_s"]["best"]
                              for m in ("exact", "fast") if "afc_casadi" in out["modes"]}

    # compute bound of the AFC's kernel
    loop = ex.compiled_loop(ex.make_config("afc", duration=T, fuzzy_kernel="fast"))
    n_params = sum(b.rows * b.cols for law in loop.controller.split for b in law.blocks)
    rate, bw = measured_bound(n_params, reps=1 if args.quick else 7)
    flops, nbytes = 6.0 * n_params, 16.0 * n_params
    bound = max(flops / rate, nbytes / bw) * loop.n_steps
    out["bound"] = {"adapted_parameters": n_params, "flops_per_sample": flops, "bytes_per_sample": nbytes,
                    "flop_rate_Gflops": rate / 1e9, "inplace_bandwidth_GBps": bw / 1e9,
                    "flop_time_per_sample_us": flops / rate * 1e6, "memory_time_per_sample_us": nbytes / bw * 1e6,
                    "afc_bound_s": bound}
    out["afc_wall_over_bound"] = out["afc_wall_s"] / bound
    out["afc_cpu_over_bound"] = out["modes"]["afc_fast"]["cpu_s"]["best"] / bound
    log(f"bound: {flops / 1e6:.2f} Mflop at {rate / 1e9:.1f} Gflop/s, {nbytes / 1e6:.2f} MB at {bw / 1e9:.1f} GB/s "
        f"in place -> {bound:.2f} s per {T:g} s run; AFC wall / bound = {out['afc_wall_over_bound']:.2f}")

    # thresholded firing, fast (sparse) kernel
    rows, base_err = [], None
    ref_x = None
    for thr in thresholds:
        gains = dataclasses.replace(thesis_gains.THESIS_AFC_GAINS, firing_threshold=thr or None)
        cfg = ex.make_config("afc", duration=T, gains=gains, fuzzy_kernel="fast")
        setup = ex.setup_run(cfg)
        loop = setup.loop
        walls, cpus, (Zf, logs) = timed_runs(loop, X0, reps)
        fired, evaluations, visited = loop.runner.last_stats
        res = ex.package(setup, Zf, logs, min(walls))
        err = res.summary["final_position_error"]
        x = res["x"]
        if thr == 0.0:
            base_err, ref_x = err, x
        row = {"threshold": thr, "wall_s": stat(walls), "cpu_s": stat(cpus),
               "rules_fired_per_system_sample": fired / evaluations,
               "rows_visited_per_system_sample": visited / evaluations, "rules_per_system": 15625,
               "final_position_error": err, "final_force_error": res.summary["final_force_error"],
               "final_error_change": (err - base_err) / base_err,
               "max_payload_pose_difference_from_threshold_0": float(np.abs(x - ref_x).max())}
        rows.append(row)
        log(f"threshold {thr:g}: wall {min(walls):.3f} s, CPU {min(cpus):.3f} s, {fired / evaluations:.0f} of 15625 rules "
            f"fire per system and sample ({visited / evaluations:.0f} rows visited), final position error {err:.4g} "
            f"({row['final_error_change']:+.2%})")
    out["thresholds"] = rows
    sparse = next(r for r in rows if r["threshold"] == 1e-3)
    out["afc_sparse_wall_s"] = sparse["wall_s"]["best"]
    out["afc_sparse_final_error_change"] = abs(sparse["final_error_change"])

    out["exact_mode_bitwise_equal"] = None if args.quick else exact_mode_bitwise_equal()
    out["machine"] = {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                      "python": platform.python_version(), "load_average": os.getloadavg()}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
