"""Scaling: derivation, instruction counts, compile time and compiled evaluation of the recursive and the
Lagrangian routes against Pinocchio and adam-robotics, growth with the number of joints, and the two-UR5 loop.

    .venv/bin/python benchmarks/scaling.py [--json] [--quick]

Prints ONE JSON object on stdout with --json (a short summary otherwise; progress on stderr). Per robot (the
thesis arm, UR5, Panda, Kinova j2s6s200 from example-robot-data) and per quantity Q in M, C, h (= C qd + G),
tau, Y (barycentric, qr = qd), fd (forward dynamics): ``instructions`` (SX instructions of our function, both
routes), ``compile_s`` (cold), ``<Q>_eval_us`` (per state, one batched compiled call over N states), the same
for Pinocchio (``pin_<Q>_eval_us``: crba, computeCoriolisMatrix, nonLinearEffects, rnea,
computeJointTorqueRegressor, aba, called in a Python loop over the states, so each call carries the binding's
overhead, measured as ``pin_call_overhead_us``; ours write into output buffers allocated once, as Pinocchio
writes into its Data) and adam-robotics (``adam_<Q>_eval_us`` for M, h, G, compiled
the same way as ours, fixed base: base pose identity, base velocity zero), and ``<Q>_ratio_pin_over_ours`` /
``<Q>_ratio_adam_over_ours`` (their time over ours, same run). Times are medians of 3 repetitions with
``<key>_range`` [min, max]; ``eval_native_us`` and ``ratio_pin_over_ours_native``: ours compiled with
``-O3 -march=native`` instead of the portable default (not in --quick). Top level: ``two_ur5_compile_s`` (the cooperative CAC loop of two UR5s, cache
cleared; ``two_ur5_flags``: at -O1/-O2/-O3 with the run time of 1000 steps), ``instruction_growth_exponent`` (the largest fitted exponent p of instructions ~ n^p over random
2-12-joint chains, recursive route; per quantity in ``instruction_growth_exponents``), ``eval_growth_exponent``,
``crossover`` (the routes compared on 2-7 joints) and ``flags`` (-O1/-O2/-O3 and -march=native: compile against
run time on the Panda); the Panda's ``function_set_s``: derived and every function compiled, cold. ``--quick`` (seconds
once its functions are in the compile cache): 200 states, 1 repetition, chains of 2, 3, 4 and 6 joints, the thesis arm
and the UR5 (``panda`` and ``kinova`` then say "skipped in --quick"), compiles into the ambient cache; the same
keys.
"""
from __future__ import annotations

import argparse
import glob
import json
import math
import os
import statistics
import sys
import tempfile
import time

import casadi as ca
import numpy as np

QUANTITIES = ("M", "C", "h", "tau", "Y", "fd")
CFG = {"states": 10_000, "repeats": 3, "dofs": tuple(range(2, 13)), "eval_dofs": (2, 3, 4, 6, 8, 10, 12),
       "eval_quantities": QUANTITIES, "lagrange_dofs": tuple(range(2, 8)), "lagrange_eval_dofs": (2, 3, 4, 5),
       "robots": ("ur5", "panda", "kinova"), "flags": True, "cold": True}
QUICK = {"states": 200, "repeats": 1, "dofs": (2, 3, 4, 6), "eval_dofs": (2, 4), "eval_quantities": ("M", "tau"),
         "lagrange_dofs": (2, 3), "lagrange_eval_dofs": (2,), "robots": ("ur5",), "flags": False, "cold": False}


def compile_dir(cfg):
    """Where a timed compile goes: a fresh temporary directory (a real compile), or with --quick the ambient
    compile cache (``directory=None``: a cache hit once built, so --quick's compile times say little)."""
    import contextlib

    return tempfile.TemporaryDirectory() if cfg["cold"] else contextlib.nullcontext(None)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def robots_dir() -> str:
    hits = glob.glob(os.path.join(sys.prefix, "lib", "python*", "site-packages", "cmeel.prefix", "share",
                                  "example-robot-data", "robots"))
    return hits[0] if hits else ""


def timed(fn, repeats):
    """(median, [min, max]) of ``repeats`` wall-clock runs of fn, and fn's last result."""
    runs, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs), [min(runs), max(runs)], out


def timed_batch(f, args, repeats):
    """``timed`` of one batched call of a compiled function into buffers allocated once (as Pinocchio reuses
    its Data): the time is the evaluation's, not the first touch of fresh output pages. One warm-up call."""
    out = f.output_buffers(args[0].shape[0])
    f.batch(*args, out=out)
    return timed(lambda: f.batch(*args, out=out), repeats)


def put(row: dict, key: str, seconds_range, scale: float = 1.0) -> None:
    median, rng, _ = seconds_range
    row[key] = median * scale
    row[f"{key}_range"] = [rng[0] * scale, rng[1] * scale]


def functions(model, reg) -> dict:
    """Our named functions per quantity (nominal parameters)."""
    q, qd = model.q, model.qd
    h = model.nominal(model.bias_torque())
    return {"M": model.function("mass_matrix"), "C": model.function("coriolis"),
            "h": ca.Function(f"{model.name}_bias", [q, qd], [h], ["q", "qd"], ["h"]),
            "tau": model.function("inverse_dynamics"), "Y": reg.function(), "fd": model.function("forward_dynamics")}


def inputs(Q, V, A, quantity):
    return {"M": (Q,), "C": (Q, V), "h": (Q, V), "tau": (Q, V, A), "Y": (Q, V, V, A), "fd": (Q, V, A)}[quantity]


def derive(desc, method, cfg):
    from coopsym.symbolic.lagrange import BARYCENTRIC_SUFFIXES, derive_arm
    from coopsym.symbolic.regressor import regressor

    names = [f"{link.name}.{s}" for link in desc.links for s in BARYCENTRIC_SUFFIXES]

    def run():
        model = derive_arm(desc, inertial="barycentric", method=method)
        return model, regressor(model, names)

    return timed(run, cfg["repeats"])


def robot_row(label, desc, urdf, joint_names, cfg) -> dict:
    from coopsym.codegen import compile_functions

    n = desc.dof
    row: dict = {"dof": n}
    t_rec = derive(desc, "recursive", cfg)
    t_lag = derive(desc, "lagrange", cfg)
    put(row, "derive_s", t_rec)
    put(row, "derive_lagrange_s", t_lag)
    ours = functions(*t_rec[2])
    lag = functions(*t_lag[2])
    row["instructions"] = {k: f.n_instructions() for k, f in ours.items()}
    row["instructions_lagrange"] = {k: f.n_instructions() for k, f in lag.items()}
    with compile_dir(cfg) as cold:
        t = time.perf_counter()
        compiled = dict(zip(ours, compile_functions(list(ours.values()), directory=cold)))
        row["compile_s"] = time.perf_counter() - t  # all six, cold, 2 compilers in parallel
    rng = np.random.default_rng(0)
    N = cfg["states"]
    Q, V, A = rng.uniform(-math.pi, math.pi, (N, n)), rng.normal(size=(N, n)), rng.normal(size=(N, n))
    for k, f in compiled.items():
        put(row, f"{k}_eval_us", timed_batch(f, inputs(Q, V, A, k), cfg["repeats"]), 1e6 / N)
    if cfg["flags"]:  # the non-portable option as well: -O3 -march=native (FMA, AVX on this CPU)
        from coopsym.codegen import compile_flags

        with tempfile.TemporaryDirectory() as cold:
            native = compile_functions(list(ours.values()), directory=cold, flags=compile_flags("-O3", native=True))
        row["eval_native_us"] = {k: timed_batch(f, inputs(Q, V, A, k), cfg["repeats"])[0] * 1e6 / N
                                 for k, f in zip(ours, native)}
    if label == "panda":
        row["function_set_s"] = function_set_seconds(desc)
    if label == "thesis":  # no URDF: the two routes compared with each other instead
        with compile_dir(cfg) as cold:
            comp_lag = dict(zip(lag, compile_functions(list(lag.values()), directory=cold)))
        for k, f in comp_lag.items():
            put(row, f"lagrange_{k}_eval_us", timed_batch(f, inputs(Q, V, A, k), cfg["repeats"]), 1e6 / N)
        return row
    pinocchio(row, urdf, joint_names, Q, V, A, cfg)
    adam(row, urdf, joint_names, Q, V, cfg)
    return row


def function_set_seconds(desc) -> float:
    """Wall time to derive an arm (recursive route) and compile every function ArmModel.function names plus the
    barycentric regressor, cold (2 compilers in parallel)."""
    from coopsym.codegen import compile_functions

    names = ("fk", "jacobian", "jacobian_dot", "mass_matrix", "mass_matrix_dot", "coriolis", "gravity",
             "friction", "inverse_dynamics", "forward_dynamics", "energy", "link_frames")
    with tempfile.TemporaryDirectory() as cold:
        t = time.perf_counter()
        model, reg = derive(desc, "recursive", {"repeats": 1})[2]
        compile_functions([model.function(nm) for nm in names] + [reg.function()], directory=cold)
        return time.perf_counter() - t


def pinocchio(row, urdf, joint_names, Q, V, A, cfg) -> None:
    import pinocchio as pin

    pm = pin.buildModelFromUrdf(urdf)
    lock = [j for j in range(1, pm.njoints) if pm.names[j] not in joint_names]
    if lock:
        pm = pin.buildReducedModel(pm, lock, pin.neutral(pm))
    perm = [pm.joints[pm.getJointId(nm)].idx_v for nm in joint_names]
    if pm.nv != len(joint_names) or perm != list(range(pm.nv)) or pm.nq != pm.nv:
        row["pinocchio"] = "joint order or continuous joints differ: not compared"
        return
    pd = pm.createData()
    N = Q.shape[0]
    calls = {"M": lambda k: pin.crba(pm, pd, Q[k]), "C": lambda k: pin.computeCoriolisMatrix(pm, pd, Q[k], V[k]),
             "h": lambda k: pin.nonLinearEffects(pm, pd, Q[k], V[k]), "tau": lambda k: pin.rnea(pm, pd, Q[k], V[k], A[k]),
             "Y": lambda k: pin.computeJointTorqueRegressor(pm, pd, Q[k], V[k], A[k]),
             "fd": lambda k: pin.aba(pm, pd, Q[k], V[k], A[k]), "overhead": lambda k: pd.M}
    for key, call in calls.items():
        def loop(call=call):
            for k in range(N):
                call(k)
        name = "pin_call_overhead_us" if key == "overhead" else f"pin_{key}_eval_us"
        put(row, name, timed(loop, cfg["repeats"]), 1e6 / N)
        if key != "overhead":
            row[f"{key}_ratio_pin_over_ours"] = row[name] / row[f"{key}_eval_us"]
            if "eval_native_us" in row:
                row.setdefault("ratio_pin_over_ours_native", {})[key] = row[name] / row["eval_native_us"][key]


def adam(row, urdf, joint_names, Q, V, cfg) -> None:
    try:
        from adam.casadi import KinDynComputations
    except ImportError as exc:
        row["adam"] = f"adam-robotics not importable: {exc}"
        return
    from coopsym.codegen import compile_functions

    n = len(joint_names)
    s, sd = ca.SX.sym("s", n), ca.SX.sym("sd", n)
    H, vb = ca.SX.eye(4), ca.SX.zeros(6)
    try:
        kd = KinDynComputations(urdf, list(joint_names), gravity=np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
        fns = {"M": ca.Function("adam_M", [s], [kd.mass_matrix_fun()(H, s)[6:, 6:]], ["q"], ["M"]),
               "h": ca.Function("adam_h", [s, sd], [kd.bias_force_fun()(H, s, vb, sd)[6:]], ["q", "qd"], ["h"]),
               "G": ca.Function("adam_G", [s], [kd.gravity_term_fun()(H, s)[6:]], ["q"], ["G"])}
    except Exception as exc:  # adam's own failure on this URDF (e.g. the Panda's mimic finger), reported as such
        row["adam"] = f"adam-robotics failed on this URDF: {type(exc).__name__}: {str(exc)[:200]}"
        return
    row["adam_instructions"] = {k: f.n_instructions() for k, f in fns.items()}
    with tempfile.TemporaryDirectory() as cold:
        t = time.perf_counter()
        compiled = dict(zip(fns, compile_functions(list(fns.values()), directory=cold)))
        row["adam_compile_s"] = time.perf_counter() - t
    N = Q.shape[0]
    for key, f in compiled.items():
        args = (Q,) if key in ("M", "G") else (Q, V)
        put(row, f"adam_{key}_eval_us", timed_batch(f, args, cfg["repeats"]), 1e6 / N)
    for key in ("M", "h"):
        row[f"{key}_ratio_adam_over_ours"] = row[f"adam_{key}_eval_us"] / row[f"{key}_eval_us"]
    row["tau_ratio_adam_h_over_ours"] = row["adam_h_eval_us"] / row["tau_eval_us"]  # adam has no tau(q, qd, qdd)


def robots(out: dict, cfg) -> None:
    from coopsym.models.thesis import thesis_arm
    from coopsym.models.urdf import import_urdf

    root = robots_dir()
    out["thesis"] = robot_row("thesis", thesis_arm(1), None, None, cfg)
    log(f"thesis: {out['thesis']}")
    for label, rel, tip in (("ur5", "ur_description/urdf/ur5_robot.urdf", None),
                            ("panda", "panda_description/urdf/panda.urdf", "panda_link8"),
                            ("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_link_6")):
        if label not in cfg["robots"]:
            out[label] = "skipped in --quick"
            continue
        path = os.path.join(root, rel)
        if not os.path.isfile(path):
            out[label] = "example-robot-data not found"
            continue
        imp = import_urdf(path, tip_link=tip)
        urdf_joint = {ident: name for name, ident in imp.joint_names.items()}
        joint_names = [urdf_joint[c.name] for c in imp.description.coordinates]
        out[label] = robot_row(label, imp.description, path, joint_names, cfg)
        log(f"{label}: {out[label]}")


def random_chain(n: int, rng):
    from coopsym.symbolic.bodies import ArmDescription, Inertia, Joint, Link, Origin

    links = tuple(
        Link(f"l{k}", Joint(f"j{k}", "revolute", tuple(rng.normal(size=3)),
                            Origin(tuple(rng.uniform(-0.3, 0.3, 3)), tuple(rng.uniform(-1, 1, 3)))),
             mass=1.0, com=tuple(rng.uniform(-0.1, 0.1, 3)), inertia=Inertia(0.02, 0.02, 0.02))
        for k in range(n))
    return ArmDescription(f"chain{n}", links)


def fit_exponent(ns, values) -> float:
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def dof_scaling(out: dict, cfg) -> None:
    """Random chains (random axes and origins, so nothing folds): instructions of the recursive route over
    ``dofs``, compiled evaluation over ``eval_dofs``; both routes over ``lagrange_dofs`` for the crossover."""
    from coopsym.codegen import compile_functions

    rows, cross = [], []
    for n in sorted(set(cfg["dofs"]) | set(cfg["lagrange_dofs"])):
        desc = random_chain(n, np.random.default_rng(n))
        row = {"dof": n}
        routes = ("recursive", "lagrange") if n in cfg["lagrange_dofs"] else ("recursive",)
        for method in routes:
            t = derive(desc, method, {"repeats": 1})
            fns = functions(*t[2])
            tag = "" if method == "recursive" else "lagrange_"
            row[f"{tag}derive_s"] = t[0]
            row[f"{tag}instructions"] = {k: f.n_instructions() for k, f in fns.items()}
            crossing = n in cfg["lagrange_eval_dofs"]
            if crossing or (method == "recursive" and n in cfg["eval_dofs"]):
                keep = tuple(k for k in QUANTITIES if (crossing and k in ("M", "C", "tau"))
                             or (method == "recursive" and n in cfg["eval_dofs"] and k in cfg["eval_quantities"]))
                with compile_dir(cfg) as cold:
                    c0 = time.perf_counter()
                    comp = dict(zip(keep, compile_functions([fns[k] for k in keep], directory=cold)))
                    row[f"{tag}compile_s"] = time.perf_counter() - c0
                N = cfg["states"]
                rng = np.random.default_rng(0)
                Q, V, A = rng.uniform(-3, 3, (N, n)), rng.normal(size=(N, n)), rng.normal(size=(N, n))
                row[f"{tag}eval_us"] = {k: timed_batch(f, inputs(Q, V, A, k), cfg["repeats"])[0] * 1e6 / N
                                        for k, f in comp.items()}
        if "lagrange_eval_us" in row and "eval_us" in row:
            cross.append({"dof": n, **{f"{k}_lagrange_over_recursive": row["lagrange_eval_us"][k] / row["eval_us"][k]
                                       for k in ("M", "C", "tau")}})
        rows.append(row)
        log(f"dof {n}: {row}")
    out["dof_scaling"] = rows
    ns = [r["dof"] for r in rows if r["dof"] in cfg["dofs"]]
    exps = {k: fit_exponent(ns, [r["instructions"][k] for r in rows if r["dof"] in cfg["dofs"]]) for k in QUANTITIES}
    out["instruction_growth_exponents"] = exps
    out["instruction_growth_exponent"] = max(exps.values())
    ev = [r for r in rows if "eval_us" in r and r["dof"] in cfg["eval_dofs"]]
    ev_exps = {k: fit_exponent([r["dof"] for r in ev], [r["eval_us"][k] for r in ev]) for k in cfg["eval_quantities"]}
    out["eval_growth_exponents"] = ev_exps
    out["eval_growth_exponent"] = max(ev_exps.values())
    out["crossover"] = cross


def two_ur5_compile(out: dict, cfg) -> None:
    """The cooperative CAC loop of two UR5s (src/coopsym/models/data/two_ur5.toml), compiled with an empty cache
    (--quick: the ambient cache); without --quick also at -O1 and -O3 ($COOPSYM_CFLAGS), each with the wall time
    of 1 s simulated (1000 steps)."""
    old = os.environ.get("COOPSYM_CACHE")
    old_flags = os.environ.get("COOPSYM_CFLAGS")
    with tempfile.TemporaryDirectory() as cold:
        if cfg["cold"]:
            os.environ["COOPSYM_CACHE"] = cold
        try:
            from coopsym import runs as ex
            from coopsym.sim.engine import build_loop

            system = os.path.join(os.path.dirname(__file__), "..", "src", "coopsym", "models", "data",
                                  "two_ur5.toml")
            t0 = time.perf_counter()
            # the system file's [system.scenario] gives the UR5s' 6-joint gains (the thesis's are 3-joint)
            setup = ex.setup_run(ex.with_scenario(ex.make_config("cac", model=system, duration=1.0)))
            out["two_ur5_setup_s"] = time.perf_counter() - t0
            out["two_ur5_compile_s"] = setup.loop.compile_s
            out["two_ur5_arm_method"] = setup.model.arms[0].arm.method
            if cfg["flags"]:
                X0 = ex.initial_state(setup)
                levels = {}
                for level in ("-O1", "-O2", "-O3"):
                    os.environ["COOPSYM_CFLAGS"] = level
                    os.environ["COOPSYM_CACHE"] = tempfile.mkdtemp(dir=cold)
                    lp = build_loop(setup.plant, setup.controller, 1000)
                    levels[level] = {"compile_s": lp.compile_s, "run_1000_steps_s": timed(lambda: lp.run(X0, 0.0), 3)[0]}
                out["two_ur5_flags"] = levels
            else:
                out["two_ur5_flags"] = "skipped in --quick"
        finally:
            for key, value in (("COOPSYM_CACHE", old), ("COOPSYM_CFLAGS", old_flags)):
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
    log(f"two_ur5: compile {out['two_ur5_compile_s']:.1f} s")


def flag_study(out: dict, cfg) -> None:
    """Compile time against run time of the Panda's C and Y at -O1, -O2, -O3 (and -O3 -march=native)."""
    from coopsym.codegen import compile_flags, compile_functions
    from coopsym.models.urdf import load_urdf

    path = os.path.join(robots_dir(), "panda_description/urdf/panda.urdf")
    if not os.path.isfile(path):
        out["flags"] = "example-robot-data not found"
        return
    model, reg = derive(load_urdf(path, tip_link="panda_link8"), "recursive", {"repeats": 1})[2]
    fns = functions(model, reg)
    keep = ("M", "C", "tau", "Y", "fd")
    N = cfg["states"]
    rng = np.random.default_rng(0)
    Q, V, A = rng.uniform(-3, 3, (N, 7)), rng.normal(size=(N, 7)), rng.normal(size=(N, 7))
    rows = {}
    levels = (("-O1", False), ("-O2", False), ("-O3", False), ("-O3", True))
    for level, native in levels:
        name = level + (" -march=native" if native else "")
        row = {}
        with tempfile.TemporaryDirectory() as cold:
            for k in keep:  # one at a time: compile time per function, not shared cores
                t = time.perf_counter()
                f = compile_functions([fns[k]], flags=compile_flags(level, native=native), directory=cold, jobs=1)[0]
                row[f"{k}_compile_s"] = time.perf_counter() - t
                row[f"{k}_eval_us"] = timed_batch(f, inputs(Q, V, A, k), cfg["repeats"])[0] * 1e6 / N
        rows[name] = row
        log(f"flags {name}: {row}")
    out["flags"] = rows


def summary(out: dict) -> str:
    lines = []
    for label in ("ur5", "panda", "kinova"):
        r = out.get(label)
        if isinstance(r, dict):
            ratios = ", ".join(f"{q} {r.get(f'{q}_ratio_pin_over_ours', float('nan')):.2f}x" for q in QUANTITIES)
            lines.append(f"{label}: Pinocchio time / ours: {ratios}")
    lines.append(f"two_ur5_compile_s: {out.get('two_ur5_compile_s')}")
    lines.append(f"instruction_growth_exponent: {out.get('instruction_growth_exponent'):.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the JSON object on stdout")
    ap.add_argument("--quick", action="store_true", help="200 states, 1 repetition, 4 chain sizes, the thesis arm and the UR5, the ambient cache")
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else CFG
    t0 = time.perf_counter()
    out: dict = {"benchmark": "scaling", "quick": args.quick, "n_states": cfg["states"], "repeats": cfg["repeats"],
                 "cflags": " ".join(__import__("coopsym.codegen", fromlist=["x"]).default_flags())}
    two_ur5_compile(out, cfg)
    robots(out, cfg)
    dof_scaling(out, cfg)
    if cfg["flags"]:
        flag_study(out, cfg)
    else:
        out["flags"] = "skipped in --quick"
    out["wall_s"] = time.perf_counter() - t0
    print(json.dumps(out) if args.json else summary(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
