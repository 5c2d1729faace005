"""A Monte-Carlo study's report: statistics tables, figures and the STUDY.md section. They read the study's rows
and its statistics (:mod:`coopsym.study`) and compute nothing else; figures are returned."""
from __future__ import annotations

import datetime
import json
import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..io import atomic_write, atomic_write_text
from .figures import plt

UNITS = {"final_position_error": "m", "final_force_error": "N", "final_orientation_error": "rad",
         "max_abs_position_error_last_5s": "m", "max_abs_force_error_last_5s": "N", "settling_time_1mm": "s",
         "effort_total": "N^2 m^2 s", "constraint_drift_max": "m", "wall_time_s": "s"}
PARAMETER_UNITS = {"alpha": "-", "payload_mass_scale": "x nominal", "link_inertia_scale": "x nominal",
                   "friction_scale": "x nominal", "disturbance_omega": "rad/s", "dt": "s", "duration": "s",
                   "substeps": "-", "k_c": "N/m", "baumgarte": "rad/s", "fl_omega": "rad/s", "fl_model_scale": "-"}
COLOURS = {"fl": "tab:purple", "cac": "tab:blue", "afc": "tab:orange", "hic": "tab:green", "none": "tab:grey"}


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.3g}"


def save_figure(fig, path: Path) -> Path:
    """Save atomically (:func:`coopsym.io.atomic_write`)."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))


def statistics_markdown(stats: dict) -> str:
    """Per-controller statistics of the final position and internal-force errors (over the ok runs)."""
    lines = ["| controller | runs | ok / diverged / error | converged | final position error [m]: mean / median / "
             "p95 / max | final force error [N]: mean / median / p95 / max |", "|---|---|---|---|---|---|"]
    for c, e in stats["controllers"].items():
        cells = []
        for m in ("final_position_error", "final_force_error"):
            s = e["metrics"][m]
            cells.append(" / ".join(_fmt(s[k]) for k in ("mean", "median", "p95", "max")))
        lines.append(f"| {c.upper()} | {e['runs']} | {e['ok']} / {e['diverged']} / {e['error']} | "
                     f"{100 * e['fraction_converged']:.0f} % | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def _ok(rows, controller):
    return [r for r in rows if r["controller"] == controller and r["status"] == "ok"]


def error_distribution_figure(study, rows):
    """Distributions (empirical CDFs) of the final position and internal-force errors, one curve per controller."""
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6))
    for ax, metric, label in zip(axes, ("final_position_error", "final_force_error"),
                                 ("final position error [m]", "final internal-force error [N]")):
        for c in study.controllers:
            v = np.sort([float(r[metric]) for r in _ok(rows, c) if r[metric] is not None
                         and math.isfinite(float(r[metric])) and float(r[metric]) > 0])
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=COLOURS.get(c), label=c.upper())
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs [-]")
        ax.grid(True, alpha=0.3, which="both")
        if ax.get_lines():
            ax.legend(fontsize=8)
        else:  # every run diverged or failed: nothing to draw, and the figure says so
            ax.text(0.5, 0.5, "no finished runs", transform=ax.transAxes, ha="center", va="center")
    fig.suptitle(f"Study {study.name}: distribution of the final errors over {study.draws} draw(s) "
                 f"(ok runs; cf. the single-alpha sweeps of Fig. 6.10, 7.10)", fontsize=9)
    fig.tight_layout()
    return fig


def error_versus_parameter_figure(study, rows, parameter: str):
    """Final position and internal-force error of every ok run against one varied parameter, per controller."""
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), sharex=True)
    unit = PARAMETER_UNITS.get(parameter, "-")
    for ax, metric, label in zip(axes, ("final_position_error", "final_force_error"),
                                 ("final position error [m]", "final internal-force error [N]")):
        for c in study.controllers:
            pts = [(float(r[parameter]), float(r[metric])) for r in _ok(rows, c)
                   if r.get(parameter) is not None and r[metric] is not None and float(r[metric]) > 0]
            if pts:
                x, y = np.array(pts).T
                ax.plot(x, y, "o", ms=3, alpha=0.6, color=COLOURS.get(c), label=c.upper())
        bad = [float(r[parameter]) for r in rows if r["status"] != "ok" and r.get(parameter) is not None]
        if bad:
            ax.plot(bad, np.full(len(bad), ax.get_ylim()[1] if ax.lines else 1.0), "kx", ms=5,
                    label="diverged / error")
        ax.set_yscale("log")
        ax.set_xlabel(f"{parameter} [{unit}]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3, which="both")
        if ax.get_lines():
            ax.legend(fontsize=8)
        else:  # every run diverged or failed: nothing to draw, and the figure says so
            ax.text(0.5, 0.5, "no finished runs", transform=ax.transAxes, ha="center", va="center")
    fig.suptitle(f"Study {study.name}: final errors against {parameter}", fontsize=9)
    fig.tight_layout()
    return fig


def _parameter_line(p) -> str:
    if p.is_grid:
        return f"`{p.name}`: grid {list(p.values)}"
    a = dict(p.args)
    return f"`{p.name}`: {p.distribution} " + ", ".join(f"{k} = {v:g}" for k, v in a.items())


def study_markdown(study, stats: dict, rows, figures: list[str], wall_s: float) -> str:
    """The STUDY.md report section: what was varied, the statistics, the figures and the failed runs."""
    base = study.source.get("base", {})
    lines = [f"# Monte-Carlo study `{study.name}`", "",
             f"*coopsym {__version__}, {datetime.date.today().isoformat()}; {len(study.runs)} runs "
             f"({len(study.controllers)} controller(s) x {len(study.runs) // max(len(study.controllers), 1)} "
             f"point(s)), study seed {study.seed}, fingerprint `{study.fingerprint}`; "
             + (f"this invocation took {wall_s:.0f} s.*" if wall_s else "report written from the runs on disk.*"), "",
             *([f"**Partial: {len(rows)} of {len(study.runs)} runs finished** (the study was stopped; running it "
                "again resumes). The statistics are over the finished runs.", ""] if len(rows) < len(study.runs)
               else []),
             "Each run simulates the thesis system with the plant's parameters drawn as below while each controller "
             "keeps its nominal model (the uncertainty is in \"reality\" only). Every controller meets the same "
             "draws.", "",
             "Base experiment: " + (", ".join(f"`{k} = {v}`" for k, v in base.items()) or "the defaults") + ".", "",
             "Varied:", ""]
    lines += [f"* {_parameter_line(p)}" for p in study.parameters] or ["* nothing"]
    lines += ["", f"## Statistics per controller (ok runs; converged: final position error < "
                  f"{study.converged_below:g} m)", "", statistics_markdown(stats)]
    extra = [m for m in study.metrics if m not in ("final_position_error", "final_force_error")]
    if extra:
        lines += ["Other metrics (median / p95 / max over ok runs; `lyap.*`: the check's max residual):", "",
                  "| controller | " + " | ".join(f"{m} [{UNITS.get(m, '-')}]" for m in extra) + " |",
                  "|---|" + "---|" * len(extra)]
        for c, e in stats["controllers"].items():
            cells = [" / ".join(_fmt(e["metrics"][m][k]) for k in ("median", "p95", "max")) for m in extra]
            lines.append(f"| {c.upper()} | " + " | ".join(cells) + " |")
        lines.append("")
    notes = sorted({r["note"] for r in rows if r.get("note")})
    if notes:
        lines += ["Notes on metrics:", ""] + [f"* {n}" for n in notes[:10]] + [""]
    lines += ["## Figures", ""]
    for f in figures:
        lines += [f"![{f}]({f})", ""]
    failed = [r for r in rows if r["status"] != "ok"]
    lines += [f"## Runs that did not finish ({len(failed)})", ""]
    if failed:
        lines += ["| id | status | " + " | ".join(study.parameter_names) + " | error |",
                  "|---|---|" + "---|" * len(study.parameter_names) + "---|"]
        for r in failed[:50]:
            vals = " | ".join(_fmt(r.get(p)) for p in study.parameter_names)
            lines.append(f"| {r['id']} | {r['status']} | {vals} | {str(r['error'])[:120]} |")
        if len(failed) > 50:
            lines.append(f"\n({len(failed) - 50} more in results.csv)")
    else:
        lines.append("None: every run finished.")
    lines += ["", "The full table is `results.csv` (one row per run: parameters, status, metrics, wall time, error); "
              "`summary.json` holds these statistics.", ""]
    return "\n".join(lines)


def write_report(outcome, stats: dict) -> dict[str, Path]:
    """summary.json, summary.md, the figures and STUDY.md in the output folder, from the rows of ``outcome`` (a
    :class:`coopsym.study.StudyOutcome`) and their statistics ``stats`` (:func:`coopsym.study.summary_statistics`)."""
    study, out, rows = outcome.study, outcome.out, list(outcome.rows)
    paths = {"summary.json": atomic_write_text(out / "summary.json", json.dumps(stats, indent=2) + "\n")}
    table = statistics_markdown(stats)
    paths["summary.md"] = atomic_write_text(out / "summary.md", table)
    figures = {"errors_distribution.png": error_distribution_figure(study, rows)}
    for p in study.parameter_names:
        figures[f"errors_vs_{p}.png"] = error_versus_parameter_figure(study, rows, p)
    for name, fig in figures.items():
        paths[name] = save_figure(fig, out / name)
    plt.close("all")
    paths["STUDY.md"] = atomic_write_text(out / "STUDY.md", study_markdown(study, stats, rows, list(figures),
                                                                             outcome.wall_s))
    return paths

