"""Report sections for the comparisons the thesis makes and the claims table does not spell out: FL as printed
against its variant, the CAC's effort against FL's per joint (Sec. 4.3.3), the robust term (6.24, 7.35), the
superimposed controllers, and which of the thesis's figures have a counterpart. Reads stored numbers only."""
from __future__ import annotations

import math

from .figures import NOT_MADE
from .verdicts import FORCE_TOL, POS_TOL


def _fmt(x, digits=3):
    return "-" if x is None else f"{x:.{digits}g}"


FL_RUNS = (("fl_exact", "rigid", "exact", "-"), ("fl_model_1.01", "rigid", "1.01 x", "no"),
           ("fl_model_1.01_force_scaled", "rigid", "1.01 x", "yes"), ("fl_exact_compliant", "compliant", "exact", "-"),
           ("fl_model_1.01_compliant", "compliant", "1.01 x", "no"),
           ("fl_model_1.01_force_scaled_compliant", "compliant", "1.01 x", "yes"),
           ("fl_ff_exact", "rigid (variant: f_d fed forward)", "exact", "-"),
           ("fl_ff_model_1.01", "rigid (variant: f_d fed forward)", "1.01 x", "no"))

NEARLY_INVISIBLE = 0.05
"""A model error is "nearly invisible" when it moves the criterion's position and force errors (max over the last
5 s) by less than this fraction of their lines (POS_TOL, FORCE_TOL)."""


def _steps(E, key, kind):
    return (E.get(key, {}).get("steps") or {}).get(kind) or []


def _span(values) -> str:
    return f"{_fmt(min(values))}-{_fmt(max(values))}" if values else "-"


def _exact_model(E) -> str:
    """Fig. 4.2-4.3: the position steps tracked, the squeeze not (the force error stays near |f_d|)."""
    p, f = _steps(E, "fl_exact", "position"), _steps(E, "fl_exact", "force")
    if not p or not f:
        return ""
    tracked = max(p) < POS_TOL
    squeezed = max(f) < FORCE_TOL
    fd = E["fl_exact"].get("squeeze")
    s = (f"with the exact model the printed law {'tracks' if tracked else 'does not track'} each position step "
         f"(error at each step's end {_span(p)} m, line {_fmt(POS_TOL)} m) and "
         + (f"tracks the squeeze too (force error {_span(f)} N, line {_fmt(FORCE_TOL)} N: not Fig. 4.2-4.3)"
            if squeezed else f"leaves the squeeze untracked (force error {_span(f)} N at the {len(f)} steps' ends"
            + (f", |f_d| = {_fmt(fd)} N" if fd else "") + ")"))
    if tracked and not squeezed:
        s += ": Fig. 4.2-4.3"
    return s


def _unscaled(E, D) -> str:
    """Fig. 4.5's growth: the internal-force error rising from step to step and after the motion stops."""
    f = _steps(E, "fl_model_1.01", "force")
    if len(f) < 2:
        return ""
    j, rising = E["fl_model_1.01"]["criterion"], sum(b > a for a, b in zip(f, f[1:]))
    span = E["fl_model_1.01"].get("staircase_s", 30.0)
    s = ("with the 1.01 x model and the force term unscaled the rigid chain's internal-force error "
         + ("grows at every step" if rising == len(f) - 1 else f"rises at {rising} of {len(f) - 1} steps")
         + f" ({_fmt(f[0])} to {_fmt(f[-1])} N)")
    growth = rising == len(f) - 1 and j["force"] > FORCE_TOL
    if j.get("force_half") is not None:
        s += (" and keeps growing after the motion stops" if j["force"] > j["force_half"] else
              " and stops growing once the motion stops")
        s += (f" ({_fmt(j['force_half'])} N in the 5 s before {span:g} s, {_fmt(j['force'])} N in the last 5 s"
              + ("; Fig. 4.5's growth)" if growth else ")"))
    elif growth:
        s += " (Fig. 4.5's growth)"
    if D.get("fl_model_1.01"):
        s += f", and it diverges at {_fmt(D['fl_model_1.01']['time'], 4)} s"
    else:
        s += (" while the position still settles" if j["position"] < POS_TOL else
              f" and the position does not settle ({_fmt(j['position'])} m)") + ", no divergence in the run"
    return s


def _scaled(E, D) -> str:
    """Fig. 4.4's instability "towards the end": when (and whether) the run with the force term scaled diverges."""
    key = "fl_model_1.01_force_scaled"
    if key not in E:
        return ""
    d, span = D.get(key), E[key].get("staircase_s", 30.0)
    if not d:
        return "with the force term scaled too it does not diverge in the run (no instability)"
    t = d["time"]
    when = ("at the start rather than 'towards the end'" if t < 0.7 * span else
            "towards the end, as in Fig. 4.4" if t <= span else "only after the motion has ended")
    return f"with the force term scaled too it diverges at {_fmt(t, 4)} s (instability, {when})"


def _compliant(E) -> str:
    """How much the 1 % model error changes the compliant grasp's criterion numbers (against its exact model)."""
    ref = E.get("fl_exact_compliant", {}).get("criterion")
    keys = [k for k in ("fl_model_1.01_compliant", "fl_model_1.01_force_scaled_compliant") if k in E]
    if not ref or not keys:
        return ""
    lines = {"position": POS_TOL, "force": FORCE_TOL}
    vals = [(E[k]["criterion"].get(m), ref.get(m), lines[m]) for k in keys for m in lines]
    moved = max((abs(a - b) / line if a is not None and b is not None else math.inf) for a, b, line in vals)
    rigid = E.get("fl_exact", {}).get("criterion"), E.get("fl_model_1.01", {}).get("criterion")
    against = ""
    if all(rigid):
        rigid_moved = abs(rigid[1]["force"] - rigid[0]["force"]) / FORCE_TOL
        against = f"; on the rigid chain, the force error by {_fmt(100 * rigid_moved)} %"
    return ("the compliant grasp's springs make the 1 % model error "
            + ("nearly invisible" if moved < NEARLY_INVISIBLE else "visible")
            + f" (it moves the criterion's position and force errors by at most {_fmt(100 * moved, 2)} % of "
              f"their lines{against})")


def _variant(E, D) -> str:
    """The f_d-feedforward variant: it tracks the squeeze, so it reproduces neither figure."""
    if "fl_ff_exact" not in E:
        return ""
    fe = E["fl_ff_exact"]["criterion"]["force"]
    m = E.get("fl_ff_model_1.01")
    s = (f"The f_d-feedforward variant {'tracks' if fe < FORCE_TOL else 'does not track'} the squeeze open-loop "
         f"(force error {_fmt(fe)} N with the exact model")
    grows = None
    if m:
        fm = m["criterion"]["force"]
        grows = fm > FORCE_TOL or bool(D.get("fl_ff_model_1.01"))
        s += f", {_fmt(fm)} N with the 1.01 x model" + (", diverged" if D.get("fl_ff_model_1.01") else "")
    s += ")"
    figs = [f for f, ok in (("Fig. 4.2-4.3", fe >= FORCE_TOL), ("Fig. 4.4-4.5", grows)) if ok]
    return s + (" and reproduces neither figure." if not figs else f" and reproduces {' and '.join(figs)}.")


def fl_verdict(data_experiments: dict) -> str:
    """Which of Figs. 4.2-4.5 the FL runs reproduce, every clause decided by the stored numbers (the step-end
    errors, the criterion's windows, the divergence times) against the claims table's lines."""
    E = data_experiments
    D = {k: e.get("diverged") for k, e in E.items()}
    clauses = [c for c in (_exact_model(E), _unscaled(E, D), _scaled(E, D)) if c]
    s = ("Which reproduce Figs. 4.2-4.5: " + "; ".join(clauses[:1]) + ("; " + ", and ".join(clauses[1:])
                                                                          if clauses[1:] else "")) if clauses else ""
    comp = _compliant(E)
    s += ("; " + comp if s and comp else comp) + ("." if s or comp else "")
    var = _variant(E, D)
    return (s + " " + var).strip()


def fl_markdown(data: dict) -> list[str]:
    E = data["experiments"]
    L = ["## Feedback linearization as printed (4.5) (Figs. 4.2-4.5)", "",
         "-J^T f_i with f_i the internal force measured from the contact wrenches, read at each sample instant "
         "with the previous torque still held (one plant evaluation per sample more; rigid: the constraint "
         "multipliers, compliant: the springs). 60 s: the 10 steps span the trajectory's 30 s, then the last level "
         "is held. Errors by the criterion of the claims table (position against the stepped reference); the middle "
         "column is the 5 s before the motion ends at 30 s (it holds the last step's transient at 27 s).", "",
         "| run | plant | model | force term scaled | diverged | max position / force error, 5 s before 30 s | "
         "max position / force error, last 5 s |", "|---|---|---|---|---|---|---|"]
    for key, plant, model, scaled in FL_RUNS:
        if key not in E:
            continue
        j, d = E[key]["criterion"], E[key]["diverged"]
        L.append(f"| [{key}]({key}.png) | {plant} | {model} | {scaled} | "
                 f"{'at ' + _fmt(d['time'], 4) + ' s' if d else 'no'} | {_fmt(j['position_half'])} m / "
                 f"{_fmt(j['force_half'])} N | {_fmt(j['position'])} m / {_fmt(j['force'])} N |")
    L += ["", fl_verdict(E), ""]
    return L


def motion_share(E) -> tuple[float, float] | None:
    """(FL's total effort, the CAC's) over the same 30 s at alpha = 0: FL (4.5) with the exact model tracks the
    same motion and squeezes nothing, so its share bounds what the motion costs against the static squeeze."""
    fl = E.get("fl_exact", {}).get("effort_first_30s")
    cac = E.get("cac_alpha0", {}).get("summary", {}).get("effort_per_joint")
    if not fl or not cac:
        return None
    return sum(map(sum, fl.values())), sum(map(sum, cac.values()))


def _effort_reason(E, less: int) -> str:
    """Why the CAC needs more effort than FL, from the numbers: FL leaves the squeeze untracked, and what it
    pays is a small share of the CAC's effort."""
    f, share = _steps(E, "fl_exact", "force"), motion_share(E)
    if less == 6 or not f or not share:
        return ""
    if min(f) < FORCE_TOL:
        return "FL as printed tracks the squeeze here, so the squeeze does not explain the difference."
    return (f"FL as printed leaves the squeeze untracked (force error {_span(f)} N), so it pays none of the static "
            f"squeeze torque J^T f_d: its whole effort is {_fmt(share[0])} against the CAC's {_fmt(share[1])} "
            f"({100 * share[0] / share[1]:.0f} %); on this plant the claim can hold only if FL's f_i is not the "
            "measured force.")


def effort_markdown(data: dict) -> list[str]:
    E = data["experiments"]
    fl = E.get("fl_exact", {}).get("effort_first_30s")
    if not fl:
        return []
    cac = E["cac_alpha0"]["summary"]["effort_per_joint"]
    L = ["## Control effort, CAC against FL (Sec. 4.3.3)", "",
         "beta_i^(j) over the same 30 s, alpha = 0, FL the printed law (4.5) with the exact model.", "",
         "| | a1 j1 | a1 j2 | a1 j3 | a2 j1 | a2 j2 | a2 j3 |", "|---|---|---|---|---|---|---|"]
    L.append("| CAC | " + " | ".join(f"{v:.1f}" for a in ("arm1", "arm2") for v in cac[a]) + " |")
    L.append("| FL | " + " | ".join(f"{v:.1f}" for a in ("arm1", "arm2") for v in fl[a]) + " |")
    ff = E.get("fl_ff_exact", {}).get("effort_first_30s")
    if ff:
        L.append("| FL variant (f_d fed forward) | " + " | ".join(f"{v:.1f}" for a in ("arm1", "arm2") for v in ff[a])
                 + " |")
    less = sum(cac[a][k] < fl[a][k] for a in ("arm1", "arm2") for k in range(3))
    L += ["", f"The CAC needs less effort than FL (4.5) on {less} of 6 joints (the thesis: all six)"
          + (f", than the f_d-feedforward variant on "
             f"{sum(cac[a][k] < ff[a][k] for a in ('arm1', 'arm2') for k in range(3))} of 6" if ff else "")
          + ". " + _effort_reason(E, less) + " ![effort](effort_cac_fl.png)", ""]
    return L


def robust_markdown(data: dict) -> list[str]:
    E = data["experiments"]
    pairs = [(p, r) for p, r in (("afc_alpha1", "afc_robust_alpha1"), ("hic_alpha1", "hic_robust_alpha1"))
             if p in E and r in E]
    if not pairs:
        return []
    L = ["## The robust term -W sgn(s) (6.24), (7.35), alpha = 1", "",
         "W = diag(2, 2, 0.5) N m (the thesis gives no W). Chattering: mean |tau_k - tau_(k-1)| per sample over "
         "the last 5 s, worst joint.", "",
         "| run | max position / force error, last 5 s | chattering [N m per sample] |", "|---|---|---|"]
    for p, r in pairs:
        for k in (p, r):
            j = E[k]["criterion"]
            L.append(f"| {k} | {_fmt(j['position'])} m / {_fmt(j['force'])} N | {_fmt(E[k].get('chattering'))} |")
    L += ["", "![robust term](robust_term.png)", ""]
    return L


FIGURES = (("Fig. 4.2-4.3", "fl_exact.png"), ("Fig. 4.4-4.5", "fl_model_1.01.png, fl_model_1.01_force_scaled.png"),
           ("Fig. 4.8-4.9", "cac_alpha0.png"), ("Fig. 4.10-4.11", "cac_alpha1.png"), ("Fig. 6.3",
                                                                                       "membership_functions.png"),
           ("Fig. 6.4, 6.6", "afc_alpha0.png"), ("Fig. 6.5, 7.5", "comparison_alpha0.png"),
           ("Fig. 6.7, 6.9", "afc_alpha1.png"), ("Fig. 6.8, 7.8", "comparison_alpha1.png"),
           ("Fig. 6.10, 7.10", "robustness_sweep.png"), ("Fig. 7.4, 7.6", "hic_alpha0.png"),
           ("Fig. 7.7, 7.9", "hic_alpha1.png"))


def figures_markdown() -> list[str]:
    L = ["## The thesis's figures and ours", "", "| thesis | here |", "|---|---|"]
    L += [f"| {t} | {f} |" for t, f in FIGURES]
    L += ["", "Not made:", ""] + [f"* {t}: {why}." for t, why in NOT_MADE] + [""]
    return L


def comparisons_markdown(data: dict) -> list[str]:
    return (fl_markdown(data) + effort_markdown(data) + robust_markdown(data)
            + ["## CAC, AFC and HIC superimposed (Figs. 6.5, 6.8, 7.5, 7.8)", "",
               "![alpha = 0](comparison_alpha0.png)", "", "![alpha = 1](comparison_alpha1.png)", ""]
            + figures_markdown())
