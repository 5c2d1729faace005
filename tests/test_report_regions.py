"""REPORT.md's proof-steps-over-a-region section (coopsym.thesis.region_report), from analyses shaped as reproduce
stores them: along the run beside over the region, unexpected falsifications named, residual sets against the
run's settled error."""
from coopsym.thesis.region_report import region_markdown


def _check(cid, verdict, worst, expected, along="", state=None):
    return {"id": cid, "claim": cid, "verdict": verdict, "worst_violation": worst, "worst_state": state,
            "samples": 1000, "expected": expected, "along": along}


def _lyap(checks, residual=None, along=()):
    return {"checks": [{"id": i, "passed": p, "max_residual": r} for i, p, r in along],
            "region": {"region": {"widen": 1.5}, "region_checks": checks, "residual_set": residual}}


def test_section_puts_along_beside_over_and_names_what_fails():
    lyap = {
        "run_a": _lyap([_check("lyap.region.skew_arm1", "no counterexample", -1e-12, "holds everywhere",
                               "lyap.skew_along_trajectory"),
                        _check("lyap.region.dissipation", "falsified", 0.5, "holds everywhere",
                               state={"s1": [0.1, 0.2], "q1": [1.0, 2.0]})],
                       along=[("lyap.skew_along_trajectory", True, 1.6e-15)]),
        "run_b": _lyap([_check("lyap.region.vdot_alpha1", "falsified", 0.0055,
                               "holds only outside a residual set (UUB)", "lyap.nonincreasing",
                               state={"x_err": [1e-13], "s1": [0.007]})],
                       residual={"level": 0.0024, "x_err_bound": 0.0218, "run_settled_x_err": 0.03},
                       along=[("lyap.nonincreasing", False, 2.8e-4)]),
        "no_region": {"checks": []}}
    text = "\n".join(region_markdown(lyap))
    assert "| run_a | `skew_arm1` | holds (1.6e-15) | holds (no counterexample) | -1e-12 | holds everywhere |" in text
    assert "| run_a | `dissipation` | not checked alone | **falsified** | 0.5 |" in text
    # the unexpected falsification is named with its sliding variables (not the joint angles)
    assert "* **run_a**, `lyap.region.dissipation`: violation 0.5 at s1 = [0.1, 0.2]" in text
    assert "nowhere" not in text
    # the residual set row: the run settles outside the radius -> "no"
    row = next(line for line in text.splitlines() if line.startswith("| run_b | x_err"))
    assert "| 0.0024 | 0.0218 | 0.03 | **no** |" in row
    assert "no_region" not in text


def test_no_section_without_region_checks():
    assert region_markdown({"a": {"checks": []}}) == []
