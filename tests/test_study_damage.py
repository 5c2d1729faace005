"""Studies that survive damage: a resume validates every row file, moves the damaged ones to rows/damaged/ and runs
them again (the final table equals an undamaged study's); a damaged plan file is reported with what to do;
``--fresh`` removes only the files the study's manifest lists; run keys follow the model file's contents."""
import json
import shutil
from pathlib import Path

import pytest

from coopsym.cli import main
from coopsym.errors import ConfigError
from coopsym.runs import config_key, make_config
from coopsym.study import read_table, run_study, study_from_dict

DATA = Path(__file__).parents[1] / "src" / "coopsym" / "models" / "data"
DAMAGE = {  # how a row file is damaged -> its new bytes (from the good ones)
    "empty": lambda good: b"",
    "truncated": lambda good: good[: len(good) // 2],
    "garbage": lambda good: b"this is not a row {{{",
    "binary": lambda good: bytes(range(256)),
    "json_list": lambda good: b"[1, 2, 3]\n",
    "no_key": lambda good: json.dumps({k: v for k, v in json.loads(good).items() if k != "key"}).encode(),
    "no_id": lambda good: json.dumps({k: v for k, v in json.loads(good).items() if k != "id"}).encode(),
}


def study_data() -> dict:
    return {"study": {"name": "damage", "controllers": ["cac"], "metrics": ["final_position_error"]},
            "base": {"duration": 0.05}, "parameters": {"alpha": {"values": [0.1 * k for k in range(len(DAMAGE))]}}}


def table_without_times(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in read_table(path)]


@pytest.fixture(scope="module")
def undamaged(tmp_path_factory):
    out = tmp_path_factory.mktemp("undamaged")
    run_study(study_from_dict(study_data()), out, processes=1, progress=False)
    return out


def test_damaged_rows_are_moved_aside_and_rerun_to_the_same_table(undamaged, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    rows = sorted((out / "rows").glob("*.json"))
    assert len(rows) == len(DAMAGE)
    for (kind, damage), path in zip(DAMAGE.items(), rows):
        path.write_bytes(damage(path.read_bytes()))
    outcome = run_study(study_from_dict(study_data()), out, processes=1, progress=False, report=False)
    assert outcome.ran == len(DAMAGE) and outcome.skipped == 0 and len(outcome.damaged) == len(DAMAGE)
    assert sorted(p.name for p in (out / "rows" / "damaged").iterdir()) == sorted(p.name for p in rows)
    for needle in ("empty", "not JSON", "a JSON list", "lacks key", "lacks id", "not UTF-8"):
        assert any(needle in d for d in outcome.damaged), needle
    assert table_without_times(out / "results.csv") == table_without_times(undamaged / "results.csv")


def test_one_damaged_row_reruns_only_that_run(undamaged, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    first = sorted((out / "rows").glob("*.json"))[0]
    first.write_text("")
    outcome = run_study(study_from_dict(study_data()), out, processes=1, progress=False, report=False)
    assert outcome.ran == 1 and outcome.skipped == len(DAMAGE) - 1
    assert table_without_times(out / "results.csv") == table_without_times(undamaged / "results.csv")


def test_the_cli_reports_damaged_rows(undamaged, tmp_path, capsys):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    sorted((out / "rows").glob("*.json"))[0].write_bytes(b"\x00\x01")
    path = tmp_path / "damage.toml"
    path.write_text('[study]\nname = "damage"\ncontrollers = ["cac"]\nmetrics = ["final_position_error"]\n'
                    '[base]\nduration = 0.05\n[parameters.alpha]\nvalues = '
                    f'{[0.1 * k for k in range(len(DAMAGE))]}\n')
    assert main(["study", str(path), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "1 damaged row file(s) moved to" in err and "rows/damaged" in err and "Traceback" not in err


def test_a_damaged_plan_file_is_reported_with_what_to_do(undamaged, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    (out / "study.json").write_text('{"name": "damage", "metr')
    with pytest.raises(ConfigError, match=r"study.json is damaged .* remove .* or run with --fresh"):
        run_study(study_from_dict(study_data()), out, processes=1, progress=False)
    outcome = run_study(study_from_dict(study_data()), out, processes=1, progress=False, report=False, fresh=True)
    assert outcome.ran == len(DAMAGE)


def test_fresh_removes_only_what_the_study_wrote(undamaged, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    foreign = [out / "runs" / "cac_alpha0_0123abcd.npz", out / "runs" / "cac_alpha0_0123abcd.json",
               out / "rows" / "damage-notes.json", out / "notes.txt"]
    for p in foreign:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("kept\n")
    manifest = json.loads((out / "study.json").read_text())
    assert len(manifest["files"]) == len(DAMAGE) and all(f.startswith("rows/") for f in manifest["files"])
    from coopsym.study.resume import fresh_start

    removed = fresh_start(out)
    assert sorted(removed) == sorted([*manifest["files"], "results.csv", "study.json"])
    assert all(p.read_text() == "kept\n" for p in foreign)
    assert fresh_start(out) == []  # no manifest now: nothing is removed


def test_a_manifest_naming_paths_outside_the_study_removes_nothing_there(tmp_path):
    from coopsym.study.resume import fresh_start

    out, outside = tmp_path / "study", tmp_path / "precious.txt"
    out.mkdir()
    outside.write_text("mine\n")
    (out / "study.json").write_text(json.dumps({"files": ["../precious.txt", str(outside)]}))
    fresh_start(out)
    assert outside.read_text() == "mine\n"


def test_run_keys_follow_the_model_files_contents(tmp_path):
    for name in ("thesis_system.toml", "thesis_arm.toml"):
        shutil.copy(DATA / name, tmp_path / name)
    system = tmp_path / "thesis_system.toml"
    key = config_key(make_config(model=str(system)))
    assert config_key(make_config(model=str(system))) == key
    system.write_text(system.read_text().replace("mass = 11.2", "mass = 11.3"))
    edited = config_key(make_config(model=str(system)))
    assert edited != key
    arm = tmp_path / "thesis_arm.toml"
    arm.write_text(arm.read_text().replace("mass = 30.0", "mass = 31.0"))
    assert config_key(make_config(model=str(system))) not in (key, edited)


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_pool_workers_die_with_their_parent():
    """kill -9 of a process running a pool: its workers (and multiprocessing's resource tracker) exit within
    seconds instead of living on as orphans."""
    import signal
    import subprocess
    import sys
    import time

    script = ("from coopsym.runs.runner import run_pool\nimport time\n"
              "run_pool(time.sleep, [120.0, 120.0], lambda i, o: None, processes=2, retries=0, "
              "error_row=lambda i, m: m)\n")
    parent = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.time() + 60
        # 2 workers (+ multiprocessing's resource tracker under spawn, started before them; forked workers have none)
        while len(_children(parent.pid)) < 2 and time.time() < deadline:
            time.sleep(0.2)
        workers = _children(parent.pid)
        assert len(workers) >= 2, workers
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.time() + 10
        while any(_alive(w) for w in workers) and time.time() < deadline:
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), [w for w in workers if _alive(w)]
    finally:
        if parent.poll() is None:
            parent.kill()


def test_the_temporary_file_of_a_killed_write_is_no_row(undamaged, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(undamaged, out)
    first = sorted((out / "rows").glob("*.json"))[0]
    leftover = out / "rows" / f".{first.stem}.k3j2x9.json"  # as io.atomic_path names them
    leftover.write_text('{"id": "cac-g0-d0')
    first.unlink()
    outcome = run_study(study_from_dict(study_data()), out, processes=1, progress=False, report=False)
    assert outcome.ran == 1 and outcome.damaged == () and not leftover.exists()
    assert table_without_times(out / "results.csv") == table_without_times(undamaged / "results.csv")


def test_rows_a_worker_wrote_before_an_interrupt_are_in_the_table(undamaged, tmp_path):
    """A pool worker writes its row file before its result reaches the parent; an interrupt between the two must
    not leave the table without a run whose row is on disk (the resume would count it done)."""
    from coopsym.study.execution import _adopt_written_rows, _Recorder

    study = study_from_dict(study_data())
    out = tmp_path / "s"
    shutil.copytree(undamaged, out)
    recorder = _Recorder(study, out, {}, None)  # the parent received nothing
    ids = [r.id for r in study.runs]
    stale = json.loads((out / "rows" / f"{ids[0]}.json").read_text())
    (out / "rows" / f"{ids[0]}.json").write_text(json.dumps({**stale, "key": "0" * 16}))  # another plan's row
    _adopt_written_rows(study, out, recorder, study.runs)
    assert sorted(recorder.rows) == sorted(ids[1:])
    assert recorder.rows[ids[1]] == json.loads((out / "rows" / f"{ids[1]}.json").read_text())
