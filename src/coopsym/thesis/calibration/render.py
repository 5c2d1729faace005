"""CALIBRATION.md and calibration.json from a :class:`~coopsym.thesis.calibration.search.Calibration` (renders only)."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ... import __version__
from ...io import atomic_write_text
from .search import CONTROLLERS, Calibration, number_keys, residuals, setup_config

WITHIN = 0.25  # the bar: each number within 25 % of the thesis's


def _within(res: dict | None, bar: float) -> int | None:
    return None if res is None else sum(abs(res[k]["rel"]) <= bar for k in number_keys())


def difference(fit_efforts: dict | None, others: dict, targets) -> dict:
    """The AFC's and HIC's total effort against the fitted controller's, ours and the thesis's: the sign agrees
    and the magnitude is within half the thesis's (e.g. -9 % against between -4.5 % and -13.5 %)."""
    out, fit = {}, targets.fit
    for c, o in others.items():
        if not (fit_efforts and o.get("efforts")):
            continue
        th = targets.values[c]["total"] / targets.values[fit]["total"] - 1.0
        ours = o["efforts"]["total"] / fit_efforts["total"] - 1.0
        out[f"{c}_vs_{fit}"] = {"thesis": th, "ours": ours, "sign": (ours < 0) == (th < 0),
                                "magnitude": abs(ours - th) <= 0.5 * abs(th)}
    out["reproduced"] = bool(out) and all(v["sign"] and v["magnitude"] for v in out.values())
    return out


def free_choices(cal: Calibration) -> dict:
    """The choices searched against the numbers fitted: each discrete one with more than one option, each gain."""
    t = cal.targets
    discrete = {k: len(v) for k, v in (("plant", t.plants), ("grasps", t.grasps), ("elbows", t.elbows),
                                       ("fd_frame", t.fd_frames), ("squeeze_sign", t.squeeze_signs),
                                       ("duration", t.durations)) if len(v) > 1}
    gains = [g for g in t.gains if g != "fd_angle" or cal.best.fd_frame == "world_x"]
    return {"count": len(discrete) + len(gains), "discrete": discrete, "continuous": gains,
            "combinations": math.prod(discrete.values()) if discrete else 1}


def to_dict(cal: Calibration) -> dict:
    """Everything the search found and the configurations that made it (open JSON)."""
    t = cal.targets
    best_res = residuals(cal.efforts, t.values[t.fit])
    others_res = {c: o.get("residuals") for c, o in cal.others.items()}
    return {"coopsym": __version__, "targets": {"source": t.source, "values": t.values, "fit": t.fit,
                                                "fitted_numbers": 6, "published_numbers": 9 * len(t.values),
                                                "plants": t.plants, "elbows": t.elbows, "grasps": t.grasps,
                                                "fd_frames": t.fd_frames, "squeeze_signs": t.squeeze_signs,
                                                "durations": t.durations, "gains": t.gains,
                                                "gain_range": t.gain_range},
            "free_choices": free_choices(cal), "at_bound": cal.at_bound,
            f"{t.fit}_within_25pct": _within(best_res, WITHIN),
            **{f"{c}_predicted_within_25pct": _within(r, WITHIN) for c, r in others_res.items()},
            "within_10pct": {t.fit: _within(best_res, 0.10), **{c: _within(r, 0.10) for c, r in others_res.items()}},
            "controller_difference_reproduced": difference(cal.efforts, cal.others, t),
            "best": {"setup": dataclasses.asdict(cal.best), "label": cal.best.label(), "cost": cal.cost,
                     "converged_alpha0": cal.converged, "efforts": cal.efforts, "residuals": best_res,
                     "config": setup_config(cal.best, t.fit).to_dict()},
            "printed": {**cal.printed, **({"controller_difference": difference(cal.printed.get("efforts"),
                                                                                cal.printed.get("others", {}), t),
                                           "within_25pct": {t.fit: _within(cal.printed.get("residuals"), WITHIN),
                                                            **{c: _within(o.get("residuals"), WITHIN) for c, o in
                                                               cal.printed.get("others", {}).items()}},
                                           "within_10pct": {t.fit: _within(cal.printed.get("residuals"), 0.10),
                                                            **{c: _within(o.get("residuals"), 0.10) for c, o in
                                                               cal.printed.get("others", {}).items()}}}
                                          if cal.printed else {})},
            "leaving_grasp_line": leaving_grasp_line(cal),
            "default": cal.default, "alternatives": cal.alternatives, "sensitivity": cal.sensitivity,
            "profile": cal.profile, "others": cal.others, "evaluated": cal.evaluated, "wall_s": cal.wall_s}


def leaving_grasp_line(cal: Calibration) -> dict:
    """The cost of f_d off the printed line: the best fit with f_d on the grasp line (the printed fit's, else
    the best such alternative at the best gains) against the best fit overall."""
    on = [a["cost"] for a in cal.alternatives if a["fd_frame"] == "grasp_line"]
    c_on = cal.printed.get("cost") if cal.printed else (min(on) if on else None)
    return {"grasp_line_cost": c_on, "best_cost": cal.cost, "best_fd_frame": cal.best.fd_frame,
            "cost_drop": None if c_on is None else c_on - cal.cost}


def _res_table(name: str, res: dict, ours: str = "best fit") -> list[str]:
    L = [f"| {name} | " + " | ".join(k for k in number_keys()) + " |", "|---|" + "---|" * len(number_keys())]
    L.append("| thesis | " + " | ".join(f"{res[k]['thesis']:.2f}" for k in number_keys()) + " |")
    L.append(f"| {ours} | " + " | ".join(f"{res[k]['ours']:.2f}" for k in number_keys()) + " |")
    L.append("| ours / thesis - 1 | " + " | ".join(
        (f"{100 * res[k]['rel']:+.0f} %" if abs(res[k]["rel"]) <= WITHIN else f"**{100 * res[k]['rel']:+.0f} %**")
        for k in number_keys()) + " |")
    return L


def _grid_edge(T: float, grid) -> str:
    if len(grid) > 1 and T in (min(grid), max(grid)):
        return f" Its window T = {T:g} s is at the {'top' if T == max(grid) else 'bottom'} of the searched grid."
    return ""


def _profile_note(cal: Calibration) -> list[str]:
    """A profile point below the search's best: the search stopped short, and that gain is not determined."""
    lower = [(g, p) for g, pts in cal.profile.items() for p in pts if p["cost"] < cal.cost - 1e-9]
    if not lower:
        return []
    return ["* The profile (below) finds lower costs than the search's best: "
            + ", ".join(f"{g} x{p['value']:.3g}: {p['cost']:.4g}" if g != "fd_angle" else
                        f"{g} {math.degrees(p['value']):.0f} deg: {p['cost']:.4g}" for g, p in lower)
            + f". The gain search ({cal.targets.starts} start(s), its evaluations capped) stopped short of the "
              "optimum; the cost moves little along these gains: the data do not determine them."]


def _pct(x):
    return f"{100 * x:+.1f} %"


def calibration_markdown(cal: Calibration) -> str:
    t = cal.targets
    d = to_dict(cal)
    res = d["best"]["residuals"]
    fc = d["free_choices"]
    L = ["# Calibration: the thesis's open choices fitted to its published efforts", "",
         f"Generated by `coopsym calibrate` (coopsym {__version__}) from `{Path(t.source).name}`, in "
         f"{cal.wall_s:.0f} s. Fitted on the {t.fit.upper()}'s six per-joint efforts only (cost = sum of ln(ours / "
         f"thesis)^2, plus {10:g} when the {t.fit.upper()} does not converge at alpha = 0 over the longest run), "
         f"the gains' scale factors within [1/{t.gain_range:g}, {t.gain_range:g}]; the AFC's and HIC's numbers are "
         "then *predicted* (run at the fit, not fitted).", "",
         f"**Free choices against targets:** {fc['count']} choices ({', '.join(f'{k} ({v} options)' for k, v in fc['discrete'].items())}"
         f"; continuous: {', '.join(fc['continuous']) or 'none'}; {fc['combinations']} discrete combinations) "
         f"fitted to 6 numbers. Searched: plants {', '.join(t.plants)}; held ends {', '.join(t.grasps)}; elbows "
         f"{', '.join(t.elbows)}; f_d {', '.join(t.fd_frames)}; squeeze signs {', '.join(f'{x:+d}' for x in t.squeeze_signs)}; "
         f"T = {', '.join(f'{x:g}' for x in t.durations)} s (the effort's window [0, t_f]).", "",
         "## Best fit", "",
         f"* **{cal.best.label()}**; cost {cal.cost:.4g} (default setup: {cal.default['cost']:.4g}); "
         f"{t.fit.upper()} converges at alpha = 0: {'yes' if cal.converged else 'no'}.",
         f"* Gains on the searched range's bound: {', '.join(cal.at_bound) if cal.at_bound else 'none'}"
         + (" (the optimum lies outside the range: a finding, not a fit)" if cal.at_bound else "") + "."
         + _grid_edge(cal.best.duration, t.durations),
         *_profile_note(cal),
         f"* Within 25 %: {t.fit.upper()} {d[t.fit + '_within_25pct']} of 9 (fitted)"
         + "".join(f", {c.upper()} {d.get(c + '_predicted_within_25pct')} of 9 (predicted)" for c in cal.others)
         + "; within 10 %: " + ", ".join(f"{c.upper()} {v}" for c, v in d["within_10pct"].items()) + ".", ""]
    L += _res_table(t.fit.upper(), res) + [""]
    for c, o in cal.others.items():
        if o["residuals"]:
            L += [f"{c.upper()} at the best fit (predicted, not fitted; converges at alpha = 0: "
                  f"{'yes' if o['converged'] else 'no'}):", ""] + _res_table(c.upper(), o["residuals"]) + [""]
        else:
            L += [f"{c.upper()} at the best fit: diverged.", ""]
    diff = d["controller_difference_reproduced"]
    if len(diff) > 1:
        L += ["**The controllers' differences** (total effort against the CAC's; reproduced: the same sign and "
              "within half the thesis's magnitude): " + "; ".join(
                  f"{k.replace('_vs_', ' vs ').upper()} ours {_pct(v['ours'])}, thesis {_pct(v['thesis'])}"
                  for k, v in diff.items() if k != "reproduced")
              + f": **{'reproduced' if diff['reproduced'] else 'not reproduced'}**.", ""]
    pr = d.get("printed") or {}
    if pr.get("efforts"):
        L += ["## The printed setup: f_d on the grasp line, the printed elbows and held ends", "",
              f"* **{pr['label']}**; cost {pr['cost']:.4g}; the cost of leaving the printed line and branches for "
              f"the best fit: {d['leaving_grasp_line']['cost_drop']:.3g} (best fit {cal.cost:.4g})."
              + _grid_edge(pr["setup"]["duration"], t.durations),
              f"* Within 25 %: " + ", ".join(f"{c.upper()} {v} of 9" for c, v in pr["within_25pct"].items())
              + "; within 10 %: " + ", ".join(f"{c.upper()} {v}" for c, v in pr["within_10pct"].items()) + ".", ""]
        L += _res_table(t.fit.upper(), pr["residuals"], "printed fit") + [""]
        for c, o in pr.get("others", {}).items():
            if o.get("residuals"):
                L += [f"{c.upper()} at the printed fit (predicted):", ""] + _res_table(c.upper(), o["residuals"],
                                                                                     "printed fit") + [""]
        pd = pr.get("controller_difference") or {}
        if len(pd) > 1:
            L += ["Differences at the printed fit: " + "; ".join(
                f"{k.replace('_vs_', ' vs ').upper()} ours {_pct(v['ours'])}, thesis {_pct(v['thesis'])}"
                for k, v in pd.items() if k != "reproduced") + f": {'reproduced' if pd['reproduced'] else 'not reproduced'}.", ""]
    if cal.default.get("efforts"):
        dres = residuals(cal.default["efforts"], t.values[t.fit])
        L += ["The default setup (f_d along the line joining the grasps, +10 N, 30 s, the shipped gains), for "
              "comparison:", ""] + _res_table(t.fit.upper() + " (default)", dres, "default") + [""]
    L += ["## How well each discrete choice is determined (at the best gains)", "",
          "Cost with the convergence penalty, and the fit alone (no penalty), every alternative at the best fit's "
          "gains: a profile of the discrete choices.", "",
          "| plant | grasps | elbows | f_d frame | squeeze | T [s] | cost | fit alone | total beta | converges |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for a in sorted(cal.alternatives, key=lambda a: a["cost"])[:40]:
        head = (f"| {a.get('plant', 'rigid')} | {a.get('grasps', 'printed')} | {a.get('elbows', 'printed')} | "
                f"{a['fd_frame']} | {'+' if a['squeeze_sign'] > 0 else '-'}10 N | {a['duration']:g} | ")
        L.append(head + (f"{a['cost']:.4g} | {a['fit_cost']:.4g} | {a['total']:.1f} | "
                         f"{'yes' if a['converged'] else 'no'} |" if a["total"] is not None else "diverged | | | no |"))
    if len(cal.alternatives) > 40:
        L += ["", f"(the best 40 of {len(cal.alternatives)}; all in `calibration.json`)"]
    if cal.sensitivity:
        L += ["", "## Which gains the data determine", "",
              "Local sensitivity (central differences in ln(gain); in rad for fd_angle) and the profile: the cost "
              "with one gain moved, the others held.", "",
              "| gain | best | d cost / d ln(gain) | d ln(total beta) / d ln(gain) | largest d ln(beta_j) / d ln(gain) "
              "| profile: cost at (value) |", "|---|---|---|---|---|---|"]
        for g, s in cal.sensitivity.items():
            e = s["dln_effort_dln"] or {}
            big = max(e, key=lambda k: abs(e[k])) if e else None
            prof = ", ".join(f"{p['cost']:.3g} (x{p['value']:.3g})" if g != "fd_angle" else
                             f"{p['cost']:.3g} ({math.degrees(p['value']):.0f} deg)" for p in cal.profile.get(g, []))
            L.append(f"| {g} | {getattr(cal.best, g):.3g} | {s['dcost_dln']:.3g} | {e.get('total', float('nan')):.3g} | "
                     + (f"{big}: {e[big]:.3g}" if big else "-") + f" | {prof or '-'} |")
    L += ["", "## What was not searched", "",
          "* Beyond the choices listed above, the geometry itself (grasp offsets, bases) is the thesis's.",
          "* The AFC's and HIC's own rates (their loops are too costly to search here); Gamma of the CAC (its "
          "adaptation moves the payload mass estimate, not the static squeeze that dominates the effort).",
          "", f"Every evaluated point, its configuration and efforts: `calibration.json` ({len(cal.evaluated)} "
          "evaluations).", ""]
    return "\n".join(L)


def summary(cal: Calibration) -> dict:
    """What `coopsym calibrate --json` prints: the keys of the issue's Done-when and the two fits' labels."""
    d = to_dict(cal)
    keys = ("free_choices", "at_bound", "controller_difference_reproduced", "leaving_grasp_line", "within_10pct")
    out = {"targets": {"fitted": d["targets"]["fitted_numbers"], "published": d["targets"]["published_numbers"],
                       "fit": cal.targets.fit}, **{k: d[k] for k in keys},
           **{f"{c}_{'within' if c == cal.targets.fit else 'predicted_within'}_25pct": None
              for c in CONTROLLERS},  # None: not evaluated (--no-evaluate) or no published numbers
           **{k: v for k, v in d.items() if k.endswith("within_25pct")},
           "best": {"label": d["best"]["label"], "cost": d["best"]["cost"], "setup": d["best"]["setup"]},
           "printed": {k: d["printed"].get(k) for k in ("label", "cost", "within_25pct", "within_10pct",
                                                          "controller_difference")} if d["printed"] else None,
           "wall_s": cal.wall_s}
    return out


def write_calibration(cal: Calibration, out: str | Path) -> Path:
    """``out``/CALIBRATION.md and ``out``/calibration.json; returns the markdown's path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # one line: every evaluated point is kept (~1000 of them), so no indentation
    atomic_write_text(out / "calibration.json", json.dumps(to_dict(cal), default=str) + "\n")
    return atomic_write_text(out / "CALIBRATION.md", calibration_markdown(cal))
