"""The runtime benchmarks of issue 24 (benchmarks/firing_threshold.py, benchmarks/study.py) in their --quick mode
(seconds once the loops are compiled): each runs as a user runs it, in a subprocess with this session's compile
cache, and prints the JSON keys its documentation promises. Timings are never asserted (they depend on the load of
the machine); what the scripts count and compare is."""
from __future__ import annotations

from test_benchmarks import has, run_quick  # the one runner of benchmarks/ scripts (tests/ is on sys.path)


def test_firing_threshold_quick_counts_the_fired_rules_and_the_cost_of_the_threshold():
    out = run_quick("firing_threshold.py")
    has(out, "benchmark", "quick", "duration_s", "kernel", "runs")
    assert out["quick"] is True and out["kernel"] == "fast"
    dense, sparse = out["runs"]
    assert (dense["threshold"], sparse["threshold"]) == (None, 1e-3)
    for r in out["runs"]:
        has(r, "wall_s", "cpu_s", "rules_fired_per_system_sample", "rows_visited_per_system_sample",
            "final_position_error", "final_force_error", "max_rel_log_diff_vs_dense",
            "final_position_error_change_vs_dense", "final_force_error_change_vs_dense")
    assert dense["rules_fired_per_system_sample"] == dense["rows_visited_per_system_sample"] == 15625
    assert dense["max_rel_log_diff_vs_dense"] == 0.0
    # the sparse walk visits exactly the rules that fire, a small part of the grid
    assert sparse["rows_visited_per_system_sample"] == sparse["rules_fired_per_system_sample"] < 0.2 * 15625
    # the threshold changes the run (a different basis), measurably but not wholesale (0.2 on these 0.2 s runs:
    # the fuzzy outputs early in the transient; the 30 s runs' final errors move by a few per cent)
    assert 0 < sparse["max_rel_log_diff_vs_dense"] < 1


def test_study_quick_reports_throughput_cpu_and_overhead_per_run():
    out = run_quick("study.py")
    has(out, "benchmark", "quick", "runs", "duration_s", "cpu_count", "loadavg_1min_at_start", "runs_per_s", "cpu_s",
        "loop_cpu_s", "overhead_per_run_cpu_s", "run_s", "overhead_per_run_s", "speedup_2_over_1",
        "projected_speedup_2_over_1")
    for key in ("runs_per_s", "cpu_s", "overhead_per_run_cpu_s"):
        has(out[key], "pool_1", "pool_2")
    assert out["runs"] == 4 and out["quick"] is True
    assert out["loop_cpu_s"] > 0 and all(v > 0 for v in out["cpu_s"].values())
