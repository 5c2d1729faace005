"""Audit of the thesis's printed model against the model derived from its physical description.

Each finding is a check with a stable id. ``passed`` means *what the thesis printed agrees with the
derivation (or with arithmetic)*; a failed check is a finding about the text, not an error of the audit. The
comparisons are numeric, at seeded random states.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..codegen import numeric
from ..checks import ArmFunctions, CheckReport, CheckResult, check_regressor_identity, check_skew, result, sample_states
from ..symbolic.fuzzy import afc_rule_count, hic_rule_count
from ..symbolic.lagrange import derive_arm
from ..symbolic.regressor import base_parameters
from ..models import thesis as th

_EPS = np.finfo(float).eps
TABLE_3_2_PARAMETERS = ("I1", "I2", "I3", "m1*", "m2*", "m3*", "I_col", "VV1", "VV2", "VV3", "VS1", "VS2", "VS3")


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1.0))


def audit_thesis(*, samples: int = 20, seed: int = 0) -> CheckReport:
    """Compare the printed M, Q, W, forward and inverse kinematics of Sec. 3.5 with the derived model."""
    desc = th.thesis_arm(1)
    model = derive_arm(desc)
    fns = ArmFunctions.of(model)
    states = sample_states(model.dof, samples, seed)
    vv = th.ARM["VV"]
    checks: list[CheckResult] = []

    worst = max(_rel(fns.mass_matrix(q), th.printed_M(q)) for q, *_ in states)
    checks.append(result("thesis.mass_matrix", worst, 1e3 * _EPS,
                         "derived M (Hessian of T in qd) vs the printed M_i with a, b, c from Table 3.2", samples,
                         "mass matrix"))

    worst = max(_rel(fns.coriolis(q, qd), th.printed_Q(q, qd) - vv * np.eye(3)) for q, qd, *_ in states)
    checks.append(result("thesis.coriolis", worst, 1e3 * _EPS,
                         "Christoffel C vs the velocity-dependent part of the printed Q_i (Q_i - diag(VV))",
                         samples, "Coriolis matrix"))

    worst = max(_rel(fns.friction(qd, qd), vv * qd + th.printed_W(qd)) for _, qd, *_ in states)
    checks.append(result("thesis.friction", worst, 1e3 * _EPS,
                         "derived F_v qd + F_c sign(qd) vs diag(Q_i) qd + W_i", samples, "friction"))

    skew = check_skew(fns, states, "thesis.skew.christoffel")
    checks.append(CheckResult("thesis.skew.christoffel", skew.passed, skew.max_residual, skew.tolerance,
                              "Mdot - 2C with C from Christoffel symbols: " + skew.detail, samples,
                              "skew symmetry (Christoffel C)"))

    printed = check_skew(fns, states, "thesis.skew.printed_Q", coriolis=th.printed_Q)
    quad_max, sym_err = -math.inf, 0.0
    for q, qd, _, _, x in states:
        N = fns.mass_matrix_dot(q, qd) - 2 * th.printed_Q(q, qd)
        quad_max = max(quad_max, float(x @ N @ x) / float(x @ x))
        sym_err = max(sym_err, float(np.abs(0.5 * (N + N.T) + 2 * vv * np.eye(3)).max()))
    dissipative = quad_max < 0 and sym_err < 1e3 * _EPS * 10
    checks.append(CheckResult(
        "thesis.skew.printed_Q", printed.passed, printed.max_residual, printed.tolerance,
        f"Mdot - 2Q with the printed Q is not skew-symmetric: Q carries viscous friction VV = {vv} on its diagonal. "
        f"Its symmetric part equals -2 diag(VV) (max deviation {sym_err:.2g}), so x^T (Mdot - 2Q) x = "
        f"-2 x^T F_v x < 0: the remainder is {'dissipative' if dissipative else 'NOT dissipative'} "
        f"(max x^T N x / |x|^2 over samples = {quad_max:.4g})",
        samples, "skew symmetry (printed Q)",
    ))

    pos_err = max(_rel(fns.fk(q)[1][:2], th.printed_fk(q)[:2]) for q, *_ in states)
    checks.append(result("thesis.fk_position", pos_err, 1e3 * _EPS,
                         "printed (x_e, y_e) vs the derived end-effector position", samples,
                         "forward kinematics: position"))

    def angle_error(a: float, b: float) -> float:
        return abs(math.remainder(a - b, 2 * math.pi))

    psi_printed = max(angle_error(fns.fk(q)[1][2], th.printed_fk(q)[2]) for q, *_ in states)
    psi_alt = max(angle_error(fns.fk(q)[1][2], q[1] + q[2]) for q, *_ in states)
    checks.append(result(
        "thesis.fk_orientation", psi_printed, 1e3 * _EPS,
        f"the printed psi_e = q1 + q2 disagrees with the derived orientation (max error {psi_printed:.3g} rad); "
        f"psi_e = q2 + q3 agrees (max error {psi_alt:.2g} rad), as the printed IK (q3 = psi - q2) and M "
        f"(I3 couples q2 and q3) imply",
        samples, "forward kinematics: orientation",
    ))

    checks.append(_ik_roundtrip(fns, samples))
    checks.append(_initial_offset())
    checks.append(check_regressor_identity(
        model, fns, states, "thesis", [th.PARAMETER_NAMES[p] for p in TABLE_3_2_PARAMETERS]))
    checks.append(_base_parameters(model))
    checks.append(_unused_parameters(model))
    checks.append(_rule_counts())
    meta = {"model": model.name, "samples": samples, "seed": seed, "grasp_offsets": th.GRASP_OFFSETS,
            "note": "numeric comparisons at seeded random states; passed = the printed text agrees",
            "initial_configuration": initial_configuration()}
    # Every row compares what the thesis printed: a disagreement is a finding about the text, not a failure.
    checks = [dataclasses.replace(c, finding=True) for c in checks]
    return CheckReport("audit of the thesis's printed model (Sec. 3.5) against the derivation", tuple(checks), meta)


def initial_configuration() -> dict:
    """Both arms at the initial payload pose (printed IK, derived FK): joint angles and the points to draw."""
    config: dict = {}
    for arm in (1, 2):
        frames = ArmFunctions.of(derive_arm(th.thesis_arm(arm)))
        q = th.printed_ik(th.end_effector_pose(th.INITIAL_PAYLOAD_POSE, arm), arm)
        link_frames = numeric_link_frames(arm, q)
        points = [f[:2, 3].tolist() for f in link_frames] + [frames.fk(q)[0][:2, 3].tolist()]
        config[f"arm{arm}"] = {"q": q.tolist(), "points": points}
    x, y, psi = th.INITIAL_PAYLOAD_POSE
    half = th.PAYLOAD["d"] / 2 * np.array([math.cos(psi), math.sin(psi)])
    config["payload"] = [[x - half[0], y - half[1]], [x + half[0], y + half[1]]]
    config["desired_path"] = [th.desired_payload_pose(t)[:2].tolist() for t in np.linspace(0.0, 30.0, 61)]
    return config


def numeric_link_frames(arm: int, q: np.ndarray) -> list[np.ndarray]:
    """Every link frame of the derived arm ``arm`` at q (the audit's drawing of the configuration)."""
    fn = numeric(derive_arm(th.thesis_arm(arm)).function("link_frames"), backend="vm")
    out = fn(q)
    return list(out) if isinstance(out, tuple) else [out]


def _ik_roundtrip(fns: ArmFunctions, samples: int) -> CheckResult:
    """Printed IK of each arm's end-effector pose (initial payload pose, then along x_d(t)), then derived FK."""
    poses = [th.INITIAL_PAYLOAD_POSE] + [th.desired_payload_pose(t) for t in np.linspace(0.0, 30.0, 7)]
    worst = worst_printed = 0.0
    for arm in (1, 2):
        arm_fns = fns if arm == 1 else ArmFunctions.of(derive_arm(th.thesis_arm(2)))
        for payload in poses:
            target = th.end_effector_pose(payload, arm)
            q = th.printed_ik(target, arm)
            err = arm_fns.fk(q)[1] - target
            err[2] = math.remainder(err[2], 2 * math.pi)
            worst = max(worst, float(np.abs(err).max()))
            perr = th.printed_fk(q, arm) - target
            worst_printed = max(worst_printed, abs(math.remainder(perr[2], 2 * math.pi)))
    return result(
        "thesis.ik_roundtrip", worst, 1e-12,
        f"printed IK of both arms' end-effector poses (initial payload pose {np.round(th.INITIAL_PAYLOAD_POSE, 4).tolist()} "
        f"and 7 poses of x_d(t)), then derived FK: max error {worst:.2g}; through the printed FK (psi = q1 + q2) "
        f"the orientation misses by up to {worst_printed:.3g} rad",
        2 * len(poses), "inverse kinematics round trip",
    )


def _initial_offset() -> CheckResult:
    """Sec. 3.5: the payload 'initially starts at (0.6, 0.6/sqrt3 - 0.2, pi/3 - 0.1), that is (0.1 m, 0.1 m,
    0.1 rad) off its desired initial position'."""
    offset = th.desired_payload_pose(0.0) - th.INITIAL_PAYLOAD_POSE
    stated = np.array([0.1, 0.1, 0.1])
    residual = float(np.abs(np.abs(offset) - stated).max())
    return result(
        "thesis.initial_offset", residual, 1e-12,
        f"x_d(0) - x(0) = ({offset[0]:.4f} m, {offset[1]:.4f} m, {offset[2]:.4f} rad); the text says "
        f"(0.1 m, 0.1 m, 0.1 rad). The y offset is 0.1/sqrt(3) = {0.1 / math.sqrt(3):.4f} m: the printed initial "
        f"pose and desired trajectory are used as printed",
        1, "initial pose offset",
    )


def _base_parameters(model) -> CheckResult:
    inertial = [th.PARAMETER_NAMES[p] for p in ("I1", "I2", "I3", "m1*", "m2*", "m3*", "I_col")]
    bp = base_parameters(model, inertial)
    # The printed M is parameterized by exactly four constants: a, b, c and I3.
    return result(
        "thesis.base_parameters", abs(bp.rank - 4), 0,
        f"rank of the inertial regressor over {len(inertial)} Table 3.2 inertial parameters = {bp.rank} "
        f"(the printed M has 4 constants: a, b, c, I3); regrouping: " + "; ".join(bp.regrouping(digits=4))
        + (f"; no effect: {', '.join(bp.no_effect)}" if bp.no_effect else ""),
        bp.samples, "base parameters",
    )


def _unused_parameters(model) -> CheckResult:
    names = [th.PARAMETER_NAMES[p] for p in TABLE_3_2_PARAMETERS]
    bp = base_parameters(model, names)
    unused = [p for p in TABLE_3_2_PARAMETERS if th.PARAMETER_NAMES[p] in bp.no_effect]
    unused_printed = [p for p in th.ARM if p not in th.PRINTED_SYMBOLS]
    return result(
        "thesis.unused_parameters", len(unused), 0,
        f"Table 3.2 parameters that enter neither the derived dynamics nor any printed matrix: "
        f"{', '.join(unused) or 'none'} (printed matrices: {', '.join(unused_printed) or 'none'} unused). "
        f"m1* cannot matter: link 1's frame origin is fixed and I1 is about the joint axis",
        bp.samples, "unused parameters",
    )


def _rule_counts() -> CheckResult:
    printed = [  # (what, printed value, computed value)
        ("full AFC, kappa=3, k=2: 3^10 (Sec. 6.2)", 59049, afc_rule_count(3, 2, reduced=False)),
        ("reduced AFC, kappa=3, k=2: 3*3^4 (Sec. 6.3)", 234, afc_rule_count(3, 2)),
        ("full HIC, kappa=3, k=2 (Sec. 7.3)", 6561, hic_rule_count(3, 2, reduced=False)),
        ("reduced HIC, kappa=3, k=2: 2(3)^2 + 3^4 (Sec. 7.3)", 99, hic_rule_count(3, 2)),
    ]
    afc, hic = afc_rule_count(5, 3), hic_rule_count(5, 3)
    ratio = 100.0 * hic / afc
    parts = [f"{what}: printed {p:,}, computed {c:,}" + ("" if p == c else " (SLIP)") for what, p, c in printed]
    parts.append(f"kappa=5, k=3: AFC {afc:,} rules, HIC {hic:,} rules, HIC/AFC = {ratio:.2f} % (printed 34.13 %)")
    residual = max([abs(p - c) for _, p, c in printed] + [abs(round(ratio, 2) - 34.13)])
    return result("thesis.rule_counts", residual, 0, "; ".join(parts), len(printed) + 1, "fuzzy rule counts")
