"""One criterion for every claim of the report: the errors a run is judged by, and when it settles.

A run **converges** when, over the last ``WINDOW`` = 5 s of the run, the largest payload position error
|x - x_d| (position part) stays below ``POS_TOL`` = 1 mm *and* the largest internal-force error |f_i - f_d_i|
(force part, worst arm) below ``FORCE_TOL`` = 0.5 N (|f_d| = 10 N). It **settles** at the first time from which
both errors stay below those thresholds to the end of the run (``settling_both``; ``settling_position`` and
``settling_force`` each on its own). Every controller is judged the same way; the position error is against the
reference the controller tracks: x_d, and for FL its stepped reference (logged as ``x_ref1``; its runs last 60 s,
the steps span the first 30 s and the last level, x_d(30 s), is then held).

Numeric only (it reads a :class:`~coopsym.sim.results.SimResult`); :mod:`coopsym.thesis.experiments` stores the
judgement with each run and :mod:`coopsym.report` prints it.
"""
from __future__ import annotations

import numpy as np

POS_TOL, FORCE_TOL, WINDOW = 1e-3, 0.5, 5.0  # m, N, s
LEVER = 0.12  # m: half the thesis payload's length (d = 0.24 m, Table 3.1), the arm of the rotational lines
ORIENT_TOL, MOMENT_TOL = POS_TOL / LEVER, FORCE_TOL * LEVER  # rad, N m: the same lines at the payload's ends
LINES = (1.0, 0.3, 0.1)  # the settling lines, as fractions of (POS_TOL, FORCE_TOL): a comparison of settling
# times is judged at each (a single line can hide a plateau just under it)
MARGINAL = 0.2  # a verdict whose measure lies within +-20 % of its line is "marginal"

CRITERION = (f"**Criterion (every row):** a run *converges* when over the last {WINDOW:g} s its largest payload "
             f"position error |x - x_d| (FL: against its stepped reference) is below {POS_TOL * 1e3:g} mm and its largest internal-force error "
             f"|f_i - f_d_i| (worst arm) below {FORCE_TOL:g} N (|f_d| = 10 N); it *settles* at the first time from "
             f"which both stay below those thresholds to the end of the run (position and force settling are also "
             f"given apart). The orientation |psi - psi_d| and the internal moment |n_i - n_d_i| are judged beside them, at "
             f"the same lines at the payload's ends ({ORIENT_TOL * 1e3:.3g} mrad, {MOMENT_TOL:g} N m: the lines times "
             f"or over the half-length {LEVER:g} m). Every row states its measure, its line and its **margin**: how "
             f"far the measure is from the line, as a fraction of the line (positive: on the side the claim needs; "
             f"a row of several parts takes the part nearest to flipping); within +-{100 * MARGINAL:.0f} % the "
             f"verdict is *marginal*. A claim that one controller is better, slower or cheaper is judged by the "
             f"comparison itself (a ratio, at several settling lines or over repetitions, with its spread), not by "
             f"each side's pass/fail.")


def error_signals(result) -> tuple[np.ndarray, np.ndarray]:
    """(position error [m], worst arm's internal-force error |f_i - f_d_i| [N]) per sample; the position error is
    |x - x_d|, or |x - x_ref| for a run that logs its own reference ``x_ref1`` (FL's stepped reference)."""
    pos, force, _, _ = pose_and_wrench_errors(result)
    return pos, force


def pose_and_wrench_errors(result) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position error [m], worst arm's force error [N], orientation error [rad], worst arm's internal-moment
    error [N m]) per sample: the position and force parts of :func:`error_signals` and the rest of the pose and
    wrench errors (planar: psi and the moment; spatial: roll-pitch-yaw and the moment vector, as norms)."""
    x_err = result["x"] - result["x_ref1"] if "x_ref1" in result.signals else result["x_err"]
    n_pos = 3 if x_err.shape[1] == 6 else 2
    pos = np.linalg.norm(x_err[:, :n_pos], axis=1)
    orient = np.linalg.norm(x_err[:, n_pos:], axis=1)
    m = sum(1 for k in result.signals if k.startswith("f_err"))
    f = [result[f"f_err{i + 1}"] for i in range(m)]
    force = np.max([np.linalg.norm(fi[:, :n_pos], axis=1) for fi in f], axis=0)
    moment = np.max([np.linalg.norm(fi[:, n_pos:], axis=1) for fi in f], axis=0)
    return pos, force, orient, moment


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
    pos, force, orient, moment = pose_and_wrench_errors(result)
    if t.size == 0:
        return {"position": None, "force": None, "orientation": None, "moment": None, "converged": False,
                "settling_position": None, "settling_force": None, "settling_both": None, "settling_lines": {},
                "position_half": None, "force_half": None}
    end = t[-1] if result.diverged is None else float(result.meta["config"]["run"]["duration"])
    last = t >= t[-1] - window + 1e-12
    half = (t >= end / 2 - window) & (t < end / 2)
    both = np.maximum(pos / pos_tol, force / force_tol)
    out = {"position": float(pos[last].max()), "force": float(force[last].max()),
           "orientation": float(orient[last].max()), "moment": float(moment[last].max()),
           "settling_position": settling_time(t, pos, pos_tol), "settling_force": settling_time(t, force, force_tol),
           "settling_both": settling_time(t, both, 1.0),
           "settling_lines": {f"{f:g}": settling_time(t, both, f) for f in LINES},
           "position_half": float(pos[half].max()) if half.any() else None,
           "force_half": float(force[half].max()) if half.any() else None}
    out["converged"] = bool(result.diverged is None and out["position"] < pos_tol and out["force"] < force_tol)
    if result.diverged is not None:
        out["settling_position"] = out["settling_force"] = out["settling_both"] = None
        out["settling_lines"] = {k: None for k in out["settling_lines"]}
    return out


def step_residuals(result, steps: int, span: float) -> dict:
    """A staircase reference of ``steps`` equal steps over [0, ``span``) (FL, Sec. 4.2.3): the position and force
    errors at the end of each step (the mean over its last 10 %, before the next step), what "the errors increase
    after each excitation cycle" is read on. Steps the run did not reach (it diverged) are left out."""
    t = result.time
    pos, force = error_signals(result)
    h = span / steps
    out = {"position": [], "force": []}
    for k in range(steps):
        sel = (t >= (k + 0.9) * h) & (t < (k + 1) * h - 1e-12)
        if not sel.any() or t[-1] < (k + 1) * h - 2 * (t[1] - t[0] if t.size > 1 else 0):
            break
        out["position"].append(float(np.mean(pos[sel])))
        out["force"].append(float(np.mean(force[sel])))
    return out


def chattering(result, *, window: float = WINDOW) -> float:
    """Mean |tau_k - tau_(k-1)| per sample over the last ``window`` s, worst joint [N m]: how much the torque
    switches (the robust term -W sgn(s) of (6.24), (7.35) makes it chatter)."""
    last = result.time >= result.time[-1] - window
    m = sum(1 for k in result.signals if k.startswith("tau") and k[3:].isdigit())
    return max(float(np.abs(np.diff(result[f"tau{i + 1}"][last], axis=0)).mean(axis=0).max()) for i in range(m))
