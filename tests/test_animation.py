"""Animations: the drawn arms end where the payload is grasped (a rigid run keeps them together), the GIF is
written for planar and spatial systems, and bad requests are refused."""
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from coopsym.cli import main
from coopsym.errors import ConfigError
from coopsym.report.animation import animate, scene
from coopsym.runs import make_config, setup_run, simulate, with_scenario

DATA = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data"


@pytest.fixture(scope="module")
def thesis_run():
    return simulate(make_config("cac", duration=2.0))


@pytest.fixture(scope="module")
def thesis_model():
    return setup_run(make_config("cac", duration=2.0)).model


def test_each_arm_ends_at_its_grasp_point(thesis_run, thesis_model):
    sc = scene(thesis_model, thesis_run, fps=10)
    assert sc.planar and sc.frames == 20
    for i, arm in enumerate(sc.arms):
        assert arm.shape == (sc.frames, 5, 3)  # base, three link frames, end effector
        # the rigid grasp holds to the constraint drift: the end effector is the payload's grasp point
        assert np.abs(arm[:, -1] - sc.payload[:, 1 + i]).max() < 1e-6
        assert np.allclose(arm[:, 0, :2], [(0.0, 0.0), (1.0, 0.0)][i])  # the bases of Sec. 3.5
    # the ghost is the desired pose: its centre is x_d
    idx = np.searchsorted(thesis_run.time, sc.time)
    assert np.allclose(sc.desired[:, 0, :2], thesis_run["x_d"][idx, :2])
    assert not np.allclose(sc.desired, sc.payload)  # the run starts off the desired pose


def test_gif_is_written_with_one_frame_per_sample(thesis_run, thesis_model, tmp_path):
    sc = scene(thesis_model, thesis_run, fps=5, speed=2.0)
    path = animate(sc, tmp_path / "run.gif", fps=5)
    with Image.open(path) as im:
        assert im.n_frames == sc.frames == 5
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # no temporary file left


def test_bad_requests_are_refused(thesis_run, thesis_model, tmp_path):
    model = thesis_model
    with pytest.raises(ConfigError, match="positive"):
        scene(model, thesis_run, fps=0)
    with pytest.raises(ConfigError, match=".gif or .mp4"):
        animate(scene(model, thesis_run, fps=2), tmp_path / "run.avi")
    assert list(tmp_path.iterdir()) == []


def test_cli_animate(thesis_run, tmp_path, capsys):
    thesis_run.save(tmp_path / "run.npz")
    assert main(["animate", str(tmp_path / "run.npz"), "--out", str(tmp_path / "a.gif"), "--fps", "4"]) == 0
    assert (tmp_path / "a.gif").stat().st_size > 1000 and "8 frames" in capsys.readouterr().err
    assert main(["animate", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "b.gif")]) == 2
    # the configuration read back from the sidecar is the run's own
    from coopsym.runs.config import config_from_dict
    from coopsym.sim.results import SimResult

    assert config_from_dict(SimResult.load(tmp_path / "run.npz").meta["config"]) == make_config("cac", duration=2.0)


@pytest.mark.slow
def test_two_ur5_animation_is_spatial(tmp_path):
    path = str(DATA / "two_ur5.toml")
    assert main(["simulate", "--model", path, "--duration", "0.5", "--out", str(tmp_path / "ur5.npz")]) == 0
    assert main(["animate", str(tmp_path / "ur5.npz"), "--out", str(tmp_path / "ur5.gif"), "--fps", "10"]) == 0
    from coopsym.sim.results import SimResult

    res = SimResult.load(tmp_path / "ur5.npz")
    sc = scene(setup_run(with_scenario(make_config("cac", model=path, duration=0.5))).model, res, fps=10)
    assert not sc.planar and len(sc.arms) == 2
    for i, arm in enumerate(sc.arms):
        assert np.abs(arm[:, -1] - sc.payload[:, 1 + i]).max() < 1e-6
    assert np.ptp(sc.payload[:, :, 2]) > 0 or np.abs(sc.payload[:, :, 2]).max() > 0  # really 3-D
    with Image.open(tmp_path / "ur5.gif") as im:
        assert im.n_frames == sc.frames
    json.loads((tmp_path / "ur5.json").read_text())
