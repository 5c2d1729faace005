"""A study's statistics, per controller, from its rows only: counts by status, the fraction converged and
diverged, and each metric's n, mean, median, 95th percentile and maximum over the finished runs."""
from __future__ import annotations

import math

import numpy as np

from .plan import STATUSES, Study

# ------------------------------------------------------------------------------------------- statistics
def summary_statistics(study: Study, rows) -> dict:
    """Per controller: run counts by status, the fractions converged (ok and final position error below
    ``converged_below``) and diverged, and mean / median / p95 / max of every metric over its ok runs (finite
    values; a diverged run's errors are those of its partial result and are left out)."""
    out = {}
    for c in study.controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        n = len(mine)
        entry = {"runs": n, **{s: sum(1 for r in mine if r["status"] == s) for s in STATUSES}}
        conv = [r for r in ok if r["final_position_error"] is not None
                and float(r["final_position_error"]) < study.converged_below]
        entry["fraction_converged"] = len(conv) / n if n else math.nan
        entry["fraction_diverged"] = entry["diverged"] / n if n else math.nan
        metrics = {}
        for m in study.metrics:
            vals = np.array([float(r[m]) for r in ok if r.get(m) is not None], dtype=float)
            vals = vals[np.isfinite(vals)]
            metrics[m] = ({"n": int(vals.size), "mean": float(vals.mean()), "median": float(np.median(vals)),
                           "p95": float(np.percentile(vals, 95)), "max": float(vals.max())} if vals.size
                          else {"n": 0, "mean": None, "median": None, "p95": None, "max": None})
        entry["metrics"] = metrics
        out[c] = entry
    return {"study": study.name, "fingerprint": study.fingerprint, "converged_below": study.converged_below,
            "controllers": out}


