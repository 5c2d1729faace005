"""REPORT.md's section on the proof steps over regions: each step of each analysed run, "holds along the run"
beside "holds over the region" (the run's envelope widened x 1.5: a counterexample search by sampling and
multi-start ipopt, :mod:`coopsym.lyapunov.region`), the counterexamples where a step fails, and the residual
sets where V-dot <= 0 holds only outside one, against the error the run settles to."""
from __future__ import annotations

VERDICT = {"proven": "proven", "no counterexample": "holds (no counterexample)", "falsified": "**falsified**",
           "undecided": "undecided"}


def _along(rep: dict, check_id: str) -> str:
    c = next((c for c in rep.get("checks", []) if c["id"] == check_id), None)
    if c is None:
        return "not checked alone"
    return f"{'holds' if c['passed'] else '**fails**'} ({c['max_residual']:.2g})"


def _state(worst: dict | None, keep=("s", "x_err", "eps", "t")) -> str:
    if not worst:
        return ""
    parts = [f"{k} = [{', '.join(f'{v:.3g}' for v in vals)}]" for k, vals in worst.items() if k.startswith(keep)]
    return "; ".join(parts)


def region_markdown(lyap: dict) -> list[str]:
    """The section's lines, from each analysis's ``region`` (its :class:`~coopsym.lyapunov.region.RegionAnalysis`
    as a dict); nothing when no analysis carries one."""
    runs = {k: r["region"] for k, r in lyap.items() if r.get("region")}
    if not runs:
        return []
    samples = max(c["samples"] for r in runs.values() for c in r["region_checks"])
    L = ["## The proof steps over a region, not one run", "",
         f"Each step of the same proofs, claimed over a box of the closed loop's signals: the run's envelope of each "
         f"signal widened x {next(iter(runs.values()))['region']['widen']:g} about its centre (joint angles, rates, "
         f"sliding variables, pose errors, parameter errors, contact forces, eps_i). Per step {samples:,} sampled "
         f"states (Sobol and uniform) on the compiled claim, then multi-start ipopt maximizing the violation "
         f"(`coopsym lyapunov --region`). A search proves nothing; the certificates (exact identities in a prime "
         f"field, interval branch-and-bound) are in [PROOF_REGIONS.md](PROOF_REGIONS.md) "
         f"(`analysis/proof_regions.py`, its own run).", "",
         "| run | step | along the run | over the region | worst violation | the proof says |",
         "|---|---|---|---|---|---|"]
    rep_by = {k: lyap[k] for k in runs}
    for key, reg in runs.items():
        for c in reg["region_checks"]:
            L.append(f"| {key} | `{c['id'].removeprefix('lyap.region.')}` | {_along(rep_by[key], c['along'])} | "
                     f"{VERDICT.get(c['verdict'], c['verdict'])} | {c['worst_violation']:.3g} | {c['expected']} |")
    unexpected = [(k, c) for k, r in runs.items() for c in r["region_checks"]
                  if c["verdict"] == "falsified" and "residual set" not in c["expected"]]
    L += ["", "Where a step the proof states everywhere is falsified over the region:", ""]
    L += [f"* **{k}**, `{c['id']}`: violation {c['worst_violation']:.3g} at {_state(c['worst_state']) or 'see JSON'}"
          for k, c in unexpected] or ["* nowhere: every such step held on every sampled and searched state."]
    sets = [(k, r["residual_set"], next(c for c in r["region_checks"] if c["id"].startswith("lyap.region.vdot")))
            for k, r in runs.items() if r.get("residual_set")]
    if sets:
        L += ["", "V-dot <= 0 falsified near the origin, as a UUB argument allows: the counterexample, and the "
              "smallest level set of V_s = sum_i 1/2 s_i^T D_i s_i + 1/2 x~^T K_i x~ outside which V-dot < 0 on the "
              "region (its ||x~|| radius), against the run's settled error (max over its last quarter):", "",
              "| run | counterexample (s_i, x~) | residual set V_s <= [J] | ||x~|| radius [m, rad] | run settles to "
              "||x~|| | inside? |", "|---|---|---|---|---|---|"]
        for k, r, c in sets:
            settled = r.get("run_settled_x_err")
            inside = "-" if settled is None else ("yes" if settled <= r["x_err_bound"] else "**no**")
            L.append(f"| {k} | {_state(c['worst_state'], ('s', 'x_err'))} | {r['level']:.3g} | "
                     f"{r['x_err_bound']:.3g} | {settled if settled is None else f'{settled:.3g}'} | {inside} |")
    return L + [""]
