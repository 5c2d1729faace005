"""Cooperative-system model files: the shipped thesis system equals the Python one; errors are collected."""
import json
from pathlib import Path

import pytest

from coopsym import ModelError
from coopsym.cli import main
from coopsym.models import thesis as th
from coopsym.models.system_file import load_system

DATA = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data"


def test_thesis_system_file_matches_the_python_description():
    desc = load_system(DATA / "thesis_system.toml")
    ref = th.thesis_system()
    assert [a.base for a in desc.arms] == [a.base for a in ref.arms]
    assert [a.links for a in desc.arms] == [a.links for a in ref.arms]
    for g, h in zip(desc.grasps, ref.grasps):
        assert (g.offset_x, g.offset_y) == pytest.approx((h.offset_x, h.offset_y))
        assert g.angle == pytest.approx(h.angle)
    assert desc.payload.mass == ref.payload.mass and desc.payload.inertia == pytest.approx(ref.payload.inertia)


def test_check_system_file_cli(capsys):
    assert main(["check", str(DATA / "thesis_system.toml"), "--json", "--samples", "3"]) == 0
    ids = {c["id"] for c in json.loads(capsys.readouterr().out)["checks"]}
    assert {"arm1.skew", "arm2.skew", "coop.skew", "coop.jacobian_chain"} <= ids


def test_problems_are_reported_together(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f"""
[system]
colour = "red"
[system.payload]
mass = -1.0
inertia = 0.05
[[system.arms]]
model = "{DATA / 'thesis_arm.toml'}"
[[system.arms]]
model = "missing.toml"
grasp = {{ offset = [0.1, 0.0] }}
""")
    with pytest.raises(ModelError) as exc:
        load_system(bad)
    text = str(exc.value)
    assert "system: unknown key 'colour'" in text
    assert "system.arms[0]: missing required key 'grasp'" in text
    assert "system.arms[1]" in text and "does not exist" in text
    assert main(["check", str(bad)]) == 2


def test_simulate_a_system_file(capsys):
    from coopsym.runs import make_config, simulate

    result = simulate(make_config(model=str(DATA / "thesis_system.toml"), duration=5.0))
    assert result.summary["final_position_error"] < 1e-3 and result.summary["constraint_drift_max"] < 1e-9
    assert main(["simulate", "--model", str(DATA / "thesis_system.toml"), "--duration", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 1000


def _with_scenario(tmp_path, scenario: str) -> Path:
    """The thesis system file (its arm paths made absolute) with a [system.scenario] appended."""
    text = (DATA / "thesis_system.toml").read_text().replace('model = "', f'model = "{DATA}/')
    path = tmp_path / "scenario_system.toml"
    path.write_text(text + "\n" + scenario)
    return path


def test_scenario_sets_trajectory_start_and_gains(tmp_path):
    """A scenario's trajectory is what the run tracks (x_d in the result), its initial pose where the payload
    starts, and its CAC gains what the controller uses."""
    import numpy as np

    from coopsym.runs import make_config, simulate, with_scenario

    path = _with_scenario(tmp_path, """
[system.scenario]
trajectory = [[0.55, -0.15, 2.0, 0.1, 1.0], [0.1, -0.1, 2.0, 0.05, 1.0], [1.0, 0.0, 1.0, 0.0, 1.0]]
initial_pose = [0.5, 0.05, 1.0]
cac = { K_s = [25.0, 25.0, 6.0] }
""")
    config = with_scenario(make_config(duration=2.0, model=str(path)))
    assert config.gains.K_s == (25.0, 25.0, 6.0) and config.gains.gamma == 2.0  # the rest stays the thesis's
    assert with_scenario(make_config("hic", model=str(path))).gains.cac.K_s == (25.0, 25.0, 6.0)
    res = simulate(config)
    np.testing.assert_allclose(res["x"][0], [0.5, 0.05, 1.0], atol=1e-9)
    t = res.time
    expected = np.stack([0.55 - 0.15 * np.exp(-t / 2) + 0.1 * np.exp(-t), 0.1 - 0.1 * np.exp(-t / 2)
                         + 0.05 * np.exp(-t), np.ones_like(t)], axis=1)
    np.testing.assert_allclose(res["x_d"], expected, atol=1e-12)
    assert res.summary["final_position_error"] < 0.01  # it tracks the scenario's trajectory, not the thesis's
    assert list(res.meta["controller"]["gains"][0]["K_s"]) == [25.0, 25.0, 6.0]


def test_scenario_problems_are_reported_together(tmp_path):
    from coopsym.models.system_file import load_scenario

    path = _with_scenario(tmp_path, """
[system.scenario]
trajectory = [[0.5, 0.0, -1.0, 0.0, 1.0], [0.1, 0.0, 1.0]]
initial_pose = [0.5, 0.1]
ik_guess = [0.1, 0.2]
speed = 3
cac = { K_s = [1, 2, 3], stiffness = 4 }
""")
    with pytest.raises(ModelError) as err:
        load_scenario(path)
    text = str(err.value)
    for needle in ("system.scenario.trajectory: expected 3 rows", "speed", "initial_pose: expected 3",
                   "ik_guess", "stiffness"):
        assert needle in text, needle


def test_two_ur5_system_file_simulates_and_checks_its_lyapunov_function(capsys, tmp_path):
    """The spatial system file carries its scenario: simulate and lyapunov --model run it (CAC, 1 s; one
    compiled loop serves both commands); the HIC's Lyapunov analysis refuses its per-joint fuzzy systems."""
    path = str(DATA / "two_ur5.toml")
    assert main(["simulate", "--model", path, "--duration", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["constraint_drift_max"] < 1e-9
    assert summary["final_position_error"] < 0.01 and "final_moment_error" in summary
    assert main(["lyapunov", "--model", path, "--duration", "1", "--out", str(tmp_path), "--json"]) == 0
    checks = {c["id"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    for cid in ("lyap.internal_force_terms_cancel", "lyap.adaptation_terms_vanish", "lyap.skew_along_trajectory",
                "lyap.gain_condition"):
        assert checks[cid]["passed"], checks[cid]
    assert main(["lyapunov", "--controller", "hic", "--model", path, "--duration", "1", "--out",
                 str(tmp_path)]) != 0
    assert "per_joint" in capsys.readouterr().err
