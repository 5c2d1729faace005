"""Animations of a run: the arms as stick figures through their link frames, the payload (its centre joined to
the grasp points), and the desired payload pose ghosted. Planar systems are drawn in the plane, spatial ones in
3-D (matplotlib's mplot3d).

:func:`scene` evaluates the model's generated functions (link frames, grasp points) on the run's samples, once,
into a :class:`Scene` of plain arrays; :func:`animate` only draws it, frame by frame, into a GIF (Pillow) or an
MP4 (ffmpeg, when installed), written to a temporary file beside the target and renamed.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation as mpl_animation

from ..codegen import numeric
from ..errors import ConfigError
from ..io import atomic_write, check_file_destination
from ..symbolic.payload import grasp_points_function

FORMATS = (".gif", ".mp4")


@dataclass(frozen=True)
class Scene:
    """What an animation draws, per frame (F frames).

    ``time``: (F,) [s]; ``arms``: one (F, n_i + 2, 3) array per arm, the base, every link frame's origin and the
    end effector [m]; ``payload``, ``desired``: (F, 1 + m, 3), the payload's centre then its grasp points, at the
    actual and at the desired pose [m]; ``planar``: draw in the x-y plane; ``title``.
    """

    time: np.ndarray
    arms: tuple[np.ndarray, ...]
    payload: np.ndarray
    desired: np.ndarray
    planar: bool
    title: str = ""

    @property
    def frames(self) -> int:
        return int(self.time.size)


def scene(model, result, *, fps: float = 15.0, speed: float = 1.0, title: str = "") -> Scene:
    """The drawing of ``result`` (a SimResult of the cooperative system ``model``), sampled at ``fps`` frames
    per second of animation, the run played ``speed`` times faster than real time."""
    if not (fps > 0 and speed > 0 and np.isfinite(fps) and np.isfinite(speed)):
        raise ConfigError(f"animation: fps and speed must be positive numbers, got fps={fps!r}, speed={speed!r}")
    t = np.asarray(result.time, float)
    if t.size == 0:
        raise ConfigError("animation: the run has no samples")
    wanted = np.arange(t[0], t[-1] + 1e-12, speed / fps)
    idx = np.unique(np.clip(np.searchsorted(t, wanted), 0, t.size - 1))
    kind = model.description.payload.kind
    arms = []
    for i, dm in enumerate(model.arms):
        q = np.asarray(result[f"q{i + 1}"], float)[idx]
        frames = numeric(dm.arm.function("link_frames"), backend="vm").batch(q)
        frames = frames if isinstance(frames, tuple) else (frames,)
        ee = numeric(dm.arm.function("fk"), backend="vm").batch(q)[0]
        base = np.broadcast_to(np.asarray(dm.arm.description.base.xyz, float), (idx.size, 3))
        arms.append(np.stack([base, *[T[:, :3, 3] for T in frames], ee[:, :3, 3]], axis=1))
    points = numeric(grasp_points_function(model.description.grasps, kind), backend="vm")

    def outline(pose: np.ndarray) -> np.ndarray:
        centre = pose[:, :3] if kind == "spatial" else np.column_stack([pose[:, :2], np.zeros(len(pose))])
        grasp = np.swapaxes(points.batch(pose), 1, 2)  # (F, m, 3)
        return np.concatenate([centre[:, None, :], grasp], axis=1)

    return Scene(t[idx], tuple(arms), outline(np.asarray(result["x"], float)[idx]),
                 outline(np.asarray(result["x_d"], float)[idx]), kind != "spatial", title)


def _limits(sc: Scene) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([a.reshape(-1, 3) for a in sc.arms] + [sc.payload.reshape(-1, 3),
                                                                sc.desired.reshape(-1, 3)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.05) * 1.1
    return centre - half, centre + half


def figure(sc: Scene):
    """The figure and a function ``draw(k)`` that shows frame k (returns the artists it changed)."""
    fig = plt.figure(figsize=(6.0, 5.0))
    lo, hi = _limits(sc)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if sc.planar:
        ax = fig.add_subplot(111)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        dims = 2
    else:
        ax = fig.add_subplot(111, projection="3d")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_zlabel("z [m]")
        dims = 3
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    arm_lines = [ax.plot(*([[]] * dims), "-o", color=colours[i % len(colours)], lw=3, ms=4,
                         label=f"arm {i + 1}")[0] for i in range(len(sc.arms))]
    ghost = ax.plot(*([[]] * dims), "--", color="grey", lw=2, alpha=0.5, label="desired payload pose")[0]
    body = ax.plot(*([[]] * dims), "-", color="tab:green", lw=5, label="payload")[0]
    path = ax.plot(*(sc.desired[:, 0, :dims].T), ":", color="grey", lw=1, alpha=0.6)[0]
    clock = ax.text2D(0.02, 0.95, "", transform=ax.transAxes) if not sc.planar else \
        ax.text(0.02, 0.95, "", transform=ax.transAxes)
    ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(sc.title, fontsize=9)

    def star(shape: np.ndarray) -> np.ndarray:  # centre -> each grasp point, and the grasp points joined
        c, g = shape[0], shape[1:]
        return np.vstack([np.vstack([c, p]) for p in g] + [g, g[:1]])

    def put(line, xyz: np.ndarray) -> None:
        line.set_data(xyz[:, 0], xyz[:, 1])
        if dims == 3:
            line.set_3d_properties(xyz[:, 2])

    def draw(k: int):
        for line, pts in zip(arm_lines, sc.arms):
            put(line, pts[k])
        put(body, star(sc.payload[k]))
        put(ghost, star(sc.desired[k]))
        clock.set_text(f"t = {sc.time[k]:.2f} s")
        return [*arm_lines, body, ghost, clock, path]

    return fig, draw


def animate(sc: Scene, path: str | os.PathLike, *, fps: float = 15.0, dpi: int = 72) -> Path:
    """Write ``sc`` to ``path`` (.gif or .mp4), atomically; returns the path."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ConfigError(f"{path}: an animation is written as {' or '.join(FORMATS)}, got {path.suffix or 'no suffix'!r}")
    if path.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(f"{path}: MP4 needs ffmpeg, which is not installed; write a .gif instead")
    check_file_destination(path, "animation")
    fig, draw = figure(sc)
    writer = mpl_animation.PillowWriter(fps=fps) if path.suffix.lower() == ".gif" else \
        mpl_animation.FFMpegWriter(fps=fps)
    def save(tmp) -> None:  # each frame drawn once, by the writer's grab (FuncAnimation.save drew it twice)
        with writer.saving(fig, tmp, dpi):
            for k in range(sc.frames):
                draw(k)
                writer.grab_frame()

    try:
        atomic_write(path, save)
    finally:
        plt.close(fig)
    return path
