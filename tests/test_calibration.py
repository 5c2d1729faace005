"""The calibration (issue 16): the search recovers a known setup from the efforts it made, and refuses bad targets."""
from __future__ import annotations

import dataclasses

import pytest

from coopsym import ConfigError
from coopsym.thesis.calibration import Setup, Targets, calibrate, load_targets, targets_from_setup, write_calibration
from coopsym.thesis.report import THESIS_EFFORT


def test_thesis_targets_are_tables_6_1_and_7_1():
    t = load_targets()
    assert t.fit == "cac" and set(t.values) == {"cac", "afc", "hic"}
    for c in ("cac", "afc", "hic"):
        for k in ("arm1", "arm2", "arm1_total", "arm2_total", "total"):
            assert t.values[c][k] == pytest.approx(THESIS_EFFORT[c][k])


def test_bad_targets_list_every_problem(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text('[cac]\narm1 = [1.0, 2.0]\narm2 = [1, 2, -3]\narm1_total = 1\narm2_total = 1\ntotal = 1\n'
                 '[search]\nfd_frames = ["diagonal"]\nfit = "cac"\n')
    with pytest.raises(ConfigError) as err:
        load_targets(p)
    text = str(err.value)
    assert "[cac].arm1" in text and "[cac].arm2" in text and "'diagonal'" in text


def test_recovers_a_known_setup(tmp_path):
    # Targets made from f_d along world x, squeeze -10 N, a 10 s run: the search over frame x sign x {8, 10} s
    # must find exactly that (cost ~0) and every other alternative must fit measurably worse
    known = Setup(fd_frame="world_x", squeeze_sign=-1, duration=10.0, elbows="flip2")
    search = Targets({}, durations=(8.0, 10.0), gains=(), elbows=("printed", "flip2"))
    targets = targets_from_setup(known, search=search)
    cal = calibrate(targets, max_evals=0, evaluate=(), progress=False)
    assert (cal.best.elbows, cal.best.fd_frame, cal.best.squeeze_sign, cal.best.duration) == \
        ("flip2", "world_x", -1, 10.0)
    assert cal.cost < 1e-20 and cal.converged
    others = [a["cost"] for a in cal.alternatives
              if (a["elbows"], a["fd_frame"], a["squeeze_sign"], a["duration"]) != ("flip2", "world_x", -1, 10.0)]
    assert len(others) == 15 and min(others) > 1e-3
    path = write_calibration(cal, tmp_path)
    text = path.read_text()
    assert "elbows flip2, f_d world_x, squeeze -10 N, T = 10 s" in text and (tmp_path / "calibration.json").exists()


@pytest.mark.slow
def test_recovers_a_known_gain(tmp_path):
    # A continuous choice: K_i x 2 (the coupling gain moves the wrists' effort most); the gain search from x1
    # must come back within 10 %
    known = Setup(fd_frame="world_x", duration=10.0, K_i=2.0)
    search = Targets({}, fd_frames=("world_x",), squeeze_signs=(1,), durations=(10.0,), gains=("K_i",))
    cal = calibrate(targets_from_setup(known, search=search), max_evals=16, evaluate=(), progress=False)
    assert cal.best.K_i == pytest.approx(2.0, rel=0.1)


def test_elbow_branches_reach_the_same_grasp():
    # Both branches of the printed IK put each end effector at the same position; an unknown branch is refused
    import numpy as np

    import coopsym.models.thesis as th
    from coopsym.runs import make_config

    for i in (1, 2):
        target = th.end_effector_pose(th.INITIAL_PAYLOAD_POSE, i)
        q_a, q_b = th.printed_ik(target, i, 1), th.printed_ik(target, i, -1)
        assert abs(q_a[0] - q_b[0]) > 0.5                          # a different configuration ...
        for q in (q_a, q_b):                                         # ... reaching the same point
            l1, l2 = th.ARM["l1"], th.ARM["l2"]
            bx, by = th.BASES[i - 1]
            tip = np.array([l1 * np.cos(q[0]) + l2 * np.cos(q[1]) + bx, l1 * np.sin(q[0]) + l2 * np.sin(q[1]) + by])
            assert tip == pytest.approx(target[:2], abs=1e-12)
    assert any("run.elbows" in p for p in make_config("cac", elbows="sideways").problems())
    assert not make_config("cac", elbows="flip1").problems()


def test_swapped_grasps_start_on_the_constraint():
    # The other assignment of the held ends: arm 1 holds +d/2; the initial state must satisfy both grasps
    # (|phi_i(q_i) - x0| at round-off), and the option is refused for a system file
    import numpy as np

    from coopsym.runs import initial_state, make_config, setup_run

    setup = setup_run(make_config("cac", grasps="swapped", duration=0.01))
    X0 = initial_state(setup)
    g = np.asarray(setup.plant.constraint(X0))
    assert np.abs(g).max() < 1e-12
    assert setup.description.grasps[0].offset_x > 0 > setup.description.grasps[1].offset_x
    cfg = make_config("cac", grasps="swapped", model="src/coopsym/models/data/two_ur5.toml")
    assert any("run.grasps" in p for p in cfg.problems())


def test_compliant_plant_and_short_windows_in_the_search(tmp_path, capsys):
    # Targets made on the compliant plant (Table 3.1's k_c) with a 6 s window: the search over both plants and
    # {6, 8} s finds them; `coopsym calibrate --json` reports the Done-when keys
    import json

    from coopsym.cli import main

    known = Setup(plant="compliant:300", duration=6.0, squeeze_sign=-1)
    search = Targets({}, durations=(6.0, 8.0), gains=(), plants=("rigid", "compliant:300"), fd_frames=("grasp_line",))
    targets = targets_from_setup(known, search=search)
    t = targets.values["cac"]
    text = "".join(f"[cac]\narm1 = {list(t['arm1'])}\narm2 = {list(t['arm2'])}\narm1_total = {t['arm1_total']}\n"
                   f"arm2_total = {t['arm2_total']}\ntotal = {t['total']}\n")
    text += ('[search]\nfd_frames = ["grasp_line"]\nplants = ["rigid", "compliant:300"]\ndurations = [6.0, 8.0]\n'
             'gains = []\nelbows = ["printed"]\ngrasps = ["printed"]\n')
    path = tmp_path / "t.toml"
    path.write_text(text)
    assert main(["calibrate", str(path), "--json", "--no-evaluate", "--no-progress", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("free_choices", "targets", "at_bound", "cac_within_25pct", "afc_predicted_within_25pct",
              "hic_predicted_within_25pct", "controller_difference_reproduced"):
        assert k in out
    # the compliant CAC does not converge (the penalty); the fit alone recovers the known plant and window exactly
    alts = json.loads((tmp_path / "calibration.json").read_text())["alternatives"]
    fits = sorted(alts, key=lambda a: a["fit_cost"])
    assert (fits[0]["plant"], fits[0]["duration"], fits[0]["squeeze_sign"]) == ("compliant:300", 6.0, -1)
    assert fits[0]["fit_cost"] < 1e-12 < fits[1]["fit_cost"] and out["at_bound"] == []
    assert out["best"]["cost"] <= 10.0 + 1e-9
    assert out["free_choices"]["discrete"] == {"plant": 2, "squeeze_sign": 2, "duration": 2}
    assert out["printed"]["label"].startswith("compliant k_c = 300 N/m")
    assert main(["calibrate", str(path).replace("t.toml", "nope.toml"), "--json", "--out", str(tmp_path)]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('"compliant:300"]', '"springy"]'))
    assert main(["calibrate", str(bad), "--no-progress", "--out", str(tmp_path)]) == 2
    assert "'springy'" in capsys.readouterr().err
