"""The options several commands share (:func:`run_options`, :func:`common_options`, :func:`parallel_options`, ...),
what the command line checks about a run's options before anything runs, and how it names a run: options that
the chosen controller or plant would ignore are refused (every one at once), and figure titles list every
run-defining option not left at its default."""
from __future__ import annotations

import argparse

from ..errors import ConfigError
from .values import finite_float, nonnegative_int, positive_float, positive_int


def run_options(p: argparse.ArgumentParser) -> None:
    """The options that say which run to make, shared by simulate and lyapunov."""
    p.add_argument("--model", metavar="SYSTEM.toml",
                   help="a cooperative-system file instead of the thesis's system (its [system.scenario] gives the "
                        "trajectory, initial pose and gains, else the thesis's; joint angles by IK per grasp)")
    p.add_argument("--alpha", type=finite_float, default=0.0, help="disturbance amplitude alpha of (3.16)-(3.17)")
    p.add_argument("--duration", type=positive_float, default=30.0, help="simulated time [s] (default 30)")
    p.add_argument("--dt", type=positive_float, default=1e-3, help="controller sample period [s] (default 0.001)")
    p.add_argument("--arm-gamma", metavar="G1,G2", help="a gamma per arm (unequal gammas break the theorems' "
                                                        "cancellation: allowed, with a warning)")
    limits(p)
    p.add_argument("--gain", action="append", metavar="NAME=VALUE",
                   help="change a gain of the chosen controller, e.g. --gain K_s=30,30,5 --gain gamma=3 "
                        "(HIC: cac.K_s=... for its CAC part, afc_every=1; AFC/HIC: labels=3); repeatable")


def limits(p: argparse.ArgumentParser) -> None:
    """``--max-log-gb``, of every command that simulates."""
    p.add_argument("--max-log-gb", type=positive_float, metavar="GB",
                   help="refuse a run whose log would pass GB GiB (default 4; $COOPSYM_MAX_LOG_GB)")


def chain_links(p: argparse.ArgumentParser) -> None:
    """``--base-link`` and ``--tip-link``: which chain of a URDF robot an arm model is (check, derive)."""
    p.add_argument("--base-link", metavar="LINK", help="URDF only: the chain's first link (default: the root)")
    p.add_argument("--tip-link", metavar="LINK", help="URDF only: the chain's last link (default: the longest "
                                                      "chain that can be modelled)")


def common_options(p: argparse.ArgumentParser) -> None:
    """``--json``, ``--samples`` and ``--seed`` of the commands that check at seeded random states."""
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--samples", type=positive_int, default=20, help="random states per numeric check (default 20)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the random states (default 0)")


def parallel_options(p: argparse.ArgumentParser) -> None:
    """Options of the commands that run many simulations over local processes."""
    p.add_argument("--jobs", type=positive_int, default=None, help="local processes (default: all cores)")
    limits(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def controller_argument(*, lyapunov: bool = False):
    """The type of ``--controller``: a registered controller's name, ``module:attribute`` or
    ``path/to/file.py:ATTRIBUTE`` (imported and registered here); returns the controller's name. ``lyapunov``:
    only controllers with a Lyapunov specification."""
    from ..control.registry import controller_spec, specs

    def parse(text: str) -> str:
        try:
            spec = controller_spec(text)
        except ConfigError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix("controller: ")) from None
        if lyapunov and spec.lyapunov is None:
            with_one = ", ".join(s.name for s in specs() if s.lyapunov is not None)
            raise argparse.ArgumentTypeError(f"controller {spec.name!r} has no Lyapunov specification "
                                             f"(ControllerSpec.lyapunov); controllers with one: {with_one}")
        return spec.name

    parse.__name__ = "controller"
    return parse


def controller_help(*, lyapunov: bool = False) -> str:
    """``--controller``'s help: the registered controllers, one phrase each."""
    from ..control.registry import DEFAULT_CONTROLLER, specs

    shown = [s for s in specs() if not lyapunov or s.lyapunov is not None]
    return ("; ".join(f"{s.name}: {s.description}" if s.description else s.name for s in shown)
            + f" (default {DEFAULT_CONTROLLER}); or a controller of your own: module:ATTRIBUTE or path/to/file.py:"
              f"ATTRIBUTE naming a coopsym.ControllerSpec")


def options_that_do_not_apply(args: argparse.Namespace) -> list[str]:
    """Options given on the command line that the chosen controller or plant would ignore, one message each."""
    from ..control.registry import controller_spec, specs
    from ..runs.config import gain_options

    problems = []
    controller = args.controller
    spec = controller_spec(controller)
    adaptive = ", ".join(s.name for s in specs() if s.adapts)
    owner = gain_options().get("fl_model_scale", ("?", ""))[0]
    if getattr(args, "fl_model_scale", None) is not None and "fl_model_scale" not in spec.options:
        problems.append(f"--fl-model-scale scales the model of the {owner.upper()} controller (--controller {owner}); "
                        f"the {controller} controller has no such model")
    if getattr(args, "frozen", False) and not spec.adapts:
        problems.append(f"--frozen freezes the adaptation of the {adaptive} controllers; {controller} "
                        f"does not adapt")
    if args.arm_gamma and spec.set_gamma is None:
        problems.append(f"--arm-gamma sets the sliding-reference gain gamma of the "
                        f"{', '.join(s.name for s in specs() if s.set_gamma is not None)} controllers; controller "
                        f"{controller!r} has none")
    if args.gain and not spec.settable_names:
        problems.append(f"--gain changes gains of the {', '.join(s.name for s in specs() if s.settable_names)} "
                        f"controllers; controller {controller!r} has none to change here")
    if getattr(args, "k_c", None) is not None and getattr(args, "plant", "rigid") != "compliant":
        problems.append("--k-c is the stiffness of the compliant grasp: add --plant compliant")
    lyap = spec.lyapunov_spec if (getattr(args, "n_fit", None) is not None
                                  or getattr(args, "labels", None) is not None) else None
    fitted = [s.name.upper() for s in specs() if s.lyapunov is not None and getattr(s.lyapunov_spec, "fits", False)]
    if getattr(args, "n_fit", None) is not None and not getattr(lyap, "fits", False):
        problems.append(f"--n-fit sets the samples of the {' and '.join(fitted)}'s Theta* fit; the "
                        f"{controller.upper()} has no fuzzy systems")
    if getattr(args, "labels", None) is not None and "labels" not in {f for f in spec.settable_names}:
        labelled = " or ".join(s.name for s in specs() if "labels" in s.settable_names)
        problems.append(f"--labels: the {controller.upper()} has no fuzzy systems (use --controller {labelled})")
    return problems


def refuse_options_that_do_not_apply(args: argparse.Namespace) -> None:
    problems = options_that_do_not_apply(args)
    if problems:
        raise ConfigError("options that do not apply to this run:\n" + "\n".join(f"  - {p}" for p in problems))


def run_title(args: argparse.Namespace, defaults: dict) -> str:
    """A figure title that names the run: controller, alpha, plant, and every run-defining option not at its
    default (``defaults``: the command's parsed defaults), so figures of different runs never share a title."""
    skip = {"func", "command", "out", "plot", "json", "controller", "alpha", "plant", "backend", "region", "certify",
            "widen", "region_samples"}
    extra = []
    for key, value in vars(args).items():
        if key in skip or value == defaults.get(key) or value is None or value is False:
            continue
        name = "--" + key.replace("_", "-")
        if value is True:
            extra.append(name.lstrip("-"))
        elif isinstance(value, list):
            extra.append(", ".join(f"{name} {v}" for v in value))
        else:
            extra.append(f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}")
    head = f"{args.controller.upper()}, alpha = {args.alpha:g}, {getattr(args, 'plant', 'rigid')} grasp"
    return head + (f" ({'; '.join(extra)})" if extra else "")
