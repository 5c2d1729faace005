"""REPORT.md and its figures, rendered from results: the summaries of every experiment and of the sweep, the
Lyapunov analyses' check reports and the controllers' CPU time, all computed and handed over by
:func:`coopsym.thesis.experiments.reproduce`. This module renders; it runs nothing.
"""
from __future__ import annotations

import datetime
import functools
import json
import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..runs import thesis_compliance
from ..runs.runner import map_forked
from .gains import THESIS_AFC_GAINS, THESIS_CAC_GAINS, THESIS_HIC_GAINS
from ..sim.results import SimResult
from ..io import atomic_write_text
from ..symbolic.fuzzy import afc_rule_count, hic_rule_count
from .claims import claims_markdown
from .comparisons import comparisons_markdown, motion_share
from ..report.figures import lyapunov_figure, plt, report_style, save_png, simulation_figure, tracking_figure
from ..report.linear import linear_markdown
from .region_report import region_markdown

# Tables 6.1 and 7.1 (alpha = 0): beta per joint, per robot, total.
THESIS_EFFORT = {
    "cac": {"arm1": (360.20, 272.20, 8.87), "arm2": (414.68, 404.86, 36.93), "arm1_total": 641.35,
            "arm2_total": 856.47, "total": 1497.82},
    "afc": {"arm1": (357.01, 247.80, 9.66), "arm2": (415.20, 318.38, 18.29), "arm1_total": 614.48,
            "arm2_total": 751.87, "total": 1366.35},
    "hic": {"arm1": (309.84, 248.07, 9.36), "arm2": (409.95, 284.79, 21.28), "arm1_total": 567.27,
            "arm2_total": 716.02, "total": 1283.29},
}
from .verdicts import FORCE_TOL, POS_TOL  # noqa: F401 - the one criterion (kept importable from here)

TRACKING_FIGURES = ("cac_alpha0", "cac_alpha1", "afc_alpha1", "hic_alpha1")
"""The runs the report also draws with :func:`~coopsym.report.figures.tracking_figure`."""


def _fmt(x, digits=3):
    if x is None:
        return "never"
    if isinstance(x, float) and (math.isnan(x) or math.isinf(x)):
        return str(x)
    return f"{x:.{digits}g}"


def _adoption(best: dict | None) -> str:
    """Why the calibration's best fit is not the default (the numbers from the calibration)."""
    if not best or best.get("cost") is None:
        return ""
    bound = best.get("at_bound")
    why = (f"{', '.join(bound)} on the searched range's bound" if bound else
           "it leaves the printed f_d line or elbows" if best.get("printed_cost") is not None else
           "its choices are weakly determined")
    printed = (f"; with f_d on the grasp line and the printed elbows the fit costs {best['printed_cost']:.3g}"
               if best.get("printed_cost") is not None else "")
    return (f"; its best fit (cost {best['cost']:.3g} against the default's {best['default_cost']:.3g}{printed}) is "
            f"not adopted as the default here ({why}); the claims table shows what it changes, and the tests' "
            "committed references are on the current default")


def _metrics(summary: dict) -> tuple[str, str, str]:
    """Which errors judge a run: the largest over the last 5 s for runs of 15 s or more, else the final ones
    (a 5 s window would then contain the whole transient)."""
    if summary.get("steps", 0) * summary.get("dt", 0.0) >= 15.0:
        return "max_abs_position_error_last_5s", "max_abs_force_error_last_5s", "max over the last 5 s"
    return "final_position_error", "final_force_error", "final"


def _sweep_figure(rows):
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6))
    pk, fk, what = _metrics(rows[0][2])
    for c, marker in (("cac", "o"), ("afc", "s"), ("hic", "^")):
        pts = sorted((a, s) for cc, a, s, _ in rows if cc == c)
        if not pts:
            continue
        a = [p[0] for p in pts]
        axes[0].semilogy(a, [p[1][pk] for p in pts], marker=marker, label=c.upper())
        axes[1].semilogy(a, [p[1][fk] for p in pts], marker=marker, label=c.upper())
    axes[0].set_ylabel("position error [m]")  # short labels: a long one runs into the title
    axes[1].set_ylabel("internal-force error [N]")
    for ax in axes:
        ax.set_xlabel("disturbance amplitude alpha [-]")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"Robustness over alpha (cf. Fig. 6.10, 7.10): errors, {what}", fontsize=10)
    fig.tight_layout()
    return fig


LYAP_IDS = ("lyap.derivative_consistency", "lyap.internal_force_terms_cancel", "lyap.adaptation_terms_vanish",
            "lyap.approximation_error", "lyap.nonincreasing", "lyap.gain_condition", "lyap.skew_along_trajectory")


def _squeeze_reason(E) -> str:
    """How much of the CAC's effort the motion itself costs: FL (4.5), which tracks the same motion and squeezes
    nothing, against the CAC (the rest is the static squeeze J^T f_d)."""
    share = motion_share(E)
    if not share or share[0] >= 0.5 * share[1]:
        return ""
    return (f"the effort table is mostly the static squeeze J^T f_d (FL, the same motion without the squeeze, "
            f"needs {100 * share[0] / share[1]:.0f} % of the CAC's total beta), so f_d's direction decides it "
            "(see CALIBRATION.md); ")


def _lyapunov_markdown(lyap: dict) -> list[str]:
    L = ["## The stability proofs, step by step along the runs", "",
         "Each theorem's V = sum_i (s^T D s + x~^T K_i x~ + parameter-error terms) / 2 and the parts of its "
         "derivative, evaluated on the logged trajectories (`coopsym lyapunov`): the CAC's analogue of Theorem "
         "4.3.1, the AFC's Theorem 6.4.1 with (6.17) and the HIC's Theorem 7.4.1 with (7.32)-(7.34). For the fuzzy "
         "controllers Theta* is fitted (dual ridge regression of the fuzzy systems on the torque they stand for, "
         "sampled along the run, at a fixed budget on sum_k Gamma^k |Theta^k|^2) and the controller runs a second "
         "time carrying Theta*, so that |Theta - Theta*|^2 and the applied adaptation rate are measured in the "
         "loop. eps_i is tau_d for the CAC (its model is exact) and the fit's residual w_i for the AFC and HIC; "
         "`lyap.approximation_error` reads the thesis's \"practically zero\" as under 1 % of that torque "
         "(rms).", "",
         "| run | " + " | ".join(f"`{i.split('.')[1]}`" for i in LYAP_IDS) + " |",
         "|---|" + "---|" * len(LYAP_IDS)]
    for key, rep in lyap.items():
        by_id = {c["id"]: c for c in rep["checks"]}
        cells = [(f"{'holds' if by_id[i]['passed'] else '**fails**'} ({by_id[i]['max_residual']:.2g})"
                  if i in by_id else "-") for i in LYAP_IDS]
        L.append(f"| {key} | " + " | ".join(cells) + " |")
    L += ["", "Residuals: derivative consistency relative to max |dV/dt| (the zero-order hold's O(dt) gap); "
          "cancellation relative to the largest arm's term; adaptation terms relative to their parts (HIC: "
          "summed over each fuzzy period); approximation error rms(eps)/rms(U); non-increase as total rise over "
          "V's range; gain condition eta_i - min K_s (negative holds); skew relative to |Ddot|.", ""]
    fits = [(k, r["fit"]) for k, r in lyap.items() if r.get("fit")]
    if fits:
        L += ["Theta* fits (w_i: the minimum approximation error left along the run):", "",
              "| run | arm | rms(w)/rms(U) all samples | between fit samples | 1/2 Gamma |Theta*|^2 [J] |",
              "|---|---|---|---|---|"]
        for key, fit in fits:
            for q in fit:
                L.append(f"| {key} | {q['arm']} | {q['w_rms_rel']:.3g} | {q['w_rms_rel_between']:.3g} | "
                         f"{q['theta_star_energy']:.3g} |")
        L.append("")
    failing = [(k, c) for k, r in lyap.items() for c in r["checks"] if not c["passed"]]
    L += ["What fails, and the measured reason:", ""]
    L += [f"* **{k}**, `{c['id']}`: {c['detail']}" for k, c in failing] or ["* nothing: every step held."]
    def passed(key, cid):
        return next((c["passed"] for c in lyap.get(key, {}).get("checks", []) if c["id"] == cid), None)

    eps = [k for k in lyap if k.endswith("alpha1") and passed(k, "lyap.approximation_error") is False]
    notes = []
    if eps:
        notes.append(f"At alpha = 1 the assumption eps_i = 0 fails for {', '.join(eps)}: the disturbance enters "
                     "through eps_i = tau_d (CAC) or through a w_i that a fixed parameter budget cannot shrink "
                     "(rho(t) = sin(10 t) is no smooth function of the fuzzy inputs), as the thesis says for rho(t); "
                     "where V rises, the rise intervals above name the term responsible.")
    def residual(key, cid):
        return next((c["max_residual"] for c in lyap.get(key, {}).get("checks", []) if c["id"] == cid), None)

    fuzzy0 = [k for k in ("afc_alpha0", "hic_alpha0") if passed(k, "lyap.approximation_error") is False]
    if fuzzy0:
        pairs = [(k, residual(k, "lyap.approximation_error"),
                  residual(k.replace("alpha0", "alpha1"), "lyap.approximation_error")) for k in fuzzy0]
        txt = "; ".join(f"{k}: {100 * r0:.2g} %" + (f" (alpha = 1: {100 * r1:.2g} %)" if r1 is not None else "")
                        for k, r0, r1 in pairs)
        notes.append(f"Even at alpha = 0 the fitted fuzzy systems leave w_i above the 1 % reading of \"practically "
                     f"zero\" ({txt}): at a fixed budget on |Theta*| the thesis's five labels per input do not "
                     f"make eps_i vanish along this run, though the disturbance makes it several times larger. "
                     f"The fit's ridge weight is the choice behind that number (`fit_theta_star(ridge=...)`): "
                     f"a smaller weight buys a smaller w_i with a much larger |Theta*|.")
    if passed("hic_alpha0", "lyap.adaptation_terms_vanish") is False and \
            passed("hic_alpha0_every1", "lyap.adaptation_terms_vanish"):
        notes.append("The HIC's fuzzy torque is held over its 4-sample period, so (7.33)-(7.34) cancel only "
                     "summed over a period and then only to O(4 dt); with the fuzzy part at every sample "
                     "(`hic_alpha0_every1`) the cancellation is exact: the continuous-time proof does not cover the "
                     "multi-rate implementation the thesis describes.")
    for n in notes:
        L += ["", n]
    L += [
          "", "![Lyapunov, CAC alpha = 1](lyapunov_cac_alpha1.png)", "",
          "![Lyapunov, AFC alpha = 0](lyapunov_afc_alpha0.png)", "",
          "![Lyapunov, HIC alpha = 0](lyapunov_hic_alpha0.png)", ""]
    return L


def markdown(data: dict, experiments, results: dict[str, SimResult], out_dir: str | Path = "reports") -> str:
    S = {k: v["summary"] for k, v in data["experiments"].items()}
    D = {k: v["diverged"] for k, v in data["experiments"].items()}
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    quick = data["quick"]
    L = ["# coopsym: the thesis reproduced", ""]
    if quick:
        L += ["> **Quick mode** (`coopsym reproduce --quick`): 5 s runs instead of 30 s and a 3-point sweep. "
              "Convergence judgements below are then made on much shorter runs than the thesis's; run "
              "`coopsym reproduce` for the full report.", ""]
    L += [f"Generated by `coopsym reproduce` (coopsym {__version__}, {stamp}). Plant: the two arms and the payload "
          "as one constrained multibody system (rigid grasp unless stated), controllers at 1 kHz with zero-order "
          "hold, RK4. The audit of the printed model is in [AUDIT.md](AUDIT.md), the closed-chain study of the CAC "
          "in [CLOSED_CHAIN.md](CLOSED_CHAIN.md).", ""]

    # --- claims (one criterion; the best-fit setup's column when the calibration gave one)
    L += claims_markdown(data)
    sw = [(r["controller"], r["alpha"], r["summary"], r["diverged"]) for r in data["sweep"]]
    what = _metrics(sw[0][2])[2] if sw else ""
    L += ["![robustness sweep](robustness_sweep.png)", "",
          f"*Position and internal-force errors ({what}) of each run against the disturbance amplitude alpha of "
          "(3.16)-(3.17) (cf. Fig. 6.10, 7.10).*", "",
          "Reasons we can state from the runs: FL as printed (4.5) cancels the measured internal force, so nothing "
          "drives it to f_d; " + _squeeze_reason(data["experiments"]) + "the settling times and the sweep depend "
          "on gains the thesis does not give, and ours are shared by all three adaptive controllers.", ""]

    L += comparisons_markdown(data)

    # --- Lyapunov (every adaptive controller's proof steps, measured along its runs)
    L += _lyapunov_markdown(data["lyapunov"])
    L += region_markdown(data["lyapunov"])

    # --- effort
    L += ["## Control effort (Tables 6.1 and 7.1, alpha = 0)", "",
          "beta_i^(j) = integral of tau_i^(j)^2 dt [N^2 m^2 s]; thesis value / ours.", "",
          "| | b1(1) | b1(2) | b1(3) | b1 | b2(1) | b2(2) | b2(3) | b2 | b |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c in ("cac", "afc", "hic"):
        e = S[f"{c}_alpha0"]["effort_per_joint"]
        t = THESIS_EFFORT[c]
        cells = [f"{t['arm1'][j]:.2f} / {e['arm1'][j]:.2f}" for j in range(3)]
        cells.append(f"{t['arm1_total']:.2f} / {sum(e['arm1']):.2f}")
        cells += [f"{t['arm2'][j]:.2f} / {e['arm2'][j]:.2f}" for j in range(3)]
        cells.append(f"{t['arm2_total']:.2f} / {sum(e['arm2']):.2f}")
        cells.append(f"{t['total']:.2f} / {S[c + '_alpha0']['effort_total']:.2f}")
        L.append(f"| {c.upper()} | " + " | ".join(cells) + " |")
    order_thesis = sorted(("cac", "afc", "hic"), key=lambda c: THESIS_EFFORT[c]["total"])
    order_ours = sorted(("cac", "afc", "hic"), key=lambda c: S[c + "_alpha0"]["effort_total"])
    L += ["", f"Ranking by total effort: thesis {' < '.join(x.upper() for x in order_thesis)}, ours "
          f"{' < '.join(x.upper() for x in order_ours)}"
          + (" (same order)." if order_thesis == order_ours else " (a different order: the absolute values depend on "
             "the gains, which the thesis does not give)."), ""]
    if data.get("best_fit"):
        B = data["best_fit"]["experiments"]
        L += ["Under the best-fit setup of [CALIBRATION.md](CALIBRATION.md) (" + data["best_fit"]["label"] + "), "
              "total beta over the fit's window [0, "
              + f"{B['cac_alpha0']['summary'].get('effort_window_s', 30.0):g} s): "
              + ", ".join(f"{c.upper()} {B[c + '_alpha0']['summary']['effort_total']:.0f} (thesis "
                                         f"{THESIS_EFFORT[c]['total']:.0f})" for c in ("cac", "afc", "hic"))
              + "; the per-joint residuals are in CALIBRATION.md.", ""]

    # --- ablations, compliant
    J = {k: v["criterion"] for k, v in data["experiments"].items()}
    L += ["## What the learning adds (adaptation frozen at its initial values)", "",
          "| controller | alpha | learning on: max position / force error, last 5 s | frozen: max position / force "
          "error, last 5 s |", "|---|---|---|---|"]
    for c in ("cac", "afc", "hic"):
        for a in (0, 1):
            on, off = J[f"{c}_alpha{a}"], J[f"{c}_frozen_alpha{a}"]
            L.append(f"| {c.upper()} | {a} | {_fmt(on['position'])} m / {_fmt(on['force'])} N "
                     f"| {_fmt(off['position'])} m / {_fmt(off['force'])} N |")
    no_gain = [(c, a) for c in ("cac", "afc", "hic") for a in (0, 1)
               if J[f"{c}_frozen_alpha{a}"]["position"] <= 2 * J[f"{c}_alpha{a}"]["position"]]
    L += ["", f"With adaptation frozen, the max position error over the last 5 s stays within a factor 2 of the learning "
          f"controller's in {len(no_gain)} of 6 cases ({', '.join(f'{c.upper()} alpha={a}' for c, a in no_gain)}): "
          "with these feedback gains (K_s, K_i, gamma) the feedback terms alone hold the payload on this slow "
          "trajectory, and what the adaptation adds is small. The thesis does not report this ablation."]
    comp = thesis_compliance()
    L += ["", "## The same controllers on the compliant plant (k_c = 300 N/m)", "",
          f"Grasp spring-dampers k_c on (x, y), k_r = {comp.k_r:.3g} N m/rad, b_c = {comp.b_c:.3g} N s/m, b_r = "
          f"{comp.b_r:.3g} N m s/rad (see CLOSED_CHAIN.md).", "",
          "| controller | rigid: max position / force error, last 5 s | compliant: max position / force error, last "
          "5 s |", "|---|---|---|"]
    for c in ("cac", "afc", "hic"):
        r, k = J[f"{c}_alpha0"], J[f"{c}_compliant"]
        L.append(f"| {c.upper()} | {_fmt(r['position'])} m / {_fmt(r['force'])} N | "
                 f"{_fmt(k['position'])} m / {_fmt(k['force'])} N |")

    # --- choices
    g, ga, gh = THESIS_CAC_GAINS, THESIS_AFC_GAINS, THESIS_HIC_GAINS
    L += ["", "## Gains and the choices the thesis leaves open", "",
          f"* CAC: gamma = {g.gamma}, K_s = diag{g.K_s}, K_i = diag{g.K_i}, Gamma = {g.Gamma[0]:g}, squeeze "
          f"{g.squeeze} N. AFC: the same gamma, K_s, K_i; learning rates 1/Gamma^k = {ga.rates}. HIC: the CAC's gains "
          f"on the model scaled by {gh.model_scale}, fuzzy rates {gh.rates}, fuzzy part every {gh.afc_every} samples.",
          "  The thesis gives no gains; ours were set once on the CAC (time constant 1/gamma = 0.5 s, fast against "
          "the 6.6 s trajectory) and shared, so the comparison isolates what models the dynamics.",
          "* Sampling and integration: every controller at 1 kHz, zero-order hold; the plant by RK4, one step per "
          "sample; adaptation laws by explicit Euler at the controller's rate (the HIC's fuzzy laws at 250 Hz).",
          "* The plant: rigid grasp (Assumption 3.1.1), constraint wrenches from the KKT system, Baumgarte 50 rad/s; "
          "the compliant reading of k_c in its own section.",
          "* Which end each arm holds: arm 1 the end at -d/2, arm 2 at +d/2, each end effector pointing at the "
          "payload's centre. f_d: 10 N along the line joining the end effectors, squeezing the payload (the "
          "default, `fd_frame = grasp_line`, as printed; `coopsym calibrate` fits the open choices, the f_d frame among "
          "them, to Tables 6.1/7.1, see CALIBRATION.md" + _adoption(data.get("best_fit")) + ").",
          "* sign(qd) in the Coulomb friction, unsmoothed; tau_d^ = 0 in the CAC and HIC.",
          "* The AFC's input qdd_i: the backward difference of qd over the previous sample (causal).",
          "* FL: the 10 steps are equal increments from x_d(0) to x_d(30 s), 3 s each, then the last level is held "
          "to 60 s; the law as printed (4.5), -J^T f_i with f_i the internal force measured from the contact "
          "wrenches read at each sample instant with the previous torque still held (rigid: the constraint "
          "multipliers; compliant: the springs); the f_d-feedforward law as the variant `fl_ff_*`.", ""]
    L += ["What the main runs did, beside their errors (the payload's path against x_d, the adapted payload mass "
          "against the true one, each arm's sliding variable |s_i|, the disturbance tau_d): "
          + ", ".join(f"[{k}]({k}_tracking.png)" for k in TRACKING_FIGURES) + ".", ""]
    if data.get("linear"):
        L += linear_markdown(data["linear"])
    L += ["## Runs", "", "| id | what | reproduces | wall time [s] | diverged |", "|---|---|---|---|---|"]
    for e in experiments:
        s = S[e.id]
        L.append(f"| [{e.id}]({e.id}.png) | {e.title} | {e.figures} | {_fmt(s.get('wall_time_s'))} | "
                 f"{'at ' + _fmt(D[e.id]['time']) + ' s' if D[e.id] else 'no'} |")
    L.append("")
    return "\n".join(L)


def figure_title(e) -> str:
    """'CAC, alpha = 1 (Fig. 4.10-4.11)': the run, then what it reproduces, apart."""
    where = e.figures if e.figures.startswith("(") and e.figures.endswith(")") else f"({e.figures})"
    return f"{e.title} {where}"


def run_figure_names(experiments) -> list[str]:
    """The files :func:`save_run_figures` writes, in order."""
    names = []
    for e in experiments:
        names += [f"{e.id}.png"] + ([f"{e.id}_tracking.png"] if e.id in TRACKING_FIGURES else [])
    return names + ["robustness_sweep.png"]


def run_figure_jobs(out: Path, experiments, results: dict[str, SimResult], sweep_rows) -> list[tuple]:
    """(file name, make, dpi, path) of every figure :func:`save_run_figures` writes, in order: one per experiment
    (``<id>.png``), the tracking figures and the robustness sweep's (``robustness_sweep.png``)."""
    jobs = []
    for e in experiments:
        jobs.append((f"{e.id}.png", functools.partial(simulation_figure, results[e.id], title=figure_title(e)), 100,
                     out / f"{e.id}.png"))
        if e.id in TRACKING_FIGURES:
            res = results[e.id]
            mass = res.meta["system"]["payload"]["mass"] * res.meta["plant"]["parameters"].get("payload_mass_scale", 1)
            jobs.append((f"{e.id}_tracking.png", functools.partial(
                tracking_figure, res, true_payload_mass=mass, title=f"{e.title}: path, adapted mass, |s|, tau_d"), 90,
                out / f"{e.id}_tracking.png"))
    jobs.append(("robustness_sweep.png", functools.partial(_sweep_figure, sweep_rows), 110,
                 out / "robustness_sweep.png"))
    return jobs


def save_run_figures(out: Path, experiments, results: dict[str, SimResult], sweep_rows, *, stage=None,
                     processes: int = 1) -> None:
    """Every figure of :func:`run_figure_jobs`; ``stage`` (a :class:`coopsym.progress.Stage`) is told of each
    file."""
    draw_figures(run_figure_jobs(Path(out), experiments, results, sweep_rows), stage=stage, processes=processes)


def _draw(job) -> None:
    _, make, dpi, path = job
    with report_style():
        save_png(make(), path, dpi=dpi)


def draw_figures(jobs: list[tuple], *, stage=None, processes: int = 1) -> None:
    """Draw ``jobs`` ((file name, make, dpi, path): ``make()`` returns the figure) into their files, over
    ``processes`` forked local processes where there are several (:func:`coopsym.runs.runner.map_forked`; each
    figure is the same file whichever process draws it: no timestamps, fixed fonts); ``stage`` is told of each
    file."""
    map_forked(_draw, jobs, processes=processes, label=lambda job: job[0], what="figures",
               done=(lambda job, _: stage.advance(job[0])) if stage is not None else None)


def save_lyapunov_figure(terms, out: Path, key: str, *, title: str | None = None) -> Path:
    """``lyapunov_<key>.png``: V, its derivative's terms and eps_i along the analysed run (``title``: what the run
    is, e.g. 'CAC, alpha = 1'; the file name keeps the key)."""
    with report_style():
        fig = lyapunov_figure(terms, title=f"{title or key}: V, dV/dt terms and eps_i")
        return save_png(fig, Path(out) / f"lyapunov_{key}.png", dpi=100)


def write_report(out: Path, data: dict, experiments, results: dict[str, SimResult]) -> Path:
    """reproduce.json (``data``) and REPORT.md in ``out``; returns REPORT.md's path."""
    atomic_write_text(out / "reproduce.json", json.dumps(data, indent=2, default=str) + "\n")
    return atomic_write_text(out / "REPORT.md", markdown(data, experiments, results, out))
