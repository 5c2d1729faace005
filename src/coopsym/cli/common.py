"""What several commands share: the arm a MODEL argument names, a saved run read back, a run's output files
checked before the run, figures saved, ``START:STOP:STEP`` ranges and ``NAME=VALUE`` gains parsed. No command
module imports another, nor :mod:`coopsym.cli.parser`."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import ConfigError, CoopsymError
from ..io import atomic_write, check_file_destination

BUILTIN_MODELS = ("thesis",)
MAX_RANGE = 10_000
"""The most values a START:STOP:STEP range may hold."""


def load_model(spec: str, args: argparse.Namespace | None = None):
    from ..models import thesis
    from ..models.files import load_arm

    links = {k: getattr(args, k) for k in ("base_link", "tip_link") if getattr(args, k, None)}
    if links and not spec.lower().endswith(".urdf"):
        raise ConfigError(f"--{' and --'.join(k.replace('_', '-') for k in links)} choose the chain of a .urdf "
                          f"robot; {spec!r} is not one")
    if spec == "thesis":
        return thesis.thesis_arm(1)
    if spec.lower().endswith(".urdf"):  # untrusted XML: hardened parser, names sanitized, chain chosen automatically
        from ..models.urdf import load_urdf

        return load_urdf(spec, **links)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_arm(spec)
    raise CoopsymError(f"unknown model {spec!r}: expected one of {', '.join(BUILTIN_MODELS)} or a path to a "
                       f".toml or .urdf model file")


def save_figure(fig, path: Path) -> None:
    """Save atomically (:func:`coopsym.io.atomic_write`) and close the figure; a PNG without metadata (the same
    bytes each time, :data:`coopsym.report.figures.PNG_METADATA`)."""
    import matplotlib.pyplot as plt

    from ..report.figures import PNG_METADATA

    png = {"metadata": PNG_METADATA} if Path(path).suffix.lower() == ".png" else {}
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, **png))
    finally:
        plt.close(fig)


def check_run_destination(out: str, *, force: bool) -> None:
    """``--out RUN.npz`` names the two files written: RUN.npz and its sidecar RUN.json. Refused before the run: another
    suffix (``--out mine.json`` would write mine.npz and replace mine.json), and an existing file that coopsym did
    not write, unless ``force``."""
    from ..sim.run_file import written_by_coopsym

    path = Path(out)
    if path.suffix.lower() not in (".npz", ""):
        raise ConfigError(f"--out {out}: names the run file, RUN.npz (its sidecar RUN.json is written beside it); got "
                          f"the extension {path.suffix!r}: give e.g. --out {path.with_suffix('.npz')}")
    npz = path.with_suffix(".npz")
    for target, what in ((npz, "--out"), (npz.with_suffix(".json"), "--out's sidecar")):
        check_file_destination(target, what)
        if target.exists() and not force and not written_by_coopsym(target):
            raise ConfigError(f"{what} {target}: exists and is not a run file coopsym wrote; it is not replaced "
                              f"(choose another --out, or add --force to replace it)")


def parse_range(text: str, option: str = "--alpha") -> list[float]:
    """'0:2.5:0.1' -> [0, 0.1, ..., 2.5]; '0,1,2' -> [0, 1, 2]."""

    try:
        if ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (a, b, step)) or step <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / step))
            if n + 1 > MAX_RANGE:
                raise ConfigError(f"{option} {text}: {n + 1:.4g} values; at most {MAX_RANGE} (a run each): raise "
                                  f"the step")
            return [round(a + k * step, 12) for k in range(n + 1)]
        values = [float(v) for v in text.split(",")]
        if not all(math.isfinite(v) for v in values):
            raise ValueError
        return values
    except ValueError:
        raise ConfigError(f"{option}: expected START:STOP:STEP (e.g. 0:2.5:0.1) or a comma list of finite numbers, "
                          f"got {text!r}") from None


def split_assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise ConfigError(f"--gain {text!r}: expected NAME=VALUE, e.g. K_s=30,30,5")
    name, value = text.split("=", 1)
    return name.strip(), value.strip()


def load_run(path: str, required: tuple[str, ...] = ()):
    """A run saved by ``simulate --out``, through the guarded reader (:mod:`coopsym.sim.run_file`); a file that is
    not one (damaged, truncated, another program's, a FIFO or a device) is a ConfigError naming it."""
    from ..sim.results import SimResult

    return SimResult.load(path, required=required)


def parsed_defaults(add_parser, command: str) -> dict:
    """The options' values when ``coopsym COMMAND`` is given none (``add_parser``: the command module's), e.g. for
    :func:`coopsym.cli.options.run_title`, without building the whole parser."""
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    return vars(parser.parse_args([command]))
