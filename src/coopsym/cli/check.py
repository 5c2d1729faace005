"""``coopsym check MODEL``: an arm's (or a cooperative system's) property checks at seeded random states."""
from __future__ import annotations

import argparse

from ..errors import ConfigError
from .common import load_model
from .options import chain_links, common_options


def add_parser(sub) -> None:
    p = sub.add_parser("check", help="property checks of an arm (M SPD, skew symmetry, Y phi, Jacobians)",
                       description="Derive an arm and run its property checks at seeded random states. Exit "
                                   "status 1 if a check of the model fails; a 'finding' (the thesis's printed text "
                                   "differs from the derived model, e.g. coop.skew.printed_form) is listed and does "
                                   "not fail the command.")
    p.add_argument("model", help="'thesis', or a path to a .toml arm file, a .toml cooperative-system file "
                                 "([system] table) or a .urdf robot; example-robot-data:PATH names a robot of that "
                                 "package (e.g. example-robot-data:ur_description/urdf/ur5_robot.urdf)")
    chain_links(p)
    common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..checks import arm_checks
    from ..symbolic.lagrange import derive_arm

    if args.model.endswith(".toml"):
        from ..models.system_file import is_system_file

        if is_system_file(args.model):
            if args.base_link or args.tip_link:
                raise ConfigError("--base-link and --tip-link choose the chain of a .urdf robot; in a system file "
                                  "give base_link and tip_link in the arm's [[system.arms]] entry")
            return _check_system(args)
    model = derive_arm(load_model(args.model, args))
    report = arm_checks(model, samples=args.samples, seed=args.seed)
    if args.model != "thesis":
        print(report.to_json(indent=2) if args.json else report.table())
        return 0 if report.passed else 1
    # The thesis: arm 1's checks and the cooperative system's, in one report; a failed finding (the thesis's
    # printed (3.13)) is reported as such and leaves the exit status at 0.
    from ..checks import CheckReport
    from ..coop_checks import cooperative_checks
    from ..models.thesis import thesis_system
    from ..symbolic.cooperative import derive_cooperative

    coop = cooperative_checks(derive_cooperative(thesis_system()), samples=args.samples, seed=args.seed)
    report = CheckReport(f"{report.title}; {coop.title}", report.checks + coop.checks,
                         {"arm": report.meta, "cooperative": coop.meta})
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if report.passed else 1


def _check_system(args: argparse.Namespace) -> int:
    """A cooperative system file: every arm's checks (ids arm1.*, arm2.*, ...) and the cooperative ones."""
    from ..checks import CheckReport, arm_checks
    from ..coop_checks import cooperative_checks
    from ..models.system_file import load_system
    from ..symbolic.cooperative import derive_cooperative

    model = derive_cooperative(load_system(args.model))
    checks, meta = (), {}
    for i, dm in enumerate(model.arms):
        rep = arm_checks(dm.arm, samples=args.samples, seed=args.seed, prefix=f"arm{i + 1}")
        checks += rep.checks
        meta[f"arm{i + 1}"] = rep.meta
    coop = cooperative_checks(model, samples=args.samples, seed=args.seed)
    report = CheckReport(f"checks of the {model.m}-arm system {args.model}", checks + coop.checks,
                         {**meta, "cooperative": coop.meta})
    print(report.to_json(indent=2) if args.json else report.table())
    return 0 if report.passed else 1
