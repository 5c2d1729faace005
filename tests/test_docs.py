"""The documentation: the tutorial's code runs as printed, and the API reference builds with warnings as errors."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _code_blocks(rst: str) -> list[str]:
    blocks = []
    for m in re.finditer(r"^\.\. code-block:: python\n\n((?:(?:    .*)?\n)+)", rst, re.M):
        blocks.append("\n".join(line[4:] for line in m.group(1).splitlines()).strip() + "\n")
    return blocks


def test_the_tutorial_runs_in_order(tmp_path, monkeypatch, capsys):
    blocks = _code_blocks((DOCS / "tutorial.rst").read_text())
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/tutorial.rst block {k + 1}", "exec"), namespace)
    out = capsys.readouterr().out
    assert "CAC Lyapunov function" in out  # the last block printed its check table


def test_code_block_extraction_sees_every_block():
    rst = ".. code-block:: python\n\n    a = 1\n\n    b = 2\n\ntext\n\n.. code-block:: python\n\n    c = 3\n"
    assert _code_blocks(rst) == ["a = 1\n\nb = 2\n", "c = 3\n"]


@pytest.mark.slow
def test_the_docs_build_without_warnings(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                           str(DOCS), str(tmp_path / "html")], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-5000:]
    assert (tmp_path / "html" / "tutorial.html").exists() and (tmp_path / "html" / "api.html").exists()
