"""A Lyapunov specification of one's own over a region (coopsym.lyapunov.spec_region): the example controller's
claims hold on every sampled and searched state of the run's envelope, the closed chain's parametrization closes
it, and wrong specifications (a sign flipped, a cancellation broken by per-arm weights, an indefinite V) are
falsified with a counterexample."""
import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import coopsym
from coopsym.control.registry import controller_spec
from coopsym.errors import ConfigError
from coopsym.lyapunov.region import region_analysis, region_plan
from coopsym.lyapunov.spec_region import spec_region, spec_region_claims
from coopsym.region import check_claim

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_controller.py"
OPTS = {"samples": 4000, "starts": 2, "seed": 1}


@pytest.fixture(scope="module")
def pdff():
    spec = controller_spec(f"{EXAMPLE}:SPEC")
    analysis = coopsym.analyse(coopsym.config("pdff", duration=2.0, alpha=1.0))
    return spec.lyapunov_spec, analysis


def _checks(lyap, analysis, widen=1.5):
    region = spec_region(lyap, analysis.setup, analysis.result, widen=widen)
    return {c.id: check_claim(c, region.restricted(c.function.name_in()), **OPTS)
            for c in spec_region_claims(lyap, analysis.setup)}


def test_the_example_claims_hold_over_the_region(pdff):
    lyap, analysis = pdff
    regional = region_analysis(analysis, **OPTS)
    ids = [c.id for c in regional.checks]
    assert ids == ["lyap.region.V_nonnegative", "lyap.region.closes_chain", "lyap.region.dissipation_nonpositive",
                   "lyap.region.internal_force_cancels", "lyap.region.disturbance_bounded_by_s_times_tau_d"]
    for c in regional.checks:
        assert c.verdict == "no counterexample", (c.id, c.worst_violation, c.worst_state)
        assert c.worst_violation <= 0 and c.samples == OPTS["samples"]
    # each region claim names the along-the-run check of the same claim, and that check exists
    along = {c.id for c in analysis.report.checks}
    assert {c.along for c in regional.checks if c.along} <= along
    assert not regional.unexpected
    # the box is the run's: arm 1's joint angles cover the run's, widened
    q1 = regional.region.signal("q1")
    run_q1 = np.asarray(analysis.result["q1"])
    assert np.all(np.asarray(q1.lo) < run_q1.min(axis=0)) and np.all(np.asarray(q1.hi) > run_q1.max(axis=0))


def test_the_closed_chain_is_closed(pdff):
    """On the closed-chain parametrization, every arm's payload pose equals arm 1's to 1e-9 after the Newton
    steps, at random states of the box (evaluated here, independent of the region checker)."""
    lyap, analysis = pdff
    claim = next(c for c in spec_region_claims(lyap, analysis.setup) if c.id == "lyap.region.closes_chain")
    region = spec_region(lyap, analysis.setup, analysis.result).restricted(claim.function.name_in())
    rng = np.random.default_rng(0)
    x = region.lo + rng.random((200, region.size)) * (region.hi - region.lo)
    sl = region.slices()
    vals = [float(claim.function(*[xi[sl[n]] for n in claim.function.name_in()])) for xi in x]
    assert max(vals) < 0


def _wrong(lyap, **changes):
    return dataclasses.replace(lyap, **changes)


def test_wrong_specifications_are_falsified(pdff):
    lyap, analysis = pdff
    base_terms = lyap.terms

    def flipped(arm):  # the dissipation with its sign flipped: now >= 0
        t = dict(base_terms(arm))
        t["dissipation"] = -t["dissipation"]
        return t

    def weighted(arm):  # arm i's internal-force power weighted by 1 + i: no longer cancels
        t = dict(base_terms(arm))
        t["internal_force"] = (1.0 + arm.index) * t["internal_force"]
        return t

    c = _checks(_wrong(lyap, terms=flipped), analysis)["lyap.region.dissipation_nonpositive"]
    assert c.verdict == "falsified" and c.worst_violation > 0 and c.worst_state is not None
    c = _checks(_wrong(lyap, terms=weighted), analysis)["lyap.region.internal_force_cancels"]
    assert c.verdict == "falsified" and c.worst_violation > 0

    def indefinite(arm):
        x = arm.log["x_err_view"]
        return lyap.V(arm) - 2.0 * ca.sumsqr(x) * 1e3

    c = _checks(_wrong(lyap, V=indefinite), analysis)["lyap.region.V_nonnegative"]
    assert c.verdict == "falsified" and c.worst_violation > 0


def test_a_specification_without_region_steps_is_a_clear_error():
    analysis = SimpleNamespace(setup=SimpleNamespace(config=SimpleNamespace(
        controller="mine", spec=SimpleNamespace(lyapunov_spec=object()))))
    with pytest.raises(ConfigError, match="controller 'mine' states no steps over a region"):
        region_plan(analysis)


@pytest.mark.slow  # a subprocess that compiles the example's loop and claims (~10-20 s); in-process above
def test_region_from_the_command_line_for_ones_own_controller(tmp_path):
    out = subprocess.run([sys.executable, "-m", "coopsym.cli", "lyapunov", "--controller", f"{EXAMPLE}:SPEC",
                          "--duration", "1", "--region", "--region-samples", "2000", "--json", "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(out.stdout)
    verdicts = {c["id"]: c["verdict"] for c in data["region_checks"]}
    assert verdicts["lyap.region.internal_force_cancels"] == "no counterexample"
    assert set(verdicts.values()) == {"no counterexample"}
    assert (tmp_path / "lyapunov_pdff_alpha0_1s_region.json").is_file()
