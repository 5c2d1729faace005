"""Figures of the thesis that the per-run figures do not make: the controllers superimposed (Figs. 6.5, 6.8,
7.5, 7.8), the CAC's effort against FL's per joint (Sec. 4.3.3), the membership functions (Fig. 6.3) and the
robust term's chattering (6.24, 7.35). Each function takes saved results and returns its figure; nothing here
simulates.

Figures of Ch. 4, 6 and 7 that cannot be made as the thesis shows them are listed in :data:`NOT_MADE`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..symbolic.fuzzy import thesis_partition
from .verdicts import FORCE_TOL, POS_TOL, error_signals
from ..report.figures import plt, report_style, save_png

COLORS = {"cac": "C0", "afc": "C1", "hic": "C2", "fl": "C3"}

NOT_MADE = (
    ("Fig. 4.1, 4.6, 4.7, 6.1, 6.2, 7.1, 7.2, 7.3", "block diagrams (FL, model-reference adaptive control, the CAC, "
     "the AFC and its fuzzy modules, a hierarchical expert controller, the HIC), not results"),
    ("Fig. 4.2-4.11, 6.4-6.10, 7.4-7.10, their exact axes", "the figures are images in the thesis; the text names "
     "the quantities (tracking performance, tracking errors, computed torques, the sensitivity over alpha) but not "
     "every plotted component, so ours plot the position and internal-force errors and the torques per joint"),
)


def comparison_figure(results: dict, alpha: int):
    """|position error| and worst arm's |internal-force error| of the CAC, AFC and HIC at ``alpha`` superimposed
    (Figs. 6.5 / 6.8 for the AFC against the CAC, 7.5 / 7.8 for the HIC), log scale, with the criterion's
    thresholds."""
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
    for c in ("cac", "afc", "hic"):
        r = results.get(f"{c}_alpha{alpha}")
        if r is None:
            continue
        pos, force = error_signals(r)
        axes[0].semilogy(r.time, np.maximum(pos, 1e-9), color=COLORS[c], lw=0.9, label=c.upper())
        axes[1].semilogy(r.time, np.maximum(force, 1e-9), color=COLORS[c], lw=0.9, label=c.upper())
    axes[0].axhline(POS_TOL, color="k", ls=":", lw=0.8)
    axes[1].axhline(FORCE_TOL, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("|x - x_d| (position) [m]")
    axes[1].set_ylabel("max_i |f_i - f_d_i| [N]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(loc="upper right")
    axes[0].set_title(f"CAC, AFC, HIC superimposed, alpha = {alpha} (cf. Figs. "
                      f"{'6.5, 7.5' if alpha == 0 else '6.8, 7.8'}); dotted: the criterion's thresholds",
                      fontsize=9)
    fig.tight_layout()
    return fig


def effort_figure(cac_effort: dict, fl_effort: dict):
    """beta per joint, the CAC (alpha = 0) against FL (the printed law (4.5), exact model) over the same 30 s
    (Sec. 4.3.3: "less control effort ... for all six joints")."""
    labels = [f"arm {a} j{j}" for a in (1, 2) for j in (1, 2, 3)]
    c = [v for a in ("arm1", "arm2") for v in cac_effort[a]]
    f = [v for a in ("arm1", "arm2") for v in fl_effort[a]]
    x = np.arange(6)
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.bar(x - 0.2, c, 0.4, color=COLORS["cac"], label="CAC")
    ax.bar(x + 0.2, f, 0.4, color=COLORS["fl"], label="FL (4.5)")
    ax.set_xticks(x, labels)
    ax.set_yscale("log")
    ax.set_ylabel("beta = int tau^2 dt [N^2 m^2 s]")
    ax.set_title("Control effort per joint, CAC vs FL, alpha = 0 (Sec. 4.3.3)")
    ax.legend()
    fig.tight_layout()
    return fig


def membership_figure():
    """The five labels of (6.6) over one input (Fig. 6.3), and their normalized sum."""
    part = thesis_partition()
    x = np.linspace(-6.0, 6.0, 601)
    mu = part.numpy(x)
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    for k in range(mu.shape[1]):
        ax.plot(x, mu[:, k], label=f"mu_{k + 1}")
    ax.set_xlabel("input (joint angle [rad] or rate [rad/s])")
    ax.set_ylabel("membership [-]")
    ax.set_title("Membership functions (6.6) (cf. Fig. 6.3)")
    ax.legend(ncol=5, fontsize=8, loc="upper center")
    fig.tight_layout()
    return fig


def robust_figure(results: dict, pairs):
    """Torques of runs with and without the robust term over one second at the end ((6.24), (7.35))."""
    fig, axes = plt.subplots(len(pairs), 1, figsize=(8.0, 2.6 * len(pairs)), squeeze=False)
    for ax, (plain, robust) in zip(axes[:, 0], pairs):
        for key, ls in ((plain, "-"), (robust, "-")):
            r = results[key]
            last = r.time >= r.time[-1] - 1.0
            ax.plot(r.time[last], r["tau1"][last, 0], ls, lw=0.8, label=f"{key}: arm 1 joint 1")
        ax.set_ylabel("tau [N m]")
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("The robust term -W sgn(s) (6.24, 7.35): torques over the last second, alpha = 1")
    fig.tight_layout()
    return fig


def thesis_figure_plan(results: dict) -> list[tuple[str, object]]:
    """(file name, figure maker) for every figure whose runs are in ``results``: what
    :func:`save_thesis_figures` writes, known before it draws anything (a progress count)."""
    plan = [(f"comparison_alpha{a}.png", lambda a=a: comparison_figure(results, a)) for a in (0, 1)
            if all(f"{c}_alpha{a}" in results for c in ("cac", "afc", "hic"))]
    plan.append(("membership_functions.png", membership_figure))
    if "fl_exact" in results and "cac_alpha0" in results and results["fl_exact"].diverged is None:
        def effort():
            fl = results["fl_exact"]
            first = fl.time < 30.0 - 1e-9
            fl_e = {f"arm{i}": np.sum(fl[f"tau{i}"][first] ** 2, axis=0) * fl.summary["dt"] for i in (1, 2)}
            return effort_figure(results["cac_alpha0"].summary["effort_per_joint"], fl_e)
        plan.append(("effort_cac_fl.png", effort))
    pairs = [(p, r) for p, r in (("afc_alpha1", "afc_robust_alpha1"), ("hic_alpha1", "hic_robust_alpha1"))
             if p in results and r in results]
    if pairs:
        plan.append(("robust_term.png", lambda: robust_figure(results, pairs)))
    return plan


def save_thesis_figures(out: Path, results: dict, records: dict | None = None, *, stage=None) -> list[str]:
    """Write every figure whose runs are in ``results`` (:func:`thesis_figure_plan`); returns the file names
    written. ``stage`` (a :class:`coopsym.progress.Stage`) is told of each file."""
    out, written = Path(out), []
    with report_style():
        for name, make in thesis_figure_plan(results):
            save_png(make(), out / name, dpi=100)
            written.append(name)
            if stage is not None:
                stage.advance(name)
    return written
