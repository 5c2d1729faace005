"""Every script in benchmarks/ runs in its --quick mode and prints the JSON its documentation promises.

Timings are never asserted (they belong to the benchmarks' own reports); the keys are, and so are the checks the
scripts make of their own results (a benchmark that compares different things is worse than none). Each script
runs in a subprocess with this session's compile cache (``$COOPSYM_CACHE``, tests/conftest.py), as a user runs it.

Every --quick here is in the default suite: one robot or arm, a few states, one repetition, the ambient compile
cache, so each takes a few seconds of CPU once its functions are compiled (the first session on a machine
compiles them). One exception: ``pinocchio_cpp.py`` needs its C++ harness against the pin wheel, minutes to build
the first time (kept under ``$COOPSYM_HARNESS_DIR`` or build/pinocchio_cpp); the default suite runs its --quick
on the UR5 when the harness is there and the slow test builds it. ``export.py`` and ``region.py`` are run by
tests/test_benchmark_export.py and tests/test_region.py, ``study.py`` and ``firing_threshold.py`` by
tests/test_benchmarks_runtime.py. The first test checks that some test file runs each script's --quick.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"


def run_quick(script: str, *extra: str, timeout: float = 600) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, str(BENCH / script), "--quick", *extra], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)
    assert proc.returncode == 0, f"{script} --quick exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout)


def has(obj: dict, *keys: str) -> None:
    missing = [k for k in keys if k not in obj]
    assert not missing, f"missing keys {missing}; present: {sorted(obj)}"


def test_every_benchmark_has_a_quick_mode_tested_here():
    """Each script has --quick, and a test file names the script and --quick; those of ``tested_here`` are in
    the default suite."""
    scripts = {p.name for p in BENCH.glob("*.py")}
    tested_here = {"controllers.py", "derive.py", "optimal_control.py", "pinocchio_cpp.py", "scaling.py",
                   "simulate.py", "startup.py"}
    texts = {p.name: p.read_text() for p in (ROOT / "tests").glob("test_*.py")}
    untested = sorted(name for name in scripts
                      if not any(f'"{name}"' in text and "--quick" in text for text in texts.values()))
    assert not untested, f"benchmarks without a --quick test: {untested}"
    for name in scripts:
        assert "--quick" in (BENCH / name).read_text(), f"{name} has no --quick mode"
    source = texts[Path(__file__).name]
    for name in tested_here:
        stem = name.removesuffix(".py")
        assert f"def test_{stem}_quick(" in source, name
        assert f"@pytest.mark.slow\ndef test_{stem}_quick(" not in source, f"{name}: its --quick test is slow"


def test_startup_quick():
    out = run_quick("startup.py")
    has(out, "repeats", "import_coopsym_cpu_s", "coopsym_help_cpu_s", "python_alone_cpu_s", "meets_target",
        "slowest_imports")
    assert out["repeats"] == 2


def test_derive_quick():
    out = run_quick("derive.py")
    has(out, "coopsym_derive_s", "sympy_derive_s", "derive_speedup", "coopsym_derive_cpu_s", "sympy_derive_cpu_s",
        "derive_speedup_cpu", "derive_target_speedup", "regressor_eval_us",
        "pinocchio_regressor_eval_us", "regressor_eval_ratio", "machine")
    assert out["check_regressor_c_vs_vm_max_abs"] < 1e-9
    assert out["check_pinocchio_vs_coopsym_tau_max_abs"] < 1e-9
    assert out["check_pinocchio_regressor_times_params_vs_coopsym_tau_max_abs"] < 1e-9


def test_simulate_quick():
    out = run_quick("simulate.py")
    has(out, "wall_compiled_s", "realtime_ratio_compiled", "wall_vm_s", "compile_cold_s", "compile_cached_s",
        "build_s", "summary", "machine", "cache")
    assert out["vm_vs_compiled_max_abs_dx"] < 1e-9


def test_optimal_control_quick():
    out = run_quick("optimal_control.py")
    has(out, "problem", "repeats", "runs")
    for r in out["runs"]:
        has(r, "coulomb", "goal", "intervals", "function", "iterations", "status", "effort", "cpu_s")


def test_controllers_quick():
    out = run_quick("controllers.py")
    has(out, "modes", "plant_only_cpu_us", "controller_cpu_us", "afc_wall_s", "hic_wall_s", "afc_sparse_wall_s",
        "afc_sparse_final_error_change", "afc_over_hic_cpu", "bound", "afc_wall_over_bound", "thresholds",
        "exact_mode_bitwise_equal")
    has(out["modes"], "none_casadi", "cac_casadi", "hic_fast", "afc_fast")


def test_scaling_quick():
    out = run_quick("scaling.py", "--json")
    has(out, "two_ur5_setup_s", "two_ur5_compile_s", "two_ur5_arm_method", "thesis", "ur5", "panda",
        "instruction_growth_exponent", "eval_growth_exponent", "crossover", "dof_scaling")
    assert out["two_ur5_arm_method"] in ("recursive", "lagrange")  # the two-UR5 loop was set up and compiled
    has(out["ur5"], "instructions", "compile_s", "M_eval_us", "pin_M_eval_us", "M_ratio_pin_over_ours")
    assert out["panda"] == "skipped in --quick"
    assert [r["dof"] for r in out["dof_scaling"]] == [2, 3, 4, 6]


def _harness_built() -> bool:
    sys.path.insert(0, str(BENCH))
    try:
        import pinocchio_cpp
    finally:
        sys.path.remove(str(BENCH))
    return pinocchio_cpp.harness_path().is_file()


def _check_pinocchio_cpp(out: dict, robots) -> None:
    has(out, "pairs_total", "pairs_at_least_2x", "min_ratio", "short_pairs", "robots", "all_checks_ok", "cflags")
    assert set(out["robots"]) == set(robots)
    assert out["pairs_total"] == 3 * len(robots)
    has(out["min_ratio"], "ratio", "robot", "quantity")
    for robot in robots:
        for q in ("M", "C", "Y"):
            has(out["robots"][robot][q], "pin_us", "ours_us", "ratio", "max_rel_residual", "check_ok")
    assert out["all_checks_ok"], "our functions and Pinocchio's disagree on a checked state"


def test_pinocchio_cpp_quick():
    pytest.importorskip("pinocchio")
    if not _harness_built():
        pytest.skip("the Pinocchio C++ harness is not built yet (benchmarks/pinocchio_cpp.py builds it once, "
                    "minutes; the slow test_pinocchio_cpp_quick_builds_its_harness does)")
    _check_pinocchio_cpp(run_quick("pinocchio_cpp.py", "--json", "--robots", "ur5"), ("ur5",))


@pytest.mark.slow
def test_pinocchio_cpp_quick_builds_its_harness():
    pytest.importorskip("pinocchio")
    _check_pinocchio_cpp(run_quick("pinocchio_cpp.py", "--json", timeout=3000), ("ur5", "panda", "kinova", "baxter"))
