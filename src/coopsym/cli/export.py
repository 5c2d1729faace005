"""``coopsym export --controller NAME --out DIR``: each arm's law as a C library for a target
(:mod:`coopsym.export`)."""
from __future__ import annotations

import argparse
import json
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="each arm's control law as a self-contained C99 library for a real-time target",
                       description="Write DIR/arm<i>/ per arm: <name>_arm<i>.c/.h (C99, no allocation, no global "
                                   "state: everything in a caller-owned struct), a Makefile, a CMakeLists.txt, a "
                                   "README with the signals' order and units, and manifest.json (signals, sizes, "
                                   "rate, the configuration and its key). With --sil T: also run the arms in their "
                                   "own processes against the compiled plant for T s and compare the torques with "
                                   "the simulation's, bit for bit (exit status 1 if they differ).")
    p.add_argument("--controller", required=True, metavar="NAME", help="the controller: fl, cac, afc or hic")
    p.add_argument("--system", "--model", dest="system", metavar="SYSTEM.toml",
                   help="a cooperative-system file instead of the thesis's system")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (one subfolder per arm)")
    p.add_argument("--name", help="prefix of the files and C symbols (default: the controller's name)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="the C real type (default double; float: single precision, not bit-identical)")
    p.add_argument("--sil", type=float, metavar="T", help="then run the software-in-the-loop check over T seconds")
    p.add_argument("--json", action="store_true", help="print what was written (and the SIL result) as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..export import controller_setup, export_controller
    from ..io import check_directory

    out = check_directory(args.out)
    if args.sil is not None and not args.sil > 0:
        raise ConfigError(f"--sil: expected a duration > 0 [s], got {args.sil}")
    setup = controller_setup(args.controller, system=args.system, duration=args.sil or 0.01)
    folders = export_controller(setup, out, name=args.name, precision=args.precision)
    result = {"folders": [str(f) for f in folders]}
    if args.sil is not None:
        from ..export.sil import run_sil

        report = run_sil(setup, folders, progress=not args.json)
        result["sil"] = report.to_dict()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for f in folders:
            print(f"wrote {f}/ (make -C {f})")
        if "sil" in result:
            s = result["sil"]
            verdict = "bit-identical" if s["identical"] else (f"DIFFERENT from sample {s['first_difference']} "
                                                                 f"(max |d tau| {s['max_abs_difference']:.3g} N m)")
            print(f"SIL {s['duration_s']:g} s ({s['n_steps']} samples, {s['precision']}): torques {verdict} "
                  f"to the simulation's")
    if args.sil is not None and not result["sil"]["identical"] and args.precision == "double":
        print("coopsym: the exported arms' torques differ from the simulation's", file=sys.stderr)
        return 1
    return 0
