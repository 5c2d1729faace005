"""The committed report's claims table: it is what the code renders from the committed reproduce.json, every
row states its measure, line and margin, nothing in it is reused from another run; (slow) a regenerated report
has the same claims table, up to the CPU timings, and is the committed report up to timings (the date, the CPU
rows, the runs' wall times), its figures byte for byte."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from coopsym.thesis.claims import claim_rows, claims_markdown

REPORTS = Path(__file__).resolve().parents[1] / "reports"
TIMING_ROWS = ("the HIC needs about 1/11", "the AFC is computationally slower")  # numbers vary run to run


def _table(lines):
    return [line for line in lines if line.startswith("| ") and not line.startswith("|---")]


def _claims_section(text: str) -> list[str]:
    lines = text.splitlines()
    start = lines.index("## Thesis claims against measurements")
    end = lines.index("## Where the thesis does not reproduce")
    return _table(lines[start:end])


def test_committed_claims_table_is_rendered_from_its_data():
    data = json.loads((REPORTS / "reproduce.json").read_text())
    text = (REPORTS / "REPORT.md").read_text()
    assert "reused" not in text
    rendered = _table(claims_markdown(data))
    assert rendered == _claims_section(text)
    header = rendered[0].split(" | ")
    assert "margin" in header and any("measure and line" in h for h in header)
    keys = {r["key"] for r in claim_rows(data)}   # the rows issue 22 asked for are there
    assert {"cpu_cac", "effort_afc_cac", "effort_hic", "robust_term", "robust_chatter", "hic_model_fraction",
            "stiff_low_fd", "fl_gain_eta", "rules_6_3", "sensor_noise"} <= keys
    for row in rendered[1:]:
        cells = row.split(" | ")
        assert cells[3].endswith("%") or cells[3] in ("-", "+inf", "-inf"), row  # a margin, or not judged
    # the timings are this run's: several repetitions, their spread in the row
    cpu = data["cpu"]
    assert cpu["reps"] >= 3 and len(cpu["ratios"]["afc_hic"]) == cpu["reps"]


def _comparable(row: str) -> str:
    """A claims row without what varies between runs (the CPU timings' numbers)."""
    return row.split(" | ")[0] if any(t in row for t in TIMING_ROWS) else row


@pytest.mark.slow
def test_regenerated_report_has_the_committed_claims_table(tmp_path, monkeypatch):
    # `make demo`'s reproduce step into a fresh folder (the runs cache reused when this checkout has one: its keys
    # are the configurations' hashes, so a hit is the same run) must give the committed claims table
    from coopsym.cli import main

    cache = REPORTS / "runs"
    if cache.is_dir():
        os.symlink(cache, tmp_path / "runs")
    monkeypatch.chdir(REPORTS.parent)  # the calibration's path as make demo gives it (reproduce.json records it)
    assert main(["reproduce", "--out", str(tmp_path), "--best-fit", "reports/calibration.json", "--no-progress"]) == 0
    new = _claims_section((tmp_path / "REPORT.md").read_text())
    old = _claims_section((REPORTS / "REPORT.md").read_text())
    assert [_comparable(r) for r in new] == [_comparable(r) for r in old]
    # the whole report, up to its timings
    assert _untimed_report((tmp_path / "REPORT.md").read_text()) == _untimed_report((REPORTS / "REPORT.md").read_text())
    assert _leaf_diffs(_untimed(json.loads((tmp_path / "reproduce.json").read_text())),
                       _untimed(json.loads((REPORTS / "reproduce.json").read_text()))) == []
    made = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(made) >= 40
    differ = [name for name in made if (tmp_path / name).read_bytes() != (REPORTS / name).read_bytes()]
    assert differ == [], f"figures that differ from the committed ones: {differ}"


TIMING_KEYS = ("wall_time_s", "compile_s", "build_s", "seconds", "samples_per_second")  # region checks: their time


def _leaf_diffs(a, b, path=""):
    """The paths at which two JSON values differ (a readable failure instead of two whole reports)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [p for k in sorted(set(a) | set(b), key=str)
                for p in (_leaf_diffs(a[k], b[k], f"{path}/{k}") if k in a and k in b else [f"{path}/{k}"])]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [p for i, (x, y) in enumerate(zip(a, b)) for p in _leaf_diffs(x, y, f"{path}[{i}]")]
    return [] if a == b else [path]


def _untimed(data):
    """reproduce.json without what varies between runs: the CPU timings and each run's wall, build, compile time."""
    if isinstance(data, dict):
        return {k: _untimed(v) for k, v in data.items() if k not in TIMING_KEYS and k != "cpu"}
    if isinstance(data, list):
        return [_untimed(v) for v in data]
    return data


def _untimed_report(text: str) -> list[str]:
    """REPORT.md's non-blank lines without its timings: the generation date, the CPU rows (their verdicts too: in
    the failed and the marginal lists), the runs table's wall times."""
    import re

    out, wall = [], None
    for line in text.splitlines():
        if not line.strip() or (line.startswith("* ") and any(t in line for t in TIMING_ROWS)):
            continue
        if line.startswith("Marginal verdicts"):
            line = re.sub(r"(; )?\b(cpu|cpu_cac) \([^)]*\)", "", line).replace(": ; ", ": ")
        line = re.sub(r"\(coopsym ([^,)]+), \d{4}-\d{2}-\d{2}\)", r"(coopsym \1)", line)
        cells = line.split(" | ")
        if line.startswith("| ") and any("wall time" in c for c in cells):
            wall = next(i for i, c in enumerate(cells) if "wall time" in c)
        elif not line.startswith("|"):
            wall = None
        if any(t in line for t in TIMING_ROWS):
            line = cells[0]
        elif wall is not None and line.startswith("| ") and len(cells) > wall:
            cells[wall] = "-"
            line = " | ".join(cells)
        out.append(line)
    return out
