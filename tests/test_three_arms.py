"""m = 3: three arms of the thesis's type hold one payload; the decentralized CAC still tracks and squeezes."""
import numpy as np
import pytest

from coopsym import runs as ex
from coopsym.models import thesis as th
from coopsym.symbolic.cooperative import derive_cooperative, internal_forces

GUESSES = [np.array(g) for g in th.THREE_ARM_IK_GUESS]


@pytest.fixture(scope="module")
def run():
    setup = ex.setup_run(ex.make_config(duration=10.0, model="three_arms"))
    X0 = ex.initial_state(setup)
    assert np.abs(np.array(setup.plant.constraint(X0))).max() < 1e-12  # IK unwound to the same psi, not psi + 2 pi
    res = ex.simulate(setup)
    assert res.meta["system"]["model"] == "three_arms" and len(res.meta["system"]["grasps"]) == 3
    return res


def test_three_arms_track_and_squeeze(run):
    s = run.summary
    assert run.diverged is None
    assert s["final_position_error"] < 1e-4 and s["final_orientation_error"] < 1e-4
    assert s["final_force_error"] < 0.05  # N, against |f_d| = 10 N on each arm
    assert s["constraint_drift_max"] < 1e-9
    f = np.stack([run[f"f{i}"][-1] for i in (1, 2, 3)])
    assert np.abs(f.sum(axis=0)).max() < 1e-9  # internal forces cancel (sum c_i = I)
    f_d = np.stack([run[f"f_d{i}"][-1] for i in (1, 2, 3)])
    assert np.abs(f_d.sum(axis=0)).max() < 1e-9  # the 120-degree radial squeezes cancel too


def test_internal_forces_use_the_three_way_split(run):
    F = np.stack([run[f"F_ce{i}"] for i in (1, 2, 3)], axis=1)
    np.testing.assert_allclose(internal_forces(F, np.full((3, 3), 1 / 3)), np.stack(
        [run[f"f{i}"] for i in (1, 2, 3)], axis=1), atol=1e-12)


def test_unreachable_grasp_names_the_arm():
    from coopsym import ModelError

    model = derive_cooperative(th.three_arm_system())
    with pytest.raises(ModelError, match="arm 3"):
        ex.ik_for_grasps(model, np.array([0.6, -0.5, 1.0]), GUESSES)
