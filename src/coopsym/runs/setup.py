"""Configuration -> :class:`RunSetup`: everything one run needs, built once and memoized.

This stage owns resolving a run's system (the thesis's, a built-in one, or a cooperative-system file, each read
and parsed once per process), its scenario (trajectory, initial pose, IK starts, gains), the disturbance
(3.16)-(3.17), the plant, the controller and the compiled loop. Everything downstream (the initial state,
:func:`coopsym.runs.simulate.simulate`, packaging, the Lyapunov analysis, studies, ``analysis/*.py``) reads the
setup; none of it re-reads a path or rebuilds a model from a result's metadata.

The run-time plant parameters (:data:`coopsym.symbolic.closed_chain.PLANT_PARAMETERS`, alpha among them) are
inputs of the compiled loop, not part of it: configurations that differ only in them share one setup's model,
plant, controller and loop (:func:`setup_run` keys its memo on the configuration with them at their defaults).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.base import DecentralizedController
from ..control.reference import ExponentialTrajectory
from ..control.spec import ControllerContext
from ..errors import ConfigError
from .limits import check_log_size
from ..models import thesis as th
from ..models.system_file import Scenario, load_system_and_scenario
from ..sim.engine import CompiledLoop, build_loop
from ..sim.log_codec import LogCodec
from ..symbolic.bodies import Coordinate
from ..symbolic.closed_chain import ClosedChainPlant, Compliance, Disturbance, build_plant
from ..symbolic.cooperative import CooperativeDescription, CooperativeModel, derive_cooperative
from ..thesis.scenario import disturbance_for, thesis_compliance, thesis_disturbance  # noqa: F401 (re-exported)
from .config import DEFAULT_K_C, SimulationConfig

THESIS_TRAJECTORY = ExponentialTrajectory(th.TRAJECTORY)

# Systems known by name (``SimulationConfig.model``): the description and its scenario.
BUILTIN_SYSTEMS = {
    "three_arms": (th.three_arm_system,
                   Scenario(th.TRAJECTORY, tuple(float(v) for v in th.INITIAL_PAYLOAD_POSE), th.THREE_ARM_IK_GUESS,
                            disturbance=thesis_disturbance(3))),
}


@dataclass(frozen=True)
class RunSetup:
    """One run, set up: its configuration and everything built from it.

    ``description``: the cooperative system; ``model``: its derived decentralized model (3.12); ``scenario``: what
    its file asks to run (None: the thesis's); ``trajectory``: x_d(t), (4.26) or the scenario's; ``disturbance``:
    (3.16)-(3.17) or None; ``loop``: plant and controller compiled (``loop.plant``, ``loop.controller``).
    """

    config: SimulationConfig
    description: CooperativeDescription
    model: CooperativeModel
    scenario: Scenario | None
    trajectory: ExponentialTrajectory
    disturbance: Disturbance | None
    loop: CompiledLoop

    @property
    def plant(self) -> ClosedChainPlant:
        return self.loop.plant

    @property
    def controller(self) -> DecentralizedController:
        return self.loop.controller

    def parameter_vector(self):
        """The run-time plant parameter vector w of this run's configuration (the rest nominal)."""
        return self.plant.parameter_vector(self.config.plant_parameters())


_SYSTEMS: dict = {}
_SETUPS: dict = {}


def resolve_system(model: str | None) -> tuple[CooperativeDescription, Scenario | None]:
    """The description and scenario that ``SimulationConfig.model`` names: None (the thesis), a built-in name
    (:data:`BUILTIN_SYSTEMS`) or a cooperative-system file (read and parsed once per process)."""
    if model is None:
        return th.thesis_system(), None
    if model not in _SYSTEMS:
        if model in BUILTIN_SYSTEMS:
            build, scenario = BUILTIN_SYSTEMS[model]
            _SYSTEMS[model] = (build(), scenario)
        elif Path(model).suffix == ".toml" or Path(model).exists():
            _SYSTEMS[model] = load_system_and_scenario(model)
        else:
            raise ConfigError(f"model: expected a cooperative-system file (.toml) or one of "
                              f"{', '.join(BUILTIN_SYSTEMS)}, got {model!r}")
    return _SYSTEMS[model]


def without_friction(desc: CooperativeDescription) -> CooperativeDescription:
    """``desc`` with every joint's friction removed."""
    bare = tuple(dataclasses.replace(a, coordinates=tuple(Coordinate(c.name) for c in a.coordinates))
                 for a in desc.arms)
    return dataclasses.replace(desc, arms=bare)


def trajectory_of(scenario: Scenario | None) -> ExponentialTrajectory:
    """The desired payload trajectory: the scenario's, else the thesis's (4.26)."""
    return ExponentialTrajectory(scenario.trajectory) if scenario is not None else THESIS_TRAJECTORY


def disturbance_of(model: CooperativeModel, scenario: Scenario | None, system: str | None) -> Disturbance | None:
    """The joint-torque disturbance (3.16)-(3.17) of a run's system: its scenario's vectors
    (``[system.scenario.disturbance]``), the thesis's for the thesis's own system (``system`` None), else None
    (a run of it then needs alpha = 0)."""
    if scenario is not None and scenario.disturbance is not None:
        return scenario.disturbance
    if system is None:
        return thesis_disturbance(model.m)
    return None


def check_alpha(setup: "RunSetup", alpha: float) -> None:
    """A ConfigError when ``alpha`` != 0 asks for a disturbance the run's system has not."""
    if setup.disturbance is None and alpha != 0:
        where = setup.config.model or "this system"
        raise ConfigError(f"alpha = {alpha}: {where} has no joint-torque disturbance to scale; give its system file "
                          f"a [system.scenario.disturbance] table (friction, rho, omega, lam: one entry per joint; "
                          f"signs: one per arm), or use alpha = 0")


def compliance_for(desc: CooperativeDescription, k_c: float, scenario: Scenario | None = None,
                   *, k_c_given: bool = True) -> Compliance:
    """The compliant grasp's spring-damper, from the system's own payload: translational stiffness ``k_c``
    [N/m]; rotational k_r = k_c r^2 [N m/rad], r^2 the mean squared distance of the grasps from the payload's
    centre (the rotational stiffness the translational spring at each grasp gives about the centre); damping
    ratio 1 on each against the payload's share per grasp, b_c = 2 sqrt(k_c m / n), b_r = 2 sqrt(k_r I / n)
    (n grasps; I the payload's inertia, a spatial payload's largest principal moment). The scenario's
    ``[system.scenario.compliance]`` entries replace the derived ones (its k_c also ``k_c`` when
    ``k_c_given`` is False). For the thesis's bar (n = 2, r = d/2) these are Table 3.1's values
    (:func:`coopsym.thesis.scenario.thesis_compliance`)."""
    given = dict(scenario.compliance or {}) if scenario is not None else {}
    if "k_c" in given and not k_c_given:
        k_c = given["k_c"]
    k_c = float(k_c)
    pay = desc.payload
    offsets = [np.asarray(g.offset if hasattr(g, "offset") else (g.offset_x, g.offset_y), float)
               for g in desc.grasps]
    n = len(offsets)
    r2 = float(np.mean([o @ o for o in offsets]))
    inertia = float(np.max(np.atleast_1d(pay.inertia)))
    k_r = given.get("k_r", k_c * r2)
    return Compliance(k_c=k_c, k_r=k_r, b_c=given.get("b_c", 2 * math.sqrt(k_c * pay.mass / n)),
                      b_r=given.get("b_r", 2 * math.sqrt(k_r * inertia / n)))


def with_scenario(config: SimulationConfig) -> SimulationConfig:
    """``config`` with the gains that its system's scenario gives its controller (the spec's ``scenario`` hook,
    e.g. the CAC's from ``[system.scenario.cac]``); a controller without one, and a system without a scenario,
    unchanged."""
    _, sc = resolve_system(config.model)
    spec = config.spec
    if sc is None or spec is None or spec.scenario is None:
        return config
    try:
        return dataclasses.replace(config, gains=spec.scenario(config.gains, sc))
    except ConfigError as err:
        raise ConfigError(f"{config.model}: {err}") from None


def controller_context(config: SimulationConfig, model: CooperativeModel, trajectory: ExponentialTrajectory,
                       scenario: Scenario | None) -> ControllerContext:
    """What ``config``'s controller is built from (:class:`~coopsym.control.spec.ControllerContext`): the gains
    per arm (``arm_gamma`` gives each arm its own gamma through the spec's ``set_gamma``)."""
    spec, gains = config.spec, config.gains
    if config.arm_gamma is None:
        arm_gains = (gains,) * model.m
    elif spec.set_gamma is None:
        raise ConfigError(f"arm_gamma: controller {spec.name!r} has no sliding-surface gain gamma to set per arm")
    elif len(config.arm_gamma) != model.m:
        raise ConfigError(f"arm_gamma: expected {model.m} values (one per arm), got {len(config.arm_gamma)}")
    else:
        arm_gains = tuple(spec.set_gamma(gains, g) for g in config.arm_gamma)
    return ControllerContext(model, trajectory, gains, arm_gains, config.run.dt, config.run.duration,
                             adapt=config.adapt, monitor=config.monitor, scenario=scenario)


def make_controller(config: SimulationConfig, model: CooperativeModel, trajectory: ExponentialTrajectory,
                    scenario: Scenario | None, dofs=None) -> DecentralizedController:
    """The controller ``config`` names, on ``model`` (decentralized: one law per arm), built by its spec."""
    return config.spec.make(controller_context(config, model, trajectory, scenario))


def log_values(plant, controller: DecentralizedController) -> int:
    """The values the loop logs per sample (:class:`coopsym.sim.log_codec.LogCodec`: X, tau, F_ce, tau_d, g, T, V,
    the controller's signals, the flag), known before the loop is built."""
    return LogCodec.of(plant.layout, controller.log_signals).size


def setup_run(config: SimulationConfig) -> RunSetup:
    """The :class:`RunSetup` of ``config`` (checked: every problem at once), memoized per process on everything
    but the run-time plant parameters."""
    problems = config.problems()
    if problems:
        raise ConfigError("invalid simulation configuration:\n" + "\n".join(f"  - {p}" for p in problems))
    key = config.structural()
    if key not in _SETUPS:
        desc, scenario = resolve_system(config.model)
        if config.run.grasps == "swapped":  # the other assignment of the held ends (thesis system only)
            desc = dataclasses.replace(desc, grasps=desc.grasps[::-1])
        if not config.plant.friction:
            desc = without_friction(desc)
        model = derive_cooperative(desc)
        traj = trajectory_of(scenario)
        if model.k0 != traj.k0:
            raise ConfigError(f"{config.model}: a {desc.payload.kind} payload (k0 = {model.k0}) cannot follow the "
                              f"thesis's planar trajectory (k0 = {traj.k0}); give the file a [system.scenario] with "
                              f"its trajectory and gains (see models/data/two_ur5.toml)")
        disturbance = disturbance_of(model, scenario, config.model)
        options = config.plant
        compliance = (compliance_for(desc, options.k_c, scenario, k_c_given=options.k_c != DEFAULT_K_C)
                      if options.grasp == "compliant" else None)
        plant = build_plant(model, grasp=options.grasp, baumgarte=options.baumgarte, compliance=compliance,
                            disturbance=disturbance)
        ctrl = make_controller(config, model, traj, scenario, plant.layout.dofs)
        check_log_size(config.run.n_steps, log_values(plant, ctrl), config.run.duration, config.run.dt)
        loop = build_loop(plant, ctrl, config.run.n_steps, substeps=config.run.substeps, backend=config.run.backend,
                          kernel=config.run.fuzzy_kernel)
        _SETUPS[key] = RunSetup(key, desc, model, scenario, traj, disturbance, loop)
    setup = _SETUPS[key]
    # again on a memoized setup: the limit ($COOPSYM_MAX_LOG_GB, set per command) may be lower than when it was built
    check_log_size(config.run.n_steps, setup.loop.layout.n_log, config.run.duration, config.run.dt)
    check_alpha(setup, config.alpha)  # raises when alpha asks for a disturbance there is not
    return dataclasses.replace(setup, config=config)


def compiled_loop(config: SimulationConfig) -> CompiledLoop:
    """The compiled loop of ``config`` (one loop serves every value of the run-time plant parameters)."""
    return setup_run(config).loop


def clear_memo() -> None:
    """Forget every memoized setup and system (benchmarks that time building)."""
    _SETUPS.clear()
    _SYSTEMS.clear()


def setup_of_loop(config: SimulationConfig, loop: CompiledLoop, trajectory: ExponentialTrajectory, *,
                  scenario: Scenario | None = None) -> RunSetup:
    """The :class:`RunSetup` of a loop built by hand (a plant or controller that no configuration names, e.g. in a
    test or a benchmark): its model, description and disturbance are the plant's."""
    plant = loop.plant
    return RunSetup(config, plant.model.description, plant.model, scenario, trajectory, plant.disturbance, loop)
