"""Figures. They read results (reports, SimResults) and return the matplotlib Figure; they compute nothing."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: reports are written to files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def thesis_configuration_figure(config: dict):
    """The two arms and the payload at the initial pose, with the desired path of the payload's centre
    (Sec. 3.5; the arms drawn from the audit's ``initial_configuration``)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    for arm, colour in (("arm1", "tab:blue"), ("arm2", "tab:orange")):
        pts = np.array(config[arm]["points"])
        q = ", ".join(f"{v:.3f}" for v in config[arm]["q"])
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=colour, lw=3, ms=5, label=f"{arm}: q = ({q}) rad")
        ax.plot(*pts[0], "ks", ms=9)
    bar = np.array(config["payload"])
    ax.plot(bar[:, 0], bar[:, 1], "-", color="tab:green", lw=6, solid_capstyle="butt", label="payload (d = 0.24 m)")
    path = np.array(config["desired_path"])
    ax.plot(path[:, 0], path[:, 1], "--", color="grey", lw=1, label="desired path of the centre, 0-30 s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Initial configuration from the printed IK (Sec. 3.5)", fontsize=9)
    fig.tight_layout()
    return fig
