"""The CAC on the rigid closed chain (Sec. 4.3, Fig. 4.8-4.11), results on disk, the simulate CLI."""
import json
import os

import numpy as np
import pytest

from coopsym import ConfigError
from coopsym.cli import main
from coopsym.runs import make_config, compiled_loop, simulate
from coopsym.sim.results import SimResult


@pytest.fixture(scope="module")
def cac0():
    return simulate(make_config(alpha=0.0))


@pytest.fixture(scope="module")
def cac1():
    return simulate(make_config(alpha=1.0))


def test_cac_converges_without_disturbance(cac0):
    s = cac0.summary
    assert s["steps"] == 30000 and cac0.diverged is None
    # Fig. 4.8-4.9: position and internal-force errors go to (near) zero
    assert s["max_abs_position_error_last_5s"] < 1e-5          # m
    assert s["final_orientation_error"] < 1e-5                 # rad
    assert s["max_abs_force_error_last_5s"] < 1e-2             # N, against |f_d| = 10 N
    assert s["constraint_drift_max"] < 1e-9                    # rigid grasp held by the KKT solve
    # the internal force reaches f_d1 = -10 N along the line from end effector 1 to end effector 2
    f1 = cac0["f1"][-1, :2]
    psi = cac0["x"][-1, 2]
    assert f1 == pytest.approx(-10.0 * np.array([np.cos(psi), np.sin(psi)]), abs=1e-2)


def test_cac_does_not_converge_with_disturbance(cac0, cac1):
    # Fig. 4.10-4.11: with alpha = 1 neither error goes to zero
    s0, s1 = cac0.summary, cac1.summary
    assert s1["max_abs_position_error_last_5s"] > 100 * s0["max_abs_position_error_last_5s"]
    assert s1["max_abs_position_error_last_5s"] > 1e-4
    assert s1["max_abs_force_error_last_5s"] > 0.05
    assert np.abs(cac1["tau_d1"]).max() > 0.1 and np.abs(cac0["tau_d1"]).max() == 0.0


def test_adaptation_moves_the_estimate_and_freezing_keeps_it(cac0):
    phi = cac0["phi_hat1"][:, 0]
    assert phi[0] == 0.0 and phi[-1] > 1.0  # kg, from phi^(0) = 0 towards 11.2
    frozen = simulate(make_config(adapt=False, duration=2.0))
    assert np.all(frozen["phi_hat1"] == 0.0)


def test_laws_are_decentralized():
    loop = compiled_loop(make_config())
    for i, law in enumerate(loop.controller.laws):
        assert law.name_in() == ["q", "qd", "t", "state"]
        assert law.size1_in(0) == loop.plant.layout.dofs[i]


def test_effort_is_integral_of_squared_torque(cac0):
    tau = cac0["tau1"]
    assert cac0.summary["effort_per_joint"]["arm1"] == pytest.approx((tau**2).sum(axis=0) * 1e-3, rel=1e-12)
    assert cac0.summary["effort_total"] == pytest.approx(
        sum(sum(v) for v in cac0.summary["effort_per_joint"].values()))


def test_save_load_roundtrip(cac0, tmp_path):
    npz, side = cac0.save(tmp_path / "run.npz")
    assert sorted(os.listdir(tmp_path)) == ["run.json", "run.npz"]  # no temporary files left behind
    back = SimResult.load(npz)
    assert np.array_equal(back.time, cac0.time)
    assert set(back.signals) == set(cac0.signals)
    assert np.array_equal(back["f_err2"], cac0["f_err2"])
    meta = json.loads(side.read_text())["meta"]
    assert meta["plant"]["parameters"]["alpha"] == 0.0 and meta["controller"]["gains"][0]["gamma"] == 2.0
    assert "git" in meta and meta["coopsym"]
    (tmp_path / "run.json").unlink()
    with pytest.raises(ConfigError, match="side by side"):
        SimResult.load(npz)


def test_config_errors_list_every_problem():
    with pytest.raises(ConfigError) as exc:
        simulate(make_config("pid", grasp="soft", duration=-1.0))
    text = str(exc.value)
    assert "unknown 'pid'; valid: fl, cac, afc, hic, none" in text and "unknown 'soft'" in text and "duration" in text


def test_cli_simulate_json(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main(["simulate", "--controller", "cac", "--alpha", "0", "--duration", "2", "--out", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("final_position_error", "final_force_error", "max_abs_position_error_last_5s",
                "max_abs_force_error_last_5s", "effort_total", "effort_per_joint", "constraint_drift_max",
                "wall_time_s", "steps"):
        assert key in summary
    assert summary["steps"] == 2000 and out.exists() and out.with_suffix(".json").exists()


def test_cli_sanity_check_reports_energy_drift(capsys):
    assert main(["simulate", "--controller", "none", "--no-friction", "--duration", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["energy_drift_rel"] < 1e-9
