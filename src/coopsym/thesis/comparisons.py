"""Report sections for the comparisons the thesis makes and the claims table does not spell out: FL as printed
against its variant, the CAC's effort against FL's per joint (Sec. 4.3.3), the robust term (6.24, 7.35), the
superimposed controllers, and which of the thesis's figures have a counterpart. Reads stored numbers only."""
from __future__ import annotations

from .figures import NOT_MADE


def _fmt(x, digits=3):
    return "-" if x is None else f"{x:.{digits}g}"


FL_RUNS = (("fl_exact", "rigid", "exact", "-"), ("fl_model_1.01", "rigid", "1.01 x", "no"),
           ("fl_model_1.01_force_scaled", "rigid", "1.01 x", "yes"), ("fl_exact_compliant", "compliant", "exact", "-"),
           ("fl_model_1.01_compliant", "compliant", "1.01 x", "no"),
           ("fl_model_1.01_force_scaled_compliant", "compliant", "1.01 x", "yes"),
           ("fl_ff_exact", "rigid (variant: f_d fed forward)", "exact", "-"),
           ("fl_ff_model_1.01", "rigid (variant: f_d fed forward)", "1.01 x", "no"))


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
    L += ["", "Which reproduce Figs. 4.2-4.5: with the exact model the printed law tracks each position step and "
          "leaves the 10 N squeeze untracked (the internal force stays near its first reading: Fig. 4.2-4.3); with "
          "the 1.01 x model and the force term unscaled the rigid chain's internal force grows at every step and "
          "keeps growing after the motion stops (Fig. 4.5's growth) while the position still settles, and with the "
          "force term scaled too it diverges within 2 s (instability, but at the start rather than 'towards the "
          "end'); the compliant grasp's springs make the 1 % model error nearly invisible. The f_d-feedforward "
          "variant tracks the squeeze open-loop and reproduces neither figure.", ""]
    return L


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
          + ". FL as printed squeezes nothing (its internal force stays near its first reading), so it pays none "
          "of the static squeeze torque J^T f_d that makes up most of the CAC's effort; on this plant the claim "
          "can hold only if FL's f_i is not the measured force. ![effort](effort_cac_fl.png)", ""]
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
