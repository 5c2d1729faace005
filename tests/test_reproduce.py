"""The reproduce pipeline: cache keys, cached runs, the sweep CLI, and (slow) a quick report end to end."""
import csv
import dataclasses
from types import SimpleNamespace

import pytest

from coopsym import ConfigError
from coopsym.thesis import experiments
from coopsym import runs as ex
from coopsym.thesis import gains as thesis_gains
from coopsym.runs import runner
from coopsym.cli import main
from coopsym.cli.common import parse_range as _parse_range


def test_config_key_tracks_every_setting():
    base = ex.make_config(duration=1.0)
    assert ex.config_key(base) == ex.config_key(ex.make_config(duration=1.0))
    gains = dataclasses.replace(thesis_gains.THESIS_CAC_GAINS, gamma=3.0)
    assert ex.config_key(dataclasses.replace(base, gains=gains)) != ex.config_key(base)
    assert ex.config_key(ex.with_options(base, alpha=0.5)) != ex.config_key(base)


def test_run_cached_reads_back_without_simulating(tmp_path, monkeypatch):
    cfg = ex.make_config(duration=0.5)
    first = ex.run_cached(cfg, str(tmp_path), "cac")
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 2 and files[0].startswith("cac_")

    def boom(*_):
        raise AssertionError("simulate called for a cached configuration")

    monkeypatch.setattr(runner, "simulate", boom)
    again = ex.run_cached(cfg, str(tmp_path), "cac")
    assert again.summary["final_position_error"] == first.summary["final_position_error"]
    with pytest.raises(AssertionError, match="simulate called"):
        ex.run_cached(ex.with_options(cfg, alpha=1.0), str(tmp_path), "cac")  # a new key: runs


def test_experiment_registry_covers_the_thesis():
    ids = {e.id for e in experiments.thesis_experiments(quick=True)}
    for c in ("cac", "afc", "hic"):
        assert {f"{c}_alpha0", f"{c}_alpha1", f"{c}_frozen_alpha0", f"{c}_frozen_alpha1", f"{c}_compliant"} <= ids
    assert {"fl_exact", "fl_model_1.01"} <= ids


def test_parse_range():
    assert _parse_range("0:1:0.5") == [0.0, 0.5, 1.0]
    assert _parse_range("0,2.5") == [0.0, 2.5]
    with pytest.raises(ConfigError, match="START:STOP:STEP"):
        _parse_range("0:1")


def test_sweep_cli_writes_csv(tmp_path):
    assert main(["sweep", "--controller", "cac", "--alpha", "0,1", "--duration", "0.5", "--jobs", "1",
                 "--out", str(tmp_path), "--no-progress"]) == 0
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [float(r["alpha"]) for r in rows] == [0.0, 1.0]
    assert (tmp_path / "sweep.png").exists()
    assert main(["sweep", "--controller", "pid", "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path):
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    text = (tmp_path / "REPORT.md").read_text()
    assert "Quick mode" in text and "Tables 6.1 and 7.1" in text and "34.13 %" in text
    assert (tmp_path / "robustness_sweep.png").exists() and (tmp_path / "afc_alpha0.png").exists()


def test_gain_overrides_and_unknown_names(capsys):
    cfg = ex.with_gains(ex.make_config(), {"K_s": "30,30,5", "gamma": "3"})
    assert cfg.gains.K_s == (30.0, 30.0, 5.0) and cfg.gains.gamma == 3.0
    hic = ex.with_gains(ex.make_config("hic"), {"cac.gamma": "4", "afc_every": "2"})
    assert hic.gains.cac.gamma == 4.0 and hic.gains.afc_every == 2
    with pytest.raises(ConfigError) as exc:
        ex.with_gains(ex.make_config(), {"Kp": "1", "gamma": "x"})
    assert "unknown gain 'Kp' for cac; valid: gamma, K_s" in str(exc.value)
    assert "expected a finite float, got 'x'" in str(exc.value)
    assert main(["simulate", "--duration", "0.2", "--gain", "Kd=3"]) == 2
    assert "unknown gain 'Kd'" in capsys.readouterr().err


def test_reproduce_only_validates_ids(tmp_path, capsys):
    assert main(["reproduce", "--only", "cac_alpha9", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown experiment(s) cac_alpha9; valid: fl_exact" in err


def test_unequal_gammas_are_allowed_with_a_warning():
    from coopsym.control.base import TheoremConditionWarning

    with pytest.warns(TheoremConditionWarning, match="unequal gamma_i"):
        result = ex.simulate(ex.make_config(duration=0.5, arm_gamma=(2.0, 3.0)))
    assert result.meta["controller"]["gains"][1]["gamma"] == 3.0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", TheoremConditionWarning)
        ex.simulate(ex.make_config(duration=0.5))  # the thesis's gains: no warning


def _line_figure(k):
    from coopsym.report.figures import plt

    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1, 2], [0, k, 2 * k])
    ax.set_title(f"k = {k}")
    return fig


def _broken_figure():
    raise ValueError("no such signal")


def test_figures_drawn_over_two_processes_are_the_files_drawn_in_one(tmp_path):
    """reproduce draws its figures over the local processes: the same bytes as one process draws, every file
    told to the stage, and a figure that raises named in the error."""
    import functools

    from coopsym.thesis.report import draw_figures

    told = {1: [], 2: []}
    for procs in (1, 2):
        (tmp_path / str(procs)).mkdir()
        jobs = [(f"f{k}.png", functools.partial(_line_figure, k), 80, tmp_path / str(procs) / f"f{k}.png")
                for k in range(4)]
        draw_figures(jobs, processes=procs, stage=SimpleNamespace(advance=told[procs].append))
    assert sorted(told[1]) == sorted(told[2]) == [f"f{k}.png" for k in range(4)]
    for k in range(4):
        assert (tmp_path / "1" / f"f{k}.png").read_bytes() == (tmp_path / "2" / f"f{k}.png").read_bytes()
    with pytest.raises(RuntimeError, match="bad.png: ValueError: no such signal"):
        draw_figures([("ok.png", functools.partial(_line_figure, 1), 80, tmp_path / "ok.png"),
                      ("bad.png", _broken_figure, 80, tmp_path / "bad.png")], processes=2)
    assert (tmp_path / "ok.png").is_file() and not (tmp_path / "bad.png").exists()
