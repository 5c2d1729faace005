"""The search: discrete choices enumerated, continuous gains optimized, against published efforts.

A *setup* (:class:`Setup`) is what the thesis leaves open and this search varies: which end each arm holds
(``RunOptions.grasps``), the elbow branches of the
printed inverse kinematics (``RunOptions.elbows``: the initial configuration, hence J^T f_d), the frame of f_d
(:data:`~coopsym.control.reference.FD_FRAMES`), the squeeze's sign, the run length T [s] over which the effort
beta_i^(j) = int_0^T tau_i^(j)^2 dt is integrated, and log-scale factors on the CAC's gamma, K_s and K_i (every
other choice as in :mod:`coopsym.runs.config`). The residual of a published number b against ours is
r = ln(ours / b) (a relative error that treats the wrists' 9-37 and the shoulders' 360-415 alike); the cost is
sum r^2 over the six per-joint numbers of the fitted controller (the per-arm and total numbers follow from them and
are reported, not fitted), plus a penalty of 10 when the fitted controller does not converge at alpha = 0
(:mod:`coopsym.thesis.verdicts`, judged over the last 5 s of the longest run): the thesis's crisp claim, kept as a
constraint. The plant is a choice too: the rigid grasp, or Table 3.1's k_c read as a grasp spring
("compliant:<k_c>"); the run length T is the effort's window [0, t_f] (from 5 s: the thesis's t_f is "the time at
which the robots motion ends").

Cost of an evaluation: one run of max(durations) s per distinct (frame, sign, gains) -- every distinct gain set
compiles its own loop, a few seconds; a run is ~0.1-1 s once compiled; the run length costs nothing (the effort
over [0, T] is read from the one long run: a CAC does not know how long it will run). The AFC and HIC (loops of
~10^5 adapted parameters, minutes to compile and run here) are evaluated only at the best fit.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...control.reference import FD_FRAMES
from .targets_file import read_targets
from ...errors import ConfigError, SimulationDiverged
from ...runs.config import ELBOWS, GRASP_ASSIGNMENTS
from ...runs import make_config, simulate
from ..gains import THESIS_AFC_GAINS, THESIS_CAC_GAINS, THESIS_HIC_GAINS
from ..verdicts import FORCE_TOL, POS_TOL, WINDOW, error_signals

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

THESIS_TARGETS = Path(__file__).with_name("thesis_efforts.toml")
CONTROLLERS = ("cac", "afc", "hic")
GAINS = ("gamma", "K_s", "K_i", "fd_angle")  # fd_angle additive [rad]; the others log-scale factors
LINEAR = ("fd_angle",)
PENALTY = 10.0  # added to the cost when the fitted controller does not converge at alpha = 0


@dataclass(frozen=True)
class Targets:
    """Published efforts per controller: {"arm1": (3,), "arm2": (3,), "arm1_total", "arm2_total", "total"}, and
    what to search (see thesis_efforts.toml's [search])."""

    values: dict
    fd_frames: tuple[str, ...] = FD_FRAMES
    squeeze_signs: tuple[int, ...] = (1, -1)
    durations: tuple[float, ...] = (30.0,)
    elbows: tuple[str, ...] = ("printed",)
    grasps: tuple[str, ...] = ("printed",)
    gains: tuple[str, ...] = GAINS
    fit: str = "cac"
    gain_range: float = 2.0  # the scale factors searched lie in [1 / gain_range, gain_range]
    source: str = ""
    plants: tuple[str, ...] = ("rigid",)  # "rigid" or "compliant:<k_c in N/m>" (the grasp spring of Table 3.1)
    starts: int = 3  # the gain search starts from this many of the best discrete choices


def load_targets(path: str | Path | None = None) -> Targets:
    """The targets file (default: the thesis's Tables 6.1/7.1, thesis_efforts.toml), checked: every problem at once."""
    path = Path(path) if path is not None else THESIS_TARGETS
    data, problems = read_targets(path)  # the guarded reader and the file's keys and types (targets_file.py)
    values = {}
    for c in CONTROLLERS:
        if c not in data:
            continue
        t = data[c]
        for key, size in (("arm1", 3), ("arm2", 3), ("arm1_total", 0), ("arm2_total", 0), ("total", 0)):
            v = t.get(key)
            ok = (isinstance(v, list) and len(v) == size and all(isinstance(x, (int, float)) and x > 0 for x in v)
                  if size else isinstance(v, (int, float)) and v > 0)
            if not ok:
                problems.append(f"[{c}].{key}: expected {f'{size} numbers > 0' if size else 'a number > 0'}, got {v!r}")
        values[c] = {k: (tuple(map(float, v)) if isinstance(v, list) else float(v)) for k, v in t.items()}
    s = data.get("search", {})
    fit = s.get("fit", "cac")
    kw = {"fd_frames": tuple(s.get("fd_frames", FD_FRAMES)), "squeeze_signs": tuple(int(x) for x in
                                                                                     s.get("squeeze_signs", (1, -1))),
          "durations": tuple(float(x) for x in s.get("durations", (30.0,))), "gains": tuple(s.get("gains", GAINS)),
          "elbows": tuple(s.get("elbows", ("printed",))), "grasps": tuple(s.get("grasps", ("printed",))),
          "fit": fit, "gain_range": float(s.get("gain_range", 2.0)),
          "plants": tuple(str(x) for x in s.get("plants", ("rigid",))), "starts": int(s.get("starts", 3))}
    bad_plants = [x for x in kw["plants"] if _plant_of(x) is None]
    if bad_plants:
        problems.append(f"[search].plants: unknown {', '.join(map(repr, bad_plants))}; expected 'rigid' or "
                        "'compliant:<k_c N/m>'")
    if not kw["gain_range"] > 1.0:
        problems.append(f"[search].gain_range: expected a factor > 1, got {kw['gain_range']}")
    if fit not in values:
        problems.append(f"[search].fit = {fit!r}: no [{fit}] table of targets")
    bad = ([f for f in kw["fd_frames"] if f not in FD_FRAMES] + [g for g in kw["gains"] if g not in GAINS]
           + [e for e in kw["elbows"] if e not in ELBOWS] + [g for g in kw["grasps"] if g not in GRASP_ASSIGNMENTS])
    if bad:
        problems.append(f"[search]: unknown {', '.join(map(repr, bad))}; frames {FD_FRAMES}, gains {GAINS}, "
                        f"elbows {ELBOWS}, grasps {GRASP_ASSIGNMENTS}")
    if any(x not in (1, -1) for x in kw["squeeze_signs"]) or not kw["durations"] or min(kw["durations"]) <= 0:
        problems.append("[search]: squeeze_signs must be 1 or -1 and durations > 0 s")
    if max(kw["durations"], default=0.0) <= WINDOW:
        problems.append(f"[search].durations: the longest must exceed {WINDOW:g} s (convergence is judged on it)")
    if problems:
        raise ConfigError(f"{path}:\n" + "\n".join(f"  - {p}" for p in problems))
    return Targets(values, source=str(path), **kw)


@dataclass(frozen=True)
class Setup:
    """The open choices: f_d's frame, the squeeze's sign, the run length [s], and scale factors on the defaults'
    gamma, K_s and K_i (1: the default)."""

    fd_frame: str = "grasp_line"
    squeeze_sign: int = 1
    duration: float = 30.0
    gamma: float = 1.0
    K_s: float = 1.0
    K_i: float = 1.0
    fd_angle: float = 0.0  # [rad]: the world line's angle from x (fd_frame "world_x" only)
    elbows: str = "printed"  # which arms' IK elbow is flipped (RunOptions.elbows)
    grasps: str = "printed"  # which end each arm holds (RunOptions.grasps)
    plant: str = "rigid"  # "rigid" (Assumption 3.1.1) or "compliant:<k_c>" (Table 3.1's k_c as a grasp spring)

    def gains_key(self) -> tuple:
        return (self.plant, self.grasps, self.elbows, self.fd_frame, self.squeeze_sign, round(self.gamma, 12),
                round(self.K_s, 12), round(self.K_i, 12),
                round(self.fd_angle, 12) if self.fd_frame == "world_x" else 0.0)

    def label(self) -> str:
        return ((f"{self.plant.replace(':', ' k_c = ')} N/m, " if self.plant != "rigid" else "")
                + (f"grasps {self.grasps}, " if self.grasps != "printed" else "")
                + (f"elbows {self.elbows}, " if self.elbows != "printed" else "")
                + f"f_d {self.fd_frame}, squeeze {'+' if self.squeeze_sign > 0 else '-'}10 N, T = {self.duration:g} s, "
                f"gamma x{self.gamma:.3g}, K_s x{self.K_s:.3g}, K_i x{self.K_i:.3g}"
                + (f", f_d line at {math.degrees(self.fd_angle):.1f} deg" if self.fd_frame == "world_x" else ""))


def _scaled(g, s: Setup):
    return dataclasses.replace(g, gamma=g.gamma * s.gamma, K_s=tuple(k * s.K_s for k in g.K_s),
                               K_i=tuple(k * s.K_i for k in g.K_i), squeeze=s.squeeze_sign * abs(g.squeeze),
                               fd_frame=s.fd_frame, fd_angle=s.fd_angle if s.fd_frame == "world_x" else 0.0)


def setup_config(setup: Setup, controller: str = "cac", *, alpha: float = 0.0, duration: float | None = None):
    """The run of ``controller`` under ``setup`` (the AFC and HIC share the CAC's gamma, K_s, K_i scaling)."""
    if controller == "cac":
        gains = _scaled(THESIS_CAC_GAINS, setup)
    elif controller == "afc":
        gains = _scaled(THESIS_AFC_GAINS, setup)
    elif controller == "hic":
        gains = dataclasses.replace(THESIS_HIC_GAINS, cac=_scaled(THESIS_HIC_GAINS.cac, setup))
    else:
        raise ConfigError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    grasp, k_c = _plant_of(setup.plant) or ("rigid", None)
    plant = {} if grasp == "rigid" else {"grasp": "compliant", "k_c": k_c, "substeps": 4 if k_c > 1000 else 1}
    return make_config(controller, gains=gains, alpha=alpha, duration=duration or setup.duration,
                       elbows=setup.elbows, grasps=setup.grasps, **plant)


def _plant_of(name: str):
    """("rigid", None) or ("compliant", k_c) of a plant name; None: not one."""
    if name == "rigid":
        return "rigid", None
    head, _, tail = str(name).partition(":")
    try:
        k_c = float(tail)
    except ValueError:
        return None
    return ("compliant", k_c) if head == "compliant" and math.isfinite(k_c) and k_c > 0 else None


def efforts_of(result, duration: float) -> dict:
    """beta per joint, per arm and in total over [0, ``duration``) of ``result`` (exact for the held torque)."""
    first = result.time < duration - 1e-9
    dt = result.summary["dt"]
    arms = {f"arm{i}": tuple(float(v) for v in np.sum(result[f"tau{i}"][first] ** 2, axis=0) * dt) for i in (1, 2)}
    return {**arms, "arm1_total": sum(arms["arm1"]), "arm2_total": sum(arms["arm2"]),
            "total": sum(arms["arm1"]) + sum(arms["arm2"])}


def converged_by(result, duration: float) -> bool:
    """The criterion (:mod:`coopsym.thesis.verdicts`) on the run cut at ``duration``."""
    if result.diverged is not None:
        return False
    pos, force = error_signals(result)
    last = (result.time >= duration - WINDOW - 1e-9) & (result.time < duration - 1e-9)
    return bool(pos[last].max() < POS_TOL and force[last].max() < FORCE_TOL)


def number_keys() -> tuple[str, ...]:
    return ("arm1.j1", "arm1.j2", "arm1.j3", "arm1_total", "arm2.j1", "arm2.j2", "arm2.j3", "arm2_total", "total")


def flat(e: dict) -> dict:
    """{number key: value} of an efforts dict."""
    out = {}
    for arm in ("arm1", "arm2"):
        out.update({f"{arm}.j{j + 1}": e[arm][j] for j in range(3)})
        out[f"{arm}_total"] = e[f"{arm}_total"]
    out["total"] = e["total"]
    return out


def residuals(ours: dict, target: dict) -> dict:
    """{key: {"ours", "thesis", "log_ratio", "rel"}} for the nine numbers of one controller."""
    o, t = flat(ours), flat(target)
    return {k: {"ours": o[k], "thesis": t[k], "log_ratio": math.log(o[k] / t[k]) if o[k] > 0 else math.inf,
                "rel": o[k] / t[k] - 1.0} for k in number_keys()}


def cost_of(ours: dict, target: dict, converged: bool) -> float:
    r = residuals(ours, target)
    return sum(r[k]["log_ratio"] ** 2 for k in r if ".j" in k) + (0.0 if converged else PENALTY)


@dataclass
class Calibration:
    """What :func:`calibrate` found: the best setup and its cost; ``alternatives``: every discrete choice's fit
    at the best gains; ``sensitivity``: per gain, d cost / d ln(gain) and each number's d ln(effort) / d ln(gain)
    (per rad for fd_angle); ``profile``: per gain, the cost with that gain moved and the others held (which
    choices the data determine); ``printed``: the fit with f_d on the grasp line and the printed elbows and held
    ends (the thesis's text), its efforts and the other controllers at it; ``at_bound``: the gains whose optimum
    sits on the searched range's bound; ``evaluated``: every point tried (setup, cost, efforts); ``others``: the
    other controllers at the best fit."""

    targets: Targets
    best: Setup
    cost: float
    efforts: dict
    converged: bool
    alternatives: list = field(default_factory=list)
    sensitivity: dict = field(default_factory=dict)
    evaluated: list = field(default_factory=list)
    others: dict = field(default_factory=dict)
    default: dict = field(default_factory=dict)
    wall_s: float = 0.0
    profile: dict = field(default_factory=dict)
    printed: dict = field(default_factory=dict)
    at_bound: list = field(default_factory=list)


class _Runs:
    """One long run per (controller, plant, frame, sign, gains), memoized; the effort for any shorter T read from
    it."""

    def __init__(self, controller: str, t_max: float, progress: bool):
        self.controller, self.t_max, self.progress, self.memo = controller, t_max, progress, {}

    def __call__(self, s: Setup):
        key = s.gains_key()
        if key not in self.memo:
            start = _time.perf_counter()
            cfg = setup_config(s, self.controller, duration=self.t_max)
            try:
                self.memo[key] = simulate(cfg)
            except SimulationDiverged as err:
                self.memo[key] = err.result
            if self.progress:
                print(f"calibrate: run {len(self.memo)} ({self.controller}, {s.label()}) "
                      f"{_time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
        return self.memo[key]


def _evaluate_others(setup: Setup, targets: Targets, controllers, t_max: float, progress: bool) -> dict:
    """The controllers in ``controllers`` (with targets) under ``setup``: efforts over [0, T), convergence on the
    whole run, residuals against their published numbers."""
    out = {}
    for c in controllers:
        if c == targets.fit or c not in targets.values:
            continue
        t0 = _time.perf_counter()
        try:
            r = simulate(setup_config(setup, c, duration=t_max))
        except SimulationDiverged as err:
            r = err.result
        e = efforts_of(r, setup.duration) if r.diverged is None else None
        out[c] = {"efforts": e, "converged": converged_by(r, t_max),
                  "residuals": residuals(e, targets.values[c]) if e else None, "wall_s": _time.perf_counter() - t0}
        if progress:
            print(f"calibrate: {c} at {setup.label()} {out[c]['wall_s']:.1f} s", file=sys.stderr, flush=True)
    return out


def calibrate(targets: Targets | None = None, *, max_evals: int = 24, evaluate: tuple[str, ...] = ("afc", "hic"),
              sensitivity_step: float = 0.1, starts: int | None = None, progress: bool = True,
              profile_steps: tuple[float, ...] = (-1.0, 1.0), printed_fit: bool = True,
              journal=None) -> Calibration:
    """Fit the open choices to ``targets`` (default: the thesis's tables); see the module docstring.

    Stages: (1) every discrete alternative (plant x held ends x elbows x frame x sign x duration) at the default
    gains; (2) from the best of them and from the next ``starts - 1`` (default ``targets.starts``), Nelder-Mead on
    the log-scales of ``targets.gains`` (at most ``max_evals`` cost evaluations each; 0: skip), the duration
    re-chosen at each point (free), each factor within [1 / gain_range, gain_range] and the angle within +-90 deg;
    (3) with ``printed_fit``, the same gain search with f_d on the grasp line and the printed elbows and held ends
    (the thesis's text; plant, sign and duration still free); (4) every discrete alternative again at the best
    gains; (5) the local sensitivity by central differences of +-``sensitivity_step`` in ln(gain) (in rad for
    fd_angle) and the profile: the cost with one gain moved by each of ``profile_steps`` in ln(gain) (x0.4 in
    rad for fd_angle), the others held; (6) the controllers in ``evaluate`` (with targets) at the best and at the
    printed fit. Convergence (the penalty) is judged on the whole run (the longest duration), the effort over
    [0, T). ``journal``: a :class:`coopsym.thesis.calibration.journal.Journal` that saves each evaluation as it is made
    and gives back those of an interrupted search."""
    from scipy.optimize import minimize

    targets = targets or load_targets()
    starts = targets.starts if starts is None else starts
    start = _time.perf_counter()
    fit = targets.fit
    target = targets.values[fit]
    t_max = max(max(targets.durations), WINDOW + 1.0)
    runs = _Runs(fit, t_max, progress)
    evaluated = []

    def score(s: Setup) -> tuple[float, dict, bool]:
        saved = journal.get(s) if journal is not None else None
        if saved is not None:
            evaluated.append({"setup": dataclasses.asdict(s), "cost": saved[0], "converged": saved[2],
                              "efforts": saved[1]})
            return saved
        r = runs(s)
        e = efforts_of(r, s.duration) if r.diverged is None else None
        conv = converged_by(r, t_max)
        c = cost_of(e, target, conv) if e else math.inf
        evaluated.append({"setup": dataclasses.asdict(s), "cost": c, "converged": conv, "efforts": e})
        if journal is not None:
            journal.add(s, c, e, conv)
        return c, e, conv

    def best_duration(s: Setup) -> tuple[Setup, float]:
        scored = [(score(dataclasses.replace(s, duration=T))[0], T) for T in targets.durations]
        c, T = min(scored)
        return dataclasses.replace(s, duration=T), c

    default_setup = Setup(duration=30.0 if 30.0 in targets.durations else targets.durations[0])
    d_cost, d_eff, d_conv = score(default_setup)
    default = {"setup": dataclasses.asdict(default_setup), "cost": d_cost, "efforts": d_eff, "converged": d_conv}
    discrete = [Setup(fd_frame=f, squeeze_sign=sg, elbows=el, grasps=gr, plant=pl) for pl in targets.plants
                for f in targets.fd_frames for sg in targets.squeeze_signs for el in targets.elbows
                for gr in targets.grasps]
    ranked = sorted((best_duration(s) for s in discrete), key=lambda p: p[1])
    bound_of = {n: (math.pi / 2 if n in LINEAR else math.log(targets.gain_range)) for n in targets.gains}

    def search(ranked_starts) -> tuple[Setup, float]:
        best, best_cost = ranked_starts[0]
        if max_evals <= 0:
            return best, best_cost
        for start_setup, _ in ranked_starts[:starts]:
            names = [g for g in targets.gains if g not in LINEAR or start_setup.fd_frame == "world_x"]
            if not names:
                continue

            def point(z, names=names) -> dict:
                z = [float(np.clip(v, -bound_of[n], bound_of[n])) for n, v in zip(names, z)]
                return {n: (v if n in LINEAR else math.exp(v)) for n, v in zip(names, z)}

            def f(z, s0=start_setup, point=point):
                return best_duration(dataclasses.replace(s0, **point(z)))[1]

            x0 = np.array([getattr(start_setup, n) if n in LINEAR else math.log(getattr(start_setup, n))
                           for n in names])
            res = minimize(f, x0, method="Nelder-Mead",
                           options={"maxfev": max_evals, "xatol": 0.02, "fatol": 1e-3,
                                    "initial_simplex": [x0] + [x0 + 0.5 * np.eye(len(x0))[i] for i in range(len(x0))]})
            cand, c = best_duration(dataclasses.replace(start_setup, **point(res.x)))
            if c < best_cost:
                best, best_cost = cand, c
        return best, best_cost

    best, best_cost = search(ranked)
    names = [g for g in targets.gains if g not in LINEAR or best.fd_frame == "world_x"]
    printed = {}
    if printed_fit:
        as_printed = [p for p in ranked if (p[0].fd_frame, p[0].elbows, p[0].grasps) ==
                      ("grasp_line", "printed", "printed")]
        if as_printed:
            p_best, p_cost = search(as_printed)
            _, p_eff, p_conv = score(p_best)
            printed = {"setup": dataclasses.asdict(p_best), "label": p_best.label(), "cost": p_cost,
                       "efforts": p_eff, "converged": p_conv, "residuals": residuals(p_eff, target) if p_eff else None,
                       "others": _evaluate_others(p_best, targets, evaluate, t_max, progress)}
    alternatives = []
    for pl in targets.plants:
        for gr in targets.grasps:
            for el in targets.elbows:
                for fr in targets.fd_frames:
                    for sg in targets.squeeze_signs:
                        for T in targets.durations:
                            s = dataclasses.replace(best, fd_frame=fr, squeeze_sign=sg, duration=T, elbows=el,
                                                    grasps=gr, plant=pl)
                            c, e, conv = score(s)
                            alternatives.append({"plant": pl, "grasps": gr, "elbows": el, "fd_frame": fr,
                                                 "squeeze_sign": sg, "duration": T, "cost": c, "converged": conv,
                                                 "total": e["total"] if e else None,
                                                 "fit_cost": cost_of(e, target, True) if e else None})
    sens, prof = {}, {}
    base_eff = flat(efforts_of(runs(best), best.duration))
    for n in names:
        v, h = getattr(best, n), sensitivity_step
        up = dataclasses.replace(best, **{n: v + h if n in LINEAR else v * math.exp(h)})
        dn = dataclasses.replace(best, **{n: v - h if n in LINEAR else v * math.exp(-h)})
        (cu, eu, _), (cd, ed, _) = score(up), score(dn)
        sens[n] = {"dcost_dln": (cu - cd) / (2 * sensitivity_step),
                   "dln_effort_dln": {k: (math.log(flat(eu)[k]) - math.log(flat(ed)[k])) / (2 * sensitivity_step)
                                      for k in base_eff} if eu and ed else None}
        prof[n] = [{"step": d, "value": (v + 0.4 * d) if n in LINEAR else v * math.exp(d),
                    "cost": score(dataclasses.replace(best, **{n: (v + 0.4 * d) if n in LINEAR
                                                               else v * math.exp(d)}))[0]} for d in profile_steps]
    at_bound = [n for n in names if abs(getattr(best, n) if n in LINEAR else math.log(getattr(best, n)))
                >= bound_of[n] - 1e-3]
    _, best_eff, best_conv = score(best)
    others = _evaluate_others(best, targets, evaluate, t_max, progress)
    return Calibration(targets, best, best_cost, best_eff, best_conv, alternatives, sens, evaluated, others,
                       default, _time.perf_counter() - start, prof, printed, at_bound)


def targets_from_setup(setup: Setup, *, controller: str = "cac", search: Targets | None = None) -> Targets:
    """Targets made from a known setup (its efforts as the 'published' numbers), with ``search``'s choices (else
    the setup's own frame, both signs and its duration): the test that the search recovers what made them."""
    try:
        r = simulate(setup_config(setup, controller))
    except SimulationDiverged as err:
        raise ConfigError(f"the known setup diverged at t = {err.result.diverged['time']:.3f} s") from err
    values = {controller: efforts_of(r, setup.duration)}
    base = search or Targets(values, durations=(setup.duration,), fit=controller)
    return dataclasses.replace(base, values=values, fit=controller, source=f"made from {setup.label()}")
