"""The ``coopsym`` argument parser: one subcommand per module of :data:`COMMANDS`, in the order ``coopsym --help``
lists them; each module gives ``add_parser(subparsers)`` (its options, ``func=run``) and ``run(args) -> int``.

Each command imports its stage inside ``run``, not at the top of its module: importing every stage costs 2.7 s
(measured: coopsym.thesis.experiments, coopsym.study, coopsym.report.figures, coopsym.thesis.audit), which
``coopsym --help`` and a ``coopsym check`` should not pay.
"""
from __future__ import annotations

import argparse

from .. import __version__
from . import animate, audit, calibrate, check, derive, export, linearize, lyapunov, reproduce, simulate, study, sweep

COMMANDS = (audit, check, derive, simulate, reproduce, calibrate, export, lyapunov, sweep, study, animate, linearize)
"""The command modules, in the order of ``coopsym --help``."""

EXIT_STATUSES = """exit status:
  0  success
  1  a check or a run failed (e.g. a simulation diverged: the message names the time and the cause, and the
     partial result is still saved; a study whose every run failed)
  2  bad input: an option, a file or an output location that cannot be used (one message, every problem)
  70 internal error: a bug in coopsym, please report it (the traceback with --debug)"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopsym",
        description="Symbolic models, compiled simulation and proof-term checks for cooperative manipulators.",
        epilog=EXIT_STATUSES, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"coopsym {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an internal error, print the traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub)
    return parser
