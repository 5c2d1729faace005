"""``coopsym derive MODEL``: an arm's parameters, base parameters and generated C."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..io import check_directory
from .common import load_model
from .options import chain_links


def add_parser(sub) -> None:
    p = sub.add_parser("derive", help="derive an arm: parameters, base parameters, generated C",
                       description="Derive an arm's kinematics and dynamics and summarize them.")
    p.add_argument("model", help="'thesis', or a path to a .toml model file or a .urdf robot (or "
                                 "example-robot-data:PATH)")
    p.add_argument("--inertial", choices=("physical", "barycentric"), default="physical",
                   help="inertial parameterization (default physical)")
    p.add_argument("--method", choices=("auto", "recursive", "lagrange"), default="auto",
                   help="recursive (RNEA, CRBA) or Lagrangian derivation; auto: Lagrangian up to 3 coordinates")
    chain_links(p)
    p.add_argument("--c-source", metavar="DIR", help="write the generated C of the main functions to DIR")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from ..codegen import generate_source
    from ..io import atomic_write_text
    from ..symbolic.lagrange import derive_arm
    from ..symbolic.regressor import base_parameters

    if args.c_source:
        check_directory(args.c_source, "--c-source folder")
    start = time.perf_counter()
    model = derive_arm(load_model(args.model, args), inertial=args.inertial, method=args.method)
    derive_s = time.perf_counter() - start
    bp = base_parameters(model)
    summary = {
        "model": model.name,
        "dof": model.dof,
        "inertial": model.inertial,
        "method": model.method,
        "pose": model.pose_kind,
        "derive_s": derive_s,
        "parameters": model.params.as_dict(),
        "base_parameters": {"rank": bp.rank, "regrouping": bp.regrouping(), "no_effect": list(bp.no_effect)},
    }
    if args.c_source:
        names = ("fk", "jacobian", "jacobian_dot", "mass_matrix", "coriolis", "gravity", "inverse_dynamics")
        written = []
        for name in names:
            fn = model.function(name)
            written.append(str(atomic_write_text(Path(args.c_source) / f"{fn.name()}.c", generate_source(fn))))
        summary["c_source"] = written
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{model.name}: {model.dof} DOF, {model.pose_kind} pose, derived in {derive_s * 1e3:.1f} ms")
        print(f"parameters ({model.inertial}): " + ", ".join(f"{k}={v:g}" for k, v in summary["parameters"].items()))
        print(f"base parameters (rank {bp.rank}):")
        for line in bp.regrouping():
            print(f"  {line}")
        if bp.no_effect:
            print(f"no effect on the dynamics: {', '.join(bp.no_effect)}")
        for path in summary.get("c_source", []):
            print(f"wrote {path}")
    return 0
