"""The command line: JSON shapes, exit codes, clear errors without tracebacks, --help everywhere."""
import json
import subprocess
import sys

import pytest

from coopsym.cli import main


def test_audit_json(capsys):
    assert main(["audit", "thesis", "--json", "--samples", "5"]) == 0
    data = json.loads(capsys.readouterr().out)
    ids = [c["id"] for c in data["checks"]]
    assert "thesis.fk_orientation" in ids
    for c in data["checks"]:
        assert {"id", "passed", "max_residual", "tolerance", "detail"} <= set(c)


def test_audit_writes_report(tmp_path, capsys):
    assert main(["audit", "thesis", "--samples", "5", "--out", str(tmp_path)]) == 0
    assert "thesis.rule_counts" in (tmp_path / "AUDIT.md").read_text()
    assert json.loads((tmp_path / "audit.json").read_text())["checks"]
    assert "thesis.mass_matrix" in capsys.readouterr().out  # the plain table


def test_check_thesis_and_model_file(capsys):
    from pathlib import Path

    assert main(["check", "thesis", "--samples", "3"]) == 0
    assert "arm.skew" in capsys.readouterr().out
    toml = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data" / "thesis_arm.toml"
    assert main(["check", str(toml), "--json", "--samples", "3"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert all(c["passed"] for c in data["checks"])


def test_bad_model_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[arm]\nname = "x"\n[[arm.links]]\nname = "l1"\nmass = -1.0\njoint = { type = "screw" }\n')
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "coopsym: error:" in err and "unknown joint type 'screw'" in err and "mass: must be >= 0" in err
    assert "Traceback" not in err
    assert main(["check", "nosuchmodel"]) == 2
    assert "unknown model 'nosuchmodel'" in capsys.readouterr().err


def test_derive_json_and_c_source(tmp_path, capsys):
    assert main(["derive", "thesis", "--json", "--c-source", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dof"] == 3 and data["base_parameters"]["no_effect"] == ["link1.mass"]
    assert (tmp_path / "thesis_arm1_mass_matrix.c").read_text().count("thesis_arm1_mass_matrix") > 0


@pytest.mark.parametrize("cmd", [[], ["audit"], ["check"], ["derive"]])
def test_help_on_every_subcommand(cmd):
    proc = subprocess.run([sys.executable, "-m", "coopsym.cli", *cmd, "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "usage: coopsym" in proc.stdout
