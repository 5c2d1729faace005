"""A study's execution: one run -> one table row (never raising for a diverging or failing simulation), the
table on disk (a row file per finished run, the CSV appended a row at a time, resumable), and the backends: this
process, the local pool of :func:`coopsym.runs.runner.run_pool`, or a Dask cluster.
"""
from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import os
import re
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import ConfigError, CoopsymError, SimulationDiverged
from ..io import append_line, atomic_write_text, make_directory
from ..progress import Stage
from ..runs import setup_run, simulate
from ..runs.runner import pool_context, run_pool
from .lock import hold, holder
from .plan import RunSpec, Study
from .resume import load_done, row_problem, write_manifest
from .statistics import summary_statistics

# --------------------------------------------------------------------------------------------- one run
def _lyapunov_metric(setup, result, check_id: str) -> tuple[float, str]:
    """(max_residual, note) of check ``check_id`` in the run's Lyapunov report, for controllers whose Lyapunov
    specification checks a single plain run (``per_run``); NaN and why for the others (e.g. the AFC's and HIC's
    need a Theta* fit and a second, monitored run; FL and none have no Lyapunov specification)."""
    controller = setup.config.controller
    spec = setup.config.spec
    lyap = spec.lyapunov_spec if spec is not None else None
    if lyap is None:
        return math.nan, f"{check_id}: no Lyapunov checks for controller {controller!r} in coopsym.lyapunov"
    if not getattr(lyap, "per_run", False):
        return math.nan, (f"{check_id}: the {controller.upper()}'s Lyapunov analysis needs "
                          f"{getattr(lyap, 'needs', 'more than the run')} (coopsym.lyapunov.analyse / coopsym "
                          f"lyapunov), not done per study run")
    try:
        report = lyap.check_run(setup, result)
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
        if result.summary.get("non_finite_samples"):  # never an "ok" row with NaN in it
            row["status"] = "diverged"
            row["error"] = f"{result.summary['non_finite_samples']} non-finite samples"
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
    damaged: tuple[str, ...] = ()  # row files found damaged, moved to rows/damaged/ and run again


class _Recorder:
    """Writes each finished run at once: its row file (atomically), then its line appended to the CSV (which
    :func:`run_study` rewrites sorted, atomically, when the batch ends)."""

    def __init__(self, study: Study, out: Path, rows: dict[str, dict], bar):
        self.study, self.out, self.rows, self.bar = study, out, rows, bar
        self.failed = sum(1 for r in rows.values() if r["status"] != "ok")
        atomic_write_text(out / "results.csv", table_csv(study, list(rows.values())))

    def record(self, row: dict, written: bool = False) -> None:
        """``written``: the row file is already there (a pool worker wrote it)."""
        if not written:
            write_row(self.out, row)
        self.rows[row["id"]] = row
        append_line(self.out / "results.csv", csv_line(self.study, row))
        if row["status"] != "ok":
            self.failed += 1
        self.bar.advance(f"{row['id']} ({row['status']}" + (f"; {self.failed} failed so far)" if self.failed else ")"))


def write_row(out: Path, row: dict) -> None:
    """A finished run's row file ``rows/<id>.json``, written atomically (flushed to disk before the rename)."""
    atomic_write_text(out / "rows" / f"{row['id']}.json", json.dumps(row, default=_json_number) + "\n")


def execute_into(out: str, spec: RunSpec) -> tuple[dict, bool]:
    """In a pool worker: :func:`execute` and the row file written there (the writes and their fsync run in the
    workers, side by side, not one after another in the parent); (row, True)."""
    row = execute(spec)
    write_row(Path(out), row)
    return row, True


def _warm(todo: list[RunSpec]) -> None:
    """Before a forked pool: this process sets up (builds or loads the compiled loop of) the first run of each
    controller, so that every worker starts with it instead of loading it again. A failure is left to the run
    (its row records it)."""
    firsts = {}
    for spec in todo:
        firsts.setdefault(spec.controller, spec)
    for spec in firsts.values():
        try:
            setup_run(spec.config)
        except Exception:  # noqa: BLE001 - execute() records it on the run's row
            pass


def _json_number(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


def _error_row(spec: RunSpec, message: str) -> dict:
    return {"id": spec.id, "controller": spec.controller, "point": spec.point, "draw": spec.draw, "seed": spec.seed,
            **dict(spec.values), "status": "error", "error": message, "note": "", "key": spec.key,
            **{m: math.nan for m in spec.metrics}, "wall_time_s": math.nan}


def require_distributed() -> None:
    """Dask studies need dask.distributed, an optional dependency (the ``cluster`` extra): a clear error if absent."""
    import importlib.util

    if importlib.util.find_spec("distributed") is None:
        raise ConfigError("a study on a Dask scheduler needs dask.distributed, coopsym's cluster extra: "
                          "pip install -e '.[cluster]' in coopsym's checkout (or pip install 'dask[distributed]'); "
                          "or run the study on local processes: leave out --scheduler")


def preflight(study: Study) -> None:
    """What every run of a controller shares, checked once before the study starts (not run by run, each
    recorded as an error): its system file and its gains against the system (the derivation, no compilation).
    Every problem at once."""
    from ..runs.setup import derive_cooperative, make_controller, resolve_system, trajectory_of

    problems = []
    firsts = {}
    for spec in study.runs:
        firsts.setdefault(spec.controller, spec)
    for controller, spec in firsts.items():
        cfg = spec.config
        try:
            desc, scenario = resolve_system(cfg.model)
            model = derive_cooperative(desc)
            make_controller(cfg, model, trajectory_of(scenario), scenario, tuple(dm.arm.dof for dm in model.arms))
        except CoopsymError as err:
            problems.append(f"{controller}: {err}")
    if problems:
        raise ConfigError(f"study {study.name!r}: its runs cannot start:\n" + "\n".join(f"  - {p}" for p in problems))


_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ucx|inproc|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)(?::\d{1,5})?$")


def check_scheduler_address(address: str) -> None:
    """A Dask scheduler's address: ``[tcp|tls|ucx|ws|wss|inproc://]HOST[:PORT]``, else a ConfigError."""
    if not _ADDRESS.match(address.strip()):
        raise ConfigError(f"--scheduler {address!r}: not a scheduler address; expected e.g. tcp://HOST:8786")


def run_study(study: Study, out: str | os.PathLike, *, processes: int | None = None, scheduler: str | None = None,
              client=None, fresh: bool = False, save_runs: bool = False, progress: bool = True,
              retries: int = 2, report: bool = True) -> StudyOutcome:
    """Run every run of ``study`` not yet in ``out`` and write the table (and, with ``report``, the report).

    Backends: local processes (``processes``, default all cores; 1 runs in this process) or a Dask cluster
    (``scheduler`` address, or a ``client``). A run that diverges or raises is a row with its status and error. A
    worker that dies has its runs retried: on Dask up to ``retries`` times per task (and the scheduler's own
    rescheduling of tasks whose worker was lost), on the local pool by restarting the pool and resubmitting the
    unfinished runs up to ``retries`` times; a run that exhausts them is recorded as an error."""
    if scheduler is not None:
        check_scheduler_address(scheduler)  # before the folder is made
    if scheduler is not None or client is not None:
        require_distributed()
    start = _time.perf_counter()
    out = Path(out)
    preflight(study)
    make_directory(out / "rows", "study folder")
    with hold(out):  # one writer per folder: a second study here is refused with this one's pid
        return _run_locked(study, out, start, processes=processes, scheduler=scheduler, client=client, fresh=fresh,
                           save_runs=save_runs, progress=progress, retries=retries, report=report)


def _run_locked(study: Study, out: Path, start: float, *, processes, scheduler, client, fresh, save_runs, progress,
                retries, report) -> StudyOutcome:
    resumed = load_done(study, out, fresh)
    done = resumed.done
    write_manifest(study, out, __version__, save_runs)
    # Draw by draw, every controller in turn: an interrupted study has comparable partial results per controller.
    order = sorted(study.runs, key=lambda r: (r.draw, r.point, study.controllers.index(r.controller)))
    todo = [dataclasses.replace(r, save_path=str(out / "runs" / f"{r.id}.npz") if save_runs else None)
            for r in order if r.id not in done]
    bar = Stage(f"study {study.name}" + (f" ({len(done)} done before)" if done else ""), len(todo),
                enabled=progress)
    recorder = _Recorder(study, out, dict(done), bar)
    try:
        if scheduler is not None or client is not None:
            _run_dask(todo, recorder, scheduler, client, retries)
        elif (processes or os.cpu_count() or 1) <= 1:
            for spec in todo:
                recorder.record(execute(spec))
        else:
            if pool_context().get_start_method() == "fork":
                _warm(todo)

            def record(spec, result):  # (row, True) from a worker that wrote the row file, or an error row
                recorder.record(*result) if isinstance(result, tuple) else recorder.record(result)

            run_pool(functools.partial(execute_into, str(out)), todo, record,
                     processes=processes or os.cpu_count() or 1, retries=retries, error_row=_error_row)
    finally:
        bar.close()
        _adopt_written_rows(study, out, recorder, todo)
        atomic_write_text(out / "results.csv", table_csv(study, list(recorder.rows.values())))
    rows = tuple(recorder.rows[r.id] for r in study.runs if r.id in recorder.rows)
    outcome = StudyOutcome(study, rows, len(todo), len(done), out, _time.perf_counter() - start, resumed.damaged)
    if report and len(rows) == len(study.runs):
        from ..report.study import write_report  # matplotlib (3 s to import): only once the study is done

        write_report(outcome, summary_statistics(outcome.study, list(outcome.rows)))
    return outcome


def _adopt_written_rows(study: Study, out: Path, recorder: _Recorder, todo) -> None:
    """Rows a pool worker wrote whose result never reached this process (an interrupt between the two): read
    from their files, so the table holds every run whose row is on disk, as a resume would."""
    plan = {r.id: r.key for r in study.runs}
    for spec in todo:
        path = out / "rows" / f"{spec.id}.json"
        if spec.id not in recorder.rows and path.is_file():
            row, _ = row_problem(path, plan)
            if row is not None and row["key"] == plan[spec.id]:
                recorder.rows[spec.id] = row


def report_from_disk(study: Study, out: str | os.PathLike) -> StudyOutcome:
    """Write the report from the runs already in ``out`` without running any (a partial study says so). It reads
    the rows and changes none of them: no temporary file removed, no damaged row moved aside, and while a study
    runs there (:func:`coopsym.study.lock.holder`) its table ``results.csv`` is left to it."""
    out = Path(out)
    if not (out / "rows").is_dir():
        raise ConfigError(f"{out}: no finished runs of study {study.name!r} to report on; run the study first")
    running = holder(out)
    done = load_done(study, out, fresh=False, read_only=True).done
    if not done:
        raise ConfigError(f"{out}: no finished runs of study {study.name!r} to report on; run the study first")
    rows = tuple(done[r.id] for r in study.runs if r.id in done)
    if running is None:
        atomic_write_text(out / "results.csv", table_csv(study, list(rows)))
    outcome = StudyOutcome(study, rows, 0, len(rows), out, 0.0)
    from ..report.study import write_report

    write_report(outcome, summary_statistics(outcome.study, list(outcome.rows)))
    return outcome


def _run_dask(todo: list[RunSpec], recorder: _Recorder, scheduler: str | None, client, retries: int) -> None:
    from distributed import Client, as_completed  # an optional dependency: run_study checked it is installed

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


