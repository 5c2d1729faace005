"""One criterion for every claim of the report: the errors a run is judged by, and when it settles.

A run **converges** when, over the last ``WINDOW`` = 5 s of the run, the largest payload position error
|x - x_d| (position part) stays below ``POS_TOL`` = 1 mm *and* the largest internal-force error |f_i - f_d_i|
(force part, worst arm) below ``FORCE_TOL`` = 0.5 N (|f_d| = 10 N). It **settles** at the first time from which
both errors stay below those thresholds to the end of the run (``settling_both``; ``settling_position`` and
``settling_force`` each on its own). Every controller is judged the same way; the position error is against the
reference the controller tracks: x_d, and for FL its stepped reference (logged as ``x_ref1``; its runs last 60 s,
the steps span the first 30 s and the last level, x_d(30 s), is then held).

Numeric only (it reads a :class:`~coopsym.sim.results.SimResult`); :mod:`coopsym.experiments` stores the
judgement with each run and :mod:`coopsym.report` prints it.
"""
from __future__ import annotations

import numpy as np

POS_TOL, FORCE_TOL, WINDOW = 1e-3, 0.5, 5.0  # m, N, s

CRITERION = (f"**Criterion (every row):** a run *converges* when over the last {WINDOW:g} s its largest payload "
             f"position error |x - x_d| (FL: against its stepped reference) is below {POS_TOL * 1e3:g} mm and its largest internal-force error "
             f"|f_i - f_d_i| (worst arm) below {FORCE_TOL:g} N (|f_d| = 10 N); it *settles* at the first time from "
             f"which both stay below those thresholds to the end of the run (position and force settling are also "
             f"given apart). A claim that one controller is better compares these numbers.")


def error_signals(result) -> tuple[np.ndarray, np.ndarray]:
    """(position error [m], worst arm's internal-force error |f_i - f_d_i| [N]) per sample; the position error is
    |x - x_d|, or |x - x_ref| for a run that logs its own reference ``x_ref1`` (FL's stepped reference)."""
    x_err = result["x"] - result["x_ref1"] if "x_ref1" in result.signals else result["x_err"]
    n_pos = 3 if x_err.shape[1] == 6 else 2
    pos = np.linalg.norm(x_err[:, :n_pos], axis=1)
    m = sum(1 for k in result.signals if k.startswith("f_err"))
    force = np.max([np.linalg.norm(result[f"f_err{i + 1}"][:, :n_pos], axis=1) for i in range(m)], axis=0)
    return pos, force


def settling_time(time: np.ndarray, error: np.ndarray, tol: float) -> float | None:
    """The first time from which ``error`` stays below ``tol`` to the end (None: it ends above)."""
    outside = np.flatnonzero(~(error < tol))  # NaN counts as outside
    if outside.size == 0:
        return 0.0
    k = outside[-1] + 1
    return float(time[k]) if k < time.size else None


def judge(result, *, pos_tol: float = POS_TOL, force_tol: float = FORCE_TOL, window: float = WINDOW) -> dict:
    """The criterion's numbers for one run: ``position`` / ``force`` (max over the last ``window`` s),
    ``converged``, ``settling_position`` / ``settling_force`` / ``settling_both`` [s] (None: never), and
    ``force_half`` / ``position_half``: the same maxima over the ``window`` s before the run's half-way point (a
    60 s FL run's motion ends there: growth after it shows as ``force`` > ``force_half``). A diverged run
    (partial) is judged on what it has and never converges."""
    t = result.time
    pos, force = error_signals(result)
    if t.size == 0:
        return {"position": None, "force": None, "converged": False, "settling_position": None,
                "settling_force": None, "settling_both": None, "position_half": None, "force_half": None}
    end = t[-1] if result.diverged is None else float(result.meta["config"]["run"]["duration"])
    last = t >= t[-1] - window + 1e-12
    half = (t >= end / 2 - window) & (t < end / 2)
    both = np.maximum(pos / pos_tol, force / force_tol)
    out = {"position": float(pos[last].max()), "force": float(force[last].max()),
           "settling_position": settling_time(t, pos, pos_tol), "settling_force": settling_time(t, force, force_tol),
           "settling_both": settling_time(t, both, 1.0),
           "position_half": float(pos[half].max()) if half.any() else None,
           "force_half": float(force[half].max()) if half.any() else None}
    out["converged"] = bool(result.diverged is None and out["position"] < pos_tol and out["force"] < force_tol)
    if result.diverged is not None:
        out["settling_position"] = out["settling_force"] = out["settling_both"] = None
    return out


def chattering(result, *, window: float = WINDOW) -> float:
    """Mean |tau_k - tau_(k-1)| per sample over the last ``window`` s, worst joint [N m]: how much the torque
    switches (the robust term -W sgn(s) of (6.24), (7.35) makes it chatter)."""
    last = result.time >= result.time[-1] - window
    m = sum(1 for k in result.signals if k.startswith("tau") and k[3:].isdigit())
    return max(float(np.abs(np.diff(result[f"tau{i + 1}"][last], axis=0)).mean(axis=0).max()) for i in range(m))
