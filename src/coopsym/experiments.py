"""The thesis's experiments as data: a :class:`SimulationConfig` names everything a run depends on, and
:func:`simulate` turns it into a :class:`~coopsym.sim.results.SimResult`.

Choices the thesis leaves open (THESIS.md §6), made here and reported with every result:

* CAC gains (none are given): gamma = 2 1/s (the sliding surface's time constant 0.5 s, fast against the
  trajectory's 6.6 s), K_s = diag(20, 20, 5) N m s/rad, K_i = diag(100, 100, 10) (N/m, N/m, N m/rad),
  Gamma = 1e-4 (adaptation rate 1e4 kg per unit of Y^T s; the estimate of the 11.2 kg payload reaches about
  60 % in 30 s — the trajectory is a decaying exponential, not persistently exciting, so parameter convergence
  is not expected, only tracking); f_d squeeze 10 N.
* Sampling and integration: the controller at 1 kHz with zero-order hold; the plant by fixed-step RK4 with one
  substep per sample (checked against smaller steps in the tests); adaptation by explicit Euler at 1 kHz.
* The rigid grasp is the default plant (Assumption 3.1.1), Baumgarte rate 50 rad/s; the compliant grasp uses
  k_c = 300 N/m (Table 3.1) on (x, y), k_r = k_c (d/2)^2 = 4.32 N m/rad on psi (the rotational stiffness that
  the two translational springs at the bar's ends would give), and damping ratio 1 on each against half the
  payload (b_c = 2 sqrt(k_c m / 2), b_r = 2 sqrt(k_r I_c / 2)).
* Coulomb friction: sign(qd), as printed (no smoothing).
* Which end each arm holds, and the direction of f_d: see :mod:`coopsym.models.thesis` and
  :mod:`coopsym.control.cac`.
* tau_d^ = 0 in the CAC.
"""
from __future__ import annotations

import dataclasses
import math
import time as _time
from dataclasses import asdict, dataclass

import numpy as np

from . import __version__
from .control.afc import AFCGains, afc_controller
from .control.base import zero_controller
from .control.cac import CACGains, cac_controller
from .control.feedback_linearization import fl_controller
from .control.hic import HICGains, hic_controller
from .control.reference import ExponentialTrajectory
from .errors import ConfigError, SimulationDiverged
from .models import thesis as th
from .sim.engine import CompiledLoop, build_loop
from .sim.results import SimResult, git_revision, summarize
from .symbolic.bodies import Coordinate
from .symbolic.closed_chain import PLANT_PARAMETERS, Compliance, Disturbance, build_plant
from .symbolic.cooperative import derive_cooperative, internal_forces

CONTROLLERS = ("fl", "cac", "afc", "hic", "none")
PLANTS = ("rigid", "compliant")
STARTS = ("thesis", "moving")

THESIS_CAC_GAINS = CACGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), Gamma=(1e-4,), squeeze=10.0)
# The AFC and HIC share the CAC's sliding-surface and coupling gains, so the comparison isolates what models the
# dynamics; their learning rates 1/Gamma^k = 50 (torque [N m] per unit of basis x s [rad/s] per second).
THESIS_AFC_GAINS = AFCGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), rates=(50.0, 50.0, 50.0),
                            squeeze=10.0)
THESIS_HIC_GAINS = HICGains(cac=THESIS_CAC_GAINS, rates=(50.0, 50.0), afc_every=4, model_scale=0.5)

_S3 = math.sqrt(3.0)
THESIS_TRAJECTORY = ExponentialTrajectory((
    (0.4, -0.2, 6.6, 0.5, 6.8),
    (0.4 / _S3 - 0.2, -0.2 / _S3, 6.6, 0.5 / _S3, 6.8),
    (math.pi / 3, 0.0, 1.0, 0.0, 1.0),
))

THESIS_DISTURBANCE = Disturbance(friction=(0.15, 0.06, 0.015), rho=(0.1, 0.1, 0.05), omega=10.0,
                                 lam=(0.2, 0.1, 0.1), signs=(1.0, -1.0))  # (3.16)-(3.17)


def thesis_compliance(k_c: float = th.PAYLOAD["k_c"]) -> Compliance:
    """Grasp compliance from k_c (see the module docstring for the rotational part and the damping)."""
    m, d = th.PAYLOAD["m"], th.PAYLOAD["d"]
    k_r = k_c * (d / 2) ** 2
    return Compliance(k_c=k_c, k_r=k_r, b_c=2 * math.sqrt(k_c * m / 2), b_r=2 * math.sqrt(k_r * th.PAYLOAD["I_c"] / 2))


@dataclass(frozen=True)
class SimulationConfig:
    """Everything a thesis-system run depends on (its JSON form is saved with every result)."""

    controller: str = "cac"
    alpha: float = 0.0
    duration: float = 30.0
    dt: float = 1e-3
    substeps: int = 1
    plant: str = "rigid"
    friction: bool = True
    start: str = "thesis"
    gains: CACGains = THESIS_CAC_GAINS
    afc: AFCGains = THESIS_AFC_GAINS
    hic: HICGains = THESIS_HIC_GAINS
    fl_omega: float = 3.6
    fl_model_scale: float = 1.0
    arm_gamma: tuple[float, ...] | None = None
    model: str | None = None
    adapt: bool = True
    k_c: float = th.PAYLOAD["k_c"]
    baumgarte: float = 50.0
    backend: str = "c"
    monitor: bool = False  # AFC/HIC: carry Theta* and log the parameter-error signals (coopsym.lyapunov)
    fuzzy_kernel: str = "exact"  # AFC/HIC parameters stepped in place: "exact", "fast" or "casadi" (sim.split_loop)
    # The plant's run-time parameters besides alpha (PLANT_PARAMETERS): they change "reality" only, the controller
    # keeps its nominal model; None for the disturbance frequency means the model's (10 rad/s for the thesis).
    payload_mass_scale: float = 1.0
    link_inertia_scale: float = 1.0
    friction_scale: float = 1.0
    disturbance_omega: float | None = None

    def problems(self) -> list[str]:
        out = []
        if self.controller not in CONTROLLERS:
            out.append(f"controller: unknown {self.controller!r}; valid: {', '.join(CONTROLLERS)}")
        if self.plant not in PLANTS:
            out.append(f"plant: unknown {self.plant!r}; valid: {', '.join(PLANTS)}")
        if self.start not in STARTS:
            out.append(f"start: unknown {self.start!r}; valid: {', '.join(STARTS)}")
        if not (math.isfinite(self.alpha)):
            out.append(f"alpha: must be finite, got {self.alpha}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            out.append(f"duration: must be > 0 s, got {self.duration}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= self.duration):
            out.append(f"dt: must be in (0, duration], got {self.dt}")
        if self.substeps < 1:
            out.append(f"substeps: must be >= 1, got {self.substeps}")
        if not (math.isfinite(self.k_c) and self.k_c > 0):
            out.append(f"k_c: must be > 0 N/m, got {self.k_c}")
        if self.backend not in ("c", "vm"):
            out.append(f"backend: 'c' or 'vm', got {self.backend!r}")
        for name in ("payload_mass_scale", "link_inertia_scale"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                out.append(f"{name}: must be a finite factor > 0, got {getattr(self, name)}")
        if not (math.isfinite(self.friction_scale) and self.friction_scale >= 0):
            out.append(f"friction_scale: must be a finite factor >= 0, got {self.friction_scale}")
        if self.disturbance_omega is not None and not math.isfinite(self.disturbance_omega):
            out.append(f"disturbance_omega: must be finite [rad/s] or None (the model's), got {self.disturbance_omega}")
        return out

    def plant_parameters(self) -> dict[str, float]:
        """The run-time plant parameters this configuration sets (disturbance_omega only when given)."""
        return {name: float(getattr(self, name)) for name in RUNTIME_FIELDS if getattr(self, name) is not None}

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def to_dict(self) -> dict:
        return asdict(self)


GAIN_FIELDS = {"cac": "gains", "afc": "afc", "hic": "hic"}


def with_gains(config: SimulationConfig, assignments: dict[str, str]) -> SimulationConfig:
    """``config`` with the chosen controller's gains changed, e.g. {"K_s": "30,30,5", "gamma": "3"}; for the
    HIC, ``cac.<name>`` reaches its CAC part. Unknown names are one error that lists the valid ones."""
    import dataclasses as dc

    field_name = GAIN_FIELDS.get(config.controller)
    if field_name is None:
        raise ConfigError(f"controller {config.controller!r} has no adjustable gains here; gains exist for "
                          f"{', '.join(GAIN_FIELDS)}")
    gains = getattr(config, field_name)

    def parse(value: str, current):
        if isinstance(current, tuple):
            return tuple(float(v) for v in value.split(","))
        if isinstance(current, int) and not isinstance(current, bool):
            return int(value)
        return None if value.lower() == "none" else float(value)

    problems, updates, nested = [], {}, {}
    valid = [f.name for f in dc.fields(gains)]
    for name, value in assignments.items():
        target, key = (nested, name[4:]) if name.startswith("cac.") and config.controller == "hic" else (updates, name)
        pool = [f.name for f in dc.fields(gains.cac)] if target is nested else valid
        if key not in pool:
            problems.append(f"unknown gain {name!r} for {config.controller}; valid: {', '.join(pool)}"
                            + (" (and cac.<name> for the CAC part)" if config.controller == "hic" else ""))
            continue
        current = getattr(gains.cac if target is nested else gains, key)
        try:
            target[key] = parse(value, current)
        except ValueError:
            problems.append(f"gain {name!r}: cannot read {value!r} as {type(current).__name__}")
    if problems:
        raise ConfigError("invalid gains:\n" + "\n".join(f"  - {p}" for p in problems))
    if nested:
        updates["cac"] = dc.replace(gains.cac, **nested)
    return dc.replace(config, **{field_name: dc.replace(gains, **updates)})


def thesis_system(*, friction: bool = True, model: str | None = None):
    """The thesis's system, or the cooperative-system file ``model`` (see :mod:`coopsym.models.system_file`)."""
    if model is None:
        desc = th.thesis_system()
    else:
        from .models.system_file import load_system

        desc = load_system(model)
    if friction:
        return desc
    bare = tuple(dataclasses.replace(a, coordinates=tuple(Coordinate(c.name) for c in a.coordinates))
                 for a in desc.arms)
    return dataclasses.replace(desc, arms=bare)


_SCENARIOS: dict = {}


def scenario_for(model: str | None):
    """The ``[system.scenario]`` of the system file ``model`` (None for the thesis or a file without one)."""
    if model is None:
        return None
    if model not in _SCENARIOS:
        from .models.system_file import load_scenario

        _SCENARIOS[model] = load_scenario(model)
    return _SCENARIOS[model]


def trajectory_for(model: str | None) -> ExponentialTrajectory:
    """The desired payload trajectory on the system file ``model``: its scenario's, else the thesis's (4.26)."""
    sc = scenario_for(model)
    return ExponentialTrajectory(sc.trajectory) if sc is not None else THESIS_TRAJECTORY


def with_scenario(config: SimulationConfig) -> SimulationConfig:
    """``config`` with the CAC and HIC gains that the system file's scenario gives (the rest unchanged)."""
    sc = scenario_for(config.model)
    if sc is None:
        return config
    rp = dataclasses.replace
    try:
        gains = rp(config.gains, **sc.cac) if sc.cac else config.gains
        hic_table = {k: v for k, v in (sc.hic or {}).items() if k != "structure"}
        hic = rp(config.hic, cac=gains, **hic_table)
    except TypeError as err:
        raise ConfigError(f"{config.model}: [system.scenario] gains: {err}") from None
    return rp(config, gains=gains, hic=hic)


def hic_structure(config: SimulationConfig, model) -> str:
    """The HIC's fuzzy structure: the scenario's, else the thesis's full grid up to 3 joints, per joint beyond."""
    sc = scenario_for(config.model)
    if sc is not None and sc.hic and "structure" in sc.hic:
        return str(sc.hic["structure"])
    return "full" if max(a.dof for a in model.arms) <= 3 else "per_joint"


_LOOPS: dict = {}
# SimulationConfig fields that are run-time inputs of the compiled loop (the plant's w); every other field is
# compiled in, so a new value of it builds (or loads from the on-disk cache) another loop.
RUNTIME_FIELDS = PLANT_PARAMETERS
_RUNTIME_DEFAULTS = {"alpha": 0.0, "payload_mass_scale": 1.0, "link_inertia_scale": 1.0, "friction_scale": 1.0,
                     "disturbance_omega": None}


def compiled_loop(config: SimulationConfig) -> CompiledLoop:
    """The compiled loop for ``config`` (the run-time plant parameters RUNTIME_FIELDS, alpha among them, are inputs:
    one loop serves every value of them); memoized per process."""
    key = dataclasses.replace(config, **_RUNTIME_DEFAULTS)
    if key not in _LOOPS:
        model = derive_cooperative(thesis_system(friction=config.friction, model=config.model))
        traj = trajectory_for(config.model)
        if model.k0 != traj.k0:
            raise ConfigError(f"{config.model}: a {model.description.payload.kind} payload (k0 = {model.k0}) cannot "
                              f"follow the thesis's planar trajectory (k0 = {traj.k0}); give the file a "
                              f"[system.scenario] with its trajectory and gains (see models/data/two_ur5.toml)")
        compliance = thesis_compliance(config.k_c) if config.plant == "compliant" else None
        plant = build_plant(model, grasp=config.plant, baumgarte=config.baumgarte, compliance=compliance,
                            disturbance=disturbance_for(model))
        ctrl = make_controller(config, model, plant)
        _LOOPS[key] = dataclasses.replace(
            build_loop(plant, ctrl, config.n_steps, substeps=config.substeps, backend=config.backend,
                       kernel=config.fuzzy_kernel),
            model_file=config.model)
    return _LOOPS[key]


def make_controller(config: SimulationConfig, model, plant):
    """The controller ``config`` names, on ``model`` (decentralized: one law per arm)."""
    c, dt = config.controller, config.dt
    rp = dataclasses.replace

    def arms(gains, set_gamma):  # per-arm gains when arm_gamma gives each arm its own gamma
        if config.arm_gamma is None:
            return gains
        if len(config.arm_gamma) != model.m:
            raise ConfigError(f"arm_gamma: expected {model.m} values (one per arm), got {len(config.arm_gamma)}")
        return tuple(set_gamma(gains, g) for g in config.arm_gamma)

    traj = trajectory_for(config.model)
    if c == "cac":
        gains = arms(config.gains, lambda g, v: rp(g, gamma=v))
        return cac_controller(model, traj, gains, dt, adapt=config.adapt)
    if c == "afc":
        return afc_controller(model, traj, arms(config.afc, lambda g, v: rp(g, gamma=v)), dt,
                              adapt=config.adapt, monitor=config.monitor)
    if c == "hic":
        gains = arms(config.hic, lambda g, v: rp(g, cac=rp(g.cac, gamma=v)))
        return hic_controller(model, traj, gains, dt, adapt=config.adapt, monitor=config.monitor,
                              structure=hic_structure(config, model))
    if c == "fl":
        return fl_controller(model, traj, dt, omega=config.fl_omega, model_scale=config.fl_model_scale,
                             duration=config.duration, squeeze=config.gains.squeeze)
    return zero_controller(plant.layout.dofs, dt)


def disturbance_for(model) -> Disturbance | None:
    """(3.16)-(3.17) for the thesis; for other systems of 3-joint arms the same vectors with alternating signs,
    and none for arms of other sizes (alpha then has no effect)."""
    if model.m == 2 and all(a.dof == 3 for a in model.arms):
        return THESIS_DISTURBANCE
    if all(a.dof == 3 for a in model.arms):
        return dataclasses.replace(THESIS_DISTURBANCE, signs=tuple((-1.0) ** i for i in range(model.m)))
    return None


def initial_state(loop: CompiledLoop, start: str) -> np.ndarray:
    """Plant state at t = 0: the thesis's initial payload pose at rest ('thesis'), or the chain moving with the
    desired trajectory's initial velocity ('moving'); joint angles from the printed IK, rates qd_i = J_phi^+ xd0."""
    plant = loop.plant
    L = plant.layout
    sc = scenario_for(loop.model_file)
    traj = trajectory_for(loop.model_file)
    pose = th.INITIAL_PAYLOAD_POSE if sc is None else np.asarray(sc.initial_pose or traj(0.0), float)
    velocity = traj.velocity(0.0) if start == "moving" else np.zeros(L.k0)
    if loop.model_file is None:
        qs = [th.printed_ik(th.end_effector_pose(pose, i + 1), i + 1) for i in range(len(plant.model.arms))]
    else:  # any system: numeric IK through each grasp (the scenario's starts, or the solver's; ik_for_grasps)
        guesses = [None] * plant.model.m if sc is None or sc.ik_guess is None else [np.asarray(g) for g in sc.ik_guess]
        qs = ik_for_grasps(plant.model, pose, guesses)
    return grasped_state(plant, pose, velocity, qs)


def grasped_state(plant, pose, velocity, joint_angles) -> np.ndarray:
    """Plant state with the payload at ``pose`` moving at ``velocity`` and every arm holding it: arm i at
    ``joint_angles[i]`` (e.g. from IK) with rates qd_i = J_phi^+ xd0, so the grasp constraints hold at t = 0."""
    L = plant.layout
    X0 = np.zeros(L.size)
    for i, (dm, q) in enumerate(zip(plant.model.arms, joint_angles)):
        _, J, *_ = dm.function("kinematics")(q, np.zeros(dm.dof))
        J = np.asarray(J)
        X0[L.q_slices[i]] = q
        X0[L.qd_slices[i]] = J.T @ np.linalg.solve(J @ J.T, velocity)
    X0[L.x_slice] = pose
    X0[L.xd_slice] = velocity
    return X0


def ik_for_grasps(model, pose, guesses) -> list[np.ndarray]:
    """Joint angles of every arm holding the payload at ``pose``: numeric IK of each grasp's end-effector pose
    (``guesses[i]`` picks the branch); unreachable or singular poses are ModelErrors naming the arm."""
    from .symbolic.ik import solve_ik
    from .symbolic.payload import grasp_pose_map

    import casadi as ca

    out = []
    for i, (dm, q0) in enumerate(zip(model.arms, guesses)):
        target = np.array(ca.DM(grasp_pose_map(dm.grasp, ca.DM(np.asarray(pose, float))))).ravel()
        q = solve_ik(dm.arm, target, q0=q0, arm_label=f"arm {i + 1}")
        if dm.arm.pose_kind == "spatial":
            # phi_i reads the payload's angles from the rotation matrix (atan2), so full joint turns are harmless.
            out.append(q)
            continue
        # IK matches orientations modulo 2 pi; the controllers and the grasp constraints compare angles as
        # numbers, so unwind the full turns on a joint that moves psi one to one.
        fk = dm.arm.function("fk")
        jac = np.array(dm.arm.function("jacobian")(q)[1])
        turns = target[2] - float(np.array(fk(q)[1]).ravel()[2])
        if abs(turns) > 1e-9:
            j = max(k for k in range(dm.dof) if abs(abs(jac[2, k]) - 1.0) < 1e-12)
            q = q.copy()
            q[j] += turns / jac[2, j]
        out.append(q)
    return out


def simulate(config: SimulationConfig = SimulationConfig(), *, controller_states=None) -> SimResult:
    """Run ``config`` on the thesis system; raises SimulationDiverged (with the partial result) on divergence.
    ``controller_states``: initial controller state per arm (default: the controller's own, e.g. Theta(0) = 0)."""
    problems = config.problems()
    if config.monitor and config.controller not in ("afc", "hic"):
        problems.append(f"monitor: only the AFC and HIC carry Theta* (controller {config.controller!r})")
    if problems:
        raise ConfigError("invalid simulation configuration:\n" + "\n".join(f"  - {p}" for p in problems))
    loop = compiled_loop(config)
    X0 = initial_state(loop, config.start)
    start = _time.perf_counter()
    Z_final, logs = loop.run(X0, loop.plant.parameter_vector(config.plant_parameters()), states=controller_states)
    wall = _time.perf_counter() - start
    result = package(loop, config, Z_final, logs, wall, trajectory=trajectory_for(config.model))
    if result.diverged is not None:
        err = SimulationDiverged(
            f"simulation diverged at t = {result.diverged['time']:.4f} s ({result.diverged['reason']}); the partial "
            f"result up to the last finite sample is attached (.result)")
        err.result = result
        err.time = result.diverged["time"]
        err.last_state = result.diverged["last_state"]
        raise err
    return result


def package(loop: CompiledLoop, config: SimulationConfig, Z_final: np.ndarray, logs: np.ndarray,
            wall: float, *, trajectory: ExponentialTrajectory = THESIS_TRAJECTORY) -> SimResult:
    """Split the loop's log into named signals, compute the summary, and attach the configuration
    (``trajectory``: the desired payload trajectory the errors x - x_d are taken against)."""
    plant, ctrl = loop.plant, loop.controller
    L = plant.layout
    m, k0 = len(L.dofs), L.k0
    flags = logs[:, loop.layout.log_slices()["diverged"]][:, 0]
    diverged = None
    n = logs.shape[0]
    if flags.any():
        # Flag row k set: the sample from X_k (finite, kept) produced a non-finite or out-of-bound state at
        # t_(k+1); the loop froze at X_k. Keep samples 0..k, report t_(k+1) as the divergence time.
        k = int(np.argmax(flags > 0))
        n = k + 1
        diverged = {"time": float(n * loop.dt), "reason": "non-finite state or |X| above bound",
                    "last_good_time": float(k * loop.dt),
                    "last_state": logs[k, loop.layout.log_slices()["X"]].tolist()}
    logs = logs[:n]
    time = np.arange(logs.shape[0]) * loop.dt
    sl = loop.layout.log_slices()
    X = logs[:, sl["X"]]
    signals: dict = {}
    units: dict = {}

    def put(name, arr, unit):
        signals[name] = np.ascontiguousarray(arr)
        units[name] = unit

    F = logs[:, sl["F_ce"]].reshape(-1, m, k0)  # F_ce is k0 x m, column-major: arm i's wrench is contiguous
    c = np.asarray(plant.model.description.load_distribution)
    f = internal_forces(F, c)
    x_d = np.array([trajectory(t) for t in time]).reshape(-1, k0)
    pose_units = plant.model.description.payload.pose_units
    wrench_units = plant.model.description.payload.wrench_units
    put("x", X[:, L.x_slice], pose_units)
    put("xd", X[:, L.xd_slice], "/s, ".join(pose_units.split(", ")) + "/s")
    put("x_d", x_d, pose_units)
    put("x_err", X[:, L.x_slice] - x_d, pose_units)
    put("grasp_mismatch", logs[:, sl["g"]].reshape(-1, m, k0), pose_units)
    put("energy_T", logs[:, sl["T"]][:, 0], "J")
    put("energy_V", logs[:, sl["V"]][:, 0], "J")
    tau = logs[:, sl["tau"]]
    tau_d = logs[:, sl["tau_d"]]
    for i in range(m):
        k = str(i + 1)
        put("q" + k, X[:, L.q_slices[i]], "rad")
        put("qd" + k, X[:, L.qd_slices[i]], "rad/s")
        put("tau" + k, tau[:, L.tau_slices[i]], "N m")
        put("tau_d" + k, tau_d[:, L.tau_slices[i]], "N m")
        put("F_ce" + k, F[:, i], wrench_units)
        put("f" + k, f[:, i], wrench_units)
        for name, size, unit in ctrl.log_signals[i]:
            put(name + k, logs[:, sl[name + k]], unit)
        f_d = signals.get("f_d" + k, np.zeros_like(f[:, i]))
        put("f_err" + k, f[:, i] - f_d, wrench_units)
    summary = summarize(time, signals, m, loop.dt) if logs.shape[0] else {}
    summary.update({"wall_time_s": wall, "steps": int(logs.shape[0]), "compile_s": loop.compile_s,
                    "build_s": loop.build_s, "backend": loop.backend})
    if config.controller == "none":
        E = signals["energy_T"] + signals["energy_V"]
        summary["energy_drift_rel"] = float(np.abs(E - E[0]).max() / max(abs(E[0]), 1e-300))
    meta = {"config": config.to_dict(), "controller": ctrl.config, "plant": {
        "grasp": plant.grasp, "baumgarte": plant.baumgarte,
        "compliance": asdict(plant.compliance) if plant.compliance else None,
        "disturbance": asdict(plant.disturbance) if plant.disturbance else None},
        "system": {"payload": asdict(plant.model.description.payload), "grasps": [asdict(g) for g in
                   plant.model.description.grasps], "load_distribution": c.tolist()},
        "coopsym": __version__, "git": git_revision()}
    return SimResult(time, signals, units, meta, summary, diverged)


# ------------------------------------------------------------------------------------ the thesis's experiments
@dataclass(frozen=True)
class Experiment:
    """One run of the report: an id, what it reproduces (thesis figures), and its configuration."""

    id: str
    title: str
    figures: str
    config: SimulationConfig


def thesis_experiments(*, quick: bool = False) -> tuple[Experiment, ...]:
    """Every run of Chapters 4, 6 and 7, the ablations (adaptation frozen) and the compliant-plant repeats."""
    T = 5.0 if quick else 30.0
    base = SimulationConfig(duration=T)
    rp = dataclasses.replace
    out = [
        Experiment("fl_exact", "FL, exact model", "Fig. 4.2-4.3", rp(base, controller="fl")),
        Experiment("fl_model_1.01", "FL, model 1.01 x nominal", "Fig. 4.4-4.5",
                   rp(base, controller="fl", fl_model_scale=1.01)),
    ]
    figs = {"cac": ("Fig. 4.8-4.9", "Fig. 4.10-4.11"), "afc": ("Fig. 6.4-6.6", "Fig. 6.7-6.9"),
            "hic": ("Fig. 7.4-7.6", "Fig. 7.7-7.9")}
    for c in ("cac", "afc", "hic"):
        for alpha, fig in zip((0.0, 1.0), figs[c]):
            out.append(Experiment(f"{c}_alpha{alpha:g}", f"{c.upper()}, alpha = {alpha:g}", fig,
                                  rp(base, controller=c, alpha=alpha)))
    for c in ("cac", "afc", "hic"):
        for alpha in (0.0, 1.0):
            out.append(Experiment(f"{c}_frozen_alpha{alpha:g}", f"{c.upper()} with adaptation frozen, alpha = "
                                  f"{alpha:g}", "(ablation)", rp(base, controller=c, alpha=alpha, adapt=False)))
    for c in ("cac", "afc", "hic"):
        out.append(Experiment(f"{c}_compliant", f"{c.upper()}, alpha = 0, compliant grasp k_c = 300 N/m",
                              "(plant reading)", rp(base, controller=c, plant="compliant")))
    return tuple(out)


def config_key(config: SimulationConfig) -> str:
    """A hash of everything a run depends on (the configuration and coopsym's version)."""
    import hashlib
    import json

    # Run-time plant parameters at their defaults are left out, so keys made before those fields existed still hold.
    # The exact fuzzy kernel reproduces the runs before it bit for bit, so it keeps their keys too.
    fields = {k: v for k, v in config.to_dict().items()
              if not (k in _RUNTIME_DEFAULTS and k != "alpha" and v == _RUNTIME_DEFAULTS[k])
              and not (k == "fuzzy_kernel" and v == "exact")}
    text = json.dumps({"config": fields, "coopsym": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_cached(config: SimulationConfig, cache: str, name: str) -> SimResult:
    """``simulate(config)``, or the result saved under ``cache`` by an earlier run of the same configuration.
    A diverged run is saved (partial) and returned like a finished one, its ``diverged`` set."""
    from pathlib import Path

    path = Path(cache) / f"{name}_{config_key(config)}.npz"
    if path.exists() and path.with_suffix(".json").exists():
        return SimResult.load(path)
    try:
        result = simulate(config)
    except SimulationDiverged as err:
        result = err.result
    result.save(path)
    return result


def _run_one(args):
    config, cache, name = args
    result = run_cached(config, cache, name)
    return name, result.summary, result.diverged


def run_many(jobs: list[tuple[SimulationConfig, str]], cache: str, *, processes: int | None = None,
             progress: bool = True) -> dict:
    """Run (or load) many configurations over local processes; returns {name: (summary, diverged)}.

    Each worker compiles (or loads from the on-disk cache) the loops it needs once; alpha is a run-time input, so
    a sweep over alpha reuses one compiled loop per controller."""
    import concurrent.futures
    import multiprocessing
    import os

    from tqdm import tqdm

    processes = processes or os.cpu_count() or 1
    todo = [(cfg, cache, name) for cfg, name in jobs]
    out: dict = {}
    bar = tqdm(total=len(todo), desc="runs", unit="run", disable=not progress)
    if processes <= 1:
        for item in todo:
            name, summary, diverged = _run_one(item)
            out[name] = (summary, diverged)
            bar.update()
    else:
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=ctx) as pool:
            for name, summary, diverged in pool.map(_run_one, todo):
                out[name] = (summary, diverged)
                bar.update()
    bar.close()
    return out


def sweep_jobs(controllers, alphas, *, duration: float = 30.0) -> list[tuple[SimulationConfig, str]]:
    """The robustness sweep (Fig. 6.10, 7.10): every controller at every alpha."""
    return [(SimulationConfig(controller=c, alpha=float(a), duration=duration), f"sweep_{c}_alpha{a:.3f}")
            for c in controllers for a in alphas]


def controller_cpu_time(controllers=("afc", "hic"), *, duration: float = 5.0) -> dict:
    """Controller CPU time per sample and per run, measured in one process: the wall time of each controller's
    compiled loop minus that of the same loop with no controller (the plant alone), on the same plant."""
    none = compiled_loop(SimulationConfig(controller="none", duration=duration))
    X0 = initial_state(none, "thesis")

    def wall(loop):
        best = math.inf
        for _ in range(3):
            start = _time.perf_counter()
            loop.run(X0, 0.0)
            best = min(best, _time.perf_counter() - start)
        return best

    base = wall(none)
    out = {"plant_only_s": base, "duration_s": duration, "samples": none.n_steps}
    for c in controllers:
        loop = compiled_loop(SimulationConfig(controller=c, duration=duration))
        w = wall(loop)
        out[c] = {"run_s": w, "controller_s": max(w - base, 0.0),
                  "per_sample_us": max(w - base, 0.0) / none.n_steps * 1e6}
    return out
