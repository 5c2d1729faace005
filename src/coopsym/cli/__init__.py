"""The ``coopsym`` command line.

    coopsym audit thesis [--json] [--out DIR]      compare the thesis's printed model with the derivation
    coopsym check MODEL [--json]                    property checks of an arm (MODEL: 'thesis', .toml or .urdf)
    coopsym derive MODEL [--json] [--c-source DIR]  derive an arm: parameters, base parameters, generated C
    coopsym lyapunov --controller cac --alpha A [--json]  Lyapunov terms along a run, checked
    coopsym simulate [--controller fl|cac|afc|hic|none] [--alpha A] [--duration T] [--out run.npz] [--json] ...
    coopsym study STUDY.toml [--out DIR] [--jobs N] [--scheduler tcp://HOST:PORT] [--fresh] [--save-runs]
    coopsym animate RUN.npz --out FILE.gif [--fps F] [--speed S]   the run as an animation

Errors in the input are reported in one message, with exit status 2 and no traceback. The parser is
:mod:`coopsym.cli.parser`, the commands :mod:`coopsym.cli.commands`.
"""
from __future__ import annotations

import os
import sys

from ..errors import CoopsymError
from .parser import build_parser


def main(argv: list[str] | None = None) -> int:
    """Run ``coopsym`` with ``argv`` (default: the process's); an input error is one message and exit status 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The commands write figures to files and show none: a headless backend, unless the user chose one.
    os.environ.setdefault("MPLBACKEND", "Agg")
    if getattr(args, "samples", 1) < 1:
        parser.error("--samples must be at least 1")
    try:
        return args.func(args)
    except CoopsymError as err:
        print(f"coopsym: error: {err}", file=sys.stderr)
        return 2
