"""The thesis's claims judged by one criterion (:mod:`coopsym.thesis.verdicts`), under the default setup and, where the
calibration gave one, under the best-fit setup (:mod:`coopsym.thesis.calibration`). Reads the numbers
:func:`coopsym.thesis.experiments.reproduce` stored (``data["experiments"][id]["criterion"]``, the sweep's summaries,
the CPU timings); computes nothing from signals.

Every row is *parts*: (what is measured, its value, the line, which side of the line the claim needs). A part's
**margin** is how far its value is from the line as a fraction of the line, positive on the side the claim
needs: (line - value) / line for "below", (value - line) / line for "above". A row of parts that must all hold
takes the smallest margin (the part nearest to flipping), a row that needs any one of them the largest; the row
holds when its margin is positive and is *marginal* within +-20 % (:data:`coopsym.thesis.verdicts.MARGINAL`).
Comparative claims ("slower", "outperforms", "less effort") are parts on the ratio itself, line 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..symbolic.fuzzy import afc_rule_count, hic_rule_count
from .verdicts import CRITERION, FORCE_TOL, LINES, MARGINAL, MOMENT_TOL, ORIENT_TOL, POS_TOL

CONTROLLERS = ("cac", "afc", "hic")
THESIS_TOTAL_EFFORT = {"cac": 1497.82, "afc": 1366.35, "hic": 1283.29}  # Tables 6.1, 7.1 (beta, alpha = 0)


@dataclass(frozen=True)
class Part:
    """One measured number against its line: ``sense`` '<' (the claim needs it below) or '>' (above)."""

    what: str
    value: float | None  # None: not measured (e.g. never settled); counts as on the wrong side
    line: float
    sense: str
    unit: str = ""

    @property
    def margin(self) -> float:
        if self.value is None or (isinstance(self.value, float) and math.isnan(self.value)):
            return -math.inf
        if math.isinf(self.value):
            return -math.inf if (self.value > 0) == (self.sense == "<") else math.inf
        d = (self.line - self.value) if self.sense == "<" else (self.value - self.line)
        return d / abs(self.line)

    def text(self) -> str:
        unit = self.unit if self.value is not None and math.isfinite(self.value) else ""
        return (f"{self.what} {_fmt(self.value)}{unit} (needs {'below' if self.sense == '<' else 'above'} "
                f"{_fmt(self.line)}{self.unit})")


def _fmt(x, digits=3):
    if x is None:
        return "never"
    if isinstance(x, float) and math.isinf(x):
        return "never" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def _pct(m: float) -> str:
    if math.isinf(m):
        return "+inf" if m > 0 else "-inf"
    return f"{100 * m:+.0f} %" if abs(m) < 10 else f"{100 * m:+.3g} %"


def judge_parts(parts: list[Part], need: str = "all") -> tuple[bool, float, Part]:
    """(holds, margin, the deciding part) of parts that must ``all`` hold or of which ``any`` one must."""
    pick = min if need == "all" else max
    deciding = pick(parts, key=lambda p: p.margin)
    return deciding.margin > 0, deciding.margin, deciding


def _errs(j: dict) -> str:
    return (f"{_fmt(j['position'])} m, {_fmt(j['force'])} N; orientation {_fmt(j.get('orientation'))} rad, "
            f"moment {_fmt(j.get('moment'))} N m")


def convergence_parts(j: dict) -> list[Part]:
    """The criterion's four numbers (max over the last 5 s) below their lines: the claim 'the errors -> 0'."""
    parts = [Part("position", j["position"], POS_TOL, "<", " m"), Part("force", j["force"], FORCE_TOL, "<", " N")]
    if "orientation" in j:  # records made before the orientation was judged have neither
        parts += [Part("orientation", j["orientation"], ORIENT_TOL, "<", " rad"),
                  Part("moment", j["moment"], MOMENT_TOL, "<", " N m")]
    return parts


def convergence_row(key: str, claim: str, j: dict, *, figure: str = "", settling: bool = True) -> dict:
    """'position and force errors -> 0' (four parts below their lines) for one run's criterion numbers ``j``."""
    measured = _errs(j) + (f"; settles {_fmt(j['settling_both'])} s (position {_fmt(j['settling_position'])} s, "
                           f"force {_fmt(j['settling_force'])} s)" if settling else "")
    return make_row(key, claim, measured, convergence_parts(j), figure=figure)


def neither_row(key: str, claim: str, j: dict, *, figure: str = "") -> dict:
    """'neither error converges': the position and the force error both above their lines."""
    return make_row(key, claim, _errs(j), [Part("position", j["position"], POS_TOL, ">", " m"),
                                           Part("force", j["force"], FORCE_TOL, ">", " N")], figure=figure)


def make_row(key, claim, measured, parts, *, need="all", figure="", judged=True) -> dict:
    """A claims-table row: {key, claim, measured, parts, holds, margin, deciding, marginal, figure}."""
    if not judged or not parts:
        return {"key": key, "claim": claim, "measured": measured, "parts": [], "holds": None, "margin": None,
                "deciding": "", "marginal": False, "figure": figure}
    holds, margin, deciding = judge_parts(parts, need)
    return {"key": key, "claim": claim, "measured": measured, "parts": [p.__dict__ for p in parts],
            "holds": holds, "margin": margin, "deciding": deciding.text(),
            "need": need, "marginal": abs(margin) <= MARGINAL, "figure": figure}


def _ratio(a, b):
    if a is None and b is None:
        return math.nan
    if a is None:
        return math.inf
    if b is None or b == 0:
        return math.nan
    return a / b


def _spread(values) -> str:
    v = [x for x in values if x is not None and not math.isnan(x)]
    if not v:
        return "-"
    return f"{_fmt(min(v))}-{_fmt(max(v))}" if len(v) > 1 else _fmt(v[0])


def _fl_rows(E, J, D, add):
    if J.get("fl_exact"):
        j, v, comp = J["fl_exact"], J.get("fl_ff_exact"), J.get("fl_exact_compliant")
        add(make_row("fl_exact", "FL, exact model: position and orientation tracked, internal force not (Fig. "
                     "4.2-4.3)", f"(4.5) with measured f_i: {_errs(j)}" + (f"; compliant: {_errs(comp)}" if comp
                                                                          else "")
                     + (f"; variant f_d fed forward: {_errs(v)}" if v else ""),
                     [p for p in convergence_parts(j) if p.what in ("position", "orientation")]
                     + [Part("force", j["force"], FORCE_TOL, ">", " N")], figure="[fl_exact](fl_exact.png)"))
    for key, what in (("fl_model_1.01", "force term unscaled"), ("fl_model_1.01_force_scaled", "force term "
                                                                                              "scaled too")):
        if key not in J:
            continue
        steps = E[key].get("steps") or {"force": []}
        f = steps["force"]
        growth = (f[-1] / f[0]) if len(f) >= 2 and f[0] > 0 else None
        rising = sum(b > a for a, b in zip(f, f[1:]))
        t_div = D[key]["time"] if D[key] else math.inf
        span = E[key].get("staircase_s", 30.0)
        text = (f"diverged at t = {t_div:.3f} s" if D[key] else "no divergence in 60 s") + (
            f"; force error at the end of each step {len(f)} steps: {_fmt(f[0])} ... {_fmt(f[-1])} N (rises at "
            f"{rising} of {len(f) - 1} steps)" if len(f) >= 2 else f"; {len(f)} step(s) completed")
        comp = J.get(key + "_compliant")
        if comp:
            text += "; compliant: " + (f"diverged at {D[key + '_compliant']['time']:.3f} s"
                                       if D[key + "_compliant"] else _errs(comp))
        add(make_row(key, f"FL, model 1.01 x ({what}): errors slowly increase after each step until unstable "
                     "towards the end of the trajectory (Fig. 4.4-4.5)", text,
                     [Part("force growth, last step / first", growth, 1.0, ">"),
                      Part("divergence time", t_div, 0.7 * span, ">", " s"),
                      Part("divergence time", t_div, span + 5.0, "<", " s")], figure=f"[{key}]({key}.png)"))
    if "fl_gain_omega7.2" in E and "fl_model_1.01" in E:
        lo, hi = E["fl_model_1.01"].get("eta_rms"), E["fl_gain_omega7.2"].get("eta_rms")
        add(make_row("fl_gain_eta", "FL: larger gains K_p, K_d enlarge the uncertainty term eta of (4.11)-(4.12) "
                     "(Sec. 4.2.2)", f"rms eta = x~'' + K_d x~' + K_p x~ along the 1.01 x run (between steps): "
                     f"omega 3.6: {_fmt(lo)}, omega 7.2: {_fmt(hi)} m/s^2",
                     [Part("rms eta ratio, omega 7.2 / 3.6", _ratio(hi, lo), 1.0, ">")]))
    if "fl_exact" in E:
        add(make_row("sensor_noise", "high gains magnify force-sensor noise and the internal-force error (Sec. "
                     "4.2.3)", "not measured: coopsym's plant has no sensor-noise model", [], judged=False))


def _cpu_rows(cpu, add):
    reps = cpu.get("reps", 1)
    r = cpu.get("ratios", {})
    if "afc_hic" in r:
        v = r["afc_hic"]
        med = sorted(v)[len(v) // 2]
        add(make_row("cpu", "the HIC needs about 1/11 of the AFC's CPU time (Sec. 7.5)",
                     f"AFC {cpu['afc']['per_sample_us']:.0f} us per sample, HIC {cpu['hic']['per_sample_us']:.0f} us "
                     f"(min of {reps} interleaved repetitions): ratio median {med:.1f}, spread {_spread(v)} (about 11: "
                     "within 30 %, our line)", [Part("|ratio / 11 - 1|", abs(med / 11 - 1), 0.3, "<")]))
    if "afc_cac_loop" in r and "hic_afc" in r:
        a, hl, h = r["afc_cac_loop"], r["hic_cac_loop"], r["hic_afc"]
        raw = sorted(cpu["cac"].get("raw_per_sample_us_all", [cpu["cac"]["per_sample_us"]]))
        add(make_row("cpu_cac", "the AFC is computationally slower than the CAC (Sec. 6.6); the HIC is closer to "
                     "the CAC (Sec. 7.5)", f"the CAC's own time {_spread(raw)} us per sample (loop minus plant "
                     f"alone: within the timing noise); whole loop AFC/CAC {_spread(a)}, HIC/CAC {_spread(hl)}; "
                     f"controller HIC/AFC {_spread(h)}, over {reps} repetitions",
                     [Part("AFC/CAC loop time (smallest)", min(a), 1.0, ">"),
                      Part("HIC/AFC controller time (largest)", max(h), 1.0, "<")]))


def _comparative_rows(data, E, J, add):
    """The claims that compare the three adaptive controllers (each run at alpha 0 and 1 present)."""
    # slower: the settling-time ratio to the CAC's at every line, judged on its median over the lines
    lines = [f"{f:g}" for f in LINES]
    st = {c: J[f"{c}_alpha0"].get("settling_lines") or {"1": J[f"{c}_alpha0"]["settling_both"]} for c in CONTROLLERS}
    ratios = {c: [_ratio(st[c].get(k), st["cac"].get(k)) for k in st["cac"]] for c in ("afc", "hic")}

    def median(v):
        v = sorted(x for x in v if not math.isnan(x))
        return v[len(v) // 2] if v else math.nan

    add(make_row("slower", "AFC and HIC converge more slowly than the CAC (Sec. 6.5, 7.5)",
                 "settling (position and force) at the lines x" + ", x".join(k for k in st["cac"]) + " of (1 mm, "
                 "0.5 N): " + "; ".join(f"{c.upper()} " + ", ".join(f"{_fmt(st[c].get(k))}" for k in st["cac"])
                                         + " s" for c in CONTROLLERS)
                 + "; ratio to the CAC: " + "; ".join(f"{c.upper()} " + ", ".join(_fmt(x) for x in ratios[c])
                                                      for c in ("afc", "hic")),
                 [Part(f"{c.upper()}/CAC settling, median over {len(lines)} lines", median(ratios[c]), 1.0, ">")
                  for c in ("afc", "hic")]))
    # outperform at alpha = 1: the error ratios to the CAC's, spread over the sweep's alphas >= 1
    sw = {(r["controller"], r["alpha"]): r["summary"] for r in data.get("sweep", [])}

    def err_ratio(c, a, kind):
        k = {"position": "max_abs_position_error_last_5s", "force": "max_abs_force_error_last_5s"}[kind]
        return _ratio(sw[(c, a)][k], sw[("cac", a)][k])

    high = sorted(a for (cc, a) in sw if cc == "cac" and a >= 1.0)
    parts, text = [], []
    for c in ("afc", "hic"):
        for kind in ("position", "force"):
            r1 = _ratio(J[f"{c}_alpha1"][kind], J["cac_alpha1"][kind])
            spread = [err_ratio(c, a, kind) for a in high if (c, a) in sw and ("cac", a) in sw]
            parts.append(Part(f"{c.upper()}/CAC {kind} error", r1, 1.0, "<"))
            text.append(f"{c.upper()}/CAC {kind} {_fmt(r1)}" + (f" (alpha {high[0]:g}-{high[-1]:g}: "
                                                                f"{_spread(spread)})" if spread else ""))
    add(make_row("outperform", "AFC and HIC outperform the CAC at alpha = 1 (Figs. 6.8, 7.8)",
                 "; ".join(text) + " (errors max over the last 5 s)", parts, figure="[comparison](comparison_alpha1.png)"))
    if sw:
        alphas = sorted({a for _, a in sw})

        def worst(c):
            return max(max(sw[(c, a)]["max_abs_position_error_last_5s"] / POS_TOL,
                           sw[(c, a)]["max_abs_force_error_last_5s"] / FORCE_TOL) for a in alphas)

        n_ok = {c: sum(max(sw[(c, a)]["max_abs_position_error_last_5s"] / POS_TOL,
                           sw[(c, a)]["max_abs_force_error_last_5s"] / FORCE_TOL) < 1 for a in alphas)
                for c in CONTROLLERS}
        add(make_row("robust", f"AFC and HIC stay robust over alpha in [0, {alphas[-1]:g}] where the CAC degrades "
                     "(Fig. 6.10, 7.10)", "; ".join(f"{c.upper()} converges at {n_ok[c]} of {len(alphas)} alphas, "
                                                   f"worst error / line {_fmt(worst(c))}" for c in CONTROLLERS),
                     [Part("AFC worst error / line", worst("afc"), 1.0, "<"),
                      Part("HIC worst error / line", worst("hic"), 1.0, "<"),
                      Part("CAC worst error / line", worst("cac"), 1.0, ">")], figure="[sweep](robustness_sweep.png)"))
    # the HIC's tracking close to the AFC's: error ratios within a factor 2 (our line; the thesis gives none)
    fac = []
    for a in (0, 1):
        for kind in ("position", "force"):
            r = _ratio(J[f"hic_alpha{a}"][kind], J[f"afc_alpha{a}"][kind])
            fac.append((a, kind, r))
    add(make_row("hic_close_afc", "the HIC's tracking performance is close to the AFC's (Sec. 7.5)",
                 "HIC/AFC error ratios: " + ", ".join(f"alpha {a} {k} {_fmt(r)}" for a, k, r in fac)
                 + " (close: within a factor 2 either way, our line)",
                 [Part(f"alpha {a} {k} factor", max(r, 1 / r) if r > 0 else math.inf, 2.0, "<") for a, k, r in fac]))
    # effort (Tables 6.1, 7.1): the comparison's ratio, line 1
    tot = {c: E[f"{c}_alpha0"]["summary"]["effort_total"] for c in CONTROLLERS}
    th = THESIS_TOTAL_EFFORT
    add(make_row("effort_afc_cac", "the AFC uses less total effort than the CAC (Sec. 6.5, Table 6.1)",
                 f"beta AFC/CAC = {tot['afc']:.0f}/{tot['cac']:.0f} = {tot['afc'] / tot['cac']:.3f} (thesis "
                 f"{th['afc'] / th['cac']:.3f})", [Part("AFC/CAC total effort", tot["afc"] / tot["cac"], 1.0, "<")]))
    add(make_row("effort_hic", "the HIC uses less total effort than the AFC and the CAC (Sec. 7.5, 8.1, Table 7.1)",
                 f"beta HIC/AFC = {tot['hic'] / tot['afc']:.3f} (thesis {th['hic'] / th['afc']:.3f}), HIC/CAC = "
                 f"{tot['hic'] / tot['cac']:.3f} (thesis {th['hic'] / th['cac']:.3f})",
                 [Part("HIC/AFC total effort", tot["hic"] / tot["afc"], 1.0, "<"),
                  Part("HIC/CAC total effort", tot["hic"] / tot["cac"], 1.0, "<")]))


def claim_rows(data: dict) -> list[dict]:
    """Every claim: {key, claim, measured, parts, holds (bool or None: not judged), margin, marginal, figure}.
    A claim whose runs ``data`` lacks (the best-fit set has only the adaptive controllers) is left out."""
    E = data["experiments"]
    J = {k: v.get("criterion") for k, v in E.items()}
    D = {k: v["diverged"] for k, v in E.items()}
    rows = []
    add = rows.append
    _fl_rows(E, J, D, add)
    for c in (c for c in CONTROLLERS if f"{c}_alpha0" in J and f"{c}_alpha1" in J):
        j0, j1 = J[f"{c}_alpha0"], J[f"{c}_alpha1"]
        add(convergence_row(f"{c}_alpha0", f"{c.upper()}, alpha = 0: position/orientation and internal-force "
                            "errors -> 0", j0, figure=f"[{c}_alpha0]({c}_alpha0.png)"))
        if c == "cac":
            add(neither_row("cac_alpha1", "CAC, alpha = 1: neither the position nor the force error converges", j1,
                            figure="[cac_alpha1](cac_alpha1.png)"))
        else:
            add(convergence_row(f"{c}_alpha1", f"{c.upper()}, alpha = 1: errors converge to the vicinity of zero",
                                j1, figure=f"[{c}_alpha1]({c}_alpha1.png)", settling=False))
    if all(f"{c}_alpha{x}" in J for c in CONTROLLERS for x in (0, 1)):
        _comparative_rows(data, E, J, add)
    fl_e = E.get("fl_exact", {}).get("effort_first_30s")
    if fl_e:
        cac = E["cac_alpha0"]["summary"]["effort_per_joint"]
        r = [cac[a][k] / fl_e[a][k] if fl_e[a][k] > 0 else math.inf for a in ("arm1", "arm2") for k in range(3)]
        add(make_row("cac_vs_fl", "the CAC needs less control effort than FL for all six joints (Sec. 4.3.3)",
                     f"CAC/FL effort per joint {', '.join(_fmt(x) for x in r)}: lower on {sum(x < 1 for x in r)} of 6 "
                     "(FL (4.5) exact model, effort over the same 30 s)",
                     [Part("largest CAC/FL joint ratio", max(r), 1.0, "<")], figure="[effort](effort_cac_fl.png)"))
    # the robust term -W sgn(s) (Remarks 6.4.2, 7.4.2)
    rob = [c for c in ("afc", "hic") if f"{c}_robust_alpha1" in J and f"{c}_alpha1" in J]
    if rob:
        parts, text = [], []
        for c in rob:
            for kind in ("position", "force"):
                r = _ratio(J[f"{c}_robust_alpha1"][kind], J[f"{c}_alpha1"][kind])
                parts.append(Part(f"{c.upper()} {kind} with / without", r, 1.0, "<"))
                text.append(f"{c.upper()} {kind} {_fmt(r)}")
        add(make_row("robust_term", "the robust term -W sgn(s) reduces the effect of eps_i and enhances robustness "
                     "(Remarks 6.4.2, 7.4.2)", "error with / without the term, alpha = 1: " + ", ".join(text), parts))
        ch = [(c, _ratio(E[f"{c}_robust_alpha1"].get("chattering"), E[f"{c}_alpha1"].get("chattering"))) for c in rob]
        add(make_row("robust_chatter", "... but it makes the manipulators chatter (Remarks 6.4.2, 7.4.2)",
                     "chattering (mean |tau_k - tau_(k-1)|, last 5 s) with / without the term: "
                     + ", ".join(f"{c.upper()} {_fmt(r)}" for c, r in ch) + " (chatter: 10 x, our line)",
                     [Part(f"{c.upper()} chattering ratio", r, 10.0, ">") for c, r in ch]))
    # Sec. 3.5: a stiff grasp with a small desired internal force
    if "cac_compliant" in J and "cac_stiff_low_fd" in J:
        base, stiff = J["cac_compliant"], J["cac_stiff_low_fd"]
        rel0 = base["force"] / 10.0
        rel1 = stiff["force"] / E["cac_stiff_low_fd"].get("squeeze", 1.0) if stiff["force"] is not None else math.inf
        div = D["cac_stiff_low_fd"]
        add(make_row("stiff_low_fd", "a high stiffness with a low desired internal force may easily lead to "
                     "instability (Sec. 3.5)", f"CAC, compliant grasp: k_c = 300 N/m, |f_d| = 10 N: force error "
                     f"{_fmt(base['force'])} N ({_fmt(rel0)} of |f_d|); k_c = {E['cac_stiff_low_fd'].get('k_c', 0):g} "
                     f"N/m, |f_d| = {E['cac_stiff_low_fd'].get('squeeze', 1.0):g} N: "
                     + (f"diverged at {div['time']:.3f} s" if div else f"{_fmt(stiff['force'])} N ({_fmt(rel1)} of "
                                                                       "|f_d|)"),
                     [Part("relative force error, stiff / printed", _ratio(rel1, rel0) if not div else math.inf, 1.0,
                           ">")]))
    # Sec. 7.5: the HIC's model fraction "is not much significant"
    frac = [k for k in E if k.startswith("hic_model")]
    if frac and "hic_alpha0" in J:
        parts, text = [], []
        for k in sorted(frac):
            s = E[k].get("model_scale")
            for kind in ("position", "force"):
                r = _ratio(J[k][kind], J["hic_alpha0"][kind])
                parts.append(Part(f"model x{s:g} {kind} factor", max(r, 1 / r) if r > 0 else math.inf, 2.0, "<"))
                text.append(f"x{s:g} {kind} {_fmt(r)}")
        add(make_row("hic_model_fraction", "the HIC's partial model (D*, C*, G* = 0.5 x) is not much significant: "
                     "the AFC module compensates for any modeling error (Sec. 7.5)",
                     "HIC error at alpha = 0 against the 0.5 x model's: " + ", ".join(text)
                     + " (within a factor 2, our line)", parts))
    if data.get("cpu"):
        _cpu_rows(data["cpu"], add)
    afc, hic = afc_rule_count(5, 3), hic_rule_count(5, 3)
    add(make_row("rules", "the HIC fires 34.13 % of the AFC's rules (Sec. 7.3)",
                 f"{hic:,} / {afc:,} = {100 * hic / afc:.2f} % per arm",
                 [Part("|computed - 34.13| [%]", abs(100 * hic / afc - 34.13), 0.005, "<")]))
    n = afc_rule_count(3, 2)
    add(make_row("rules_6_3", "the reduced AFC of Sec. 6.3 (kappa = 3, k = 2) has 3 * 3^4 = 234 rules",
                 f"3 * 3^4 = {n} (the printed 234 is a slip; AUDIT.md `thesis.rule_counts`)",
                 [Part("|computed - 234|", abs(n - 234), 0.5, "<")]))
    return rows


def _flipped_by(best: dict, row: dict) -> str:
    """Which of the best fit's choices, applied alone to the default, flip ``row``'s verdict too."""
    singles = best.get("single") or {}
    alone, judged = [], []
    for k, sd in singles.items():
        try:
            rows = {r["key"]: r for r in claim_rows({**sd, "sweep": []})}
        except KeyError:  # a claim that needs runs the one-choice set does not have
            continue
        if row["key"] in rows:
            judged.append(k)
            if rows[row["key"]]["holds"] != row["holds"]:
                alone.append(k)
    if alone:
        return f"alone, {alone[0]} flips it" if len(alone) == 1 else f"alone, each of {', '.join(alone)} flips it"
    if judged:
        return f"no single choice flips it alone: the combination of {', '.join(best['choices'])}"
    if singles:
        return f"by {', '.join(best['choices'])} (not separated: the one-choice runs are the CAC's)"
    return f"by {', '.join(best['choices'])} (not separated)"


def verdict(r: dict) -> str:
    """'yes' / '**no**' (and 'marginal'), '-' when not judged."""
    if r["holds"] is None:
        return "-"
    return ("yes" if r["holds"] else "**no**") + (" (marginal)" if r["marginal"] else "")


def margin_text(r: dict) -> str:
    return "-" if r["margin"] is None else _pct(r["margin"])


def _best_rows(best: dict) -> dict:
    try:
        return {r["key"]: r for r in claim_rows(best)}
    except KeyError:  # a best-fit set without some runs: only the rows it can make
        return {}


def claims_markdown(data: dict) -> list[str]:
    """The claims table (one criterion, printed once above it); with ``data["best_fit"]`` (the same numbers
    for the runs under the best-fit setup, and ``choices``: what differs from the default) a column for it, and
    a flipped verdict names the choices behind it."""
    rows = claim_rows(data)
    best = data.get("best_fit")
    by_key = _best_rows(best) if best else {}
    L = ["## Thesis claims against measurements", "", CRITERION, ""]
    head = "| thesis says | we measured (default setup) | measure and line (deciding part) | margin | holds? |"
    if best:
        changed = ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                            for k, v in best["choices"].items())
        label = f" ({best['label']})" if best.get("label") else ""
        L += [f"Best-fit setup (from [CALIBRATION.md](CALIBRATION.md)){label}: the default with {changed} (gains "
              "as scale factors on the default's, fd_angle in rad). A flipped verdict names the choices that flip "
              "it alone (the default with that one choice of the best fit, runs at alpha 0 and 1; the sweep's "
              "claim is not separated).", "",
              head + " under the best-fit setup: margin, holds? | figure |", "|---|---|---|---|---|---|---|"]
    else:
        L += [head + " figure |", "|---|---|---|---|---|---|"]
    for r in rows:
        cells = [r["claim"], r["measured"], r["deciding"] or "-", margin_text(r), verdict(r)]
        if best:
            b = by_key.get(r["key"])
            if b is None:
                cells.append("(not run under the best fit)")
            else:
                flip = b["holds"] != r["holds"]
                cells.append(f"{b['measured']}: {margin_text(b)}, {verdict(b)}"
                             + (f" (**flips**; {_flipped_by(best, r)})" if flip else ""))
        cells.append(r["figure"])
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    failed = [r for r in rows if r["holds"] is False]
    marginal = [r for r in rows if r["marginal"]]
    L += ["## Where the thesis does not reproduce", ""]
    L += [f"* {r['claim']} (margin {margin_text(r)}: {r['deciding']})." for r in failed] or \
        ["* Every claim above held."]
    if marginal:
        L += ["", "Marginal verdicts (within +-20 % of their line: a modest change of setup flips them): "
              + "; ".join(f"{r['key']} ({margin_text(r)})" for r in marginal) + "."]
    L.append("")
    return L
