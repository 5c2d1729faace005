"""The README's Python example runs as printed, and its TOML example is the shipped model file."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_python_example_runs(capsys):
    block = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "nonlinear in parameter 'j2.origin_x'" in out
    assert "link2.izz +1*column.inertia" in out


def test_toml_example_is_the_shipped_file():
    block = re.search(r"```toml\n(.*?)```", README, re.S).group(1)
    shipped = (ROOT / "src" / "coopsym" / "models" / "data" / "thesis_arm.toml").read_text()
    assert block.strip() in shipped
