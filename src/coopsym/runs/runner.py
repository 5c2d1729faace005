"""Many runs: the on-disk result cache (a run is keyed by a hash of its configuration and coopsym's version) and
the local process pool, for ``reproduce``, ``sweep`` and ``study`` alike.

Each worker process is started once per call and keeps its memoized setups (:func:`coopsym.runs.setup.setup_run`:
model, plant, controller, compiled loop) across the runs it is given; the run-time plant parameters are inputs of
a compiled loop, so a sweep over alpha reuses one loop per controller.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import functools
from concurrent.futures.process import BrokenProcessPool
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..errors import CoopsymError, SimulationDiverged
from ..progress import Stage
from ..sim.results import SimResult
from .config import SimulationConfig
from .simulate import simulate

def config_key(config: SimulationConfig) -> str:
    """A hash of everything a run depends on (the configuration, the contents of its system file and arm files,
    the controller's definition when coopsym does not define it, and coopsym's version); memoized (a study asks
    for each run's key several times)."""
    spec = config.spec
    return _config_key(config, None if config.model is None else model_digest(config.model),
                       None if spec is None else spec.digest)


@functools.lru_cache(maxsize=4096)
def _config_key(config: SimulationConfig, digest: str | None, controller_digest: str | None = None) -> str:
    content = {"config": config.to_dict(), "coopsym": __version__}
    if digest is not None:  # the system's *contents*: an edited file is a different run
        content["model_digest"] = digest
    if controller_digest is not None:  # a user's controller: its definition's contents (an edit is a new run)
        content["controller_digest"] = controller_digest
    text = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def model_digest(path: str) -> str:
    """SHA-256 of a system file's bytes and of the arm files (TOML, URDF) it names beside it, so that a run's key
    changes when any of them is edited; memoized on the files' sizes and modification times."""
    system = Path(path).resolve()
    files = (system, *_arm_files(*_stat(system)))
    return _digest(tuple(_stat(f) for f in files))


def _stat(path: Path) -> tuple[str, int, int]:
    try:
        st = path.stat()
        return str(path), st.st_size, st.st_mtime_ns
    except OSError:
        return str(path), -1, -1


@functools.lru_cache(maxsize=256)
def _arm_files(path: str, size: int, mtime_ns: int) -> tuple[Path, ...]:
    """The arm files a system file names (those that exist beside it)."""
    from ..models.files import read_toml

    try:
        arms = read_toml(path).get("system", {}).get("arms", [])
    except CoopsymError:
        return ()
    models = [e.get("model") for e in (arms if isinstance(arms, list) else []) if isinstance(e, dict)]
    return tuple((Path(path).parent / m).resolve() for m in models
                 if isinstance(m, str) and (Path(path).parent / m).is_file())


@functools.lru_cache(maxsize=256)
def _digest(stats: tuple[tuple[str, int, int], ...]) -> str:
    h = hashlib.sha256()
    for name, size, _ in stats:
        h.update(f"{Path(name).name} {size}\n".encode())
        if size >= 0:
            h.update(Path(name).read_bytes())
    return h.hexdigest()


def run_cached(config: SimulationConfig, cache: str, name: str) -> SimResult:
    """``simulate(config)``, or the result saved under ``cache`` by an earlier run of the same configuration.
    A diverged run is saved (partial) and returned like a finished one, its ``diverged`` set."""
    path = Path(cache) / f"{name}_{config_key(config)}.npz"
    if path.exists() and path.with_suffix(".json").exists():
        try:
            return SimResult.load(path)
        except CoopsymError as err:  # a damaged entry (a kill, a full disk): run again, not exit until deleted
            warnings.warn(f"run cache: {path.name} is damaged ({str(err).splitlines()[0][:160]}); the run is made "
                          f"again", RuntimeWarning, stacklevel=2)
    try:
        result = simulate(config)
    except SimulationDiverged as err:
        result = err.result
    result.save(path, compress=False)  # a cache: written fast, read back often
    return result


def pool_context():
    """The start method of the pool's workers: ``fork`` on Linux (a worker starts in milliseconds with this
    process's imports and memoized setups, compiled loops loaded: a spawned one re-imports coopsym and loads
    its loops, ~0.7 s of CPU each, more than 30 five-second CAC runs), ``spawn`` elsewhere (fork is unsafe on
    macOS). ``COOPSYM_POOL_START=spawn`` forces spawn."""
    method = os.environ.get("COOPSYM_POOL_START", "")
    if method not in ("fork", "spawn"):
        method = "fork" if sys.platform.startswith("linux") else "spawn"
    return multiprocessing.get_context(method)


def run_pool(work, items: list, record, *, processes: int, retries: int, error_row) -> None:
    """``record(item, work(item))`` for every item, over ``processes`` worker processes (:func:`pool_context`)
    that live for the whole call (each keeps its memoized setups and compiled loops across its runs).
    ``work(item)`` that raises is recorded as ``error_row(item, message)``; a worker that dies loses every
    unfinished item of the pool, which is restarted and those items resubmitted, up to ``retries`` times per
    item.

    Interrupted (KeyboardInterrupt: Ctrl-C, or SIGTERM turned into one by the command line), every item already
    finished is recorded, the queued ones are dropped and the workers (which ignore SIGINT: the parent decides)
    are terminated at once; then the KeyboardInterrupt goes on to the caller."""
    ctx = pool_context()
    attempts = {id(item): 0 for item in items}
    pending = list(items)
    while pending:
        pool = concurrent.futures.ProcessPoolExecutor(processes, mp_context=ctx, initializer=_worker_init,
                                                      initargs=(os.getpid(),))
        futures: dict = {}
        recorded: set = set()
        lost = []
        try:  # forked workers start at the first submit: an interrupt may come while the rest are submitted
            for item in pending:
                futures[pool.submit(work, item)] = item
            for fut in concurrent.futures.as_completed(futures):
                item = futures[fut]
                recorded.add(fut)
                try:
                    out = fut.result()
                except BrokenProcessPool:
                    lost.append(item)
                    continue
                except Exception as err:  # noqa: BLE001 - e.g. the run's result could not be saved or sent back
                    out = error_row(item, f"{type(err).__name__}: {err}")
                record(item, out)
        except BaseException:
            _stop(pool, futures, recorded, record)
            raise
        pool.shutdown(wait=True)
        pending = []
        for item in lost:  # a worker died: every unfinished run of that pool is lost with it
            attempts[id(item)] += 1
            if attempts[id(item)] > retries:
                record(item, error_row(item, f"worker process died {attempts[id(item)]} times while this run was "
                                             f"unfinished (retry limit {retries})"))
            else:
                pending.append(item)


_FORKED: list = []  # (work, items) of the map_forked call under way: forked workers inherit it, nothing is pickled


def _forked_call(index: int):
    work, items = _FORKED[-1]
    return work(items[index])


def map_forked(work, items: list, *, processes: int, label=str, done=None, what: str = "work") -> list:
    """``[work(item) for item in items]``, over ``processes`` forked local processes (:func:`run_pool`) where
    there are several and the start method is fork; else in this process. ``work`` and ``items`` reach the
    workers by inheritance (closures and large results welcome: nothing is pickled but the return values).
    ``done(item, result)`` as each finishes; an item that raises in a worker ends it all in a RuntimeError naming
    each failed item by ``label(item)`` (in this process, the exception itself)."""
    if processes <= 1 or len(items) <= 1 or pool_context().get_start_method() != "fork":
        out = []
        for item in items:
            out.append(work(item))
            done and done(item, out[-1])
        return out
    results, failed = {}, []

    def record(index, result):
        if isinstance(result, _Failed):
            failed.append(f"{label(items[index])}: {result.message}")
        else:
            results[index] = result
            done and done(items[index], result)

    _FORKED.append((work, items))
    try:
        run_pool(_forked_call, list(range(len(items))), record, processes=processes, retries=1,
                 error_row=lambda index, message: _Failed(message))
    finally:
        _FORKED.pop()
    if failed:
        raise RuntimeError(f"{what} failed: " + "; ".join(failed))
    return [results[i] for i in range(len(items))]


@dataclass(frozen=True)
class _Failed:
    message: str


def _stop(pool, futures: dict, recorded: set, record) -> None:
    """An interrupted pool: record what finished, drop the queue, terminate the workers, without waiting for them."""
    for fut, item in futures.items():
        if fut not in recorded and fut.done() and not fut.cancelled() and fut.exception() is None:
            try:
                record(item, fut.result())
            except Exception:  # noqa: BLE001 - recording is best effort on the way out
                pass
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(timeout=2.0)


def _worker_init(parent: int) -> None:
    """A pool worker: Ctrl-C reaches the whole terminal's process group, but only the parent acts on it (it
    records what finished and terminates the workers); the worker exits when its parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminated)  # the pool's terminate(): no half-written run file left behind
    _fresh_stdio()
    _die_with_parent(parent)


def _fresh_stdio() -> None:
    """sys.stdout and sys.stderr anew on the same descriptors: in a forked worker, a thread of the parent (the
    progress heartbeat) may have held the old objects' locks at the fork, and a warning printed here would then
    wait for them forever."""
    for name, fd in (("stdout", 1), ("stderr", 2)):
        old = getattr(sys, name)
        with contextlib.suppress(OSError, ValueError, AttributeError):
            setattr(sys, name, open(fd, "w", buffering=1, encoding=getattr(old, "encoding", None) or "utf-8",
                                    errors=getattr(old, "errors", None) or "backslashreplace", closefd=False))


def _terminated(signum, frame) -> None:
    from ..io import remove_in_flight

    remove_in_flight()
    os._exit(128 + signum)


def _die_with_parent(parent: int, every_s: float = 0.5) -> None:
    """In a pool worker: exit as soon as the process that started it is gone (killed with -9, the worker would
    otherwise live on, an orphan waiting for work that never comes)."""
    def watch():
        while True:
            time.sleep(every_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="coopsym-die-with-parent", daemon=True).start()


def _run_one(args):
    config, cache, name = args
    result = run_cached(config, cache, name)
    return name, result.summary, result.diverged


def run_many(jobs: list[tuple[SimulationConfig, str]], cache: str, *, processes: int | None = None,
             progress: bool = True, retries: int = 2, label: str = "runs",
             step: tuple[int, int] | None = None) -> dict:
    """Run (or load) many configurations over local processes (:func:`run_pool`); returns
    {name: (summary, diverged)}. ``progress``: a :class:`~coopsym.progress.Stage` named ``label`` (``step``: its
    place among the command's stages) tells each finished run and the time left."""
    processes = processes or os.cpu_count() or 1
    todo = [(cfg, cache, name) for cfg, name in jobs]
    out: dict = {}
    bar = Stage(label, len(todo), step=step, enabled=progress)

    def record(item, value):
        if isinstance(value, Exception):
            raise value
        name, summary, diverged = value
        out[name] = (summary, diverged)
        bar.advance(name + (" (diverged)" if diverged else ""))

    def error(item, message):
        return CoopsymError(f"run {item[2]}: {message}")

    try:
        if processes <= 1:
            for item in todo:
                record(item, _run_one(item))
        else:
            run_pool(_run_one, todo, record, processes=processes, retries=retries, error_row=error)
    finally:
        bar.close()
    return out
