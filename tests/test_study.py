"""Monte-Carlo studies (coopsym.study) and the run-time plant parameters under them.

Runs are short CAC runs (1-2 s, ~10 ms each once compiled); the process tests slow a run down with RK4 substeps
(a structural field: one more compiled loop) so that a study is still running when it is interrupted.
"""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coopsym.errors import ConfigError
from coopsym.runs import make_config, compiled_loop, initial_state, setup_run, simulate
from coopsym.study import load_study, read_table, run_study, study_from_dict, summary_statistics

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
DASK = Path(sys.executable).with_name("dask")


def small(**study) -> dict:
    """A study of CAC runs of 1 s: payload mass at random, alpha on a grid."""
    head = {"name": "small", "controllers": ["cac"], "seed": 11, "draws": 3,
            "metrics": ["final_position_error", "lyap.nonincreasing"]}
    head.update(study)
    return {"study": head, "base": {"duration": 1.0},
            "parameters": {"payload_mass_scale": {"distribution": "uniform", "low": 0.5, "high": 2.0},
                           "alpha": {"values": [0.0, 1.0]}}}


def write_toml(path: Path, data: dict) -> Path:
    """A minimal TOML writer for the dicts above (tables of scalars and lists)."""
    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = []

    def table(prefix, d):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        if scalars or not d:
            lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {val(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}", v)

    for k, v in data.items():
        table(k, v)
    path.write_text("\n".join(lines) + "\n")
    return path


def metrics_of(rows, names=("final_position_error", "final_force_error")):
    return {r["id"]: tuple(float(r[m]) for m in names) for r in rows}


# ------------------------------------------------------------------------------- run-time plant parameters
def test_nominal_parameters_reproduce_the_plant_before_them():
    """Runs at the nominal w equal, bit for bit, the same runs made at 334fc10, before the plant took w."""
    ref = json.loads((ROOT / "tests" / "data" / "nominal_plant_334fc10.json").read_text())["runs"]
    configs = {"cac_a0": make_config("cac", duration=2.0),
               "cac_a1": make_config("cac", duration=2.0, alpha=1.0),
               "cac_compliant_a1": make_config("cac", duration=2.0, alpha=1.0, grasp="compliant"),
               "none_a0.5": make_config("none", duration=1.0, alpha=0.5),
               "cac_vm_a1": make_config("cac", duration=0.2, alpha=1.0, backend="vm")}
    for name, cfg in configs.items():
        setup = setup_run(cfg)
        loop = setup.loop
        Z, logs = loop.run(initial_state(setup), cfg.alpha)
        np.testing.assert_array_equal(Z[: loop.layout.n_x], ref[name]["X_final"], err_msg=name)
        np.testing.assert_array_equal(logs[-1], ref[name]["log_last"], err_msg=name)
        np.testing.assert_array_equal(logs[len(logs) // 2], ref[name]["log_mid"], err_msg=name)
        # the explicit nominal vector is the same run
        w = loop.plant.parameter_vector({"alpha": cfg.alpha})
        np.testing.assert_array_equal(loop.run(initial_state(setup), w)[0], Z)


def test_run_time_parameters_share_one_loop_and_change_only_the_plant():
    """A heavier payload in the plant, controller unchanged: the CAC (mass estimate starting at the nominal
    11.2 kg) tracks worse: larger mean and final position error over 2 s (checked: 0.5x 0.0271 m mean,
    1x 0.02712, 2x 0.02726; final 2x 8.8e-4 m against 7.8e-4 m)."""
    nominal = simulate(make_config(duration=2.0))
    heavy = simulate(make_config(duration=2.0, payload_mass_scale=2.0))
    assert compiled_loop(make_config(duration=2.0)) is compiled_loop(make_config(duration=2.0, payload_mass_scale=2.0))
    assert heavy.meta["controller"] == nominal.meta["controller"]  # the controller's model is the nominal one
    mean = [float(np.linalg.norm(r["x_err"][:, :2], axis=1).mean()) for r in (nominal, heavy)]
    assert mean[1] > mean[0]
    assert heavy.summary["final_position_error"] > nominal.summary["final_position_error"]
    # friction and the disturbance frequency reach the plant too
    for change in ({"friction_scale": 2.0}, {"link_inertia_scale": 2.0}, {"alpha": 1.0, "disturbance_omega": 20.0}):
        other = simulate(make_config(duration=2.0, **change))
        assert other.summary["final_position_error"] != nominal.summary["final_position_error"], change
    with pytest.raises(Exception, match="unknown run-time plant parameter"):
        compiled_loop(make_config(duration=2.0)).plant.parameter_vector({"payload_mass": 2.0})
    assert make_config(payload_mass_scale=0.0, friction_scale=-1.0).problems()[-2:] == [
        "payload_mass_scale: must be a finite factor > 0, got 0.0", "friction_scale: must be a finite factor >= 0, "
        "got -1.0"]


# ---------------------------------------------------------------------------------------------- validation
def test_validation_lists_every_problem_and_the_valid_names():
    data = {"study": {"name": "bad name", "controllers": ["cac", "pid"], "draws": 0, "metrics": ["final_eror"],
                      "colour": "red"},
            "base": {"duration": -1.0, "speed": 3},
            "gains": {"cac": {"K_z": 1.0}},
            "parameters": {"payload_mass_scale": {"distribution": "uniform", "low": 2.0, "high": 1.0},
                           "alpha": {"distribution": "normal", "mean": 0.0, "sigma": -1.0},
                           "friction_scale": {"distribution": "log-uniform", "low": 0.0, "high": 2.0},
                           "gravity": {"values": [1.0]},
                           "dt": {"distribution": "cauchy"},
                           "k_c": {"values": [1.0], "step": 2}},
            "extra": {}}
    with pytest.raises(ConfigError) as info:
        study_from_dict(data)
    text = str(info.value)
    for expected in ("unknown key 'extra'", "study: unknown key 'colour'", "study.name", "unknown controller 'pid'",
                     "study.draws: expected an integer >= 1", "unknown metric 'final_eror'",
                     "base: unknown key 'speed'", "unknown gain 'K_z'", "low must be < high",
                     "sigma: must be > 0", "log-uniform distribution needs low > 0", "unknown parameter 'gravity'",
                     "unknown 'cauchy'", "unknown key(s) step", "valid: alpha, payload_mass_scale"):
        assert expected in text, expected
    assert text.count("\n  - ") >= 15
    # the run configurations are checked too (a structural value that is invalid for SimulationConfig)
    with pytest.raises(ConfigError, match="dt: must be in"):
        study_from_dict({"study": {"controllers": ["cac"]}, "base": {"duration": 1.0},
                         "parameters": {"dt": {"values": [0.001, 2.0]}}})
    with pytest.raises(ConfigError, match="need draws"):
        study_from_dict({"study": {"controllers": ["cac"]}, "parameters": {"alpha": {"distribution": "uniform",
                                                                                       "low": 0.0, "high": 1.0}}})


def test_study_file_errors_name_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[study\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_study(path)
    with pytest.raises(ConfigError, match="does not exist"):
        load_study(tmp_path / "missing.toml")


# ------------------------------------------------------------------------------------- draws and the grid
def test_draws_are_deterministic_per_seed_and_parameter():
    a, b = study_from_dict(small()), study_from_dict(small())
    assert [r.values for r in a.runs] == [r.values for r in b.runs]
    assert [r.seed for r in a.runs] == [r.seed for r in b.runs]
    other = study_from_dict(small(seed=12))
    assert [r.values for r in other.runs] != [r.values for r in a.runs]
    # every controller meets the same draws; adding a parameter leaves the others' draws alone
    two = study_from_dict(small(controllers=["cac", "none"]))
    by = {(r.controller, r.point, r.draw): dict(r.values) for r in two.runs}
    assert all(by[("cac", p, d)] == by[("none", p, d)] for (_, p, d) in by)
    data = small()
    data["parameters"]["friction_scale"] = {"distribution": "log-uniform", "low": 0.5, "high": 2.0}
    more = study_from_dict(data)
    assert [dict(r.values)["payload_mass_scale"] for r in more.runs] == [dict(r.values)["payload_mass_scale"]
                                                                         for r in a.runs]
    # ranges hold, and a truncated normal stays within its bounds over many draws
    data = {"study": {"controllers": ["cac"], "draws": 400, "seed": 1},
            "parameters": {"alpha": {"distribution": "normal", "mean": 1.0, "sigma": 1.0, "low": 0.0, "high": 1.5},
                           "friction_scale": {"distribution": "log-uniform", "low": 0.25, "high": 4.0}}}
    big = study_from_dict(data)
    alpha = np.array([dict(r.values)["alpha"] for r in big.runs])
    fric = np.array([dict(r.values)["friction_scale"] for r in big.runs])
    assert alpha.min() >= 0.0 and alpha.max() <= 1.5 and alpha.std() > 0.2
    assert fric.min() >= 0.25 and fric.max() <= 4.0
    assert abs(np.median(np.log(fric))) < 0.2  # log-uniform on [1/4, 4]: the median of log is 0


def test_grid_expansion_is_the_cartesian_product():
    data = {"study": {"controllers": ["cac", "none"]}, "base": {"duration": 1.0},
            "parameters": {"alpha": {"values": [0.0, 0.5, 1.0]},
                           "friction_scale": {"low": 0.5, "high": 2.0, "num": 2},
                           "dt": {"low": 1e-3, "high": 4e-3, "num": 3, "spacing": "log"}}}
    s = study_from_dict(data)
    assert len(s.runs) == 2 * 3 * 2 * 3
    assert len({r.id for r in s.runs}) == len(s.runs)
    points = {tuple(sorted(r.values)) for r in s.runs if r.controller == "cac"}
    assert len(points) == 18
    assert sorted({dict(r.values)["dt"] for r in s.runs}) == pytest.approx([1e-3, 2e-3, 4e-3], rel=1e-12)
    assert all(r.config.run.dt == dict(r.values)["dt"] and r.config.alpha == dict(r.values)["alpha"] for r in s.runs)


# ---------------------------------------------------------------------------------------- running studies
def test_in_process_study_records_metrics_lyapunov_and_report(tmp_path):
    data = small(controllers=["cac", "none"])
    outcome = run_study(study_from_dict(data), tmp_path, processes=1, progress=False, save_runs=True)
    rows = read_table(tmp_path / "results.csv")
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    cac = [r for r in rows if r["controller"] == "cac"]
    none = [r for r in rows if r["controller"] == "none"]
    assert all(math.isfinite(r["lyap.nonincreasing"]) for r in cac)
    assert all(math.isnan(r["lyap.nonincreasing"]) and "no Lyapunov checks for controller 'none'" in r["note"]
               for r in none)
    # a row is the run: the saved result's summary agrees with it
    from coopsym.sim.results import SimResult

    res = SimResult.load(tmp_path / "runs" / "cac-g1-d00001.npz")
    row = next(r for r in rows if r["id"] == "cac-g1-d00001")
    assert res.summary["final_position_error"] == row["final_position_error"]
    assert res.meta["config"]["parameters"]["payload_mass_scale"] == row["payload_mass_scale"]
    stats = json.loads((tmp_path / "summary.json").read_text())["controllers"]
    errs = np.array([r["final_position_error"] for r in cac])
    assert stats["cac"]["metrics"]["final_position_error"]["median"] == pytest.approx(float(np.median(errs)))
    assert stats["cac"]["ok"] == 6 and stats["none"]["fraction_diverged"] == 0.0
    for name in ("STUDY.md", "summary.md", "errors_distribution.png", "errors_vs_alpha.png",
                 "errors_vs_payload_mass_scale.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "| CAC | 6 | 6 / 0 / 0 |" in (tmp_path / "STUDY.md").read_text()
    assert outcome.ran == 12 and outcome.skipped == 0


def test_diverging_and_raising_runs_are_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    data = small(controllers=["cac", "none"])
    data["gains"] = {"cac": {"K_s": [1e5, 1e5, 1e5]}}  # absurd at 1 kHz: the CAC diverges within 3 ms
    import coopsym.study.execution as st

    real = st.simulate
    study = study_from_dict(data)
    lightest = min(r.config.parameter("payload_mass_scale") for r in study.runs)

    def flaky(setup):
        config = setup.config
        if config.controller == "none" and config.alpha == 1.0 and config.parameter("payload_mass_scale") == lightest:
            raise RuntimeError("injected failure")
        return real(setup)

    monkeypatch.setattr(st, "simulate", flaky)
    run_study(study, tmp_path, processes=1, progress=False, report=False)
    rows = {r["id"]: r for r in read_table(tmp_path / "results.csv")}
    assert len(rows) == 12
    assert {r["status"] for r in rows.values() if r["controller"] == "cac"} == {"diverged"}
    assert all("diverged at t = 0.00" in r["error"] for r in rows.values() if r["controller"] == "cac")
    bad = [r for r in rows.values() if r["status"] == "error"]
    expected = [r.id for r in study.runs if r.controller == "none" and r.config.alpha == 1.0
                and r.config.parameter("payload_mass_scale") == lightest]
    assert len(expected) == 1 and sorted(r["id"] for r in bad) == sorted(expected)
    assert all(r["error"] == "RuntimeError: injected failure" for r in bad)
    assert sum(r["status"] == "ok" for r in rows.values()) == 6 - len(expected)
    stats = summary_statistics(study, list(rows.values()))["controllers"]
    assert stats["cac"]["fraction_diverged"] == 1.0 and stats["cac"]["metrics"]["final_position_error"]["n"] == 0


def test_resume_skips_done_runs_and_refuses_a_changed_study(tmp_path):
    data = small()
    first = run_study(study_from_dict(data), tmp_path, processes=1, progress=False, report=False)
    again = run_study(study_from_dict(data), tmp_path, processes=1, progress=False, report=False)
    assert first.ran == 6 and again.ran == 0 and again.skipped == 6
    more = small(draws=5)  # more draws: the first three are the same runs
    extended = run_study(study_from_dict(more), tmp_path, processes=1, progress=False, report=False)
    assert extended.ran == 4 and extended.skipped == 6
    changed = small()
    changed["base"]["duration"] = 1.5
    with pytest.raises(ConfigError, match="--fresh"):
        run_study(study_from_dict(changed), tmp_path, processes=1, progress=False)
    fresh = run_study(study_from_dict(changed), tmp_path, processes=1, progress=False, report=False, fresh=True)
    assert fresh.ran == 6 and len(read_table(tmp_path / "results.csv")) == 6


def _slow_study(tmp_path: Path, n: int, substeps: int = 40) -> dict:
    """``n`` CAC runs of 1 s slowed by ``substeps`` RK4 substeps per sample (~substeps x 5 ms each)."""
    return {"study": {"name": "slow", "controllers": ["cac"], "seed": 5, "draws": n,
                      "metrics": ["final_position_error"]},
            "base": {"duration": 1.0, "substeps": substeps},
            "parameters": {"payload_mass_scale": {"distribution": "uniform", "low": 0.5, "high": 2.0}}}


def _wait_rows(folder: Path, at_least: int, proc=None, timeout: float = 240.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        n = len(list((folder / "rows").glob("[!.]*.json"))) if (folder / "rows").exists() else 0
        if n >= at_least:
            return n
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"study process ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.02)
    raise AssertionError(f"fewer than {at_least} rows after {timeout} s")


def test_kill_and_resume_loses_nothing_and_matches_an_uninterrupted_run(tmp_path):
    data = _slow_study(tmp_path, 24)
    toml = write_toml(tmp_path / "slow.toml", data)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "coopsym.cli", "study", str(toml), "--out", str(out), "--jobs", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True)
    try:
        _wait_rows(out, 3, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = len(list((out / "rows").glob("[!.]*.json")))  # not the temporary file of a write the kill cut short
    assert 3 <= done < 24, "the study should have been killed midway"
    assert not (out / "STUDY.md").exists()
    partial = read_table(out / "results.csv")
    assert len(partial) in (done - 1, done)  # the CSV follows each row file
    rep = subprocess.run([*cmd, "--report-only"], env=ENV, capture_output=True, text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    assert f"Partial: {done} of 24 runs finished" in (out / "STUDY.md").read_text()
    res = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert f"{done} done before" in res.stderr
    rows = read_table(out / "results.csv")
    ids = [r["id"] for r in rows]
    assert len(ids) == 24 and len(set(ids)) == 24
    whole = run_study(study_from_dict(data), tmp_path / "whole", processes=1, progress=False, report=False)
    assert metrics_of(rows) == metrics_of(whole.rows)


def test_local_pool_retries_the_runs_of_a_dead_worker(tmp_path):
    psutil = pytest.importorskip("psutil")
    data = _slow_study(tmp_path, 16)
    toml = write_toml(tmp_path / "slow.toml", data)
    out = tmp_path / "pool"
    cmd = [sys.executable, "-m", "coopsym.cli", "study", str(toml), "--out", str(out), "--jobs", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_rows(out, 2, proc) < 16
        workers = [p for p in psutil.Process(proc.pid).children(recursive=True)  # forked (Linux) or spawned
                   if "resource_tracker" not in " ".join(p.cmdline())]
        assert workers
        workers[0].kill()
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    rows = read_table(out / "results.csv")
    assert len(rows) == 16 and len({r["id"] for r in rows}) == 16
    assert {r["status"] for r in rows} == {"ok"}


def test_dask_local_cluster_matches_the_local_backend(tmp_path):
    distributed = pytest.importorskip("distributed")
    study = study_from_dict(small(controllers=["cac", "none"]))
    local = run_study(study, tmp_path / "local", processes=1, progress=False, report=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = run_study(study, tmp_path / "dask", client=client, progress=False)
        # each worker built (or loaded) one loop per controller: the memo lives in the worker process
        counts = client.run(lambda: len(__import__("coopsym.runs.setup").runs.setup._SETUPS))
    assert len(on_dask.rows) == 12
    assert metrics_of(on_dask.rows) == metrics_of(local.rows)
    assert all(1 <= n <= 2 for n in counts.values())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _DaskProcesses:
    """A real `dask scheduler` and `dask worker` processes on 127.0.0.1 (each worker without a nanny, so that its
    pid is the worker's)."""

    def __init__(self, tmp_path: Path, workers: int):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs = []
        self.log = log = open(tmp_path / "dask.log", "w")
        self.procs.append(subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                            "--no-dashboard"], env=ENV, stdout=log, stderr=log))
        self.workers = [subprocess.Popen([str(DASK), "worker", self.address, "--nthreads", "1", "--no-nanny",
                                          "--host", "127.0.0.1", "--no-dashboard"], env=ENV, stdout=log, stderr=log)
                        for _ in range(workers)]
        self.procs += self.workers
        from distributed import Client

        try:
            with Client(self.address, timeout="60s") as client:
                client.wait_for_workers(workers, timeout=120)
        except BaseException:
            self.close()  # the caller never gets the object: clean up here
            raise

    def close(self):
        for p in reversed(self.procs):  # the workers, then the scheduler
            if p.poll() is None:
                p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.log.close()


@pytest.fixture(scope="module")
def dask_processes(tmp_path_factory):
    """One real scheduler and two workers for the two tests below (starting them is most of each test's time); the
    second test kills a worker, so it comes last."""
    pytest.importorskip("distributed")
    if not DASK.exists():
        pytest.skip("no dask command next to the interpreter")
    cluster = _DaskProcesses(tmp_path_factory.mktemp("dask"), 2)
    try:
        yield cluster
    finally:
        cluster.close()


def test_study_on_real_dask_scheduler_and_workers(dask_processes, tmp_path):
    data = small(controllers=["cac", "none"])
    toml = write_toml(tmp_path / "s.toml", data)
    res = subprocess.run([sys.executable, "-m", "coopsym.cli", "study", str(toml), "--out", str(tmp_path / "o"),
                          "--scheduler", dask_processes.address, "--no-progress"], env=ENV, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    rows = read_table(tmp_path / "o" / "results.csv")
    local = run_study(study_from_dict(data), tmp_path / "local", processes=1, progress=False, report=False)
    assert metrics_of(rows) == metrics_of(local.rows)


def test_a_killed_dask_worker_has_its_runs_retried(dask_processes, tmp_path):
    data = _slow_study(tmp_path, 16)
    toml = write_toml(tmp_path / "slow.toml", data)
    out = tmp_path / "o"
    cluster, proc = dask_processes, None
    assert all(w.poll() is None for w in cluster.workers)  # both alive: the test before left them so
    try:
        proc = subprocess.Popen([sys.executable, "-m", "coopsym.cli", "study", str(toml), "--out", str(out),
                                 "--scheduler", cluster.address, "--no-progress"], env=ENV, stderr=subprocess.PIPE,
                                text=True)
        assert _wait_rows(out, 2, proc) < 16
        cluster.workers[0].kill()  # SIGKILL mid-study: its task in flight is lost with it
        _, err = proc.communicate(timeout=600)
        cluster.workers[0].wait(timeout=30)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
    assert cluster.workers[0].returncode == -signal.SIGKILL
    assert proc.returncode == 0, err
    rows = read_table(out / "results.csv")
    assert len(rows) == 16 and len({r["id"] for r in rows}) == 16
    assert {r["status"] for r in rows} == {"ok"}


def test_readme_and_shipped_study_files_are_valid():
    import re

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    block = re.search(r"```toml\n(\[study\].*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    readme = study_from_dict(tomllib.loads(block))
    assert len(readme.runs) == 3 * 3 * 200
    shipped = load_study(ROOT / "analysis" / "study_robustness.toml")
    assert len(shipped.runs) == 600 and shipped.parameter_names == ("payload_mass_scale", "friction_scale", "alpha")
    lows = {p.name: dict(p.args) for p in shipped.parameters}
    assert lows == {"payload_mass_scale": {"low": 0.5, "high": 2.0}, "friction_scale": {"low": 0.5, "high": 2.0},
                    "alpha": {"low": 0.0, "high": 2.5}}


def test_a_dask_study_without_the_cluster_extra_says_which_to_install(tmp_path, monkeypatch, capsys):
    import importlib.util

    from coopsym.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name, *a))
    study = Path(__file__).resolve().parents[1] / "analysis" / "study_robustness.toml"
    assert main(["study", str(study), "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[cluster]'" in err and "Traceback" not in err  # as the README installs it
    assert not (tmp_path / "s").exists()  # refused before anything was written
