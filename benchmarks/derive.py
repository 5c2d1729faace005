"""Derivation and regressor-evaluation benchmark on the thesis's 3-DOF arm (coopsym vs sympy vs Pinocchio).

Prints ONE JSON object on stdout; progress and checks go to stderr. Run from the repository root:

    .venv/bin/python benchmarks/derive.py [--quick]

``--quick``: 3 coopsym and 1 sympy repetitions, 200 states, and the ambient compile cache (``regressor_compile_s``
is then a cache hit when the regressor was built before); the same keys.

What is timed (all on the same model, arm 1 of Sec. 3.5, in one process):

* ``coopsym_derive_s``: ``derive_arm(thesis_arm(1))`` + ``regressor(model, linear_parameter_names(model))`` +
  the Functions ``fk``, ``jacobian``, ``mass_matrix``, ``coriolis``, ``gravity``; median of repeats after a
  warm-up. Wall time (``perf_counter``) in ``*_derive_s`` and ``derive_speedup``; CPU time (``process_time``,
  what a loaded shared machine distorts least) in ``*_derive_cpu_s`` and ``derive_speedup_cpu``; the target
  (issue 24) is ``derive_target_speedup``.
* ``sympy_derive_s``: ``sympy.physics.mechanics`` on the same arm, every parameter symbolic:
  ``LagrangesMethod.form_lagranges_equations``, ``mass_matrix``, ``forcing``, the torque
  ``M qdd - forcing + VV qd + VS sign(qd)``, its Jacobian w.r.t. the same 13 linear parameters (the regressor),
  and ``trigsimp`` of M (what it takes to reach the printed ``b cos(q2 - q1)``); sympy's cache is cleared
  before every repeat. Its scope is narrower than coopsym's (no kinematics, no Jacobian, no Christoffel C, and
  its regressor is in (q, qd, qdd) rather than (q, qd, qr_dot, qr_ddot)), so the speed-up is a lower bound.
* ``regressor_eval_us``: Y(q, qd, qr_dot, qr_ddot) through the compiled C path,
  ``compile_function(reg.function()).batch(...)`` on ``n_states`` random states: the call alone, after a
  warm-up, per state (input checks and numpy reshaping in ``batch`` included). Compilation goes to a fresh
  temporary cache so ``regressor_compile_s`` is a real compile every run.
* ``pinocchio_regressor_eval_us``: ``pin.computeJointTorqueRegressor`` on the same arm built with relative RZ
  joints (the column's inertia as a massless body on joint 2, which spins at the absolute q2 rate), called in a
  Python loop over the same number of states, per state.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time

import casadi as ca
import numpy as np

COOPSYM_REPEATS = 15
SYMPY_REPEATS = 5
N_STATES = 10_000
SEED = 0


def log(*args) -> None:
    print(*args, file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------------------ coopsym
def coopsym_derive():
    from coopsym.models.thesis import thesis_arm
    from coopsym.symbolic.lagrange import derive_arm
    from coopsym.symbolic.regressor import linear_parameter_names, regressor

    t0 = time.perf_counter()
    model = derive_arm(thesis_arm(1))
    t1 = time.perf_counter()
    reg = regressor(model, linear_parameter_names(model))
    t2 = time.perf_counter()
    fns = [model.function(n) for n in ("fk", "jacobian", "mass_matrix", "coriolis", "gravity")]
    t3 = time.perf_counter()
    return model, reg, {"derive_arm_s": t1 - t0, "regressor_s": t2 - t1, "functions_s": t3 - t2}


# -------------------------------------------------------------------------------------------------- sympy
def sympy_derive():
    """The thesis arm by sympy.physics.mechanics; returns (stage times, M simplified, Y, symbols)."""
    import sympy as sp
    import sympy.physics.mechanics as me

    times = {}
    t0 = time.perf_counter()
    t = me.dynamicsymbols._t
    q = me.dynamicsymbols("q1 q2 q3")
    q1, q2, q3 = q
    qd = [x.diff(t) for x in q]
    qdd = [x.diff(t, 2) for x in q]
    I1, I2, I3, m1, m2, m3, Icol, l1, l2, r2 = sp.symbols("I1 I2 I3 m1 m2 m3 I_col l1 l2 r2", positive=True)
    VV = sp.symbols("VV1:4", positive=True)
    VS = sp.symbols("VS1:4", positive=True)
    N, A, B, W, D = (me.ReferenceFrame(n) for n in ("N", "A", "B", "W", "D"))
    A.orient_axis(N, N.z, q1)
    B.orient_axis(N, N.z, q2)
    W.orient_axis(N, N.z, q2 + q3)
    D.orient_axis(N, N.z, q2)
    O = me.Point("O")
    O.set_vel(N, 0)
    P2 = O.locatenew("P2", l1 * A.x)
    G2 = P2.locatenew("G2", r2 * B.x)
    P3 = P2.locatenew("P3", l2 * B.x)
    P2.v2pt_theory(O, N, A)
    G2.v2pt_theory(P2, N, B)
    P3.v2pt_theory(P2, N, B)
    bodies = [
        me.RigidBody("link1", O, A, m1, (me.inertia(A, 0, 0, I1), O)),
        me.RigidBody("link2", G2, B, m2, (me.inertia(B, 0, 0, I2), G2)),
        me.RigidBody("link3", P3, W, m3, (me.inertia(W, 0, 0, I3), P3)),
        me.RigidBody("column", O, D, 0, (me.inertia(D, 0, 0, Icol), O)),
    ]
    lm = me.LagrangesMethod(me.Lagrangian(N, *bodies), q)
    lm.form_lagranges_equations()
    M = lm.mass_matrix
    F = lm.forcing
    t1 = time.perf_counter()
    times["lagrange_s"] = t1 - t0
    tau = M * sp.Matrix(qdd) - F + sp.Matrix([VV[j] * qd[j] + VS[j] * sp.sign(qd[j]) for j in range(3)])
    # the same 13 parameters, in linear_parameter_names' order
    phi = [m1, I1, m2, I2, m3, I3, VV[0], VS[0], VV[1], VS[1], VV[2], VS[2], Icol]
    Y = tau.jacobian(phi)
    t2 = time.perf_counter()
    times["regressor_s"] = t2 - t1
    M_printed = sp.trigsimp(M)
    times["simplify_s"] = time.perf_counter() - t2
    syms = dict(q=q, qd=qd, qdd=qdd, I1=I1, I2=I2, I3=I3, m1=m1, m2=m2, m3=m3, Icol=Icol, l1=l1, l2=l2, r2=r2)
    return times, M_printed, Y, syms


def check_sympy_printed_form(M_printed, s) -> float:
    """Max |entry| of (sympy's simplified M - the printed M), symbolically; 0 when the printed form is reached."""
    import sympy as sp

    a = s["I1"] + (s["m2"] + s["m3"]) * s["l1"] ** 2
    b = s["m2"] * s["l1"] * s["r2"] + s["m3"] * s["l1"] * s["l2"]
    c = s["Icol"] + s["I2"] + s["I3"] + s["m2"] * s["r2"] ** 2 + s["m3"] * s["l2"] ** 2
    q1, q2, _ = s["q"]
    cb = b * sp.cos(q2 - q1)
    printed = sp.Matrix([[a, cb, 0], [cb, c, s["I3"]], [0, s["I3"], s["I3"]]])
    diff = sp.expand(M_printed - printed)
    has_products = any(e.has(sp.sin(q1) * sp.sin(q2)) for e in M_printed)  # unsimplified sin q1 sin q2 left?
    return 0.0 if diff == sp.zeros(3, 3) and not has_products else float("nan")


# ---------------------------------------------------------------------------------------------- pinocchio
def pinocchio_arm():
    import pinocchio as pin

    from coopsym.models.thesis import ARM as p

    model = pin.Model()
    rz = pin.JointModelRZ
    j1 = model.addJoint(0, rz(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(p["m1*"], np.zeros(3), np.diag([0.0, 0.0, p["I1"]])), pin.SE3.Identity())
    j2 = model.addJoint(j1, rz(), pin.SE3(np.eye(3), np.array([p["l1"], 0.0, 0.0])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(p["m2*"], np.array([p["r2"], 0.0, 0.0]), np.diag([0.0, 0.0, p["I2"]])),
                            pin.SE3.Identity())
    model.appendBodyToJoint(j2, pin.Inertia(0.0, np.zeros(3), np.diag([0.0, 0.0, p["I_col"]])), pin.SE3.Identity())
    j3 = model.addJoint(j2, rz(), pin.SE3(np.eye(3), np.array([p["l2"], 0.0, 0.0])), "j3")
    model.appendBodyToJoint(j3, pin.Inertia(p["m3*"], np.zeros(3), np.diag([0.0, 0.0, p["I3"]])), pin.SE3.Identity())
    model.gravity = pin.Motion.Zero()
    return model, model.createData()


def main() -> int:
    global COOPSYM_REPEATS, SYMPY_REPEATS, N_STATES
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 coopsym and 1 sympy repetitions, 200 states, the "
                                                         "ambient compile cache")
    quick = ap.parse_args().quick
    if quick:
        COOPSYM_REPEATS, SYMPY_REPEATS, N_STATES = 3, 1, 200
    import pinocchio as pin
    import sympy as sp
    from sympy.core.cache import clear_cache

    from coopsym.codegen import compile_function
    from coopsym.models.thesis import JOINT_MAP, thesis_arm
    from coopsym.symbolic.bodies import Coordinate
    from coopsym.symbolic.lagrange import derive_arm
    from coopsym.symbolic.regressor import random_states, stacked_regressor

    wall0 = time.perf_counter()
    out: dict = {"model": "thesis_arm(1) (Sec. 3.5, Table 3.2): 3 DOF, q1 q2 absolute, q3 relative, 1 rotor"}

    # ---- coopsym derivation
    t = time.perf_counter()
    model, reg, _ = coopsym_derive()
    first = time.perf_counter() - t
    runs, cpu_runs, cs_stages = [], [], []
    for _ in range(COOPSYM_REPEATS):
        t, c = time.perf_counter(), time.process_time()
        model, reg, st = coopsym_derive()
        runs.append(time.perf_counter() - t)
        cpu_runs.append(time.process_time() - c)
        cs_stages.append(st)
    out["coopsym_derive_s"] = statistics.median(runs)
    out["coopsym_derive_cpu_s"] = statistics.median(cpu_runs)
    out["coopsym_stages_s"] = {n: statistics.median(s[n] for s in cs_stages) for n in cs_stages[0]}
    out["coopsym_derive_first_s"] = first
    out["coopsym_derive_repeats"] = COOPSYM_REPEATS
    out["regressor_parameters"] = list(reg.names)
    log(f"coopsym derive: median {out['coopsym_derive_s'] * 1e3:.2f} ms over {COOPSYM_REPEATS} "
        f"(first {first * 1e3:.2f} ms); {len(reg.names)} parameters")

    # ---- sympy derivation
    sympy_runs, sympy_cpu, stages = [], [], []
    for k in range(SYMPY_REPEATS):
        clear_cache()  # no reuse of the previous repeat's cached expressions
        t, c = time.perf_counter(), time.process_time()
        st, M_printed, Y_sym, syms = sympy_derive()
        sympy_runs.append(time.perf_counter() - t)
        sympy_cpu.append(time.process_time() - c)
        stages.append(st)
        log(f"sympy derive {k + 1}/{SYMPY_REPEATS}: {sympy_runs[-1]:.3f} s "
            + ", ".join(f"{n} {v:.3f}" for n, v in st.items()))
    out["sympy_derive_s"] = statistics.median(sympy_runs)
    out["sympy_derive_repeats"] = SYMPY_REPEATS
    out["sympy_stages_s"] = {n: statistics.median(s[n] for s in stages) for n in stages[0]}
    out["derive_speedup"] = out["sympy_derive_s"] / out["coopsym_derive_s"]
    out["sympy_derive_cpu_s"] = statistics.median(sympy_cpu)
    out["derive_speedup_cpu"] = out["sympy_derive_cpu_s"] / out["coopsym_derive_cpu_s"]
    out["derive_target_speedup"] = 100
    out["sympy_printed_form_residual"] = check_sympy_printed_form(M_printed, syms)

    # ---- random states (the same for every evaluator)
    rng = np.random.default_rng(SEED)
    S = random_states(model.dof, N_STATES, rng)
    n = model.dof
    q, qd, qr_dot, qr_ddot = (S[:, k * n:(k + 1) * n] for k in range(4))

    # ---- coopsym compiled regressor; a fresh cache directory so the compile is real every run
    cache = tempfile.mkdtemp(prefix="coopsym_bench_")
    old_cache = os.environ.get("COOPSYM_CACHE")
    if not quick:
        os.environ["COOPSYM_CACHE"] = cache
    try:
        t = time.perf_counter()
        num = compile_function(reg.function())
        compile_point = time.perf_counter() - t
        Y_c, _ = num.batch(q, qd, qr_dot, qr_ddot)  # warm-up (no compile: one library serves every size)
        batch_runs = []
        for _ in range(5):
            t = time.perf_counter()
            Y_c, Yk_c = num.batch(q, qd, qr_dot, qr_ddot)
            batch_runs.append(time.perf_counter() - t)
    finally:
        if old_cache is None:
            os.environ.pop("COOPSYM_CACHE", None)
        else:
            os.environ["COOPSYM_CACHE"] = old_cache
        shutil.rmtree(cache, ignore_errors=True)
    batch_s = statistics.median(batch_runs)
    out["n_states"] = N_STATES
    out["regressor_backend"] = num.backend
    out["regressor_eval_us"] = batch_s / N_STATES * 1e6
    out["regressor_compile_s"] = compile_point
    out["regressor_output_nnz_per_state"] = int(reg.function().nnz_out(0))
    log(f"coopsym regressor ({num.backend}): {out['regressor_eval_us']:.3f} us/state "
        f"(batch of {N_STATES}: {batch_s * 1e3:.2f} ms), compile {out['regressor_compile_s']:.2f} s")

    # the same Y on CasADi's virtual machine (no compiler), for reference, and agreement with the C path
    t = time.perf_counter()
    Y_vm = stacked_regressor(reg, S).reshape(N_STATES, n, -1)
    out["regressor_eval_vm_us"] = (time.perf_counter() - t) / N_STATES * 1e6
    out["check_regressor_c_vs_vm_max_abs"] = float(np.abs(Y_c - Y_vm).max())

    # ---- Pinocchio
    pmodel, pdata = pinocchio_arm()
    T = np.array(JOINT_MAP)  # theta = T q
    th, thd, thdd = q @ T.T, qd @ T.T, qr_ddot @ T.T
    reg_fn = pin.computeJointTorqueRegressor
    for k in range(100):  # warm-up
        reg_fn(pmodel, pdata, th[k], thd[k], thdd[k])
    pin_runs = []
    for _ in range(3):
        t = time.perf_counter()
        for k in range(N_STATES):
            reg_fn(pmodel, pdata, th[k], thd[k], thdd[k])
        pin_runs.append(time.perf_counter() - t)
    out["pinocchio_regressor_eval_us"] = statistics.median(pin_runs) / N_STATES * 1e6
    out["regressor_eval_ratio"] = out["pinocchio_regressor_eval_us"] / out["regressor_eval_us"]
    log(f"pinocchio regressor: {out['pinocchio_regressor_eval_us']:.3f} us/state; ratio "
        f"{out['regressor_eval_ratio']:.2f} (>1: coopsym faster)")

    # ---- same arm? Pinocchio's torque (relative joints, mapped by T^T) vs coopsym's frictionless inverse dynamics
    desc0 = dataclasses.replace(thesis_arm(1), coordinates=tuple(Coordinate(f"q{j}") for j in (1, 2, 3)))
    invdyn = derive_arm(desc0).function("inverse_dynamics")
    phi_pin = np.concatenate([pmodel.inertias[i].toDynamicParameters() for i in range(1, pmodel.njoints)])
    worst_tau = worst_reg = 0.0
    for k in range(200):
        tau_pin = T.T @ pin.rnea(pmodel, pdata, th[k], thd[k], thdd[k])
        tau_cs = np.array(invdyn(q[k], qd[k], qr_ddot[k])).ravel()
        Yp = reg_fn(pmodel, pdata, th[k], thd[k], thdd[k])
        worst_tau = max(worst_tau, float(np.abs(tau_pin - tau_cs).max()))
        worst_reg = max(worst_reg, float(np.abs(T.T @ (Yp @ phi_pin) - tau_cs).max()))
    out["check_pinocchio_vs_coopsym_tau_max_abs"] = worst_tau
    out["check_pinocchio_regressor_times_params_vs_coopsym_tau_max_abs"] = worst_reg
    log(f"checks: C vs VM {out['check_regressor_c_vs_vm_max_abs']:.2e}; Pinocchio tau vs coopsym {worst_tau:.2e}; "
        f"Pinocchio Y pi vs coopsym tau {worst_reg:.2e}; sympy printed form residual "
        f"{out['sympy_printed_form_residual']}")

    out["notes"] = ("sympy scope: Lagrange equations, M, forcing, regressor d tau/d phi in (q, qd, qdd), trigsimp(M); "
                    "no kinematics/Jacobian/Christoffel C (coopsym's timing includes them), so derive_speedup is a "
                    "lower bound. Pinocchio: 3 x 30 regressor (10 barycentric parameters per joint), Python loop, "
                    "one call per state; coopsym: 3 x 13 regressor, one batched call (numpy reshaping included), a "
                    "compiled C loop over the states called through ctypes on the numpy buffers.")
    out["machine"] = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "pinocchio": pin.__version__,
        "sympy": sp.__version__,
        "numpy": np.__version__,
    }
    out["benchmark_wall_s"] = time.perf_counter() - wall0
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
