"""``coopsym linearize``: one sample of the compiled closed loop linearized (python-control), its modes, and
optionally gains designed for a dominant pole (:mod:`coopsym.linear`)."""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from ..control.registry import DEFAULT_CONTROLLER
from .common import save_figure, split_assignment
from .options import controller_argument, controller_help


def add_parser(sub) -> None:
    p = sub.add_parser("linearize", help="the closed loop linearized: poles, damping, responses (python-control)",
                       description="Linearize one sample of the compiled closed loop (plant + controller) about the "
                                   "state its run reached (--at end) or rest on the final desired pose (--at rest) "
                                   "into a discrete control.StateSpace with the joint-torque disturbances as inputs "
                                   "and the pose and internal-force errors as outputs; print its modes (poles as "
                                   "s = ln z / dt, damping, time constant; physical, constraint (Baumgarte) or "
                                   "adaptation). --design-pole first scales the gains so the dominant pole sits "
                                   "there (gamma, K_s x k, K_i x k^2).")
    p.add_argument("--controller", type=controller_argument(), default=DEFAULT_CONTROLLER, metavar="NAME",
                   help=controller_help())
    p.add_argument("--model", metavar="SYSTEM.toml", help="a cooperative-system file instead of the thesis's system")
    p.add_argument("--alpha", type=float, default=0.0, help="disturbance amplitude of the run (default 0)")
    p.add_argument("--duration", type=float, default=30.0, help="the run's length [s]; --at end linearizes there")
    p.add_argument("--at", choices=("end", "rest"), default="end", help="operating point (default end)")
    p.add_argument("--adaptation", choices=("held", "running"), help="adapted parameters as constants or as states "
                                                                     "(default: running for the CAC, held otherwise)")
    p.add_argument("--gain", action="append", metavar="NAME=VALUE", help="change a gain, as for simulate")
    p.add_argument("--design-pole", type=float, metavar="P", help="design: scale the gains so the dominant physical "
                                                                  "pole's real part is P [1/s] (< 0)")
    p.add_argument("--plot", metavar="FIG.png", help="step and frequency responses, disturbance -> errors")
    p.add_argument("--json", action="store_true", help="print poles, shapes and signal names as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..linear.closed_loop import linearize
    from ..linear.design import design_gains
    from ..linear.responses import responses
    from ..runs import make_config, setup_run, with_gains, with_scenario

    config = with_scenario(make_config(args.controller, alpha=args.alpha, duration=args.duration, model=args.model))
    if args.gain:
        config = with_gains(config, dict(split_assignment(a) for a in args.gain))
    design = None
    if args.design_pole is not None:
        design = design_gains(config, dominant=args.design_pole)
        config = dataclasses.replace(config, gains=design.gains)
    hold = {"held": True, "running": False, None: None}[args.adaptation]
    lin = linearize(setup_run(config), at=args.at, hold_adaptation=hold)
    sys_ = lin.to_statespace()
    out = {"controller": config.controller, "at": args.at, "time_s": lin.time, "dt_s": lin.dt,
           "adaptation_held": lin.adaptation_held, "shapes": lin.shapes(),
           "states": list(lin.states), "inputs": list(lin.inputs), "outputs": list(lin.outputs),
           "poles": [m.to_dict() for m in lin.modes()], "dominant": lin.dominant().to_dict(),
           "gains": dataclasses.asdict(config.gains)}
    if design is not None:
        out["design"] = {"dominant_target": design.target, "k": design.k,
                         "dominant_reached": [design.dominant.real, design.dominant.imag]}
    if args.plot:
        from ..report.figures import linear_response_figure

        save_figure(linear_response_figure(responses(lin), title=f"{config.controller.upper()} linearized at "
                                                                  f"{args.at} (t = {lin.time:g} s)"), Path(args.plot))
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{config.controller.upper()} closed loop linearized at {args.at} (t = {lin.time:g} s, dt = {lin.dt:g} s): "
          f"{sys_.nstates} states, {sys_.ninputs} inputs (joint-torque disturbances), {sys_.noutputs} outputs "
          f"(pose and internal-force errors); adaptation {'held' if lin.adaptation_held else 'running'}")
    if design is not None:
        print(f"gains designed for a dominant pole at {design.target:g} 1/s (k = {design.k:.4g}; at rest it is at "
              f"{design.dominant.real:.4g} {design.dominant.imag:+.4g}j 1/s): " + _gains_text(design.gains))
    print(f"{'s [1/s]':>24s}  {'damping':>8s}  {'tau [s]':>9s}  kind")
    for m in lin.modes():
        print(mode_line(m))
    return 0


def mode_line(m) -> str:
    """One row of ``linearize``'s table; a mode at s = 0 (an integrator, e.g. an adapted parameter) has no damping
    ratio and does not decay: '-' and 'no decay', not nan and inf."""
    damping = f"{m.damping:8.3f}" if math.isfinite(m.damping) else f"{'-':>8s}"
    tau = f"{m.time_constant:9.4g}" if math.isfinite(m.time_constant) else "no decay"
    return f"{m.s.real:11.4g} {m.s.imag:+11.4g}j  {damping}  {tau:>9s}  {m.kind}"


def _gains_text(gains) -> str:
    parts = []
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if isinstance(v, (tuple, list)) and all(isinstance(x, (int, float)) for x in v):
            parts.append(f"{f.name} = ({', '.join(f'{x:.4g}' for x in v)})")
        elif isinstance(v, float):
            parts.append(f"{f.name} = {v:.4g}")
    return ", ".join(parts)
