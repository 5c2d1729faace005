"""Figures. They read results (reports, SimResults) and return the matplotlib Figure; they compute nothing."""
from __future__ import annotations

import re

import matplotlib.pyplot as plt  # the backend is the user's: the CLI alone chooses Agg (it only writes files)
import numpy as np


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


def simulation_figure(result, *, title: str | None = None):
    """Payload pose errors, internal-force errors and joint torques of a SimResult (Fig. 4.8-4.11 style)."""
    t = result.time
    m = sum(1 for k in result.signals if re.fullmatch(r"tau\d+", k))
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.0), sharex=True)
    err = result["x_err"]
    for j, (lab, unit) in enumerate((("x", "m"), ("y", "m"), ("psi", "rad"))):
        axes[0].plot(t, err[:, j], label=f"{lab} error [{unit}]")
    axes[0].set_ylabel("payload pose error\n[m, m, rad]")
    for i in range(m):
        f_err = result[f"f_err{i + 1}"]
        for j, lab in enumerate(("x", "y")):
            axes[1].plot(t, f_err[:, j], label=f"arm {i + 1}, f_{lab} error")
    axes[1].set_ylabel("internal force error [N]")
    for i in range(m):
        tau = result[f"tau{i + 1}"]
        for j in range(tau.shape[1]):
            axes[2].plot(t, tau[:, j], label=f"arm {i + 1}, joint {j + 1}")
    axes[2].set_ylabel("torque [N m]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=3, loc="upper right")
    cfg = result.meta["config"]
    alpha = result.meta["plant"]["parameters"].get("alpha", 0.0)
    fig.suptitle(title or f"{cfg['controller'].upper()}, alpha = {alpha:g}, {cfg['plant']['grasp']} grasp",
                 fontsize=10)
    fig.tight_layout()
    return fig


def lyapunov_figure(terms, *, title: str = ""):
    """V, the parts of its derivative and the neglected term eps_i along a run (Thm 4.3.1 / 6.4.1 / 7.4.1)."""
    t = terms.time
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.4), sharex=True)
    axes[0].semilogy(t, np.maximum(terms.V, 1e-300), label="V")
    axes[0].set_ylabel("V [J]")
    for name in terms.term_names:
        axes[1].plot(t, terms.terms[name], label=name, lw=1)
    axes[1].plot(t, terms.terms["Vdot_numeric"], "k--", lw=0.8, label="dV/dt (numerical)")
    axes[1].set_ylabel("dV/dt terms [W]")
    axes[1].set_yscale("symlog", linthresh=1e-4)
    for i in range(terms.m):
        axes[2].semilogy(t, np.maximum(np.linalg.norm(terms.terms[f"eps_arm{i + 1}"], axis=1), 1e-300), lw=1,
                         label=f"|eps_{i + 1}|")
    axes[2].set_ylabel("neglected term |eps_i| [N m]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    fig.suptitle(title or "Lyapunov function and its derivative terms", fontsize=10)
    fig.tight_layout()
    return fig
