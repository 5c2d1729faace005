"""A run set up once (coopsym.runs): the run-time plant parameters' one declaration, the setup's memo, and the
defects the redesign fixed (each test fails on the code before it)."""
from __future__ import annotations

import inspect
from importlib.resources import files
from types import SimpleNamespace

import numpy as np
import pytest

from coopsym.errors import ConfigError
from coopsym.lyapunov import check_gain_condition
from coopsym.models import thesis as th
from coopsym.thesis.report import _metrics
from coopsym.runs import THESIS_TRAJECTORY, make_config, disturbance_for, setup_run
from coopsym.runs import setup as run_setup
from coopsym.runs.simulate import desired_poses
from coopsym.symbolic.closed_chain import PLANT_PARAMETERS, ClosedChainPlant, PlantParameter, build_plant
from coopsym.symbolic.cooperative import derive_cooperative
from coopsym.symbolic.ik import solve_ik
from coopsym.symbolic.lagrange import derive_arm
from coopsym.symbolic.parameters import parameter_role

SYSTEM_FILE = files("coopsym.models") / "data" / "thesis_system.toml"


@pytest.fixture(scope="module")
def thesis_model():
    return derive_cooperative(th.thesis_system())


def test_a_new_run_time_parameter_is_one_declaration(thesis_model):
    """A scale on the rotor inertias (the transmission column I_col): declared once, with the role it scales; the
    plant applies it, the parameter vector knows it, and at its default the plant is the nominal one."""
    rotor = PlantParameter("rotor_inertia_scale", "1", "every rotor's inertia", 1.0, lower=0.0, strict=True,
                           arm_roles=("rotor",))
    plain = build_plant(thesis_model)
    extended = build_plant(thesis_model, parameters=PLANT_PARAMETERS + (rotor,))
    X = np.zeros(plain.layout.size)
    X[plain.layout.qd_slices[0]] = (0.0, 1.0, 0.0)  # only q2 moves: the column spins with it
    T_nominal = float(plain.energy(X, plain.parameter_vector())[0])
    assert float(extended.energy(X, extended.parameter_vector())[0]) == T_nominal
    T_heavy = float(extended.energy(X, extended.parameter_vector({"rotor_inertia_scale": 2.0}))[0])
    # T gains 1/2 I_col qd2^2 once more (I_col = 0.57 kg m^2, Table 3.2)
    assert T_heavy - T_nominal == pytest.approx(0.5 * th.ARM["I_col"], rel=1e-12)
    assert rotor.problem(0.0) == "rotor_inertia_scale: must be a finite factor > 0, got 0.0"
    with pytest.raises(Exception, match="unknown run-time plant parameter"):
        plain.parameter_vector({"rotor_inertia_scale": 2.0})


def test_parameter_roles_are_data_on_the_parameter_set(thesis_model):
    params = thesis_model.arms[0].arm.params
    roles = dict(zip(params.names, params.roles))
    assert roles["link2.mass"] == "mass" and roles["link2.izz"] == "inertia"
    assert roles["column.inertia"] == "rotor" and roles["q1.viscous"] == "friction"
    assert roles["link2.com_x"] == "geometry" and parameter_role("j2.origin_x") == "geometry"


def test_configuration_checks_read_the_declaration():
    problems = make_config(alpha=float("nan"), link_inertia_scale=-1.0, disturbance_omega=float("inf")).problems()
    assert problems == ["alpha: must be a finite factor, got nan",
                        "link_inertia_scale: must be a finite factor > 0, got -1.0",
                        "disturbance_omega: must be finite [rad/s] or None (the model's), got inf"]


def test_setup_is_memoized_and_shares_the_loop_across_run_time_parameters():
    a = setup_run(make_config(duration=0.1))
    b = setup_run(make_config(duration=0.1, alpha=1.0, payload_mass_scale=2.0))
    assert a.loop is b.loop and a.model is b.model and a.trajectory is b.trajectory
    assert b.config.alpha == 1.0 and b.parameter_vector()[:2].tolist() == [1.0, 2.0]


def test_a_system_file_is_read_once(monkeypatch):
    calls = []
    real = run_setup.load_system_and_scenario
    monkeypatch.setattr(run_setup, "_SYSTEMS", {})
    monkeypatch.setattr(run_setup, "load_system_and_scenario", lambda p: calls.append(p) or real(p))
    for _ in range(3):
        desc, scenario = run_setup.resolve_system(str(SYSTEM_FILE))
    assert len(calls) == 1 and scenario is None and len(desc.arms) == 2


def test_desired_poses_are_the_trajectory_at_every_sample():
    t = np.arange(3001) * 1e-2
    np.testing.assert_allclose(desired_poses(THESIS_TRAJECTORY, t), [THESIS_TRAJECTORY(x) for x in t], rtol=1e-15,
                               atol=1e-15)
    np.testing.assert_allclose(desired_poses(THESIS_TRAJECTORY, t), [th.desired_payload_pose(x) for x in t],
                               rtol=1e-15, atol=1e-15)


def test_disturbance_for_refuses_an_alpha_it_cannot_apply():
    six = SimpleNamespace(m=2, arms=[SimpleNamespace(dof=6), SimpleNamespace(dof=6)])
    assert disturbance_for(six, alpha=0.0) is None
    with pytest.raises(ConfigError, match="3-joint arms only.*\\[6, 6\\]"):
        disturbance_for(six, alpha=1.0)
    three = SimpleNamespace(m=3, arms=[SimpleNamespace(dof=3)] * 3)
    assert disturbance_for(three).signs == (1.0, -1.0, 1.0)


def test_report_metrics_use_the_runs_own_sample_time():
    """10 s at dt = 0.5 ms (20000 samples) is shorter than 15 s: the final errors judge it."""
    assert _metrics({"steps": 20000, "dt": 5e-4})[2] == "final"
    assert _metrics({"steps": 20000, "dt": 1e-3})[2] == "max over the last 5 s"


def test_dead_plant_members_and_options_are_gone():
    fields = {f for f in ClosedChainPlant.__dataclass_fields__}
    assert not {"payload_views", "_cache"} & fields
    assert not hasattr(ClosedChainPlant, "parameter_names")
    assert "c_dot" not in inspect.signature(check_gain_condition).parameters


def test_ik_does_not_write_into_the_model():
    arm = derive_arm(th.thesis_arm(1))
    solve_ik(arm, th.end_effector_pose(th.INITIAL_PAYLOAD_POSE, 1), q0=np.array([1.0, 2.0, 0.0]))
    assert "ik" not in arm._cache


def test_the_configuration_says_what_it_holds():
    """The controller is the type of its gains; plant and run options and run-time parameters are apart."""
    from coopsym.control.hic import HICGains
    from coopsym.runs import FLGains, NoController, PlantOptions, RunOptions, make_config, with_options

    cfg = make_config("hic", duration=5.0, grasp="compliant", k_c=200.0, alpha=1.0)
    assert isinstance(cfg.gains, HICGains) and cfg.controller == "hic"
    assert cfg.plant == PlantOptions(grasp="compliant", k_c=200.0) and cfg.run == RunOptions(duration=5.0)
    assert cfg.parameters == (("alpha", 1.0),) and cfg.alpha == 1.0 and cfg.parameter("friction_scale") == 1.0
    assert make_config(alpha=0.0) == make_config()  # a parameter at its default is the default
    assert make_config("fl", fl_model_scale=1.01).gains == FLGains(model_scale=1.01)
    assert make_config("none").gains == NoController()
    assert with_options(cfg, alpha=2.0).alpha == 2.0 and with_options(cfg, alpha=2.0).structural() == cfg.structural()
    with pytest.raises(ConfigError, match="unknown option.*'plant_mass'"):
        make_config(plant_mass=2.0)
    assert cfg.to_dict()["plant"]["grasp"] == "compliant" and cfg.to_dict()["parameters"] == {"alpha": 1.0}


def test_table_3_2_has_one_source_the_arm_file():
    """ARM (the thesis's symbols) is read from the shipped arm file, and holds Table 3.2 as printed."""
    assert th.ARM == {"I1": 1.1, "I2": 0.3, "I3": 0.01, "m1*": 30.0, "m2*": 15.0, "m3*": 5.0, "I_col": 0.57,
                      "l1": 0.425, "l2": 0.375, "r2": 0.165, "VV": 1.2, "VS": 0.01}
    assert th.thesis_arm(2).base.xyz == (1.0, 0.0, 0.0) and th.thesis_arm(2).links == th.thesis_arm(1).links
    # the trajectory (4.26) and the disturbance (3.16)-(3.17) live there too
    assert th.desired_payload_pose(0.0) == pytest.approx([0.7, 0.5 / 3 ** 0.5 - 0.2 + 0.2 / 3 ** 0.5, np.pi / 3])
    assert THESIS_TRAJECTORY.components == th.TRAJECTORY and th.DISTURBANCE.omega == 10.0
