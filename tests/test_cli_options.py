"""Options that do not apply to the chosen run are refused, and figure titles name every option that defines it."""
import pytest

import coopsym.cli.commands as commands
from coopsym.cli import build_parser, main
from coopsym.cli.options import options_that_do_not_apply


@pytest.mark.parametrize("argv, expected", [
    (["simulate", "--controller", "cac", "--fl-model-scale", "1.01"], "--fl-model-scale scales the model of the FL"),
    (["simulate", "--controller", "afc", "--fl-model-scale", "1.0"], "--fl-model-scale"),
    (["simulate", "--controller", "fl", "--frozen"], "--frozen freezes the adaptation"),
    (["simulate", "--controller", "none", "--frozen"], "--frozen freezes the adaptation"),
    (["simulate", "--controller", "fl", "--arm-gamma", "2,3"], "--arm-gamma sets the sliding-reference gain"),
    (["simulate", "--controller", "fl", "--gain", "K_s=1,1,1"], "--gain changes gains"),
    (["simulate", "--controller", "cac", "--k-c", "100"], "--k-c is the stiffness of the compliant grasp"),
    (["lyapunov", "--controller", "cac", "--n-fit", "10"], "--n-fit sets the samples"),
    (["lyapunov", "--controller", "cac", "--labels", "3"], "the CAC has no fuzzy systems"),
])
def test_an_option_that_does_not_apply_is_refused(argv, expected, capsys):
    assert main(argv + ["--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "options that do not apply" in err and expected in err and "Traceback" not in err


def test_every_inapplicable_option_is_reported_at_once(capsys):
    assert main(["simulate", "--controller", "fl", "--frozen", "--arm-gamma", "1,2", "--k-c", "50"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n  - ") == 3


def test_options_that_apply_are_accepted():
    args = build_parser().parse_args(["simulate", "--controller", "fl", "--fl-model-scale", "1.01", "--plant",
                                      "compliant", "--k-c", "100"])
    assert options_that_do_not_apply(args) == []
    args = build_parser().parse_args(["simulate", "--controller", "hic", "--frozen", "--gain", "cac.K_s=1,1,1"])
    assert options_that_do_not_apply(args) == []


def test_plot_title_names_the_non_default_options(tmp_path, monkeypatch, capsys):
    titles = []
    monkeypatch.setattr(commands, "_save_figure", lambda fig, path: titles.append(fig._suptitle.get_text()))
    assert main(["simulate", "--controller", "fl", "--fl-model-scale", "1.01", "--duration", "0.02",
                 "--plot", str(tmp_path / "f.png")]) == 0
    assert main(["simulate", "--controller", "fl", "--duration", "0.02", "--plot", str(tmp_path / "g.png")]) == 0
    scaled, nominal = titles
    assert scaled.startswith("FL, alpha = 0, rigid grasp") and "--fl-model-scale 1.01" in scaled
    assert "--duration 0.02" in scaled and "model-scale" not in nominal and scaled != nominal
