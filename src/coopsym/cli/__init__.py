"""The ``coopsym`` command line::

    coopsym audit thesis [--json] [--out DIR]      compare the thesis's printed model with the derivation
    coopsym check MODEL [--json]                    property checks (MODEL: 'thesis', .toml, .urdf or
                                                    example-robot-data:PATH)
    coopsym derive MODEL [--json] [--c-source DIR]  derive an arm: parameters, base parameters, generated C
    coopsym lyapunov --controller cac|afc|hic [--alpha A] [--duration T] [--labels N] [--json]  V along a run, checked
    coopsym simulate [--controller fl|cac|afc|hic|none] [--alpha A] [--duration T] [--out run.npz] [--json] ...
    coopsym study STUDY.toml [--out DIR] [--jobs N] [--scheduler tcp://HOST:PORT] [--fresh] [--save-runs]
    coopsym animate RUN.npz --out FILE.gif [--fps F] [--speed S]   the run as an animation
    coopsym export --controller hic --out DIR [--sil T]   each arm's law as a C99 library (+ SIL check)

Exit status: 0 success, 1 a check or run failed (a diverged run: the time and cause named, the partial result
saved), 2 bad input (one message, every problem, no traceback), 70 an internal error ("please report"; the
traceback only with ``--debug``). One module per command (:mod:`coopsym.cli.audit`, :mod:`coopsym.cli.simulate`,
...), each with ``add_parser(subparsers)`` and ``run(args) -> int``; the options several share are
:mod:`coopsym.cli.options`, the loaders and output checks :mod:`coopsym.cli.common`; :mod:`coopsym.cli.parser`
assembles them (no command module imports it).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import traceback

from ..errors import CoopsymError, SimulationDiverged

MAX_SAMPLES = 10_000
"""The most random states per numeric check (``--samples``)."""
INTERNAL_ERROR = 70
"""The exit status of an exception coopsym did not raise on purpose (a bug: EX_SOFTWARE of sysexits.h)."""


def build_parser():
    """The ``coopsym`` argument parser (:func:`coopsym.cli.parser.build_parser`; imported on use, so that importing
    a command module does not import every other)."""
    from .parser import build_parser as build

    return build()


def main(argv: list[str] | None = None) -> int:
    """Run ``coopsym`` with ``argv`` (default: the process's); see the module docstring for the exit statuses."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # anywhere on the line, before or after the command
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(argv)
    # The commands write figures to files and show none: a headless backend, unless the user chose one.
    os.environ.setdefault("MPLBACKEND", "Agg")
    if getattr(args, "samples", 1) > MAX_SAMPLES:
        parser.error(f"--samples: at most {MAX_SAMPLES} random states per check (each is a full evaluation of the "
                     f"model), got {args.samples}")
    limit = os.environ.get("COOPSYM_MAX_LOG_GB")
    if getattr(args, "max_log_gb", None) is not None:  # the command's runs and the processes it starts
        os.environ["COOPSYM_MAX_LOG_GB"] = repr(args.max_log_gb)
    handlers = _interruptible()
    try:
        return _run(args, debug)
    finally:  # main() may be called again in this process (tests, notebooks): the limit was this command's
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        if limit is None:
            os.environ.pop("COOPSYM_MAX_LOG_GB", None)
        else:
            os.environ["COOPSYM_MAX_LOG_GB"] = limit


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C so that temporary files are removed and finished work is kept on the
    way out (the exit status is 128 + the signal's number)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def _interruptible() -> dict:
    """SIGTERM and SIGHUP raise :class:`Terminated` in this process (main thread only); returns the handlers
    they replace."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    old = {}
    for signum in (signal.SIGTERM, signal.SIGHUP):
        old[signum] = signal.signal(signum, _raise_terminated)
    return old


def resume_hint(args) -> str:
    """What an interrupted command kept and how to go on from it."""
    command = getattr(args, "command", "")
    if command == "study":
        return ("the finished runs are kept (one row file each): run the same command again to resume; only the "
                "unfinished runs run")
    if command in ("reproduce", "sweep"):
        return (f"the finished runs are kept in the run cache under {getattr(args, 'out', 'the output folder')}: run "
                f"the same command again to go on from them")
    if command == "calibrate":
        return ("the cost evaluations made so far are kept in the output folder (evaluations.jsonl): run the same "
                "command again to resume from them")
    return "nothing was written"


def memory_hint(args) -> str:
    """What makes this command's work smaller, naming only the options it has."""
    have = [o for o in ("duration", "dt", "samples", "jobs", "max_log_gb") if hasattr(args, o)]
    options = {"duration": "a shorter --duration", "dt": "a larger --dt", "samples": "fewer --samples",
               "jobs": "fewer --jobs (each process holds its own runs)", "max_log_gb": "a lower --max-log-gb"}
    parts = [options[o] for o in have]
    if getattr(args, "command", "") == "study":
        parts.insert(0, "fewer runs or a shorter base.duration in the study file")
    return "make the work smaller: " + ", ".join(parts) if parts else "free some memory and try again"


def _run(args, debug: bool) -> int:
    """The command, every exception turned into its message and exit status."""
    try:
        return args.func(args)
    except SimulationDiverged as err:  # a run that failed (commands that keep a partial result catch it first)
        print(f"coopsym: {err}", file=sys.stderr)
        return 1
    except CoopsymError as err:
        print(f"coopsym: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        signum = err.signum if isinstance(err, Terminated) else signal.SIGINT
        print(f"coopsym: interrupted ({signal.Signals(signum).name}); {resume_hint(args)}", file=sys.stderr)
        return 128 + signum
    except OSError as err:  # the environment (a file system, a path), not a bug: one line naming the path
        where = f"{str(err.filename)[:160]}: " if err.filename else ""
        print(f"coopsym: error: {where}{err.strerror or err}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"coopsym: error: out of memory ({memory_hint(args)})", file=sys.stderr)
        return 2
    except Exception as err:  # noqa: BLE001 - the one place an unexpected exception becomes a message
        if debug:
            traceback.print_exc()
        print(f"coopsym: internal error, please report (with the command line; --debug shows the traceback): "
              f"{type(err).__name__}: {err}", file=sys.stderr)
        return INTERNAL_ERROR
