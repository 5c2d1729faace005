"""Scaling: derivation and compiled evaluation against Pinocchio on UR5 and Panda, derivation time against the
number of joints (2..7), and simulation time against the number of arms (2..4).

    .venv/bin/python benchmarks/scaling.py

Prints ONE JSON object (progress on stderr). Per-evaluation costs are measured in one batched compiled call of
10,000 states (coopsym) and in a Python loop over the same states (Pinocchio's crba, computeCoriolisMatrix and
computeJointTorqueRegressor), as in benchmarks/derive.py.
"""
from __future__ import annotations

import glob
import json
import math
import os
import statistics
import sys
import time

import numpy as np

N_STATES = 10_000


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def urdf_path(name: str) -> str | None:
    hits = glob.glob(os.path.join(sys.prefix, "lib", "python*", "site-packages", "cmeel.prefix", "share",
                                  "example-robot-data", "robots", "*", "urdf", name))
    return hits[0] if hits else None


def timed(fn, repeats=5):
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs), out


def robots(out: dict) -> None:
    import pinocchio as pin

    from coopsym.codegen import compile_function
    from coopsym.models.urdf import load_urdf
    from coopsym.symbolic.lagrange import derive_arm
    from coopsym.symbolic.regressor import linear_parameter_names, regressor

    for label, file, tip in (("ur5", "ur5_robot.urdf", None), ("panda", "panda.urdf", "panda_link8")):
        path = urdf_path(file)
        if path is None:
            out[label] = "example-robot-data not found"
            continue
        desc = load_urdf(path, tip_link=tip) if tip else load_urdf(path)
        derive_s, model = timed(lambda: derive_arm(desc, inertial="barycentric"))
        names = [n for n in linear_parameter_names(model) if not n.endswith(("viscous", "coulomb", "inertia"))]
        reg_s, reg = timed(lambda: regressor(model, names), repeats=3)
        n = model.dof
        rng = np.random.default_rng(0)
        Q, V, A = (rng.uniform(-math.pi, math.pi, (N_STATES, n)), rng.normal(size=(N_STATES, n)),
                   rng.normal(size=(N_STATES, n)))
        row = {"dof": n, "derive_s": derive_s, "regressor_s": reg_s}
        fM = compile_function(model.function("mass_matrix"))
        fC = compile_function(model.function("coriolis"))
        fY = compile_function(reg.function())
        fM.batch(Q), fC.batch(Q, V), fY.batch(Q, V, V, A)  # warm
        row["M_eval_us"] = timed(lambda: fM.batch(Q))[0] / N_STATES * 1e6
        row["C_eval_us"] = timed(lambda: fC.batch(Q, V))[0] / N_STATES * 1e6
        row["Y_eval_us"] = timed(lambda: fY.batch(Q, V, V, A))[0] / N_STATES * 1e6
        pm = pin.buildModelFromUrdf(path)
        if label == "panda":
            lock = [pm.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2") if pm.existJointName(j)]
            pm = pin.buildReducedModel(pm, lock, pin.neutral(pm))
        pd = pm.createData()
        if pm.nq != n:
            row["pinocchio"] = f"pinocchio model has nq = {pm.nq}, ours {n}: not compared"
        else:
            def loop(f):
                def run():
                    for k in range(N_STATES):
                        f(k)
                return run
            row["pin_M_eval_us"] = timed(loop(lambda k: pin.crba(pm, pd, Q[k])), 3)[0] / N_STATES * 1e6
            row["pin_C_eval_us"] = timed(loop(lambda k: pin.computeCoriolisMatrix(pm, pd, Q[k], V[k])), 3)[0] \
                / N_STATES * 1e6
            row["pin_Y_eval_us"] = timed(loop(lambda k: pin.computeJointTorqueRegressor(pm, pd, Q[k], V[k], A[k])),
                                         3)[0] / N_STATES * 1e6
            for key in ("M", "C", "Y"):
                row[f"{key}_ratio_pin_over_ours"] = row[f"pin_{key}_eval_us"] / row[f"{key}_eval_us"]
        out[label] = row
        log(f"{label}: {row}")


def dof_scaling(out: dict) -> None:
    from coopsym.symbolic.bodies import ArmDescription, Inertia, Joint, Link, Origin
    from coopsym.symbolic.lagrange import derive_arm

    rng = np.random.default_rng(1)
    rows = []
    for n in range(2, 8):
        links = tuple(
            Link(f"l{k}", Joint(f"j{k}", "revolute", tuple(rng.normal(size=3)),
                                Origin(tuple(rng.uniform(-0.3, 0.3, 3)), tuple(rng.uniform(-1, 1, 3)))),
                 mass=1.0, com=tuple(rng.uniform(-0.1, 0.1, 3)), inertia=Inertia(0.02, 0.02, 0.02))
            for k in range(n))
        desc = ArmDescription(f"chain{n}", links)
        t, model = timed(lambda: derive_arm(desc), repeats=3)
        rows.append({"dof": n, "derive_s": t, "M_instructions": model.function("mass_matrix").n_instructions(),
                     "C_instructions": model.function("coriolis").n_instructions()})
        log(f"dof {n}: {rows[-1]}")
    out["dof_scaling"] = rows


def arm_scaling(out: dict) -> None:
    import dataclasses

    from coopsym import runs as ex
    from coopsym.control.cac import cac_controller
    from coopsym.models import thesis as th
    from coopsym.sim.engine import build_loop
    from coopsym.symbolic.closed_chain import build_plant
    from coopsym.symbolic.cooperative import CooperativeDescription, derive_cooperative
    from coopsym.symbolic.payload import Grasp

    rows = []
    centre = th.INITIAL_PAYLOAD_POSE[:2]
    for m in (2, 3, 4):
        angles = [math.radians(160 - 360 * k / m) for k in range(m)]
        arms, grasps = [], []
        for k, a in enumerate(angles):
            world = a + th.INITIAL_PAYLOAD_POSE[2]
            base = centre + 0.55 * np.array([math.cos(world), math.sin(world)])
            arms.append(dataclasses.replace(th.thesis_arm(1, name=f"arm{k + 1}"),
                                            base=th.Origin((float(base[0]), float(base[1]), 0.0))))
            grasps.append(Grasp(0.12 * math.cos(a), 0.12 * math.sin(a), a + math.pi))
        desc = CooperativeDescription(tuple(arms), tuple(grasps), th.thesis_payload())
        t0 = time.perf_counter()
        model = derive_cooperative(desc)
        plant = build_plant(model)
        ctrl = cac_controller(model, ex.THESIS_TRAJECTORY, ex.THESIS_CAC_GAINS, 1e-3)
        derive_s = time.perf_counter() - t0
        loop = build_loop(plant, ctrl, 30000)
        qs = ex.ik_for_grasps(model, th.INITIAL_PAYLOAD_POSE, [np.array([1.0, -1.0, 0.5])] * m)
        X0 = ex.grasped_state(plant, th.INITIAL_PAYLOAD_POSE, np.zeros(3), qs)
        wall, (Zf, logs) = timed(lambda: loop.run(X0, 0.0), repeats=3)
        res = ex.package(ex.setup_of_loop(ex.make_config(), loop, ex.THESIS_TRAJECTORY), Zf, logs, wall)
        rows.append({"arms": m, "derive_s": derive_s, "compile_s": loop.compile_s, "sim_30s_wall_s": wall,
                     "final_position_error": res.summary["final_position_error"],
                     "diverged": res.diverged is not None})
        log(f"arms {m}: {rows[-1]}")
    out["arm_scaling"] = rows


def main() -> int:
    out: dict = {"benchmark": "scaling", "n_states": N_STATES}
    robots(out)
    dof_scaling(out)
    arm_scaling(out)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
