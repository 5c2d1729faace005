"""The thesis's experiments: every run of the report as data (an id, what it reproduces, its configuration), the
robustness sweep, the controllers' CPU time (measured in one process), and ``coopsym reproduce``, which runs (or
loads from the cache of :mod:`coopsym.runs.runner`) all of them, analyses the Lyapunov runs and hands the results
to :mod:`coopsym.thesis.report` to render. The runs are cached by a hash of their configuration, so a rerun with
nothing changed only reads files, and a changed gain reruns only the runs whose configuration it changes."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write_text
from ..linear.study import linear_study
from ..lyapunov import analyse
from ..lyapunov.region import region_analysis
from ..progress import Stage
from .report import draw_figures, run_figure_jobs, run_figure_names, save_lyapunov_figure, write_report
from .figures import thesis_figure_plan
from ..runs.config import SimulationConfig, make_config
from .gains import THESIS_AFC_GAINS, THESIS_CAC_GAINS, THESIS_HIC_GAINS
from ..runs.runner import config_key, map_forked, run_cached, run_many
from ..runs.setup import setup_run
from ..runs.simulate import initial_state
from .verdicts import chattering, judge, step_residuals

REGION_SAMPLES = 20_000  # states per proof step in the report's region pass (a search; certificates: PROOF_REGIONS.md)

# ------------------------------------------------------------------------------------ the thesis's experiments
@dataclass(frozen=True)
class Experiment:
    """One run of the report: an id, what it reproduces (thesis figures), and its configuration."""

    id: str
    title: str
    figures: str
    config: SimulationConfig


def thesis_experiments(*, quick: bool = False) -> tuple[Experiment, ...]:
    """Every run of Chapters 4, 6 and 7, the ablations (adaptation frozen) and the compliant-plant repeats."""
    T = 5.0 if quick else 30.0
    # FL (Sec. 4.2.3): the law as printed, (4.5) with the measured internal force, over 60 s (the 10 steps span the
    # trajectory's 30 s, then the last level is held, so growth after the motion shows); both readings of the
    # 1.01 x model (the force term scaled or not), on the rigid and the compliant plant; the f_d-feedforward law
    # (before step 10) as a named variant.
    T_fl = 5.0 if quick else 60.0
    fl = dict(duration=T_fl, fl_staircase_duration=T_fl / 2)
    out = [
        Experiment("fl_exact", "FL (4.5), measured f_i, exact model", "Fig. 4.2-4.3", make_config("fl", **fl)),
        Experiment("fl_model_1.01", "FL (4.5), measured f_i, model 1.01 x nominal (force term unscaled)",
                   "Fig. 4.4-4.5", make_config("fl", fl_model_scale=1.01, **fl)),
        Experiment("fl_model_1.01_force_scaled", "FL (4.5), measured f_i, 1.01 x (D^ qdd + C^ qd + G^ - J^T f_i)",
                   "Fig. 4.4-4.5 (other reading)", make_config("fl", fl_model_scale=1.01, fl_force_scaled=True, **fl)),
        Experiment("fl_exact_compliant", "FL (4.5), measured f_i (springs), exact model, compliant grasp",
                   "Fig. 4.2-4.3 (plant reading)", make_config("fl", grasp="compliant", **fl)),
        Experiment("fl_model_1.01_compliant", "FL (4.5), measured f_i (springs), model 1.01 x, compliant grasp",
                   "Fig. 4.4-4.5 (plant reading)", make_config("fl", fl_model_scale=1.01, grasp="compliant", **fl)),
        Experiment("fl_model_1.01_force_scaled_compliant", "FL (4.5), measured f_i (springs), 1.01 x incl. the "
                   "force term, compliant grasp", "Fig. 4.4-4.5 (plant reading)",
                   make_config("fl", fl_model_scale=1.01, fl_force_scaled=True, grasp="compliant", **fl)),
        Experiment("fl_ff_exact", "FL variant: f_d fed forward, exact model", "(variant)",
                   make_config("fl", fl_force="desired", **fl)),
        Experiment("fl_ff_model_1.01", "FL variant: f_d fed forward, model 1.01 x nominal", "(variant)",
                   make_config("fl", fl_force="desired", fl_model_scale=1.01, **fl)),
    ]
    figs = {"cac": ("Fig. 4.8-4.9", "Fig. 4.10-4.11"), "afc": ("Fig. 6.4-6.6", "Fig. 6.7-6.9"),
            "hic": ("Fig. 7.4-7.6", "Fig. 7.7-7.9")}
    for c in ("cac", "afc", "hic"):
        for alpha, fig in zip((0.0, 1.0), figs[c]):
            out.append(Experiment(f"{c}_alpha{alpha:g}", f"{c.upper()}, alpha = {alpha:g}", fig,
                                  make_config(c, duration=T, alpha=alpha)))
    for c in ("cac", "afc", "hic"):
        for alpha in (0.0, 1.0):
            out.append(Experiment(f"{c}_frozen_alpha{alpha:g}", f"{c.upper()} with adaptation frozen, alpha = "
                                  f"{alpha:g}", "(ablation)", make_config(c, duration=T, alpha=alpha, adapt=False)))
    # The robust term -W sgn(s) of (6.24) and (7.35), W = diag(2, 2, 0.5) N m (the thesis gives no W), alpha = 1.
    W = (2.0, 2.0, 0.5)
    out.append(Experiment("afc_robust_alpha1", "AFC with the robust term (6.24), W = diag(2, 2, 0.5), alpha = 1",
                          "(6.24)", make_config("afc", gains=dataclasses.replace(THESIS_AFC_GAINS, robust=W),
                                                duration=T, alpha=1.0)))
    out.append(Experiment("hic_robust_alpha1", "HIC with the robust term (7.35), W = diag(2, 2, 0.5), alpha = 1",
                          "(7.35)", make_config("hic", gains=dataclasses.replace(THESIS_HIC_GAINS, robust=W),
                                                duration=T, alpha=1.0)))
    for c in ("cac", "afc", "hic"):
        out.append(Experiment(f"{c}_compliant", f"{c.upper()}, alpha = 0, compliant grasp k_c = 300 N/m",
                              "(plant reading)", make_config(c, duration=T, grasp="compliant")))
    # Sec. 4.2.2: larger outer-loop gains enlarge the uncertainty term eta (4.12): the 1.01 x FL run at omega x2.
    out.append(Experiment("fl_gain_omega7.2", "FL (4.5), model 1.01 x, omega = 7.2 (twice the printed 3.6)",
                          "(Sec. 4.2.2)", make_config("fl", fl_model_scale=1.01, fl_omega=7.2, **fl)))
    # Sec. 3.5: a stiff grasp with a small desired internal force "may easily lead to instability".
    stiff = dataclasses.replace(THESIS_CAC_GAINS, squeeze=1.0)
    out.append(Experiment("cac_stiff_low_fd", "CAC, alpha = 0, compliant grasp k_c = 3000 N/m, |f_d| = 1 N",
                          "(Sec. 3.5)", make_config("cac", gains=stiff, duration=T, grasp="compliant", k_c=3000.0,
                                                    substeps=4)))
    # Sec. 7.5: the HIC's partial model (0.5 x) "is not much significant": the same run at 0.25 x and 1 x.
    for s in (0.25, 1.0):
        out.append(Experiment(f"hic_model{s:g}", f"HIC, alpha = 0, partial model {s:g} x (the thesis: 0.5 x)",
                              "(Sec. 7.5)", make_config("hic", gains=dataclasses.replace(THESIS_HIC_GAINS,
                                                                                         model_scale=s),
                                                        duration=T)))
    return tuple(out)


def sweep_jobs(controllers, alphas, *, duration: float = 30.0) -> list[tuple[SimulationConfig, str]]:
    """The robustness sweep (Fig. 6.10, 7.10): every controller at every alpha."""
    return [(make_config(c, alpha=float(a), duration=duration), f"sweep_{c}_alpha{a:.3f}")
            for c in controllers for a in alphas]


def controller_cpu_time(controllers=("cac", "afc", "hic"), *, duration: float = 2.0, reps: int = 5) -> dict:
    """Controller CPU time per sample, measured in this process: the wall time of each controller's compiled loop
    minus that of the same loop with no controller (the plant alone, timed in the same repetition), ``reps``
    interleaved repetitions (plant, then every controller, then again). Per controller the minimum over the
    repetitions and every repetition's value; ``ratios``: per repetition AFC/HIC, AFC/CAC, HIC/AFC of the
    controller times (their spread is the timing's noise on a shared machine)."""
    none_setup = setup_run(make_config("none", duration=duration))
    X0 = initial_state(none_setup)
    loops = {"none": none_setup.loop, **{c: setup_run(make_config(c, duration=duration)).loop for c in controllers}}
    for loop in loops.values():  # a first call of each (page-in, caches), not timed
        loop.run(X0, 0.0)
    times = {c: [] for c in loops}
    for _ in range(reps):
        for c, loop in loops.items():
            start = _time.perf_counter()
            loop.run(X0, 0.0)
            times[c].append(_time.perf_counter() - start)
    n = none_setup.loop.n_steps
    ctrl = {c: [max(w - b, 1e-9) for w, b in zip(times[c], times["none"])] for c in controllers}
    out = {"plant_only_s": min(times["none"]), "duration_s": duration, "samples": n, "reps": reps,
           "plant_only_all_s": times["none"]}
    for c in controllers:
        out[c] = {"run_s": min(times[c]), "controller_s": min(ctrl[c]), "per_sample_us": min(ctrl[c]) / n * 1e6,
                  "per_sample_us_all": [x / n * 1e6 for x in ctrl[c]], "run_all_s": times[c],
                  "raw_per_sample_us_all": [(w - b) / n * 1e6 for w, b in zip(times[c], times["none"])]}
    pairs = {"afc_hic": ("afc", "hic"), "afc_cac": ("afc", "cac"), "hic_afc": ("hic", "afc"), "hic_cac": ("hic", "cac")}
    out["ratios"] = {k: [x / y for x, y in zip(ctrl[a], ctrl[b])] for k, (a, b) in pairs.items()
                     if a in ctrl and b in ctrl}
    # the CAC's own time can sit within the plant's timing noise: its comparison on the whole loop's time
    out["ratios"].update({f"{c}_cac_loop": [x / y for x, y in zip(times[c], times["cac"])]
                          for c in ("afc", "hic") if c in times and "cac" in times})
    return out


# ------------------------------------------------------------------------------ coopsym reproduce
def reproduce(out: str | Path = "reports", *, quick: bool = False, processes: int | None = None,
              progress: bool = True, only: list[str] | None = None, best_fit: str | Path | None = None) -> Path:
    """Run everything and write ``out``/REPORT.md; returns its path. With ``only`` (experiment ids), run just
    those (into the cache) and return the cache folder; unknown ids are an error listing the valid ones.

    ``best_fit``: a calibration.json (:mod:`coopsym.thesis.calibration`): the adaptive controllers' runs and the sweep
    are repeated under its best-fit setup for the claims table's second column. Every number is this run's: the
    runs and Lyapunov analyses come from the cache only under their configuration's key (the same
    configuration), and the CPU timings are taken anew."""
    out = Path(out)
    runs_dir = out / "runs"
    experiments = thesis_experiments(quick=quick)
    if only is not None:
        valid = [e.id for e in experiments]
        unknown = [x for x in only if x not in valid]
        if unknown:
            raise ConfigError(f"unknown experiment(s) {', '.join(unknown)}; valid: {', '.join(valid)}")
        runs_dir.mkdir(parents=True, exist_ok=True)
        chosen = [(e.config, e.id) for e in experiments if e.id in only]
        for name, (summary, diverged) in run_many(chosen, str(runs_dir), processes=processes,
                                                  progress=progress).items():
            print(f"{name}: final position error {summary['final_position_error']:.3g} m, force error "
                  f"{summary['final_force_error']:.3g} N" + (" (diverged)" if diverged else ""), file=sys.stderr)
        return runs_dir
    runs_dir.mkdir(parents=True, exist_ok=True)
    alphas = np.linspace(0.0, 2.5, 3 if quick else 6)
    sweep = sweep_jobs(("cac", "afc", "hic"), alphas, duration=5.0 if quick else 30.0)
    # No duplicate runs: a sweep point whose configuration is a main experiment's (alpha = 0 and 1) is that run.
    by_key = {config_key(e.config): e.id for e in experiments}
    sweep = [(cfg, by_key.get(config_key(cfg), name)) for cfg, name in sweep]
    jobs = [(e.config, e.id) for e in experiments] + [j for j in sweep if j[1] not in {e.id for e in experiments}]
    # The stages, told as "[k/n]" with counts and the time left (coopsym.progress).
    n_stages = 5 + bool(best_fit)
    steps = iter(range(1, n_stages + 1))
    print(f"coopsym reproduce: {len(jobs)} runs ({'quick' if quick else 'full'}), cache {runs_dir}; {n_stages} stages",
          file=sys.stderr)
    summaries = run_many(jobs, str(runs_dir), processes=processes, progress=progress, step=(next(steps), n_stages))
    sweep_rows = [(cfg.controller, cfg.alpha, summaries[name][0], summaries[name][1]) for cfg, name in sweep]
    with Stage("figures", len(run_figure_names(experiments)), step=(next(steps), n_stages),
               enabled=progress) as stage:
        stage.start("reading the runs")
        results = {e.id: run_cached(e.config, str(runs_dir), e.id) for e in experiments}  # cache hits now
        stage.add(len(thesis_figure_plan(results)))
        jobs = run_figure_jobs(out, experiments, results, sweep_rows)
        jobs += [(name, make, 100, out / name) for name, make in thesis_figure_plan(results)]
        draw_figures(jobs, stage=stage, processes=processes or os.cpu_count() or 1)
    best = best_fit_runs(best_fit, runs_dir, alphas, quick=quick, processes=processes, progress=progress,
                         step=(next(steps), n_stages)) if best_fit else None
    todo = lyapunov_runs(experiments)
    with Stage("Lyapunov analyses", len(todo), step=(next(steps), n_stages), enabled=progress) as stage:
        lyap = lyapunov_analyses(todo, runs_dir, out, results, processes=processes, stage=stage)
    with Stage("timing and linear analysis", 2, step=(next(steps), n_stages), enabled=progress) as stage:
        stage.start("controller CPU time (5 interleaved repetitions)")
        cpu = controller_cpu_time(duration=2.0, reps=5)  # per-sample cost; short, so an unchanged rerun stays quick
        stage.advance("controller CPU time")
        stage.start("linear analysis")
        linear = linear_study(duration=5.0 if quick else 30.0)  # ~35 s: linearizations, designs, their runs
        stage.advance("linear analysis")
    with Stage("report", 1, step=(next(steps), n_stages), enabled=progress, expected_s=1.0) as stage:
        stage.start("REPORT.md")
        data = {"quick": quick, "lyapunov": lyap, "experiments": experiment_records(experiments, results),
                "sweep": [{"controller": c, "alpha": a, "summary": s, "diverged": d} for c, a, s, d in sweep_rows],
                "cpu": cpu, "linear": linear, **({"best_fit": best} if best else {})}
        path = write_report(out, data, experiments, results)
        stage.advance("REPORT.md")
    print(f"wrote {path}", file=sys.stderr)
    return path


def best_fit_runs(calibration_json, runs_dir: Path, alphas, *, quick: bool, processes, progress: bool,
                  step: tuple[int, int] | None = None) -> dict:
    """The adaptive controllers at alpha 0 and 1 and the sweep under the best-fit setup of ``calibration_json``:
    what the claims table's second column reads ({"choices", "experiments", "sweep"})."""
    from .calibration.search import Setup, setup_config

    from .calibration.search import efforts_of

    cal = json.loads(Path(calibration_json).read_text())
    best = Setup(**cal["best"]["setup"])
    T_run = 5.0 if quick else 30.0  # the runs last as the default's; the best fit's duration is the effort window
    if quick:
        best = dataclasses.replace(best, duration=min(best.duration, T_run))
    default = Setup()
    choices = {k: v for k, v in dataclasses.asdict(best).items() if v != getattr(default, k)}
    exps = [Experiment(f"best_{c}_alpha{a:g}", f"{c.upper()}, alpha = {a:g}, best-fit setup", "(best fit)",
                       setup_config(best, c, alpha=a, duration=T_run)) for c in ("cac", "afc", "hic")
            for a in (0.0, 1.0)]
    sweep = [(setup_config(best, c, alpha=float(a), duration=T_run), f"best_sweep_{c}_alpha{a:.3f}")
             for c in ("cac", "afc", "hic") for a in alphas if a not in (0.0, 1.0)]
    # One choice at a time (the default with only that choice of the best fit): which choice flips a verdict. The
    # CAC's runs only (each choice that changes a gain would compile an AFC and an HIC loop of its own: minutes
    # each on a shared 2-core machine); a row that needs the AFC or HIC says it is not separated.
    singles = {}
    for k in choices:
        s = dataclasses.replace(default, **{k: getattr(best, k)},
                                **({"fd_frame": best.fd_frame} if k == "fd_angle" else {}))
        singles[k] = [Experiment(f"single_{k}_{c}_alpha{a:g}", f"{c.upper()}, alpha = {a:g}, default with {k} of "
                                 "the best fit", "(one choice)", setup_config(s, c, alpha=a, duration=T_run))
                      for c in ("cac",) for a in (0.0, 1.0)]
    jobs = [(e.config, e.id) for e in exps] + sweep + [(e.config, e.id) for v in singles.values() for e in v]
    print(f"coopsym reproduce: {len(jobs)} runs under the best-fit setup ({best.label()}) and its choices one at a "
          f"time", file=sys.stderr)
    summaries = run_many(jobs, str(runs_dir), processes=processes, progress=progress, label="best-fit runs",
                         step=step)

    def windowed(exps_, results_, T):
        """The records with the effort over the window [0, T) (the thesis's t_0..t_f), not the whole run."""
        recs = experiment_records(exps_, results_)
        for e in exps_:
            r = results_[e.id]
            if r.diverged is None:
                w = efforts_of(r, T)
                recs[e.id]["summary"] = {**recs[e.id]["summary"], "effort_per_joint": {a: list(w[a]) for a in
                                                                                      ("arm1", "arm2")},
                                         "effort_total": w["total"], "effort_window_s": T}
        return recs

    with Stage("best-fit runs: reading them back", 1 + len(singles), enabled=progress) as stage:
        results = {e.id: run_cached(e.config, str(runs_dir), e.id) for e in exps}
        records = windowed(exps, results, best.duration)
        records = {k.replace("best_", "", 1): v for k, v in records.items()}
        stage.advance("the best-fit setup's")
        single_records = {}
        for k, v in singles.items():
            T = best.duration if k == "duration" else default.duration
            rec = windowed(v, {e.id: run_cached(e.config, str(runs_dir), e.id) for e in v}, min(T, T_run))
            single_records[k] = {"experiments": {i.replace(f"single_{k}_", "", 1): r for i, r in rec.items()}}
            stage.advance(f"{k} alone")
    rows = [{"controller": c, "alpha": float(a), "summary": records[f"{c}_alpha{a:g}"]["summary"],
             "diverged": records[f"{c}_alpha{a:g}"]["diverged"]} for c in ("cac", "afc", "hic") for a in (0.0, 1.0)]
    rows += [{"controller": cfg.controller, "alpha": cfg.alpha, "summary": summaries[name][0],
              "diverged": summaries[name][1]} for cfg, name in sweep]
    return {"choices": choices, "label": best.label(), "calibration": str(calibration_json),
            "experiments": records, "sweep": rows, "single": single_records, "cost": cal["best"]["cost"],
            "default_cost": cal["default"]["cost"], "at_bound": cal.get("at_bound"),
            "printed_cost": (cal.get("printed") or {}).get("cost"),
            "printed_label": (cal.get("printed") or {}).get("label"),
            "printed_elbows_cost": min((a["cost"] for a in cal["alternatives"] if a.get("elbows") == "printed"),
                                       default=None)}


def experiment_records(experiments, results: dict) -> dict:
    """What the report reads of each run: its summary, divergence, the criterion's numbers
    (:func:`coopsym.thesis.verdicts.judge`) and, for FL, the effort over the trajectory's 30 s (Sec. 4.3.3 compares it
    with the CAC's)."""
    out = {}
    for e in experiments:
        r = results[e.id]
        rec = {"title": e.title, "figures": e.figures, "config_key": config_key(e.config), "summary": r.summary,
               "diverged": r.diverged, "criterion": judge(r),
               "chattering": chattering(r) if r.time.size > 1 else None}
        if e.config.controller == "fl":
            span = e.config.gains.staircase_duration or e.config.run.duration
            rec["staircase_s"] = span
            rec["steps"] = step_residuals(r, 10, span)
            rec["eta_rms"] = uncertainty_term_rms(r, e.config.gains.omega, 10, span)
        if e.config.controller == "fl" and r.diverged is None:
            first = r.time < 30.0 - 1e-9
            rec["effort_first_30s"] = {f"arm{i}": (np.sum(r[f"tau{i}"][first] ** 2, axis=0) * r.summary["dt"]).tolist()
                                       for i in (1, 2)}
        g = e.config.gains
        if hasattr(g, "squeeze"):
            rec["squeeze"] = abs(g.squeeze)
        if hasattr(g, "model_scale") and e.config.controller == "hic":
            rec["model_scale"] = g.model_scale
        rec["k_c"] = e.config.plant.k_c
        out[e.id] = rec
    return out


def uncertainty_term_rms(result, omega: float, steps: int, span: float) -> float | None:
    """rms over the run of eta = x~'' + K_d x~' + K_p x~ (4.11), K_p = omega^2, K_d = 2 omega, x~ = x - x_ref (the
    stepped reference, constant between steps), position part, from the logged pose by central differences;
    the 50 ms after each step and the 10 ms before it (the logged level may change a sample early) are left
    out. None: too short a run."""
    t = result.time
    if t.size < 5 or "x_ref1" not in result.signals:
        return None
    dt = t[1] - t[0]
    e = (result["x"] - result["x_ref1"])[:, :2]
    ed = np.gradient(e, dt, axis=0)
    edd = np.gradient(ed, dt, axis=0)
    eta = np.linalg.norm(edd + 2 * omega * ed + omega ** 2 * e, axis=1)
    h = span / steps
    phase = np.mod(t, h)
    keep = (phase > 0.05) & (phase < h - 0.01) & (t < span) & np.isfinite(eta)
    return float(np.sqrt(np.mean(eta[keep] ** 2))) if keep.any() else None


def lyapunov_runs(experiments) -> list[tuple[str, object]]:
    """The runs whose Lyapunov functions the report checks: each adaptive controller at alpha 0 and 1, and the HIC
    with its fuzzy part at every sample (which isolates what the multi-rate hold does to (7.33)-(7.34))."""
    by_id = {e.id: e.config for e in experiments}
    out = [(k, by_id[k]) for k in ("cac_alpha0", "cac_alpha1", "afc_alpha0", "afc_alpha1", "hic_alpha0",
                                   "hic_alpha1")]
    base = by_id["hic_alpha0"]
    out.append(("hic_alpha0_every1", dataclasses.replace(base, gains=dataclasses.replace(base.gains, afc_every=1))))
    return out


def lyapunov_analyses(todo, runs_dir: Path, out: Path, results: dict, *, processes: int | None, stage=None) -> dict:
    """Every analysis of ``todo`` ((key, config) pairs) as :func:`lyapunov_cached` gives it, in ``todo``'s order;
    over ``processes`` local processes (:func:`coopsym.runs.runner.map_forked`), the fuzzy controllers' first (a
    Theta* fit and two 30 s runs each: the longest). ``results``: the plain runs already read, by key."""
    processes = processes or os.cpu_count() or 1
    order = sorted(todo, key=lambda item: {"afc": 0, "hic": 1}.get(item[1].controller, 2))
    if stage is not None:
        n = min(processes, len(todo))
        stage.start(f"{order[0][0]} first" + (f", {n} at a time" if n > 1 else "") if todo else "")
    analyses = map_forked(lambda item: lyapunov_cached(item[1], str(runs_dir), out, item[0],
                                                       plain=results.get(item[0])),
                          order, processes=processes, label=lambda item: item[0], what="Lyapunov analyses",
                          done=(lambda item, _: stage.advance(item[0])) if stage is not None else None)
    by_key = {key: data for (key, _), data in zip(order, analyses)}
    return {key: by_key[key] for key, _ in todo}


def lyapunov_cached(config, cache: str, out_dir: Path, key: str, *, plain=None) -> dict:
    """The Lyapunov analysis of ``config`` as a dict (checks, meta, fit), from ``cache`` when an earlier reproduce
    analysed the same configuration; a fresh analysis also writes ``out_dir``/lyapunov_<key>.png."""
    path = Path(cache) / f"lyap_{key}_{config_key(config)}.json"
    if path.exists() and (Path(out_dir) / f"lyapunov_{key}.png").exists():
        data = json.loads(path.read_text())
        if "region" in data:
            return data
    an = analyse(config, plain=plain)
    every = getattr(config.gains, "afc_every", None)
    what = f"{config.controller.upper()}, alpha = {config.alpha:g}" + (f", fuzzy part every {every} sample(s)"
                                                                       if every not in (None, 4) else "")
    save_lyapunov_figure(an.terms, out_dir, key, title=what)
    # the same proof's steps over the run's envelope x 1.5 (a search, no certificates: analysis/proof_regions.py)
    regional = region_analysis(an, widen=1.5, samples=REGION_SAMPLES, starts=4)
    data = {**an.report.to_dict(), "title": an.report.title,
            "fit": [dict(q) for q in an.fit.quality] if an.fit else None, "region": regional.as_dict()}
    atomic_write_text(path, json.dumps(data, indent=2, default=str) + "\n")
    return data
