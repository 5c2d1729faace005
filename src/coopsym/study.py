"""Monte-Carlo studies: many runs of the thesis system under uncertain plant parameters, on local processes or a
Dask cluster, resumable, with every finished run on disk.

A study file (TOML) names a base experiment, the controllers, the parameters to vary and the metrics::

    [study]
    name = "robustness"                 # letters, digits, - and _
    controllers = ["cac", "afc", "hic"]
    seed = 2026                         # the study seed (default 0)
    draws = 200                         # random draws (needed when a parameter has a distribution)
    metrics = ["final_position_error", "final_force_error", "lyap.nonincreasing"]
    converged_below = 1e-3              # [m] final position error under which a run counts as converged

    [base]                              # SimulationConfig fields shared by every run
    duration = 10.0

    [gains.cac]                         # optional, per controller (as `coopsym simulate --gain`)
    K_s = [20.0, 20.0, 5.0]

    [parameters.payload_mass_scale]     # random: uniform (low, high), normal (mean, sigma [, low, high]:
    distribution = "uniform"            #   truncated), log-uniform (low > 0, high)
    low = 0.5
    high = 2.0

    [parameters.dt]                     # grid: values = [...], or low, high, num [, spacing = "log"]
    values = [0.001, 0.002]

The runs are every controller at every grid point (the Cartesian product of the grid axes) at every draw. Each
parameter's value in draw k comes from its own stream, seeded by the run seed ``SeedSequence([seed, k])`` and the
parameter's name, so every controller meets the same draws (common random numbers), adding a parameter leaves the
others' draws alone, and the same study gives the same draws and the same results.

Parameters: the plant's run-time parameters (:data:`coopsym.symbolic.closed_chain.PLANT_PARAMETERS`: inputs of the compiled
loop, one loop per controller serves the whole study) and the structural fields :data:`RECOMPILING` (each distinct
value builds, or loads from the on-disk cache, another loop, memoized per worker process). Grasp offsets, link
lengths and other geometry are not study parameters: they live in the system file (``base.model``).

Metrics: the scalar keys of the run summary (:data:`SUMMARY_METRICS`) and ``lyap.<check id>``: the check's
``max_residual`` in the Lyapunov check report for the run's controller
(``coopsym.lyapunov.<controller>_lyapunov_checks``); NaN, with the reason in ``note``, where the controller has no
such report or the report no such check. (Those reports evaluate V with the controller's nominal model, so on a
perturbed plant they measure the nominal V along the perturbed run.)

Output folder: ``rows/<id>.json`` (one file per finished run, written atomically the moment it finishes; with
``save_runs`` also the run's result ``runs/<id>.npz`` and its sidecar), ``results.csv`` (rebuilt atomically after
every run), ``study.json`` (the plan's fingerprint), and at the end ``summary.json``, ``summary.md``, the figures
and ``STUDY.md``. Running the same study again skips the runs on disk; a changed study whose runs no longer match
them is refused.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import re
import time as _time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .errors import ConfigError, SimulationDiverged
from .io import append_line, atomic_write_text
from .lyapunov import cac_lyapunov_checks
from .runs import setup_run, simulate
from .runs.runner import run_pool
from .symbolic.closed_chain import PLANT_PARAMETER_NAMES

DISTRIBUTIONS = ("uniform", "normal", "log-uniform")
# Structural SimulationConfig fields a study may vary: each value compiles its own loop.
RECOMPILING = ("dt", "duration", "substeps", "k_c", "baumgarte", "fl_omega", "fl_model_scale")
SUMMARY_METRICS = ("final_position_error", "final_orientation_error", "final_force_error",
                   "max_abs_position_error_last_5s", "max_abs_force_error_last_5s", "settling_time_1mm",
                   "effort_total", "constraint_drift_max", "energy_drift_rel", "steps")
REQUIRED_METRICS = ("final_position_error", "final_force_error")  # the statistics need them: always recorded
STATUSES = ("ok", "diverged", "error")
_BASE_EXCLUDED = ("controller", "gains", "afc", "hic", "arm_gamma")
_STUDY_KEYS = ("name", "controllers", "seed", "draws", "metrics", "converged_below")
_GRID_KEYS = ("values", "low", "high", "num", "spacing")
_RANDOM_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "sigma", "low", "high"),
                "log-uniform": ("low", "high")}


def study_parameters() -> tuple[str, ...]:
    """Every name a study may vary: the run-time plant parameters, then the recompiling fields."""
    return PLANT_PARAMETER_NAMES + RECOMPILING


@dataclass(frozen=True)
class Parameter:
    """One varied parameter: a grid axis (``values``) or a random ``distribution`` with its arguments."""

    name: str
    values: tuple[float, ...] | None = None
    distribution: str | None = None
    args: tuple[tuple[str, float], ...] = ()

    @property
    def is_grid(self) -> bool:
        return self.values is not None

    def draw(self, run_seed: int) -> float:
        """This parameter's value for the run seeded ``run_seed`` (its own stream: seed and name)."""
        rng = np.random.default_rng(np.random.SeedSequence([run_seed, zlib.crc32(self.name.encode())]))
        a = dict(self.args)
        u = rng.random() or 2.0**-54  # in (0, 1): an unbounded normal's inverse CDF is finite there
        if self.distribution == "uniform":
            return float(a["low"] + (a["high"] - a["low"]) * u)
        if self.distribution == "log-uniform":
            return float(math.exp(math.log(a["low"]) + (math.log(a["high"]) - math.log(a["low"])) * u))
        from scipy.stats import truncnorm  # normal, truncated to [low, high] (inverse CDF of one uniform draw)

        lo = (a.get("low", -math.inf) - a["mean"]) / a["sigma"]
        hi = (a.get("high", math.inf) - a["mean"]) / a["sigma"]
        return float(truncnorm.ppf(u, lo, hi, loc=a["mean"], scale=a["sigma"]))


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: stable ``id``, its controller, grid point and draw, seed, varied values and config."""

    id: str
    controller: str
    point: int
    draw: int
    seed: int
    values: tuple[tuple[str, float], ...]
    config: object  # SimulationConfig
    metrics: tuple[str, ...]
    save_path: str | None = None

    @property
    def key(self) -> str:
        from .runs import config_key

        return config_key(self.config)


@dataclass(frozen=True)
class Study:
    """A validated study: its plan (``runs``) and what to record."""

    name: str
    controllers: tuple[str, ...]
    seed: int
    draws: int
    parameters: tuple[Parameter, ...]
    metrics: tuple[str, ...]
    converged_below: float
    runs: tuple[RunSpec, ...]
    source: dict

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def fingerprint(self) -> str:
        """A hash of what every row of the table depends on (the runs' configurations, ids and the metrics)."""
        text = json.dumps({"metrics": self.metrics, "runs": [(r.id, r.key) for r in self.runs]}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------- validation
def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _parameter(name: str, spec, problems: list[str]) -> Parameter | None:
    where = f"parameters.{name}"
    if name not in study_parameters():
        problems.append(f"{where}: unknown parameter {name!r}; valid: {', '.join(study_parameters())}")
        return None
    if not isinstance(spec, dict):
        problems.append(f"{where}: expected a table (values = [...], or distribution = ...), got {spec!r}")
        return None
    integer = name == "substeps"
    if "distribution" in spec:
        dist = spec["distribution"]
        if dist not in DISTRIBUTIONS:
            problems.append(f"{where}.distribution: unknown {dist!r}; valid: {', '.join(DISTRIBUTIONS)}")
            return None
        if integer:
            problems.append(f"{where}: an integer field; vary it on a grid (values = [...])")
        allowed = _RANDOM_KEYS[dist]
        bad = [k for k in spec if k not in ("distribution", *allowed)]
        if bad:
            problems.append(f"{where}: unknown key(s) {', '.join(bad)} for a {dist} distribution; valid: "
                            f"distribution, {', '.join(allowed)}")
        required = ("low", "high") if dist != "normal" else ("mean", "sigma")
        missing = [k for k in required if k not in spec]
        if missing:
            problems.append(f"{where}: a {dist} distribution needs {', '.join(missing)}")
        args = {k: spec[k] for k in allowed if k in spec}
        for k, v in args.items():
            if not _number(v):
                problems.append(f"{where}.{k}: expected a finite number, got {v!r}")
        if missing or not all(_number(v) for v in args.values()):
            return None
        if "low" in args and "high" in args and not args["low"] < args["high"]:
            problems.append(f"{where}: low must be < high, got low = {args['low']}, high = {args['high']}")
        if dist == "normal" and not args["sigma"] > 0:
            problems.append(f"{where}.sigma: must be > 0, got {args['sigma']}")
        if dist == "log-uniform" and not args["low"] > 0:
            problems.append(f"{where}.low: a log-uniform distribution needs low > 0, got {args['low']}")
        return Parameter(name, distribution=dist, args=tuple((k, float(v)) for k, v in args.items()))
    bad = [k for k in spec if k not in _GRID_KEYS]
    if bad:
        problems.append(f"{where}: unknown key(s) {', '.join(bad)}; valid: values, or low, high, num [, spacing]; "
                        f"or distribution = {' | '.join(DISTRIBUTIONS)} with its arguments")
    if "values" in spec:
        vals = spec["values"]
        if not isinstance(vals, list) or not vals or not all(_number(v) for v in vals):
            problems.append(f"{where}.values: expected a non-empty list of finite numbers, got {vals!r}")
            return None
        if integer and not all(float(v).is_integer() for v in vals):
            problems.append(f"{where}.values: {name} takes integers, got {vals}")
        if len(set(vals)) != len(vals):
            problems.append(f"{where}.values: repeated values {vals}")
        return Parameter(name, values=tuple(int(v) if integer else float(v) for v in vals))
    missing = [k for k in ("low", "high", "num") if k not in spec]
    if missing:
        problems.append(f"{where}: a grid needs values = [...] or low, high and num (missing {', '.join(missing)}); "
                        f"a random parameter needs distribution = {' | '.join(DISTRIBUTIONS)}")
        return None
    lo, hi, num, spacing = spec["low"], spec["high"], spec["num"], spec.get("spacing", "linear")
    ok = True
    for k, v in (("low", lo), ("high", hi)):
        if not _number(v):
            problems.append(f"{where}.{k}: expected a finite number, got {v!r}")
            ok = False
    if not (isinstance(num, int) and not isinstance(num, bool) and num >= 1):
        problems.append(f"{where}.num: expected an integer >= 1, got {num!r}")
        ok = False
    if spacing not in ("linear", "log"):
        problems.append(f"{where}.spacing: 'linear' or 'log', got {spacing!r}")
        ok = False
    if not ok:
        return None
    if not lo < hi:
        problems.append(f"{where}: low must be < high, got low = {lo}, high = {hi}")
        return None
    if spacing == "log" and not lo > 0:
        problems.append(f"{where}.low: a log grid needs low > 0, got {lo}")
        return None
    vals = np.geomspace(lo, hi, num) if spacing == "log" else np.linspace(lo, hi, num)
    if integer:
        problems.append(f"{where}: {name} takes integers: give values = [...]")
        return None
    return Parameter(name, values=tuple(float(v) for v in vals))


def study_from_dict(data: dict, *, base_dir: str | os.PathLike = ".", origin: str = "study") -> Study:
    """Validate a study's dict (the TOML's content) and expand its runs; every problem in one ConfigError."""
    from .runs import CONTROLLERS, GAIN_FIELDS, SimulationConfig, with_gains

    problems: list[str] = []
    unknown = [k for k in data if k not in ("study", "base", "gains", "parameters")]
    if unknown:
        problems.append(f"unknown table(s) {', '.join(unknown)}; valid: study, base, gains, parameters")
    head = data.get("study")
    if not isinstance(head, dict):
        problems.append("missing [study] table (name, controllers, metrics, seed, draws)")
        head = {}
    bad = [k for k in head if k not in _STUDY_KEYS]
    if bad:
        problems.append(f"study: unknown key(s) {', '.join(bad)}; valid: {', '.join(_STUDY_KEYS)}")
    name = head.get("name", "study")
    if not (isinstance(name, str) and re.fullmatch(r"[A-Za-z0-9_-]+", name)):
        problems.append(f"study.name: letters, digits, '-' and '_' only, got {name!r}")
    controllers = head.get("controllers")
    if not (isinstance(controllers, list) and controllers and all(isinstance(c, str) for c in controllers)):
        problems.append(f"study.controllers: expected a non-empty list of {', '.join(CONTROLLERS)}, got "
                        f"{controllers!r}")
        controllers = []
    else:
        for c in controllers:
            if c not in CONTROLLERS:
                problems.append(f"study.controllers: unknown controller {c!r}; valid: {', '.join(CONTROLLERS)}")
        if len(set(controllers)) != len(controllers):
            problems.append(f"study.controllers: repeated entries in {controllers}")
    seed = head.get("seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        problems.append(f"study.seed: expected an integer >= 0, got {seed!r}")
        seed = 0
    metrics = head.get("metrics", list(REQUIRED_METRICS))
    if not (isinstance(metrics, list) and all(isinstance(m, str) for m in metrics)):
        problems.append(f"study.metrics: expected a list of names, got {metrics!r}")
        metrics = []
    for m in metrics:
        if m.startswith("lyap."):
            if not re.fullmatch(r"lyap\.[A-Za-z0-9_]+", m):
                problems.append(f"study.metrics: {m!r} is not lyap.<check id>")
        elif m not in SUMMARY_METRICS:
            problems.append(f"study.metrics: unknown metric {m!r}; valid: {', '.join(SUMMARY_METRICS)}, or "
                            f"lyap.<check id> (e.g. lyap.nonincreasing)")
    metrics = tuple(dict.fromkeys([*REQUIRED_METRICS, *metrics]))
    converged_below = head.get("converged_below", 1e-3)
    if not (_number(converged_below) and converged_below > 0):
        problems.append(f"study.converged_below: expected a position error > 0 [m], got {converged_below!r}")
        converged_below = 1e-3

    base = data.get("base", {})
    fields = {f.name: f for f in dataclasses.fields(SimulationConfig)}
    if not isinstance(base, dict):
        problems.append(f"base: expected a table of SimulationConfig fields, got {base!r}")
        base = {}
    valid_base = [n for n in fields if n not in _BASE_EXCLUDED]
    for k in base:
        if k not in fields or k in _BASE_EXCLUDED:
            why = " (controllers are [study] controllers; gains are [gains.<controller>])" if k in fields else ""
            problems.append(f"base: unknown key {k!r}{why}; valid: {', '.join(valid_base)}")
    base = {k: v for k, v in base.items() if k in valid_base}
    if isinstance(base.get("model"), str):
        base["model"] = str((Path(base_dir) / base["model"]).resolve())
    try:
        base_config = SimulationConfig(**base)
    except TypeError as err:
        problems.append(f"base: {err}")
        base_config = SimulationConfig()

    gains = data.get("gains", {})
    configs = {}
    if not isinstance(gains, dict):
        problems.append(f"gains: expected tables [gains.<controller>], got {gains!r}")
        gains = {}
    for c in gains:
        if c not in GAIN_FIELDS:
            problems.append(f"gains: no adjustable gains for {c!r}; gains exist for {', '.join(GAIN_FIELDS)}")
        elif c not in controllers:
            problems.append(f"gains.{c}: {c!r} is not one of study.controllers {controllers}")
    for c in controllers:
        if c not in CONTROLLERS:
            continue
        cfg = dataclasses.replace(base_config, controller=c)
        table = gains.get(c, {})
        if table and c in GAIN_FIELDS:
            if not isinstance(table, dict):
                problems.append(f"gains.{c}: expected a table of gains, got {table!r}")
            else:
                text = {k: ",".join(str(x) for x in v) if isinstance(v, list) else str(v) for k, v in table.items()}
                try:
                    cfg = with_gains(cfg, text)
                except ConfigError as err:
                    problems.append(f"gains.{c}: {err}")
        configs[c] = cfg

    params_table = data.get("parameters", {})
    if not isinstance(params_table, dict):
        problems.append(f"parameters: expected tables [parameters.<name>], got {params_table!r}")
        params_table = {}
    parameters = []
    for pname, spec in params_table.items():
        p = _parameter(pname, spec, problems)
        if p is not None:
            parameters.append(p)
    overlap = [p.name for p in parameters if p.name in base]
    if overlap:
        problems.append(f"parameters {', '.join(overlap)} also set in [base]: set each in one place")
    grid = [p for p in parameters if p.is_grid]
    random = [p for p in parameters if not p.is_grid]
    draws = head.get("draws")
    if random and draws is None:
        problems.append(f"study.draws: random parameters ({', '.join(p.name for p in random)}) need draws = N")
    if draws is not None and not (isinstance(draws, int) and not isinstance(draws, bool) and draws >= 1):
        problems.append(f"study.draws: expected an integer >= 1, got {draws!r}")
        draws = 1
    if draws is not None and draws > 1 and not random:
        problems.append(f"study.draws = {draws} without a random parameter would repeat identical runs")
    draws = draws or 1

    runs = []
    if not problems:
        runs = _expand(name, controllers, configs, grid, random, draws, seed, metrics, problems)
    if problems:
        raise ConfigError(f"{origin}: {len(problems)} problem{'s' if len(problems) != 1 else ''}:\n"
                          + "\n".join(f"  - {p}" for p in dict.fromkeys(problems)))
    return Study(name, tuple(controllers), seed, draws, tuple(parameters), metrics, float(converged_below),
                 tuple(runs), data)


def _expand(name, controllers, configs, grid, random, draws, seed, metrics, problems) -> list[RunSpec]:
    """Every controller x grid point x draw, with its seed and configuration (and the configuration's problems)."""
    runs = []
    axes = [p.values for p in grid]
    points = list(itertools.product(*axes)) if axes else [()]
    indices = list(itertools.product(*[range(len(a)) for a in axes])) if axes else [()]
    seeds = [int(np.random.SeedSequence([seed, k]).generate_state(1)[0]) for k in range(draws)]
    drawn = [[p.draw(s) for p in random] for s in seeds]
    for c in controllers:
        for gi, point in enumerate(points):
            for k in range(draws):
                values = tuple(zip([p.name for p in grid], point)) + tuple(zip([p.name for p in random], drawn[k]))
                cfg = dataclasses.replace(configs[c], **dict(values))
                for p in cfg.problems():
                    problems.append(f"run {c} at {dict(values)}: {p}")
                # ids name the index on each grid axis and the draw, so a study extended by more draws or by
                # values appended to an axis keeps the ids (and the rows) of the runs it had
                rid = f"{c}-g{'.'.join(map(str, indices[gi]))}-d{k:05d}" if grid else f"{c}-d{k:05d}"
                runs.append(RunSpec(rid, c, gi, k, seeds[k], values, cfg, metrics))
    return runs


def load_study(path: str | os.PathLike) -> Study:
    """Read and validate a study file (TOML; see the module docstring)."""
    from .symbolic.bodies import read_toml

    from .errors import ModelError

    try:
        data = read_toml(path)
    except ModelError as err:
        raise ConfigError(str(err).replace("model file", "study file")) from None
    return study_from_dict(data, base_dir=Path(path).resolve().parent, origin=str(path))


# --------------------------------------------------------------------------------------------- one run
def _lyapunov_metric(setup, result, check_id: str) -> tuple[float, str]:
    """(max_residual, note) of check ``check_id`` in the CAC run's Lyapunov report; NaN and why for the others
    (the AFC's and HIC's need a Theta* fit and a second, monitored run; FL and none have no Lyapunov function)."""
    controller = setup.config.controller
    if controller in ("afc", "hic"):
        return math.nan, (f"{check_id}: the {controller.upper()}'s Lyapunov analysis needs a Theta* fit and a second, "
                          f"monitored run (coopsym.lyapunov.analyse / coopsym lyapunov), not done per study run")
    if controller != "cac":
        return math.nan, f"{check_id}: no Lyapunov checks for controller {controller!r} in coopsym.lyapunov"
    try:
        report = cac_lyapunov_checks(setup, result)
    except Exception as err:  # noqa: BLE001 - a failed check is a note on the row, not the end of the study
        return math.nan, f"{check_id}: the {controller} Lyapunov report failed: {type(err).__name__}: {err}"
    if check_id not in report.ids:
        return math.nan, f"{check_id}: no such check for {controller}; ids: {', '.join(report.ids)}"
    c = report[check_id]
    return float(c.max_residual), ""


def execute(spec: RunSpec) -> dict:
    """Run one study run and return its table row (never raises for a diverging or failing simulation).

    Setups are memoized in this process (:func:`coopsym.runs.setup.setup_run`), so a worker builds or loads each
    compiled loop once for all the runs it is given."""
    start = _time.perf_counter()
    row = {"id": spec.id, "controller": spec.controller, "point": spec.point, "draw": spec.draw, "seed": spec.seed,
           **dict(spec.values), "status": "ok", "error": "", "note": "", "key": spec.key}
    result = setup = None
    try:
        setup = setup_run(spec.config)
        result = simulate(setup)
    except SimulationDiverged as err:
        result = err.result
        row["status"] = "diverged"
        row["error"] = str(err).split(";")[0]
    except Exception as err:  # noqa: BLE001 - recorded in the row; the study goes on
        row["status"] = "error"
        row["error"] = f"{type(err).__name__}: {err}"
    notes = []
    for m in spec.metrics:
        value = math.nan
        if result is not None and result.summary:
            if m.startswith("lyap."):
                value, note = (_lyapunov_metric(setup, result, m) if row["status"] == "ok"
                               else (math.nan, f"{m}: not evaluated on a {row['status']} run"))
                if note:
                    notes.append(note)
            else:
                v = result.summary.get(m)
                value = math.nan if v is None else float(v)
        row[m] = value
    if spec.save_path is not None and result is not None:
        result.save(spec.save_path)
    row["note"] = "; ".join(notes)
    row["wall_time_s"] = _time.perf_counter() - start
    return row


# ------------------------------------------------------------------------------------------ the table
def columns(study: Study) -> list[str]:
    return ["id", "controller", "point", "draw", "seed", *study.parameter_names, "status", *study.metrics,
            "wall_time_s", "error", "note", "key"]


def _csv_value(v) -> str:
    if isinstance(v, float):
        return repr(v)  # shortest round-trip form: the CSV holds the exact doubles
    return "" if v is None else str(v)


def csv_line(study: Study, row: dict) -> str:
    """One row of the table, as a CSV line."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_csv_value(row.get(c)) for c in columns(study)])
    return buf.getvalue()


def table_csv(study: Study, rows: list[dict]) -> str:
    buf = io.StringIO()
    cols = columns(study)
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    for r in sorted(rows, key=lambda r: (study.controllers.index(r["controller"]), r["id"])):
        writer.writerow([_csv_value(r.get(c)) for c in cols])
    return buf.getvalue()


def read_table(path: str | os.PathLike) -> list[dict]:
    """The rows of a study's ``results.csv`` (numbers as floats, empty cells as None)."""
    out = []
    with open(path, newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                if k in ("id", "controller", "status", "error", "note", "key"):
                    row[k] = v
                elif v == "":
                    row[k] = None
                else:
                    row[k] = float(v)
            out.append(row)
    return out


@dataclass(frozen=True)
class StudyOutcome:
    """What :func:`run_study` did: the rows (all runs, done before or now), how many ran now, the output folder."""

    study: Study
    rows: tuple[dict, ...]
    ran: int
    skipped: int
    out: Path
    wall_s: float


class _Recorder:
    """Writes each finished run at once: its row file (atomically), then its line appended to the CSV (which
    :func:`run_study` rewrites sorted, atomically, when the batch ends)."""

    def __init__(self, study: Study, out: Path, rows: dict[str, dict], bar):
        self.study, self.out, self.rows, self.bar = study, out, rows, bar
        self.failed = sum(1 for r in rows.values() if r["status"] != "ok")
        atomic_write_text(out / "results.csv", table_csv(study, list(rows.values())))

    def record(self, row: dict) -> None:
        atomic_write_text(self.out / "rows" / f"{row['id']}.json", json.dumps(row, default=_json_number) + "\n")
        self.rows[row["id"]] = row
        append_line(self.out / "results.csv", csv_line(self.study, row))
        if row["status"] != "ok":
            self.failed += 1
        self.bar.set_postfix(failed=self.failed, refresh=False)
        self.bar.update()


def _json_number(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


def _error_row(spec: RunSpec, message: str) -> dict:
    return {"id": spec.id, "controller": spec.controller, "point": spec.point, "draw": spec.draw, "seed": spec.seed,
            **dict(spec.values), "status": "error", "error": message, "note": "", "key": spec.key,
            **{m: math.nan for m in spec.metrics}, "wall_time_s": math.nan}


def _load_done(study: Study, out: Path, fresh: bool) -> dict[str, dict]:
    """The rows already on disk for this study (none with ``fresh``); a plan that no longer matches them is refused."""
    rows_dir, runs_dir = out / "rows", out / "runs"
    marker = out / "study.json"
    if fresh:
        for p in [*rows_dir.glob("*.json"), *runs_dir.glob("*.json"), *runs_dir.glob("*.npz")]:
            p.unlink()
        for p in (out / "results.csv", marker):
            if p.exists():
                p.unlink()
        return {}
    done: dict[str, dict] = {}
    for p in sorted(rows_dir.glob("*.json")):
        row = json.loads(p.read_text())
        done[row["id"]] = row
    if not done:
        return {}
    plan = {r.id: r.key for r in study.runs}
    stale = [i for i, row in done.items() if plan.get(i) != row["key"]]
    previous = json.loads(marker.read_text()) if marker.exists() else {}
    changed_metrics = previous.get("metrics") not in (None, list(study.metrics))
    if stale or changed_metrics:
        what = []
        if stale:
            what.append(f"{len(stale)} finished run(s) (e.g. {', '.join(sorted(stale)[:3])}) no longer match the "
                        f"study's runs (a changed base, gains, parameter or seed, or fewer runs)")
        if changed_metrics:
            what.append(f"the metrics changed from {previous.get('metrics')} to {list(study.metrics)}")
        raise ConfigError(f"{out} holds results of a different study: {'; '.join(what)}. Run with --fresh to "
                          f"discard them, or choose another --out")
    return done


def run_study(study: Study, out: str | os.PathLike, *, processes: int | None = None, scheduler: str | None = None,
              client=None, fresh: bool = False, save_runs: bool = False, progress: bool = True,
              retries: int = 2, report: bool = True) -> StudyOutcome:
    """Run every run of ``study`` not yet in ``out`` and write the table (and, with ``report``, the report).

    Backends: local processes (``processes``, default all cores; 1 runs in this process) or a Dask cluster
    (``scheduler`` address, or a ``client``). A run that diverges or raises is a row with its status and error. A
    worker that dies has its runs retried: on Dask up to ``retries`` times per task (and the scheduler's own
    rescheduling of tasks whose worker was lost), on the local pool by restarting the pool and resubmitting the
    unfinished runs up to ``retries`` times; a run that exhausts them is recorded as an error."""
    from tqdm import tqdm

    start = _time.perf_counter()
    out = Path(out)
    (out / "rows").mkdir(parents=True, exist_ok=True)
    done = _load_done(study, out, fresh)
    atomic_write_text(out / "study.json", json.dumps({
        "name": study.name, "fingerprint": study.fingerprint, "metrics": list(study.metrics), "runs": len(study.runs),
        "coopsym": __version__, "source": study.source}, indent=2, default=str) + "\n")
    # Draw by draw, every controller in turn: an interrupted study has comparable partial results per controller.
    order = sorted(study.runs, key=lambda r: (r.draw, r.point, study.controllers.index(r.controller)))
    todo = [dataclasses.replace(r, save_path=str(out / "runs" / f"{r.id}.npz") if save_runs else None)
            for r in order if r.id not in done]
    bar = tqdm(total=len(todo), desc=f"{study.name} ({len(done)} done before)" if done else study.name, unit="run",
               disable=not progress, smoothing=0.1)
    recorder = _Recorder(study, out, dict(done), bar)
    try:
        if scheduler is not None or client is not None:
            _run_dask(todo, recorder, scheduler, client, retries)
        elif (processes or os.cpu_count() or 1) <= 1:
            for spec in todo:
                recorder.record(execute(spec))
        else:
            run_pool(execute, todo, lambda spec, row: recorder.record(row), processes=processes or os.cpu_count() or 1,
                     retries=retries, error_row=_error_row)
    finally:
        bar.close()
        atomic_write_text(out / "results.csv", table_csv(study, list(recorder.rows.values())))
    rows = tuple(recorder.rows[r.id] for r in study.runs if r.id in recorder.rows)
    outcome = StudyOutcome(study, rows, len(todo), len(done), out, _time.perf_counter() - start)
    if report and len(rows) == len(study.runs):
        write_report(outcome)
    return outcome


def report_from_disk(study: Study, out: str | os.PathLike) -> StudyOutcome:
    """Write the report from the runs already in ``out`` without running any (a partial study says so)."""
    out = Path(out)
    done = _load_done(study, out, fresh=False)
    if not done:
        raise ConfigError(f"{out}: no finished runs of study {study.name!r} to report on; run the study first")
    rows = tuple(done[r.id] for r in study.runs if r.id in done)
    atomic_write_text(out / "results.csv", table_csv(study, list(rows)))
    outcome = StudyOutcome(study, rows, 0, len(rows), out, 0.0)
    write_report(outcome)
    return outcome


def _run_dask(todo: list[RunSpec], recorder: _Recorder, scheduler: str | None, client, retries: int) -> None:
    from distributed import Client, as_completed

    own = client is None
    if own:
        client = Client(scheduler, timeout="30s")
    try:
        specs, futures = {}, []
        for spec in todo:
            fut = client.submit(execute, spec, key=f"coopsym-study-{spec.id}-{spec.key}", pure=False,
                                retries=retries)
            specs[fut.key] = spec
            futures.append(fut)
        for fut in as_completed(futures):
            spec = specs[fut.key]
            try:
                recorder.record(fut.result())
            except Exception as err:  # noqa: BLE001 - e.g. KilledWorker: the task's workers kept dying
                recorder.record(_error_row(spec, f"{type(err).__name__}: {err}"))
            fut.release()
    finally:
        if own:
            client.close()


# ------------------------------------------------------------------------------------------- statistics
def summary_statistics(study: Study, rows) -> dict:
    """Per controller: run counts by status, the fractions converged (ok and final position error below
    ``converged_below``) and diverged, and mean / median / p95 / max of every metric over its ok runs (finite
    values; a diverged run's errors are those of its partial result and are left out)."""
    out = {}
    for c in study.controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        n = len(mine)
        entry = {"runs": n, **{s: sum(1 for r in mine if r["status"] == s) for s in STATUSES}}
        conv = [r for r in ok if r["final_position_error"] is not None
                and float(r["final_position_error"]) < study.converged_below]
        entry["fraction_converged"] = len(conv) / n if n else math.nan
        entry["fraction_diverged"] = entry["diverged"] / n if n else math.nan
        metrics = {}
        for m in study.metrics:
            vals = np.array([float(r[m]) for r in ok if r.get(m) is not None], dtype=float)
            vals = vals[np.isfinite(vals)]
            metrics[m] = ({"n": int(vals.size), "mean": float(vals.mean()), "median": float(np.median(vals)),
                           "p95": float(np.percentile(vals, 95)), "max": float(vals.max())} if vals.size
                          else {"n": 0, "mean": None, "median": None, "p95": None, "max": None})
        entry["metrics"] = metrics
        out[c] = entry
    return {"study": study.name, "fingerprint": study.fingerprint, "converged_below": study.converged_below,
            "controllers": out}


def write_report(outcome: StudyOutcome) -> dict[str, Path]:
    """summary.json, summary.md, the figures and STUDY.md in the output folder (from the rows only)."""
    from .report import study as rs
    from .report.figures import plt

    study, out, rows = outcome.study, outcome.out, list(outcome.rows)
    stats = summary_statistics(study, rows)
    paths = {"summary.json": atomic_write_text(out / "summary.json", json.dumps(stats, indent=2) + "\n")}
    table = rs.statistics_markdown(stats)
    paths["summary.md"] = atomic_write_text(out / "summary.md", table)
    figures = {"errors_distribution.png": rs.error_distribution_figure(study, rows)}
    for p in study.parameter_names:
        figures[f"errors_vs_{p}.png"] = rs.error_versus_parameter_figure(study, rows, p)
    for name, fig in figures.items():
        paths[name] = rs.save_figure(fig, out / name)
    plt.close("all")
    paths["STUDY.md"] = atomic_write_text(out / "STUDY.md", rs.study_markdown(study, stats, rows, list(figures),
                                                                             outcome.wall_s))
    return paths
