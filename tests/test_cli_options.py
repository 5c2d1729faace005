"""Options that do not apply to the chosen run are refused, and figure titles name every option that defines it;
the command line is one module per command, with no import circle."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

import coopsym.cli.simulate as simulate_command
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
    monkeypatch.setattr(simulate_command, "save_figure", lambda fig, path: titles.append(fig._suptitle.get_text()))
    assert main(["simulate", "--controller", "fl", "--fl-model-scale", "1.01", "--duration", "0.02",
                 "--plot", str(tmp_path / "f.png")]) == 0
    assert main(["simulate", "--controller", "fl", "--duration", "0.02", "--plot", str(tmp_path / "g.png")]) == 0
    scaled, nominal = titles
    assert scaled.startswith("FL, alpha = 0, rigid grasp") and "--fl-model-scale 1.01" in scaled
    assert "--duration 0.02" in scaled and "model-scale" not in nominal and scaled != nominal


CLI = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "cli"


def test_every_command_is_one_module_and_none_imports_the_parser():
    """parser.COMMANDS is every subcommand, each a module with add_parser and run; no command module (nor the
    shared ones) imports coopsym.cli.parser, neither at the top nor inside a function, and importing them all leaves
    the parser unimported."""
    from coopsym.cli import parser

    names = [m.__name__.rsplit(".", 1)[1] for m in parser.COMMANDS]
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert names == list(sub.choices)
    assert all(callable(m.add_parser) and callable(m.run) for m in parser.COMMANDS)
    modules = names + ["common", "options", "values"]
    for name in modules:
        tree = ast.parse((CLI / f"{name}.py").read_text())
        imported = {(n.module or "") + ":" + a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                    for a in n.names}
        assert not any(i.startswith("parser:") or i == ":parser" or "cli.parser" in i for i in imported), name
    code = ("import sys\n" + "".join(f"import coopsym.cli.{m}\n" for m in modules)
            + "print('coopsym.cli.parser' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
