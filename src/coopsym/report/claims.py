"""The thesis's claims judged by one criterion (:mod:`coopsym.verdicts`), under the default setup and, where the
calibration gave one, under the best-fit setup (:mod:`coopsym.calibration`). Reads the numbers
:func:`coopsym.experiments.reproduce` stored (``data["experiments"][id]["criterion"]``, the sweep's summaries);
computes nothing from signals."""
from __future__ import annotations

from ..symbolic.fuzzy import afc_rule_count, hic_rule_count
from ..verdicts import CRITERION, FORCE_TOL, POS_TOL


def _fmt(x, digits=3):
    return "never" if x is None else f"{x:.{digits}g}"


def _conv(summary: dict) -> bool:
    """The criterion on a summary (the sweep's runs): the maxima over the last 5 s."""
    return (summary["max_abs_position_error_last_5s"] < POS_TOL
            and summary["max_abs_force_error_last_5s"] < FORCE_TOL)


def _errs(j: dict) -> str:
    return f"{_fmt(j['position'])} m, {_fmt(j['force'])} N"


def claim_rows(data: dict) -> list[dict]:
    """Every claim: {key, claim, measured, holds (bool or None: not judged here), figure}."""
    E = data["experiments"]
    J = {k: v.get("criterion") for k, v in E.items()}
    D = {k: v["diverged"] for k, v in E.items()}
    rows = []

    def add(key, claim, measured, holds, figure=""):
        rows.append({"key": key, "claim": claim, "measured": measured, "holds": holds, "figure": figure})

    if "fl_exact" in J and J["fl_exact"]:
        j, v = J["fl_exact"], J.get("fl_ff_exact")
        comp = J.get("fl_exact_compliant")
        add("fl_exact", "FL, exact model: position tracked, internal force not (Fig. 4.2-4.3)",
            f"(4.5) with measured f_i: {_errs(j)}" + (f"; compliant: {_errs(comp)}" if comp else "")
            + (f"; variant f_d fed forward: {_errs(v)}" if v else ""),
            j["position"] < POS_TOL and j["force"] > FORCE_TOL, "[fl_exact](fl_exact.png)")
        for key, what in (("fl_model_1.01", "force term unscaled"), ("fl_model_1.01_force_scaled", "force term "
                                                                                                  "scaled too")):
            if key not in J:
                continue
            j = J[key]
            if D[key]:
                text = f"diverged at t = {D[key]['time']:.3f} s"
            else:
                text = (f"no divergence in 60 s; force error {_fmt(j['force_half'])} N in the 5 s before the motion ends, "
                        f"{_fmt(j['force'])} N over the last 5 s; position {_fmt(j['position'])} m")
            comp = J.get(key + "_compliant")
            if comp:
                text += "; compliant: " + (f"diverged at {D[key + '_compliant']['time']:.3f} s"
                                           if D[key + "_compliant"] else _errs(comp))
            growing = j["force_half"] is not None and j["force"] > 1.2 * j["force_half"] > FORCE_TOL
            add(key, f"FL, model 1.01 x ({what}): errors grow after each step until unstable (Fig. 4.4-4.5)",
                text, bool(D[key]) or growing, f"[{key}]({key}.png)")
    for c in ("cac", "afc", "hic"):
        j0, j1 = J[f"{c}_alpha0"], J[f"{c}_alpha1"]
        add(f"{c}_alpha0", f"{c.upper()}, alpha = 0: position and force errors -> 0",
            f"{_errs(j0)}; settles {_fmt(j0['settling_both'])} s (position {_fmt(j0['settling_position'])} s, "
            f"force {_fmt(j0['settling_force'])} s)", j0["converged"], f"[{c}_alpha0]({c}_alpha0.png)")
        claim = "neither error converges" if c == "cac" else "errors stay near zero"
        add(f"{c}_alpha1", f"{c.upper()}, alpha = 1: {claim}", _errs(j1),
            (not j1["converged"]) if c == "cac" else j1["converged"], f"[{c}_alpha1]({c}_alpha1.png)")
    st = {c: J[f"{c}_alpha0"]["settling_both"] for c in ("cac", "afc", "hic")}
    slower = st["cac"] is not None and all(st[c] is None or st[c] >= st["cac"] for c in ("afc", "hic"))
    add("slower", "AFC and HIC converge more slowly than the CAC",
        "settling (position and force): " + ", ".join(f"{c.upper()} {_fmt(st[c])} s" for c in st), slower)
    better = all(J[f"{c}_alpha1"]["position"] < J["cac_alpha1"]["position"]
                 and J[f"{c}_alpha1"]["force"] < J["cac_alpha1"]["force"] for c in ("afc", "hic"))
    add("outperform", "AFC and HIC outperform the CAC at alpha = 1 (Figs. 6.8, 7.8)",
        "; ".join(f"{c.upper()} {_errs(J[c + '_alpha1'])}" for c in ("cac", "afc", "hic")), better,
        "[comparison](comparison_alpha1.png)")
    sw = {(r["controller"], r["alpha"]): r["summary"] for r in data.get("sweep", [])}
    if sw:
        alphas = sorted({a for _, a in sw})
        ok = {c: [a for a in alphas if _conv(sw[(c, a)])] for c in ("cac", "afc", "hic")}
        robust = all(len(ok[c]) == len(alphas) for c in ("afc", "hic")) and len(ok["cac"]) < len(alphas)
        a_max = alphas[-1]
        add("robust", f"AFC and HIC stay robust over alpha in [0, {a_max:g}] where the CAC degrades (Fig. 6.10, "
            "7.10)", "; ".join(f"{c.upper()} converges at {len(ok[c])} of {len(alphas)} alphas (at {a_max:g}: "
                               f"{_fmt(sw[(c, a_max)]['max_abs_position_error_last_5s'])} m, "
                               f"{_fmt(sw[(c, a_max)]['max_abs_force_error_last_5s'])} N)"
                               for c in ("cac", "afc", "hic")), robust, "[sweep](robustness_sweep.png)")
    ea, eh = E["afc_alpha0"]["summary"]["effort_total"], E["hic_alpha0"]["summary"]["effort_total"]
    close = all(J[f"hic_alpha{a}"]["converged"] == J[f"afc_alpha{a}"]["converged"] for a in (0, 1)) \
        and abs(eh - ea) / ea < 0.1
    add("hic_close_afc", "the HIC performs close to the AFC (Sec. 7.5)",
        f"same verdicts at alpha 0 and 1: {all(J[f'hic_alpha{a}']['converged'] == J[f'afc_alpha{a}']['converged'] for a in (0, 1))}; "
        f"total effort HIC {eh:.0f} vs AFC {ea:.0f} ({100 * (eh - ea) / ea:+.1f} %; close: within 10 %)", close)
    fl_e = E.get("fl_exact", {}).get("effort_first_30s")
    if fl_e:
        cac = E["cac_alpha0"]["summary"]["effort_per_joint"]
        less = [cac[a][k] < fl_e[a][k] for a in ("arm1", "arm2") for k in range(3)]
        add("cac_vs_fl", "the CAC needs less control effort than FL for all six joints (Sec. 4.3.3)",
            f"CAC lower on {sum(less)} of 6 joints (FL (4.5) exact model, effort over the same 30 s)", all(less),
            "[effort](effort_cac_fl.png)")
    if data.get("cpu"):
        cpu = data["cpu"]
        ratio = cpu["afc"]["controller_s"] / max(cpu["hic"]["controller_s"], 1e-12)
        add("cpu", "the HIC needs about 1/11 of the AFC's CPU time (Sec. 7.5)",
            f"AFC {cpu['afc']['per_sample_us']:.0f} us per sample, HIC {cpu['hic']['per_sample_us']:.0f} us: "
            f"ratio {ratio:.1f} (same order: within 30 %)", abs(ratio - 11) / 11 < 0.3)
    afc, hic = afc_rule_count(5, 3), hic_rule_count(5, 3)
    add("rules", "the HIC fires 34.13 % of the AFC's rules", f"{hic:,} / {afc:,} = {100 * hic / afc:.2f} % per arm",
        abs(100 * hic / afc - 34.13) < 0.01)
    return rows


def _flipped_by(best: dict, row: dict) -> str:
    """Which of the best fit's choices, applied alone to the default, flip ``row``'s verdict too."""
    singles = best.get("single") or {}
    alone = []
    for k, sd in singles.items():
        try:
            rows = {r["key"]: r for r in claim_rows({**sd, "sweep": []})}
        except KeyError:  # a claim that needs runs the one-choice set does not have
            continue
        if row["key"] in rows and rows[row["key"]]["holds"] != row["holds"]:
            alone.append(k)
    if alone:
        return f"alone, {alone[0]} flips it" if len(alone) == 1 else f"alone, each of {', '.join(alone)} flips it"
    if singles:
        return f"no single choice flips it alone: the combination of {', '.join(best['choices'])}"
    return f"by {', '.join(best['choices'])} (not separated)"


def _yes(b) -> str:
    return "-" if b is None else ("yes" if b else "**no**")


def claims_markdown(data: dict) -> list[str]:
    """The claims table (one criterion, printed once above it); with ``data["best_fit"]`` (the same numbers
    for the runs under the best-fit setup, and ``choices``: what differs from the default) a column for it, and
    a flipped verdict names the choices behind it."""
    rows = claim_rows(data)
    best = data.get("best_fit")
    by_key = {}
    if best:
        by_key = {r["key"]: r for r in claim_rows(best) if r["key"] not in ("rules",)}
    L = ["## Thesis claims against measurements", "", CRITERION, ""]
    if best:
        changed = ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                            for k, v in best["choices"].items())
        label = f" ({best['label']})" if best.get("label") else ""
        L += [f"Best-fit setup (from [CALIBRATION.md](CALIBRATION.md)){label}: the default with {changed} (gains "
              "as scale factors on the default's, fd_angle in rad). A flipped verdict names the choices that flip "
              "it alone (the default with that one choice of the best fit, runs at alpha 0 and 1; the sweep's "
              "claim is not separated).", "",
              "| thesis says | we measured (default setup) | holds? | under the best-fit setup | figure |",
              "|---|---|---|---|---|"]
    else:
        L += ["| thesis says | we measured | holds? | figure |", "|---|---|---|---|"]
    for r in rows:
        cells = [r["claim"], r["measured"], _yes(r["holds"])]
        if best:
            b = by_key.get(r["key"])
            if b is None:
                cells.append("(not a calibrated choice: as default)")
            else:
                flip = b["holds"] != r["holds"]
                cells.append(f"{b['measured']}: {_yes(b['holds'])}" + (f" (**flips**; {_flipped_by(best, r)})"
                                                                        if flip else ""))
        cells.append(r["figure"])
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    failed = [r["claim"] for r in rows if r["holds"] is False]
    L += ["## Where the thesis does not reproduce", ""]
    L += [f"* {c}." for c in failed] or ["* Every claim above held."]
    L.append("")
    return L
