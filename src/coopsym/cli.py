"""The ``coopsym`` command line.

    coopsym audit thesis [--json] [--out DIR]      compare the thesis's printed model with the derivation
    coopsym check MODEL [--json]                    property checks of an arm (MODEL: 'thesis' or a .toml file)
    coopsym derive MODEL [--json] [--c-source DIR]  derive an arm: parameters, base parameters, generated C

Errors in the input are reported in one message, with exit status 2 and no traceback.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .errors import CoopsymError

BUILTIN_MODELS = ("thesis",)


def _load_model(spec: str):
    from .models import thesis
    from .symbolic.bodies import load_arm

    if spec == "thesis":
        return thesis.thesis_arm(1)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_arm(spec)
    raise CoopsymError(f"unknown model {spec!r}: expected one of {', '.join(BUILTIN_MODELS)} or a path to a "
                       f".toml model file")


def _cmd_audit(args: argparse.Namespace) -> int:
    from .io import atomic_write_text
    from .models.audit import audit_thesis
    from .report.figures import thesis_configuration_figure
    from .report.markdown import audit_markdown

    report = audit_thesis(samples=args.samples, seed=args.seed)
    if args.out:
        out = Path(args.out)
        atomic_write_text(out / "audit.json", report.to_json(indent=2) + "\n")
        atomic_write_text(out / "AUDIT.md", audit_markdown(report))
        _save_figure(thesis_configuration_figure(report.meta["initial_configuration"]),
                     out / "thesis_configuration.png")
        print(f"wrote {out / 'AUDIT.md'}, {out / 'audit.json'} and {out / 'thesis_configuration.png'}",
              file=sys.stderr)
    print(report.to_json(indent=2) if args.json else report.table())
    return 0


def _save_figure(fig, path: Path) -> None:
    """Save atomically (temporary file in the same folder, then rename)."""
    import os
    import tempfile

    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _cmd_check(args: argparse.Namespace) -> int:
    from .checks import arm_checks
    from .symbolic.lagrange import derive_arm

    model = derive_arm(_load_model(args.model))
    report = arm_checks(model, samples=args.samples, seed=args.seed)
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if report.all_passed else 1


def _cmd_derive(args: argparse.Namespace) -> int:
    import time

    from .codegen import generate_source
    from .io import atomic_write_text
    from .symbolic.lagrange import derive_arm
    from .symbolic.regressor import base_parameters

    start = time.perf_counter()
    model = derive_arm(_load_model(args.model), inertial=args.inertial)
    derive_s = time.perf_counter() - start
    bp = base_parameters(model)
    summary = {
        "model": model.name,
        "dof": model.dof,
        "inertial": model.inertial,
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


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--samples", type=int, default=20, help="random states per numeric check (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopsym",
        description="Symbolic models, compiled simulation and proof-term checks for cooperative manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"coopsym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("audit", help="compare what the thesis printed with the model derived from physics",
                       description="Audit the thesis's printed model (Sec. 3.5) against the derivation. Each "
                                   "finding is a check with a stable id; exit status 0 when the audit ran.")
    p.add_argument("target", choices=BUILTIN_MODELS, help="what to audit")
    p.add_argument("--out", metavar="DIR", help="also write DIR/AUDIT.md and DIR/audit.json")
    _common(p)
    p.set_defaults(func=_cmd_audit)

    p = sub.add_parser("check", help="property checks of an arm (M SPD, skew symmetry, Y phi, Jacobians)",
                       description="Derive an arm and run its property checks at seeded random states. Exit "
                                   "status 1 if a check fails.")
    p.add_argument("model", help="'thesis' or a path to a .toml model file")
    _common(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("derive", help="derive an arm: parameters, base parameters, generated C",
                       description="Derive an arm's kinematics and dynamics and summarize them.")
    p.add_argument("model", help="'thesis' or a path to a .toml model file")
    p.add_argument("--inertial", choices=("physical", "barycentric"), default="physical",
                   help="inertial parameterization (default physical)")
    p.add_argument("--c-source", metavar="DIR", help="write the generated C of the main functions to DIR")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_derive)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "samples", 1) < 1:
        parser.error("--samples must be at least 1")
    try:
        return args.func(args)
    except CoopsymError as err:
        print(f"coopsym: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
