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
    assert "unknown key(s) colour" in text
    assert "payload.mass: must be a finite number > 0" in text
    assert "system.arms[0]: missing 'grasp' table" in text
    assert "system.arms[1]" in text and "does not exist" in text
    assert main(["check", str(bad)]) == 2


def test_simulate_a_system_file(capsys):
    from coopsym.experiments import SimulationConfig, simulate

    result = simulate(SimulationConfig(model=str(DATA / "thesis_system.toml"), duration=5.0))
    assert result.summary["final_position_error"] < 1e-3 and result.summary["constraint_drift_max"] < 1e-9
    assert main(["simulate", "--model", str(DATA / "thesis_system.toml"), "--duration", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 1000
