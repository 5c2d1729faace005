"""The thesis's experiments as data: every run of the report (an id, what it reproduces, its configuration), the
robustness sweep, and the controllers' CPU time (measured in one process)."""
from __future__ import annotations

import dataclasses
import math
import time as _time
from dataclasses import dataclass

from .runs.config import SimulationConfig
from .runs.setup import setup_run
from .runs.simulate import initial_state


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
    base = SimulationConfig(duration=T)
    rp = dataclasses.replace
    out = [
        Experiment("fl_exact", "FL, exact model", "Fig. 4.2-4.3", rp(base, controller="fl")),
        Experiment("fl_model_1.01", "FL, model 1.01 x nominal", "Fig. 4.4-4.5",
                   rp(base, controller="fl", fl_model_scale=1.01)),
    ]
    figs = {"cac": ("Fig. 4.8-4.9", "Fig. 4.10-4.11"), "afc": ("Fig. 6.4-6.6", "Fig. 6.7-6.9"),
            "hic": ("Fig. 7.4-7.6", "Fig. 7.7-7.9")}
    for c in ("cac", "afc", "hic"):
        for alpha, fig in zip((0.0, 1.0), figs[c]):
            out.append(Experiment(f"{c}_alpha{alpha:g}", f"{c.upper()}, alpha = {alpha:g}", fig,
                                  rp(base, controller=c, alpha=alpha)))
    for c in ("cac", "afc", "hic"):
        for alpha in (0.0, 1.0):
            out.append(Experiment(f"{c}_frozen_alpha{alpha:g}", f"{c.upper()} with adaptation frozen, alpha = "
                                  f"{alpha:g}", "(ablation)", rp(base, controller=c, alpha=alpha, adapt=False)))
    for c in ("cac", "afc", "hic"):
        out.append(Experiment(f"{c}_compliant", f"{c.upper()}, alpha = 0, compliant grasp k_c = 300 N/m",
                              "(plant reading)", rp(base, controller=c, plant="compliant")))
    return tuple(out)


def sweep_jobs(controllers, alphas, *, duration: float = 30.0) -> list[tuple[SimulationConfig, str]]:
    """The robustness sweep (Fig. 6.10, 7.10): every controller at every alpha."""
    return [(SimulationConfig(controller=c, alpha=float(a), duration=duration), f"sweep_{c}_alpha{a:.3f}")
            for c in controllers for a in alphas]


def controller_cpu_time(controllers=("afc", "hic"), *, duration: float = 5.0) -> dict:
    """Controller CPU time per sample and per run, measured in one process: the wall time of each controller's
    compiled loop minus that of the same loop with no controller (the plant alone), on the same plant."""
    none_setup = setup_run(SimulationConfig(controller="none", duration=duration))
    none = none_setup.loop
    X0 = initial_state(none_setup)

    def wall(loop):
        best = math.inf
        for _ in range(3):
            start = _time.perf_counter()
            loop.run(X0, 0.0)
            best = min(best, _time.perf_counter() - start)
        return best

    base = wall(none)
    out = {"plant_only_s": base, "duration_s": duration, "samples": none.n_steps}
    for c in controllers:
        loop = setup_run(SimulationConfig(controller=c, duration=duration)).loop
        w = wall(loop)
        out[c] = {"run_s": w, "controller_s": max(w - base, 0.0),
                  "per_sample_us": max(w - base, 0.0) / none.n_steps * 1e6}
    return out
