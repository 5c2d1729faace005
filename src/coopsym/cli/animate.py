"""``coopsym animate RUN.npz --out FILE.gif``: a saved run as an animation (:mod:`coopsym.report.animation`)."""
from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError, CoopsymError
from ..io import check_file_destination
from .common import load_run
from .values import positive_float

MAX_FRAMES = 10_000
"""The most frames an animation may have (a 30 s run at 15 fps has 450)."""


def add_parser(sub) -> None:
    p = sub.add_parser("animate", help="animate a saved run: arms, payload and the desired pose (GIF or MP4)",
                       description="Draw a run saved by 'coopsym simulate --out RUN.npz' (with its .json sidecar) "
                                   "as an animation: each arm a stick figure through its link frames, the payload "
                                   "(centre and grasp points), the desired payload pose ghosted. Planar systems in "
                                   "the plane, spatial ones in 3-D.")
    p.add_argument("run", metavar="RUN.npz", help="a saved run (RUN.npz and RUN.json side by side)")
    p.add_argument("--out", metavar="FILE.gif", required=True, help="the animation: .gif, or .mp4 (needs ffmpeg)")
    p.add_argument("--fps", type=positive_float, default=15.0, help="frames per second of the animation (default 15)")
    p.add_argument("--speed", type=positive_float, default=1.0,
                   help="play the run this many times faster than real time")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..report.animation import animate, scene
    from ..runs import setup_run
    from ..runs.config import config_from_dict

    check_file_destination(args.out, "--out", (".gif", ".mp4"))
    if not 0.1 <= args.fps <= 240:
        raise ConfigError(f"--fps: expected 0.1 to 240 frames per second, got {args.fps:g}")
    if not 1e-6 <= args.speed <= 1e6:
        raise ConfigError(f"--speed: expected a factor in [1e-6, 1e6], got {args.speed:g}")
    result = load_run(args.run, ("x", "x_d"))
    frames = (result.time[-1] - result.time[0]) * args.fps / args.speed + 1
    if frames > MAX_FRAMES:
        raise ConfigError(f"the animation would have {frames:.3g} frames, more than {MAX_FRAMES}: lower --fps or "
                          f"raise --speed")
    # A saved run records the configuration that made it: the system is set up again from it, here at the top.
    try:
        config = config_from_dict(result.meta.get("config"))
    except CoopsymError as err:
        raise ConfigError(f"{args.run}: its sidecar's meta.config: {err}") from None
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise ConfigError(f"{args.run}: its sidecar's meta.config is not a run configuration "
                          f"({type(err).__name__}: {str(err)[:160]})") from None
    setup = setup_run(config)
    _check_run_signals(args.run, result, setup.model)
    cfg = setup.config  # the title says what ran, not which file it was saved in
    title = (f"{cfg.controller.upper()}, alpha = {cfg.alpha:g}, {cfg.plant.grasp} grasp"
             + (f", {cfg.model}" if cfg.model else ""))
    sc = scene(setup.model, result, fps=args.fps, speed=args.speed, title=title)
    path = animate(sc, args.out, fps=args.fps)
    print(f"wrote {path} ({sc.frames} frames)", file=sys.stderr)
    return 0


def _check_run_signals(path: str, result, model) -> None:
    """The signals an animation draws, shaped as the run's system has them and finite: every problem at once."""
    import numpy as np

    n = result.time.size
    coords = model.description.payload.k0
    want = {f"q{i + 1}": dm.arm.dof for i, dm in enumerate(model.arms)}
    want.update({"x": coords, "x_d": coords})
    problems = []
    for name, width in want.items():
        arr = result.signals.get(name)
        if arr is None:
            problems.append(f"missing signal {name!r}")
        elif arr.ndim != 2 or arr.shape[0] != n or (width is not None and arr.shape[1] != width):
            problems.append(f"{name}: expected shape ({n}, {width if width is not None else 'k'}), got {arr.shape}")
        elif not np.all(np.isfinite(arr)):
            problems.append(f"{name}: holds NaN or inf")
    if problems:
        raise ConfigError(f"{path}: not a run of the system its sidecar names:\n"
                          + "\n".join(f"  - {p}" for p in problems))
