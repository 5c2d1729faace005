"""Spatial payloads (k0 = 6, ZYX Euler chart), spatial arms (UR5 from example-robot-data), redundant arms.

References are independent of coopsym's derivation where possible: a Newton-Euler rigid body mapped through
T(eta), finite differences, the geometric Jacobian's twist, energy conservation of the closed chain.
"""
import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from coopsym import runs as ex
from coopsym.codegen import compile_function
from coopsym.control.base import zero_controller
from coopsym.control.cac import CACGains, NullSpace, cac_controller
from coopsym.control.hic import HICGains, hic_controller
from coopsym.control.reference import ExponentialTrajectory
from coopsym.errors import ConfigError, ModelError
from coopsym.models.system_file import system_from_dict
from coopsym.models.urdf import example_robot_data_dir
from coopsym.sim.engine import build_loop
from coopsym.symbolic.bodies import ArmDescription, Inertia, Joint, Link, Origin
from coopsym.symbolic.closed_chain import build_plant
from coopsym.symbolic.cooperative import CooperativeDescription, derive_cooperative, internal_forces
from coopsym.symbolic.kinematics import rpy_matrix
from coopsym.symbolic.payload import (Grasp, PayloadDescription, SpatialGrasp, angular_velocity_map, derive_payload,
                                      grasp_map, grasp_pose_map, payload_pose_from_frame, wrench_from_generalized)

EPS = np.finfo(float).eps
BOX = PayloadDescription(mass=2.0, inertia=(2 * 0.08 / 12, 2 * 0.2 / 12, 2 * 0.2 / 12), kind="spatial",
                         gravity=(0.0, 0.0, -9.81))


# ----------------------------------------------------------------------------------- numpy references
def T_np(eta):
    """omega_world = T eta_dot for R = Rz(yaw) Ry(pitch) Rx(roll), written from the rotation's factors:
    omega = yaw_dot e_z + pitch_dot Rz e_y + roll_dot Rz Ry e_x."""
    _, p, y = eta
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    return np.column_stack([Rz @ Ry @ np.array([1.0, 0, 0]), Rz @ np.array([0, 1.0, 0]), np.array([0, 0, 1.0])])


def newton_euler(desc, x, xd, xdd):
    """Generalized force [f; T^T n] of a rigid body: m pdd = f + m g, I_w omegadot + omega x I_w omega = n."""
    eta, eta_d, eta_dd = x[3:], xd[3:], xdd[3:]
    T = T_np(eta)
    h = 1e-30
    T_dot = T_np(eta + 1j * h * eta_d).imag / h  # complex step: exact to round-off
    omega = T @ eta_d
    omega_dot = T @ eta_dd + T_dot @ eta_d
    R = rpy_matrix(eta)
    I_w = R @ np.diag(desc.inertia) @ R.T
    n = I_w @ omega_dot + np.cross(omega, I_w @ omega)
    f = desc.mass * (xdd[:3] - np.asarray(desc.gravity))
    return np.concatenate([f, T.T @ n])


def payload_functions(desc):
    pm = derive_payload(desc)
    M0, Q0, W0 = pm.params.substitute([pm.M0, pm.Q0, pm.W0])
    return ca.Function("payload", [pm.x, pm.xd], [M0, Q0, W0])


def random_pose(rng):
    return np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-1.2, 1.2, 3)])


# ------------------------------------------------------------------------------------- the payload
def test_spatial_payload_matches_newton_euler():
    fn = payload_functions(BOX)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        x, xd, xdd = random_pose(rng), rng.normal(size=6), rng.normal(size=6)
        M0, Q0, W0 = (np.array(v) for v in fn(x, xd))
        ours = M0 @ xdd + Q0 @ xd + W0.ravel()
        ref = newton_euler(BOX, x, xd, xdd)
        worst = max(worst, np.abs(ours - ref).max() / np.abs(ref).max())
    assert worst < 1e3 * EPS
    # and the reference is sensitive: dropping the gyroscopic term omega x I_w omega (Q0 = 0) is caught
    x, xd, xdd = random_pose(rng), rng.normal(size=6), rng.normal(size=6)
    M0, Q0, W0 = (np.array(v) for v in fn(x, xd))
    assert np.abs(M0 @ xdd + W0.ravel() - newton_euler(BOX, x, xd, xdd)).max() > 1e-3


def test_spatial_payload_inertia_is_the_pulled_back_world_inertia():
    fn = payload_functions(BOX)
    x = np.array([0.1, 0.2, 0.3, 0.4, -0.5, 0.6])
    M0 = np.array(fn(x, np.zeros(6))[0])
    R, T = rpy_matrix(x[3:]), T_np(x[3:])
    np.testing.assert_allclose(M0[:3, :3], BOX.mass * np.eye(3), atol=1e-15)
    np.testing.assert_allclose(M0[3:, 3:], T.T @ R @ np.diag(BOX.inertia) @ R.T @ T, atol=1e-15)
    assert np.abs(M0[:3, 3:]).max() == 0.0


def test_christoffel_form_makes_2Q0_minus_M0dot_skew():
    fn = payload_functions(BOX)
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(10):
        x, xd = random_pose(rng), rng.normal(size=6)
        M0, Q0, _ = (np.array(v) for v in fn(x, xd))
        M0_dot = (np.array(fn(x + h * xd, xd)[0]) - np.array(fn(x - h * xd, xd)[0])) / (2 * h)  # independent
        N = 2 * Q0 - M0_dot
        scale = np.abs(M0_dot).max()
        assert scale > 1e-2 * np.abs(M0[3:, 3:]).max()  # not trivially skew: Mdot0 is non-zero (and symmetric)
        assert np.abs(N + N.T).max() < 1e-6 * scale  # central differences: relative error ~ h^2


def test_angular_velocity_map_and_its_singularity():
    rng = np.random.default_rng(2)
    eta_sym = ca.SX.sym("eta", 3)
    T_fn = ca.Function("T", [eta_sym], [angular_velocity_map(eta_sym)])
    h = 1e-6
    for _ in range(10):
        eta, eta_d = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        R_dot = (rpy_matrix(eta + h * eta_d) - rpy_matrix(eta - h * eta_d)) / (2 * h)
        W = R_dot @ rpy_matrix(eta).T  # [omega]x
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        T = np.array(T_fn(eta))
        np.testing.assert_allclose(T @ eta_d, omega, atol=1e-8)
        assert np.linalg.det(T) == pytest.approx(math.cos(eta[1]), abs=1e-14)
    assert np.linalg.matrix_rank(np.array(T_fn([0.3, math.pi / 2, -0.2]))) == 2  # pitch = 90 deg


def test_spatial_grasp_map_against_finite_differences_and_twists():
    rng = np.random.default_rng(3)
    grasp = SpatialGrasp((0.2, -0.1, 0.05), (0.3, -0.2, 2.5))
    x = ca.SX.sym("x", 6)
    ee = ca.Function("ee", [x], [grasp_pose_map(grasp, x), grasp_map(grasp, x)])
    h = 1e-6
    for _ in range(10):
        x0, xd = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.8, 0.8, 3)]), rng.normal(size=6)
        pose, J_ce = (np.array(v) for v in ee(x0))
        fd = np.column_stack([(np.array(ee(x0 + h * e)[0]) - np.array(ee(x0 - h * e)[0])).ravel() / (2 * h)
                              for e in np.eye(6)])
        np.testing.assert_allclose(J_ce, fd, atol=1e-8)
        # J_ce xd = end-effector pose rates: v_e = pdot + omega x R o, eta_e_dot = T(eta_e)^-1 omega
        R, omega = rpy_matrix(x0[3:]), T_np(x0[3:]) @ xd[3:]
        v_e = xd[:3] + np.cross(omega, R @ np.asarray(grasp.offset))
        rates = np.concatenate([v_e, np.linalg.solve(T_np(pose.ravel()[3:]), omega)])
        np.testing.assert_allclose(J_ce @ xd, rates, atol=1e-12 * max(1.0, np.abs(rates).max()))


def test_payload_pose_from_frame_inverts_the_grasp():
    grasp = SpatialGrasp((-0.2, 0.05, 0.1), (0.1, 0.2, -3.0))
    x0 = np.array([0.3, -0.2, 0.5, 0.2, -0.4, 1.1])
    R0 = rpy_matrix(x0[3:])
    frame = np.eye(4)
    frame[:3, :3] = R0 @ grasp.rotation
    frame[:3, 3] = x0[:3] + R0 @ np.asarray(grasp.offset)
    np.testing.assert_allclose(np.array(ca.DM(payload_pose_from_frame(grasp, ca.SX(frame)))).ravel(), x0,
                               atol=1e-14)


def test_spatial_internal_wrenches_sum_to_zero():
    rng = np.random.default_rng(4)
    c = np.array([[0.3, 0.6, 0.5, 0.4, 0.4, 0.4], [0.7, 0.4, 0.5, 0.6, 0.6, 0.6]])
    F = rng.normal(size=(50, 2, 6)) * 10
    f = internal_forces(F, c)
    assert np.abs(f.sum(axis=1)).max() < 1e3 * EPS * np.abs(F).max()
    assert np.abs(internal_forces(F, c * 0.9).sum(axis=1)).max() > 0.1  # sum c_i != I: they do not cancel
    # the generalized moment T^T n maps back to the physical moment
    pose = np.array([0, 0, 0, 0.2, -0.3, 0.4])
    n = np.array([1.0, -2.0, 0.5])
    W = wrench_from_generalized(np.concatenate([[1.0, 2.0, 3.0], T_np(pose[3:]).T @ n]), pose)
    np.testing.assert_allclose(W, [1.0, 2.0, 3.0, *n], atol=1e-14)


def test_spatial_descriptions_report_every_problem():
    with pytest.raises(ModelError) as err:
        PayloadDescription(mass=-1.0, inertia=0.1, kind="spatial")
    assert "payload.mass" in str(err.value) and "3 principal moments" in str(err.value)
    with pytest.raises(ModelError, match="triangle"):
        PayloadDescription(mass=1.0, inertia=(0.1, 0.1, 0.5), kind="spatial")
    arm = ArmDescription("a6", tuple(Link(f"l{k}", Joint(f"j{k}", axis=(0, 0, 1) if k % 2 == 0 else (0, 1, 0),
                                                              origin=Origin((0.0, 0.0, 0.2))), 1.0,
                                          inertia=Inertia(0.01, 0.01, 0.01)) for k in range(6)))
    arms = (arm, dataclasses.replace(arm, name="b6"))
    with pytest.raises(ModelError) as err:
        CooperativeDescription(arms, (Grasp(0.1), SpatialGrasp((0.1, 0, 0))), BOX,
                               ((0.5, 0.5, 0.5, 0.3, 0.5, 0.5), (0.5, 0.5, 0.5, 0.7, 0.5, 0.5)))
    text = str(err.value)
    assert "grasps[0]" in text and "SpatialGrasp" in text and "equal rotational entries" in text


def test_spatial_system_file_reports_every_problem(tmp_path):
    data = {"payload": {"kind": "spatial", "mass": 2.0, "inertia": 0.1},
            "arms": [{"arm": {}, "grasp": {"offset": [0.1, 0.0], "angle": 1.0}},
                     {"model": "example-robot-data:no/such.urdf", "grasp": {"offset": [0.1, 0.0, 0.0]}}]}
    with pytest.raises(ModelError) as err:
        system_from_dict(data, tmp_path)
    text = str(err.value)
    for expected in ("system.arms[0].grasp", "angle", "offset", "3 principal moments", "system.arms[1]"):
        assert expected in text


# ------------------------------------------------------------------------------------ two UR5 arms
@pytest.fixture(scope="module")
def ur5_pair():
    if example_robot_data_dir() is None:
        pytest.skip("example-robot-data is not installed")
    from importlib.resources import files

    from coopsym.models.system_file import load_system

    model = derive_cooperative(load_system(files("coopsym.models") / "data" / "two_ur5.toml"))
    return model, build_plant(model)


GUESS = np.array([0.0, -1.0, 1.5, -0.5, 1.57, 0.0])
START = np.array([0.0, 0.0, 0.35, 0.0, 0.0, 0.0])


def test_ur5_decentralized_model_properties(ur5_pair):
    from coopsym.coop_checks import cooperative_checks

    model, _ = ur5_pair
    report = cooperative_checks(model, samples=8)
    checks = {c.id: c for c in report.checks}
    assert report.passed, [c for c in report.checks if not c.passed]
    assert checks["coop.skew"].max_residual < 1e3 * EPS  # (3.13) with cdot != 0
    assert checks["coop.jacobian_fd"].max_residual < 1e-6


def test_ur5_payload_view_rates_equal_the_end_effector_twist(ur5_pair):
    model, _ = ur5_pair
    rng = np.random.default_rng(5)
    for dm in model.arms:
        kin = dm.function("kinematics")
        jac = dm.arm.function("jacobian")
        for _ in range(5):
            q, qd = rng.uniform(-math.pi, math.pi, 6), rng.normal(size=6)
            phi, J_phi, _, J_ce, J_e = (np.array(v) for v in kin(q, qd))
            twist = np.array(jac(q)[0]) @ qd  # geometric Jacobian [v; omega] (world)
            ee_pose = np.array(dm.arm.function("fk")(q)[1]).ravel()
            rates = np.concatenate([twist[:3], np.linalg.solve(T_np(ee_pose[3:]), twist[3:])])
            np.testing.assert_allclose(J_ce @ J_phi @ qd, rates, atol=1e-9 * max(1.0, np.abs(rates).max()))
            # the payload's own velocity through this arm: omega_payload = omega_ee (rigid grasp)
            xd = J_phi @ qd
            np.testing.assert_allclose(T_np(phi.ravel()[3:]) @ xd[3:], twist[3:], atol=1e-9)


def test_ur5_closed_chain_conserves_energy_with_rk4_order(ur5_pair):
    model, plant = ur5_pair
    ode = compile_function(plant.ode)
    energy = compile_function(plant.energy)
    qs = ex.ik_for_grasps(model, START, [GUESS] * 2)
    X0 = ex.grasped_state(plant, START, np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.2]), qs)
    tau = np.zeros(12)
    w = plant.parameter_vector(0.0)  # alpha = 0, the plant's nominal parameters

    def drift(h, duration=0.2):
        X = X0.copy()
        E0 = sum(energy(X, w))
        worst = 0.0
        for k in range(int(round(duration / h))):
            f = lambda Z: np.asarray(ode(Z, tau, 0.0, w)[0]).ravel()  # noqa: E731
            k1 = f(X)
            k2 = f(X + h / 2 * k1)
            k3 = f(X + h / 2 * k2)
            k4 = f(X + h * k3)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            worst = max(worst, abs(sum(energy(X, w)) - E0))
        return worst, np.abs(np.asarray(plant.constraint(X))).max(), X

    e1, g1, X1 = drift(4e-3)
    e2, g2, _ = drift(2e-3)
    assert np.abs(X1[:6] - X0[:6]).max() > 0.05  # the chain really moved (it falls under gravity)
    assert e2 < 1e-6 * abs(sum(energy(X0, w)))
    rate = math.log2(e1 / e2)
    assert 3.0 < rate < 5.5, (e1, e2, rate)  # RK4: the energy error falls with h^4 (measured 3.8)
    # grasp drift under Baumgarte (50 rad/s) is the integrator's error too: measured 6.7e-8 m -> 3.8e-9 m
    assert g2 < 1e-8 and g1 / g2 > 8


def _trajectory(start, final):
    return ExponentialTrajectory(tuple((f, 2.0 * (s - f), 1.0, -(s - f), 0.5) for s, f in zip(start, final)))


UR5_GAINS = CACGains(gamma=3.0, K_s=(60.0, 60.0, 30.0, 6.0, 6.0, 3.0), K_i=(200.0,) * 3 + (20.0,) * 3,
                     Gamma=(2e-3,), squeeze=10.0)
UR5_FINAL = np.array([0.04, -0.05, 0.42, 0.08, -0.05, 0.1])


def _run_ur5(ur5_pair, ctrl, duration):
    model, plant = ur5_pair
    loop = build_loop(plant, ctrl, int(round(duration / ctrl.dt)))
    x0 = START + np.array([0.01, -0.01, -0.02, 0.0, 0.03, -0.03])
    X0 = ex.grasped_state(plant, x0, np.zeros(6), ex.ik_for_grasps(model, x0, [GUESS] * 2))
    Zf, logs = loop.run(X0, 0.0)
    setup = ex.setup_of_loop(ex.make_config(duration=duration), loop, _trajectory(START, UR5_FINAL))
    return ex.package(setup, Zf, logs, 0.0)


def test_cac_two_ur5_converges(ur5_pair):
    model, _ = ur5_pair
    traj = _trajectory(START, UR5_FINAL)
    res = _run_ur5(ur5_pair, cac_controller(model, traj, UR5_GAINS, 1e-3), 3.0)
    s = res.summary
    assert res.diverged is None
    err0 = np.linalg.norm(res["x_err"][0, :3])
    assert err0 > 0.02  # it started 2.4 cm off
    # measured at 3 s: 3.1e-6 m, 1.4e-6 rad, 7.9e-5 N, 3.5e-5 N m; asserted with a margin of ~30
    assert s["final_position_error"] < 1e-4 and s["final_orientation_error"] < 1e-4
    assert s["final_force_error"] < 3e-3 and s["final_moment_error"] < 3e-3  # against a 10 N squeeze
    assert s["constraint_drift_max"] < 1e-9
    f = np.stack([res[f"f{i}"][-1] for i in (1, 2)])
    assert np.abs(f.sum(axis=0)).max() < 1e-9


@pytest.mark.slow
def test_hic_two_ur5_tracks(ur5_pair):
    model, _ = ur5_pair
    gains = HICGains(cac=UR5_GAINS, rates=(1000.0, 1000.0), afc_every=4, model_scale=0.5)
    res = _run_ur5(ur5_pair, hic_controller(model, _trajectory(START, UR5_FINAL), gains, 1e-3,
                                            structure="per_joint"), 8.0)
    assert res.diverged is None
    assert res.summary["final_position_error"] < 1e-4


def test_hic_structure_for_six_joints(ur5_pair):
    model, _ = ur5_pair
    gains = HICGains(cac=UR5_GAINS, rates=(50.0, 50.0))
    traj = _trajectory(START, UR5_FINAL)
    with pytest.raises(ConfigError, match="per_joint"):
        hic_controller(model, traj, gains, 1e-3)  # the thesis's full grid: 5^12 rules
    ctrl = hic_controller(model, traj, gains, 1e-3, structure="per_joint")
    assert [s.size for s in ctrl.initial_states] == [1 + 6 * (5 + 25) + 6] * 2
    assert ctrl.config["rules"] == {"structure": "per_joint", "U1_each_joint": 5, "U2_each_joint": 25}


# ------------------------------------------------------------------- redundancy: planar 4R arms, k0 = 3
def _planar_4r(name: str, base) -> ArmDescription:
    lengths = (0.0, 0.4, 0.3, 0.25)
    links = tuple(Link(f"l{k}", Joint(f"j{k}", "revolute", (0, 0, 1), Origin((a, 0.0, 0.0))), mass=1.0,
                       com=(0.1, 0.0, 0.0), inertia=Inertia.planar_z(0.01)) for k, a in enumerate(lengths))
    return ArmDescription(name, links, gravity=(0.0, 0.0, 0.0), tool=Origin((0.15, 0.0, 0.0)),
                          base=Origin((base[0], base[1], 0.0)))


@pytest.fixture(scope="module")
def redundant_pair():
    payload = PayloadDescription(mass=2.0, inertia=0.01)
    desc = CooperativeDescription((_planar_4r("r4_left", (0.0, 0.0)), _planar_4r("r4_right", (1.0, 0.0))),
                                  (Grasp(-0.12, 0.0, 0.0), Grasp(0.12, 0.0, math.pi)), payload)
    model = derive_cooperative(desc)
    return model, build_plant(model)


R_START = np.array([0.5, 0.45, 0.0])
R_FINAL = np.array([0.55, 0.5, 0.15])
R_GAINS = CACGains(gamma=3.0, K_s=(10.0, 10.0, 5.0, 2.0), K_i=(100.0, 100.0, 10.0), Gamma=(1e-3,), squeeze=10.0)
R_GUESSES = [np.array([1.2, -0.8, -0.6, 0.2]), np.array([2.0, 0.8, 0.6, -0.2])]


def _run_redundant(redundant_pair, null_space, duration=4.0):
    model, plant = redundant_pair
    traj = _trajectory(R_START, R_FINAL)
    ctrl = cac_controller(model, traj, R_GAINS, 1e-3, null_space=null_space)
    loop = build_loop(plant, ctrl, int(round(duration / 1e-3)))
    qs = ex.ik_for_grasps(model, R_START, R_GUESSES)
    Zf, logs = loop.run(ex.grasped_state(plant, R_START, np.zeros(3), qs), 0.0)
    return ex.package(ex.setup_of_loop(ex.make_config(duration=duration), loop, traj), Zf, logs, 0.0), qs


def test_redundant_arms_track_with_the_pseudo_inverse(redundant_pair):
    res, _ = _run_redundant(redundant_pair, None)
    assert res.diverged is None  # measured at 4 s: 1.2e-5 m, 2.5e-6 rad, 4.4e-4 N
    assert res.summary["final_position_error"] < 1e-4 and res.summary["final_orientation_error"] < 1e-4
    assert res.summary["final_force_error"] < 0.05


def test_null_space_term_moves_the_joints_not_the_task(redundant_pair):
    free, qs = _run_redundant(redundant_pair, None)
    rest = tuple(tuple(q + np.array([0.0, 0.4, -0.4, 0.3])) for q in qs)
    steered, _ = _run_redundant(redundant_pair, tuple(NullSpace(gain=3.0, rest=r) for r in rest))
    assert steered.diverged is None
    # measured: joints differ by 0.41 / 0.43 rad at 4 s, distance to rest 0.30 vs 0.68 (arm 1), 0.46 vs 0.77;
    # the task errors differ by 2.7e-3 during the first transient (s(0) differs) and by 1.9e-6 at 4 s
    for i in (1, 2):
        q_free, q_steered = free[f"q{i}"][-1], steered[f"q{i}"][-1]
        assert np.abs(q_free - q_steered).max() > 0.05  # the self-motion changed the joint motion
        # toward the rest posture
        assert np.linalg.norm(q_steered - rest[i - 1]) < np.linalg.norm(q_free - rest[i - 1]) - 0.05
    assert steered.summary["final_position_error"] < 1e-4 and steered.summary["final_orientation_error"] < 1e-4
    np.testing.assert_allclose(steered["x_err"][-1], free["x_err"][-1], atol=1e-4)


def test_afc_refuses_the_full_grid_for_six_joints(ur5_pair):
    from coopsym.control.afc import AFCGains, afc_controller

    model, _ = ur5_pair
    gains = AFCGains(gamma=3.0, K_s=(10.0,) * 6, K_i=(100.0,) * 6, rates=(50.0, 50.0, 50.0))
    with pytest.raises(ConfigError, match="244,140,625 rules"):
        afc_controller(model, _trajectory(START, UR5_FINAL), gains, 1e-3)


def test_null_space_needs_a_redundant_arm(ur5_pair):
    model, _ = ur5_pair
    with pytest.raises(ConfigError, match="no null space"):
        cac_controller(model, _trajectory(START, UR5_FINAL), UR5_GAINS, 1e-3,
                       null_space=NullSpace(gain=1.0, rest=(0.0,) * 6))


@pytest.mark.slow
def test_two_redundant_pandas_track_with_and_without_the_null_space_term():
    """k_i = 7 > k0 = 6: two Pandas (example-robot-data) on the box; each build compiles for ~3 minutes here.
    Joint limits are not modelled (the IK's q5 = -3.1 rad is outside the real Panda's range)."""
    robots = example_robot_data_dir()
    if robots is None or not (robots / "panda_description/urdf/panda.urdf").is_file():
        pytest.skip("example-robot-data's Panda is not installed")
    from coopsym.models.urdf import load_urdf

    panda = load_urdf(robots / "panda_description/urdf/panda.urdf", tip_link="panda_link8")
    arms = (dataclasses.replace(panda, name="panda_left", base=Origin((-0.6, 0.0, 0.0))),
            dataclasses.replace(panda, name="panda_right", base=Origin((0.6, 0.0, 0.0), (0.0, 0.0, math.pi))))
    # the flange's z axis points at the box's centre, its x axis horizontal (so the end-effector chart's pitch is 0)
    grasps = (SpatialGrasp((-0.2, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
              SpatialGrasp((0.2, 0.0, 0.0), (math.pi / 2, 0.0, -math.pi / 2)))
    model = derive_cooperative(CooperativeDescription(arms, grasps, BOX))
    plant = build_plant(model)
    start = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    traj = _trajectory(start, start + np.array([0.04, -0.05, 0.07, 0.08, -0.05, 0.1]))
    guess = np.array([0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8])
    gains = CACGains(gamma=3.0, K_s=(40.0, 40.0, 30.0, 20.0, 5.0, 5.0, 2.0), K_i=(200.0,) * 3 + (20.0,) * 3,
                     Gamma=(2e-3,), squeeze=10.0)
    x0 = start + np.array([0.01, -0.01, -0.02, 0.0, 0.03, -0.03])
    qs = ex.ik_for_grasps(model, x0, [guess] * 2)
    runs = []
    for ns in (None, NullSpace(gain=2.0, rest=tuple(guess))):
        loop = build_loop(plant, cac_controller(model, traj, gains, 1e-3, null_space=ns), 4000)
        Zf, logs = loop.run(ex.grasped_state(plant, x0, np.zeros(6), qs), 0.0)
        runs.append(ex.package(ex.setup_of_loop(ex.make_config(duration=4.0), loop, traj), Zf, logs, 0.0))
    for res in runs:  # measured at 4 s: 1.8e-7 m, 5e-8 rad (free); 2.4e-7 m, 9e-7 rad (null-space term on)
        assert res.diverged is None
        assert res.summary["final_position_error"] < 1e-5 and res.summary["final_orientation_error"] < 1e-5
        assert res.summary["constraint_drift_max"] < 1e-9
    free, steered = runs
    assert np.abs(free["q1"][-1] - steered["q1"][-1]).max() > 0.05  # the self-motion moved: measured 0.16 rad


def test_cli_checks_and_refuses_the_two_ur5_system(ur5_pair, capsys, tmp_path):
    import json
    from importlib.resources import files

    from coopsym.cli import main

    path = str(files("coopsym.models") / "data" / "two_ur5.toml")
    assert main(["check", path, "--json", "--samples", "3"]) == 0
    checks = {c["id"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    assert checks["coop.skew"]["passed"] and checks["arm2.skew"]["passed"]
    # without a [system.scenario], simulate --model runs the thesis's planar trajectory: a spatial system is a
    # clear error, not a traceback
    text = open(path).read()
    bare = tmp_path / "two_ur5_no_scenario.toml"
    bare.write_text(text[: text.index("[system.scenario]")])
    assert main(["simulate", "--model", str(bare), "--duration", "0.01"]) != 0
    err = capsys.readouterr().err
    assert "spatial payload (k0 = 6)" in err and "[system.scenario]" in err
