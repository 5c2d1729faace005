"""Proof steps over regions (coopsym.region, coopsym.thesis.proof_regions): enclosures that contain every value,
exact identity certificates that catch a perturbation of 1e-12, wrong claims falsified, the CAC's steps proven
and its alpha = 1 derivative falsified near the origin with a residual set the run settles into."""
import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from coopsym.region import (Region, RegionClaim, Signal, check_claim, identity_test, program, prove_nonpositive,
                            residual_level)
from coopsym.region.intervals import evaluate


def _random_function(rng, n=3, depth=6):
    """A random expression of n inputs over the operations with interval rules."""
    x = ca.SX.sym("x", n)
    pool = [x[i] for i in range(n)] + [ca.SX(float(rng.uniform(-2, 2)))]
    for _ in range(depth):
        a, b = (pool[k] for k in rng.integers(0, len(pool), 2))
        op = rng.integers(0, 9)
        pool.append([a + b, a - b, a * b, a / (b * b + 0.5), ca.sin(a), ca.cos(a * b), a * a,
                     ca.exp(0.3 * a), ca.sqrt(b * b + 0.1)][op])
    return ca.Function("g", [x], [pool[-1] + pool[-2]], ["x"], ["y"])


def test_interval_enclosures_contain_every_sampled_value():
    rng = np.random.default_rng(3)
    for trial in range(30):
        fn = _random_function(rng)
        lo = rng.uniform(-2, 1, (40, 3))
        hi = lo + rng.uniform(0, 1.5, (40, 3))
        f_lo, f_hi = evaluate(program(fn), [(lo, hi)])[0]
        pts = lo[:, None, :] + rng.random((40, 200, 3)) * (hi - lo)[:, None, :]
        vals = np.asarray(fn.map(40 * 200)(pts.reshape(-1, 3).T)).reshape(40, 200)
        ok = np.isnan(vals) | ((vals >= f_lo[:, :1]) & (vals <= f_hi[:, :1]))
        assert ok.all(), f"trial {trial}: a value outside its enclosure"


def test_intervals_are_tight_on_a_monotone_function():
    x = ca.SX.sym("x")
    fn = ca.Function("g", [x], [ca.exp(x) + x])
    lo, hi = evaluate(program(fn), [(np.array([[0.0]]), np.array([[1.0]]))])[0]
    assert lo[0, 0] <= 1.0 and hi[0, 0] >= np.e + 1
    assert hi[0, 0] - lo[0, 0] < (np.e + 1 - 1.0) * (1 + 1e-12)


def test_identity_certificate_proves_and_refutes():
    q = ca.SX.sym("q", 2)
    angle = {(0, 0), (0, 1)}
    ident = ca.cos(q[1] - q[0]) - ca.cos(q[1]) * ca.cos(q[0]) - ca.sin(q[1]) * ca.sin(q[0])
    t = identity_test(program(ca.Function("f", [q], [ident])), angle)
    assert t.proven and t.abstracted == ()
    # an angle offset by pi and 2 q: still exact
    ident2 = ca.sin(2 * q[0] - np.pi) + 2 * ca.sin(q[0]) * ca.cos(q[0])
    assert not identity_test(program(ca.Function("f", [q], [ident2])), angle).proven  # sin(pi) is not 0 in doubles
    ident3 = ca.sin(2 * q[0]) - 2 * ca.sin(q[0]) * ca.cos(q[0])
    assert identity_test(program(ca.Function("f", [q], [ident3])), angle).proven
    # a perturbation of 1e-12 is caught exactly
    bad = ident + 1e-12 * ca.sin(q[0]) * ca.cos(q[1])
    t_bad = identity_test(program(ca.Function("f", [q], [bad])), angle)
    assert not t_bad.zero and t_bad.disproven
    # an exp abstracted as an unknown function: two copies of it still agree
    e = ca.exp(-q[0] / 6.6) - ca.exp(-q[0] / 6.6) * 1.0
    t_e = identity_test(program(ca.Function("f", [q], [e * q[1]])), set())
    assert t_e.proven


def test_branch_and_bound_proves_a_quadratic_form_and_finds_a_counterexample():
    s = ca.SX.sym("s", 4)
    K = ca.diag(ca.DM([3.0, 2.0, 1.0, 0.5]))
    neg = ca.Function("v", [s], [-ca.mtimes(s.T, ca.mtimes(K, s))])
    bb = prove_nonpositive(program(neg), lambda p: np.asarray(neg.map(p.shape[0])(p.T)).ravel(), -np.ones(4),
                           np.ones(4), splits=[(j, 0.0) for j in range(4)])
    assert bb.proven and bb.undecided_fraction == 0.0
    # a sign condition that fails on a sliver of the box: the search returns a point where it fails
    bad = ca.Function("v", [s], [-ca.mtimes(s.T, ca.mtimes(K, s)) + 0.01 * s[0]])
    bb2 = prove_nonpositive(program(bad), lambda p: np.asarray(bad.map(p.shape[0])(p.T)).ravel(), -np.ones(4),
                            np.ones(4), splits=[(j, 0.0) for j in range(4)])
    assert not bb2.proven and bb2.counterexample is not None
    assert float(bad(bb2.counterexample)) > 0


@pytest.fixture(scope="module")
def cac_runs():
    from coopsym.runs import make_config, setup_run, simulate_partial, with_scenario

    out = {}
    for alpha in (0.0, 1.0):
        setup = setup_run(with_scenario(make_config("cac", alpha=alpha, duration=4.0)))
        out[alpha] = (setup, simulate_partial(setup))
    return out


def test_cac_proof_steps_proven_on_the_default_region(cac_runs):
    from coopsym.thesis.proof_regions import default_region, proof_claims

    setup, res = cac_runs[0.0]
    region = default_region(setup, res)
    verdicts = {}
    for claim in proof_claims(setup):
        r = check_claim(claim, region.restricted(claim.function.name_in()), samples=4000, starts=2, certify=True)
        verdicts[r.id] = r
    for name in ("skew_arm1", "skew_arm2", "internal_force_cancel", "adaptation_vanish_arm1",
                 "adaptation_vanish_arm2", "dissipation", "vdot_alpha0"):
        assert verdicts[f"lyap.region.{name}"].verdict == "proven", (name, verdicts[f"lyap.region.{name}"])
    assert verdicts["lyap.region.skew_arm1"].certificate["log10_error_probability"] < -100


def test_wrong_claims_are_falsified(cac_runs):
    """A test's own specification: the dissipation with a sign flipped, and the adaptation step with a regressor
    perturbed by 0.1 %: both falsified, with the state named."""
    from coopsym.thesis.proof_regions import adaptation_claim, default_region, proof_gains
    from coopsym.symbolic.regressor import regressor

    setup, res = cac_runs[0.0]
    region = default_region(setup, res)
    s = ca.SX.sym("s1", 3)
    flipped = RegionClaim("flipped", "+s^T K s <= 0", "nonpositive",
                          ca.Function("f", [s], [ca.mtimes(s.T, ca.mtimes(ca.diag(ca.DM([30.0, 30, 5])), s))],
                                      ["s1"], ["value"]))
    r = check_claim(flipped, region.restricted(["s1"]), samples=2000, starts=2, certify=True)
    assert r.verdict == "falsified" and set(r.worst_state) == {"s1"} and r.worst_violation > 0
    # the adaptation term with Y -> 1.001 Y in its s^T Y phi~ part
    good = adaptation_claim(setup.model.arms[0], setup, proof_gains(setup)[0], (0.5, 0.5, 0.5))
    fn = good.function
    q, qd, t, ph = (ca.SX.sym(n, fn.nnz_in(n)) for n in fn.name_in())
    res_, scale = fn(q, qd, t, ph)
    dm = setup.model.arms[0]
    from coopsym.control.reference import sliding_reference
    g = proof_gains(setup)[0]
    _, s1, qr_dot, qr_ddot, _, _ = sliding_reference(dm, setup.trajectory, g.gamma, g.K_i, g.squeeze,
                                                     fd_frame=g.fd_frame, fd_angle=g.fd_angle)(q, qd, t)
    Y, _ = regressor(dm, ("payload.mass",)).function()(q, qd, qr_dot, qr_ddot, ca.DM([0.5] * 3))
    perturbed = res_ + 1e-3 * ca.mtimes(s1.T, ca.mtimes(Y, ph))
    claim = RegionClaim("perturbed", "adaptation with Y perturbed", "identity",
                        ca.Function("p", [q, qd, t, ph], [perturbed, scale], list(fn.name_in()),
                                    ["residual", "scale"]), tolerance=1e-9, atol=1e-12)
    r2 = check_claim(claim, region.restricted(fn.name_in()), samples=2000, starts=2)
    assert r2.verdict == "falsified" and r2.worst_violation > 1e-6


def test_cac_alpha1_vdot_falsified_near_the_origin_with_a_residual_set(cac_runs):
    from coopsym.thesis.proof_regions import default_region, proof_claims, residual_set

    setup, res = cac_runs[1.0]
    region = default_region(setup, res)
    vdot = [c for c in proof_claims(setup) if c.id.startswith("lyap.region.vdot")][0]
    r = check_claim(vdot, region.restricted(vdot.function.name_in()), samples=20000, starts=4)
    assert r.verdict == "falsified" and r.expected.startswith("holds only outside")
    s_box = max(max(abs(v) for v in region.signal("s1").lo + region.signal("s1").hi), 1e-9)
    assert np.linalg.norm(r.worst_state["s1"]) < 0.2 * s_box * np.sqrt(3)  # near the origin of s
    out = residual_set(setup, region=region, controller="cac", alpha=1.0, res=res, seeds=[r.worst_state],
                       samples=5000, starts=3)
    assert out["level"] > 0 and out["x_err_bound"] > 0
    assert out["run_settled_V_s"] < out["level"]  # the run settles inside the estimated residual set


def test_residual_level_of_a_scalar_uub_example():
    """Vdot = -k s^2 + d s with |d| <= D: Vdot >= 0 for 0 <= s <= d/k, so max V = 1/2 (D/k)^2."""
    s, d = ca.SX.sym("s"), ca.SX.sym("d")
    V = ca.Function("V", [s], [0.5 * s * s], ["s"], ["V"])
    Vd = ca.Function("Vd", [s, d], [-2.0 * s * s + d * s], ["s", "d"], ["Vdot"])
    region = Region((Signal("s", (-1.0,), (1.0,)), Signal("d", (-0.5,), (0.5,))))
    out = residual_level(V, Vd, region, samples=4000, starts=4)
    assert out["level"] == pytest.approx(0.5 * (0.5 / 2.0) ** 2, rel=1e-4)


def test_region_refuses_bad_bounds():
    from coopsym.errors import ConfigError

    with pytest.raises(ConfigError, match="lower bound above"):
        Region((Signal("s", (1.0,), (0.0,)),))
    with pytest.raises(ConfigError, match="finite"):
        Region((Signal("s", (0.0,), (np.inf,)),))


def test_cli_region_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "coopsym.cli", "lyapunov", "--controller", "cac", "--duration", "2",
                          "--region", "--certify", "--region-samples", "2000", "--json", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(out.stdout)
    keys = {"id", "claim", "verdict", "worst_violation", "worst_state", "samples", "starts", "seconds"}
    assert data["region_checks"] and all(keys <= set(c) for c in data["region_checks"])
    verdicts = {c["id"]: c["verdict"] for c in data["region_checks"]}
    assert verdicts["lyap.region.skew_arm1"] == "proven"
    assert verdicts["lyap.region.internal_force_cancel"] == "proven"
    assert verdicts["lyap.region.dissipation"] == "proven"
    assert list(tmp_path.glob("lyapunov_cac_alpha0*_region.json"))  # the stem carries --duration
    bad = subprocess.run([sys.executable, "-m", "coopsym.cli", "lyapunov", "--certify", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--region only" in bad.stderr


def test_benchmark_quick_prints_its_keys():
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "region.py"
    out = subprocess.run([sys.executable, str(script), "--quick", "--json"], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(out.stdout)
    assert data["benchmark"] == "region" and data["claims"]
    for row in data["claims"].values():
        assert {"samples_per_second_c", "samples_per_second_vm", "ratio_c_over_vm", "certify_seconds",
                "verdict", "certificate"} <= set(row)


def test_the_regions_page_runs_as_printed(capsys):
    from pathlib import Path

    from test_docs import _code_blocks

    blocks = _code_blocks((Path(__file__).resolve().parents[1] / "docs" / "regions.rst").read_text())
    assert len(blocks) >= 3
    namespace: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/regions.rst block {k + 1}", "exec"), namespace)
    out = capsys.readouterr().out.split("\n")
    assert out[0] == "proven"
    assert out[1].startswith("falsified {'s': [")
    assert out[2] == "True"
    assert out[3] == "0.03125"


@pytest.mark.slow
def test_afc_alpha0_vdot_falsified_near_the_origin(tmp_path):
    """The AFC's V-dot with the approximation error the run measured: falsified near s = 0, a residual set, and
    the run settling inside it (a monitored 10 s run with a Theta* fit)."""
    out = subprocess.run([sys.executable, "-m", "coopsym.cli", "lyapunov", "--controller", "afc", "--duration", "10",
                          "--region", "--region-samples", "20000", "--json", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=3000)
    assert out.returncode in (0, 1), out.stderr[-2000:]
    data = json.loads(out.stdout)
    vdot = [c for c in data["region_checks"] if c["id"] == "lyap.region.vdot_alpha0"][0]
    assert vdot["verdict"] == "falsified"
    res = data["residual_set"]
    assert res["level"] > 0 and res["run_settled_V_s"] <= res["level"]
    assert all(c["verdict"] != "falsified" for c in data["region_checks"] if c["expected"] == "holds everywhere")
