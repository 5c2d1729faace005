"""The committed report's claims table: it is what the code renders from the committed reproduce.json, every
row states its measure, line and margin, nothing in it is reused from another run; (slow) a regenerated report
has the same claims table, up to the CPU timings."""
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
def test_regenerated_report_has_the_committed_claims_table(tmp_path):
    # `make demo`'s reproduce step into a fresh folder (the runs cache reused when this checkout has one: its keys
    # are the configurations' hashes, so a hit is the same run) must give the committed claims table
    from coopsym.cli import main

    cache = REPORTS / "runs"
    if cache.is_dir():
        os.symlink(cache, tmp_path / "runs")
    assert main(["reproduce", "--out", str(tmp_path), "--best-fit", str(REPORTS / "calibration.json"),
                 "--no-progress"]) == 0
    new = _claims_section((tmp_path / "REPORT.md").read_text())
    old = _claims_section((REPORTS / "REPORT.md").read_text())
    assert [_comparable(r) for r in new] == [_comparable(r) for r in old]
