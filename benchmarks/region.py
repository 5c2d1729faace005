"""Proof steps over a region: how fast the counterexample search samples and how long the certificates take, per
claim of the CAC's proof (Theorem 4.3.1) on the run's envelope x 1.5, compiled C against CasADi's VM.

    .venv/bin/python benchmarks/region.py [--json] [--quick] [--samples N]

Prints ONE JSON object (with --json; a table on stderr either way): per claim, samples per second with the
compiled batched Function (``c``) and with the uncompiled CasADi VM (``vm``), their ratio, the certificate's
method, verdict and seconds. The sampling rate is CPU-bound and single-threaded; the machine's load is reported
(os.getloadavg) because a shared machine slows it. --quick: a 2 s run, 5,000 samples, no ipopt starts (the
JSON keys are the same; the default test suite runs it).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--samples", type=int, default=None)
    args = p.parse_args()
    samples = args.samples or (5_000 if args.quick else 200_000)
    duration = 2.0 if args.quick else 5.0

    from coopsym.thesis.proof_regions import default_region, proof_claims
    from coopsym.region import check_claim
    from coopsym.runs import make_config, setup_run, simulate_partial, with_scenario

    setup = setup_run(with_scenario(make_config("cac", alpha=0.0, duration=duration)))
    res = simulate_partial(setup)
    region = default_region(setup, res)
    out = {"benchmark": "region", "controller": "cac", "duration_s": duration, "samples": samples,
           "load_average": list(os.getloadavg()), "claims": {}}
    for claim in proof_claims(setup):
        sub = region.restricted(claim.function.name_in())
        row = {}
        for backend in ("c", "vm"):
            n = samples if backend == "c" else max(1000, samples // 20)
            r = check_claim(claim, sub, samples=n, starts=0, backend=backend)
            row[f"samples_per_second_{backend}"] = r.samples_per_second
        t = time.perf_counter()
        cert = check_claim(claim, sub, samples=1000, starts=0, certify=True)
        row.update({"ratio_c_over_vm": row["samples_per_second_c"] / row["samples_per_second_vm"],
                    "certificate": cert.certificate.get("method"), "verdict": cert.verdict,
                    "certify_seconds": float(cert.certificate.get("seconds", time.perf_counter() - t)),
                    "dimension": sub.size})
        out["claims"][claim.id] = row
        print(f"{claim.id:42s} {row['samples_per_second_c']:12.0f}/s C {row['samples_per_second_vm']:10.0f}/s VM "
              f"x{row['ratio_c_over_vm']:6.1f}  {cert.verdict:10s} {row['certify_seconds']:.2f} s", file=sys.stderr)
    out["interval_backends"] = _interval_backends(region, proof_claims(setup), boxes=200 if args.quick else 2000)
    if args.json:
        print(json.dumps(out))
    return 0


def _arb_evaluate(prog, lo, hi):
    """The program in python-flint's arb balls, one box (1-D lo, hi) at a time: the library the issue names."""
    import flint

    reg = [None] * prog.n_registers
    out = None
    for st in prog.steps:
        op, a = st.op, st.args
        if op == "INPUT":
            k = a[1]
            r = flint.arb((lo[k] + hi[k]) / 2, (hi[k] - lo[k]) / 2)
        elif op == "OUTPUT":
            out = reg[a[0]]
            continue
        elif op == "CONST":
            r = flint.arb(st.value)
        elif op == "ASSIGN":
            r = reg[a[0]]
        elif op in ("ADD", "SUB", "MUL", "DIV"):
            x, y = reg[a[0]], reg[a[1]]
            r = {"ADD": x + y, "SUB": x - y, "MUL": x * y, "DIV": x / y if not y.contains(0) else flint.arb(0, float("inf"))}[op]
        elif op == "NEG":
            r = -reg[a[0]]
        elif op == "SQ":
            r = reg[a[0]] ** 2
        elif op == "TWICE":
            r = 2 * reg[a[0]]
        elif op in ("SIN", "COS", "EXP", "SQRT"):
            r = getattr(reg[a[0]], op.lower())()
        elif op in ("CONSTPOW", "POW"):
            r = reg[a[0]] ** reg[a[1]]
        elif op == "FABS":
            r = abs(reg[a[0]])
        else:
            raise ValueError(op)
        reg[st.out[0]] = r
    return out


def _interval_backends(region, claims, *, boxes: int) -> dict:
    """Boxes per second of the numpy interval evaluation (all boxes in one vectorized pass) and of arb balls
    (python-flint, box by box), on the same random boxes of each claim's region; the enclosures' widths too."""
    import numpy as np

    from coopsym.region import flatten, program
    from coopsym.region.intervals import evaluate

    try:
        import flint  # noqa: F401
    except ModuleNotFoundError:
        return {"arb": "python-flint is not installed (pip install python-flint): only numpy measured"}
    rows = {}
    rng = np.random.default_rng(0)
    for claim in claims:
        sub = region.restricted(claim.function.name_in())
        prog = program(flatten(claim, sub)[0])
        lo = sub.lo + rng.random((boxes, sub.size)) * (sub.hi - sub.lo) * 0.9
        hi = lo + (sub.hi - lo) * 0.05
        t = time.perf_counter()
        n_lo, n_hi = evaluate(prog, [(lo, hi)])[0]
        t_np = time.perf_counter() - t
        k = max(1, boxes // 10)
        t = time.perf_counter()
        balls = [_arb_evaluate(prog, lo[j], hi[j]) for j in range(k)]
        t_arb = (time.perf_counter() - t) * boxes / k
        w_np = float(np.median(n_hi[:k, 0] - n_lo[:k, 0]))
        w_arb = float(np.median([2 * float(b.rad()) for b in balls]))
        rows[claim.id] = {"numpy_boxes_per_second": boxes / t_np, "arb_boxes_per_second": boxes / t_arb,
                          "numpy_over_arb": t_arb / t_np, "median_width_numpy": w_np, "median_width_arb": w_arb}
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
