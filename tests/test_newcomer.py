"""A newcomer's first hour (issue 26): robots of example-robot-data by name, output that says what it did, the
audit's findings told as findings, progress that never falls silent, figures that are the same bytes each time."""
import io
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coopsym.cli import main
from coopsym.errors import ModelError
from coopsym.models import urdf
from coopsym.progress import Stage, duration_text

UR5 = "example-robot-data:ur_description/urdf/ur5_robot.urdf"
needs_robots = pytest.mark.skipif(urdf.example_robot_data_dir() is None, reason="example-robot-data not installed")


# ------------------------------------------------------------------------------- example-robot-data paths
@needs_robots
def test_check_accepts_an_example_robot_data_path(capsys):
    assert main(["check", UR5]) == 0
    out = capsys.readouterr().out
    assert "all 9 checks of the model passed" in out


@needs_robots
def test_load_urdf_accepts_an_example_robot_data_path():
    desc = urdf.load_urdf(UR5)
    assert len([l for l in desc.links if l.joint.type != "fixed"]) == 6


@needs_robots
def test_an_unknown_robot_file_names_close_ones_and_a_path_may_not_leave_the_folder():
    with pytest.raises(ModelError, match="did you mean example-robot-data:ur_description/urdf/ur5_robot.urdf"):
        urdf.load_urdf("example-robot-data:ur_description/urdf/ur5_robt.urdf")
    with pytest.raises(ModelError, match="leaves example-robot-data's robots folder"):
        urdf.load_urdf("example-robot-data:../../../../etc/passwd")


def test_without_the_extra_the_error_says_how_to_install(monkeypatch, capsys):
    monkeypatch.setattr(urdf, "example_robot_data_dir", lambda: None)
    with pytest.raises(ModelError, match=r"pip install -e '\.\[robots\]'"):
        urdf.load_urdf(UR5)
    assert main(["check", UR5]) == 2
    assert "example-robot-data is not installed" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ the audit
def test_the_audit_reports_findings_not_failures(capsys):
    assert main(["audit", "thesis"]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out
    assert "8 of 13 printed items agree with the derivation; 5 finding(s)" in out
    assert out.count(" finding ") >= 5


# ------------------------------------------------------------------------------------ small CLI items
def test_simulate_prints_units_and_says_it_did_not_diverge(capsys):
    assert main(["simulate", "--duration", "0.2"]) == 0
    lines = dict(line.split(None, 1) for line in capsys.readouterr().out.splitlines())
    assert lines["final_position_error"].endswith(" m") and lines["final_force_error"].endswith(" N")
    assert lines["diverged"] == "no" and lines["steps"] == "200 samples"
    value = lines["final_position_error"].split()[0]
    assert len(value.replace(".", "").replace("e-", "").lstrip("0")) <= 6  # 4 significant digits, not 16
    assert "None" not in "".join(lines.values())


def test_a_mode_at_zero_prints_no_nan_or_inf():
    from coopsym.cli.linearize import mode_line
    from coopsym.linear.statespace import Mode

    line = mode_line(Mode(z=1.0 + 0j, s=0j, damping=float("nan"), natural_frequency=0.0,
                          time_constant=float("inf"), kind="adaptation"))
    assert "nan" not in line and "inf" not in line and "no decay" in line


def test_linearize_with_a_design_pole_prints_the_designed_gains(capsys):
    assert main(["linearize", "--controller", "cac", "--design-pole", "-5"]) == 0
    out = capsys.readouterr().out
    assert "gains designed for a dominant pole at -5 1/s" in out and "K_s = (" in out
    assert not re.search(r"\b(nan|inf)\b", out)


def test_lyapunov_file_names_say_what_was_analysed(tmp_path):
    assert main(["lyapunov", "--controller", "cac", "--duration", "2", "--out", str(tmp_path)]) in (0, 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lyapunov_cac_alpha0_2s.json", "lyapunov_cac_alpha0_2s.png"]


def test_analysis_readme_lists_every_script():
    folder = Path(__file__).resolve().parents[1] / "analysis"
    text = (folder / "README.md").read_text()
    for path in sorted(folder.glob("*.py")) + sorted(folder.glob("*.toml")):
        assert f"`{path.name}" in text, path.name


def test_the_tutorial_says_how_long_its_run_is():
    text = (Path(__file__).resolve().parents[1] / "docs" / "tutorial.rst").read_text()
    assert "whole\n30 s run" not in text and "make_config(\"cac\", alpha=0.0, duration=10.0)" in text
    assert "first 10 s" in text


# ----------------------------------------------------------------------------------------- progress
def test_a_stage_in_a_log_counts_estimates_and_never_falls_silent():
    out = io.StringIO()
    with Stage("analyses", 3, step=(2, 5), file=out, heartbeat=0.2, min_interval=0.0) as stage:
        for item in ("a", "b", "c"):
            stage.start(item)
            time.sleep(1.2)
            stage.advance(item)
    lines = out.getvalue().splitlines()
    assert all(line.startswith("coopsym [2/5] analyses: ") for line in lines), lines
    assert any("working on a" in line for line in lines), lines  # the heartbeat while an item runs
    assert any("1 of 3 done" in line and "s left" in line for line in lines), lines  # an estimate after one
    assert lines[-1].startswith("coopsym [2/5] analyses: 3 of 3 done in ")
    assert "\r" not in out.getvalue()


def test_a_stage_on_a_terminal_is_one_bar_with_the_count_and_the_time_left():
    out = io.StringIO()
    with Stage("runs", 3, step=(1, 6), file=out, tty=True) as stage:
        stage.add(1)  # a count known once part of the work is done
        for item in "abcd":
            stage.advance(item)
    text = out.getvalue()
    assert "coopsym [1/6] runs: 4 of 4" in text and "left" in text
    assert re.search(r"\ncoopsym \[1/6\] runs: 4 of 4 done in \d+ s\n$", text), text


def test_durations_read_as_people_write_them():
    assert [duration_text(s) for s in (4.4, 65, 3725)] == ["4 s", "1 min 05 s", "1 h 02 min"]


# ------------------------------------------------------------------------------------------ figures
def test_a_saved_figure_is_the_same_bytes_each_time_and_names_no_software(tmp_path):
    from coopsym.report.figures import plt, report_style, save_png

    def draw(path):
        with report_style():
            fig, ax = plt.subplots()
            ax.plot(np.linspace(0, 1, 50) ** 2, label="x^2")
            ax.legend()
            save_png(fig, path)
        return path.read_bytes()

    a, b = draw(tmp_path / "a.png"), draw(tmp_path / "b.png")
    assert a == b and b"Software" not in a and b"matplotlib" not in a.lower()


# ------------------------------------------------------------------------------- reproduce --quick
@pytest.mark.slow
def test_reproduce_quick_is_never_silent_for_long(tmp_path):
    """Every stage says "N of M" with the time left, and no two lines are more than 15 s apart (on 2 shared
    cores; the heartbeat is 8 s)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-u", "-m", "coopsym.cli", "reproduce", "--quick", "--out",
                             str(tmp_path / "r")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=tmp_path)
    stamps, lines = [time.monotonic()], []
    for line in proc.stdout:
        stamps.append(time.monotonic())
        lines.append(line.rstrip("\n"))
    assert proc.wait(timeout=60) == 0, "\n".join(lines[-30:])
    gaps = np.diff(stamps)
    worst = int(np.argmax(gaps))
    assert gaps.max() <= 15.0, f"{gaps.max():.1f} s of silence before {lines[worst] if worst < len(lines) else ''!r}"
    assert not any("\r" in line for line in lines)
    for stage in ("runs", "figures", "Lyapunov analyses", "timing and linear analysis", "report"):
        mine = [line for line in lines if f"] {stage}: " in line]
        assert any(" of " in line and "s left" in line for line in mine), (stage, mine[:3])
    assert (tmp_path / "r" / "REPORT.md").is_file()


def test_the_animation_is_titled_by_what_ran_not_by_its_file(tmp_path, monkeypatch):
    import coopsym.report.animation as animation

    titles = []
    monkeypatch.setattr(animation, "animate", lambda sc, out, fps: titles.append(sc.title) or Path(out))
    assert main(["simulate", "--duration", "0.2", "--out", str(tmp_path / "run.npz")]) == 0
    assert main(["animate", str(tmp_path / "run.npz"), "--out", str(tmp_path / "run.gif")]) == 0
    assert titles == ["CAC, alpha = 0, rigid grasp"]


def test_figure_titles_labels_and_legends_leave_room():
    import types

    from coopsym.thesis.experiments import thesis_experiments
    from coopsym.report.figures import lyapunov_figure, plt
    from coopsym.thesis.report import _sweep_figure, figure_title

    e = next(x for x in thesis_experiments(quick=True) if x.id == "cac_alpha1")
    assert figure_title(e) == "CAC, alpha = 1 (Fig. 4.10-4.11)"
    rows = [(c, a, {"max_abs_position_error_last_5s": 1e-4 + a, "max_abs_force_error_last_5s": 0.1 + a,
                    "steps": 30000, "dt": 1e-3}, None) for c in ("cac", "afc", "hic") for a in (0.0, 1.0)]
    fig = _sweep_figure(rows)
    assert [ax.get_ylabel() for ax in fig.axes] == ["position error [m]", "internal-force error [N]"]
    plt.close(fig)
    # V of 41,820 J that moves by 2 J (the HIC's): plotted above its floor on a linear axis, no offset ticks
    t = np.linspace(0.0, 30.0, 3001)
    osc = np.sin(12.0 * t)
    terms = types.SimpleNamespace(time=t, V=41820.0 + 2.0 * np.exp(-t), m=1, term_names=["Vdot_1"],
                                  terms={"Vdot_1": 3.0 * osc, "Vdot_numeric": 3.0 * osc,
                                         "eps_arm1": np.zeros((t.size, 3))})
    fig = lyapunov_figure(terms)
    v, dv, _ = fig.axes[:3]
    assert v.get_yscale() == "linear" and v.get_ylabel() == "V - 41820 J [J]"
    fig.canvas.draw()
    assert v.yaxis.get_offset_text().get_text() == ""
    assert dv.get_yscale() == "symlog" and dv.yaxis.get_transform().linthresh == pytest.approx(3e-3, rel=1e-3)
    plt.close(fig)
