"""What a run is: a :class:`SimulationConfig` names everything a run depends on, in four parts: the controller's
typed gains (:class:`~coopsym.control.cac.CACGains`, :class:`~coopsym.control.afc.AFCGains`,
:class:`~coopsym.control.hic.HICGains`, :class:`FLGains` or :class:`NoController`; the controller is their type),
the plant's options (:class:`PlantOptions`, compiled in), the run's options (:class:`RunOptions`) and the run-time
plant parameters (by name, as :data:`~coopsym.symbolic.closed_chain.PLANT_PARAMETERS` declares them: inputs of
the compiled loop). Numbers and names only: nothing here reads a file or builds a model
(:func:`coopsym.runs.setup.setup_run` does, once). :func:`make_config` and :func:`with_options` build one from
flat names (the CLI's options, a study file's ``[base]`` table and parameters).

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
from dataclasses import asdict, dataclass

from ..control.afc import AFCGains
from ..control.cac import CACGains
from ..control.hic import HICGains
from ..errors import ConfigError
from .limits import MAX_SUBSTEPS
from ..models import thesis as th
from ..symbolic.closed_chain import PLANT_PARAMETERS

PLANTS = ("rigid", "compliant")
STARTS = ("thesis", "moving")
BACKENDS = ("c", "vm")
FUZZY_KERNELS = ("exact", "fast", "casadi")
ELBOWS = ("printed", "flip1", "flip2", "flip_both")
GRASP_ASSIGNMENTS = ("printed", "swapped")  # RunOptions.grasps: which end of the payload each arm holds  # RunOptions.elbows: which arms' IK elbow is flipped  # sim.build_loop(kernel=...)

THESIS_CAC_GAINS = CACGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), Gamma=(1e-4,), squeeze=10.0)
# The AFC and HIC share the CAC's sliding-surface and coupling gains, so the comparison isolates what models the
# dynamics; their learning rates 1/Gamma^k = 50 (torque [N m] per unit of basis x s [rad/s] per second).
THESIS_AFC_GAINS = AFCGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), rates=(50.0, 50.0, 50.0),
                            squeeze=10.0)
THESIS_HIC_GAINS = HICGains(cac=THESIS_CAC_GAINS, rates=(50.0, 50.0), afc_every=4, model_scale=0.5)


@dataclass(frozen=True)
class FLGains:
    """Feedback linearization (Sec. 4.2): the outer loop's natural frequency ``omega`` [rad/s], the model's scale
    (D^, C^, G^ = model_scale x nominal; experiment 2: 1.01), the squeeze f_d [N], which internal force the law's
    -J^T f term of (4.5) uses (``force``: "measured", the printed law; "desired", f_d fed forward; "none"), whether
    the model scale multiplies that term too (``force_scaled``), and the span the reference's 10 steps cover
    (``staircase_duration`` [s], None: the run's duration; a longer run then holds the last level)."""

    omega: float = 3.6
    model_scale: float = 1.0
    squeeze: float = 10.0
    force: str = "measured"
    force_scaled: bool = False
    staircase_duration: float | None = None


@dataclass(frozen=True)
class NoController:
    """Zero torque (the plant's own motion: its sanity check)."""


THESIS_FL_GAINS = FLGains()
# The controller a run uses is the type of its gains.
CONTROLLER_OF = {CACGains: "cac", AFCGains: "afc", HICGains: "hic", FLGains: "fl", NoController: "none"}
CONTROLLERS = ("fl", "cac", "afc", "hic", "none")
THESIS_GAINS = {"cac": THESIS_CAC_GAINS, "afc": THESIS_AFC_GAINS, "hic": THESIS_HIC_GAINS, "fl": THESIS_FL_GAINS,
                "none": NoController()}


@dataclass(frozen=True)
class PlantOptions:
    """The plant (compiled into the loop): the grasp model (Assumption 3.1.1's rigid grasp or the compliant one),
    the arms' friction on or off, the compliant grasp's stiffness ``k_c`` [N/m] and the rigid grasp's Baumgarte
    rate [rad/s]."""

    grasp: str = "rigid"
    friction: bool = True
    k_c: float = th.PAYLOAD["k_c"]
    baumgarte: float = 50.0


@dataclass(frozen=True)
class RunOptions:
    """How the run is made: simulated time [s], the controller's sample period [s], RK4 steps per sample, the
    initial state ('thesis': the payload at the thesis's initial pose at rest; 'moving': with x_d's initial
    velocity), the backend ('c': compiled C; 'vm': CasADi's virtual machine) and how the AFC's and HIC's adapted
    parameters are stepped in place (``fuzzy_kernel``: 'exact', 'fast' or 'casadi'; :mod:`coopsym.sim.split_loop`)."""

    duration: float = 30.0
    dt: float = 1e-3
    substeps: int = 1
    start: str = "thesis"
    backend: str = "c"
    fuzzy_kernel: str = "exact"
    elbows: str = "printed"  # the thesis system's IK branches: "printed" (mirror elbows), "flip1", "flip2", "flip_both"
    grasps: str = "printed"  # the thesis system's held ends: "printed" (arm 1 at -d/2) or "swapped" (arm 1 at +d/2)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))


_DECLARED = {p.name: p for p in PLANT_PARAMETERS}


@dataclass(frozen=True)
class SimulationConfig:
    """Everything a run depends on (its JSON form, :meth:`to_dict`, is saved with every result).

    ``gains``: the controller's; ``model``: the system (None: the thesis's; a cooperative-system file; or a
    built-in name, :data:`coopsym.runs.setup.BUILTIN_SYSTEMS`); ``arm_gamma``: a gamma per arm (else the gains');
    ``adapt``: False freezes the adaptation (ablation); ``monitor``: the AFC/HIC carry Theta* and log the
    parameter-error signals (:mod:`coopsym.lyapunov`); ``parameters``: the run-time plant parameters set, as
    (name, value) pairs in declaration order (a dict is accepted), the rest nominal.
    """

    gains: CACGains | AFCGains | HICGains | FLGains | NoController = THESIS_CAC_GAINS
    plant: PlantOptions = PlantOptions()
    run: RunOptions = RunOptions()
    model: str | None = None
    arm_gamma: tuple[float, ...] | None = None
    adapt: bool = True
    monitor: bool = False
    parameters: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        # canonical: declaration order, a value equal to its default left out (it is the default)
        given = {k: v for k, v in dict(self.parameters).items() if k not in _DECLARED or v != _DECLARED[k].default}
        order = [p.name for p in PLANT_PARAMETERS]
        known = sorted((k for k in given if k in _DECLARED), key=order.index)
        unknown = [k for k in given if k not in _DECLARED]
        object.__setattr__(self, "parameters", tuple((k, given[k]) for k in known + unknown))

    @property
    def controller(self) -> str:
        """The controller's name (``cac``, ``afc``, ``hic``, ``fl``, ``none``): the type of the gains."""
        return CONTROLLER_OF.get(type(self.gains), "unknown")

    def parameter(self, name: str) -> float | None:
        """The run-time plant parameter ``name``: its value here, else its declared default."""
        if name not in _DECLARED:
            raise ConfigError(f"unknown run-time plant parameter {name!r}; valid: {', '.join(_DECLARED)}")
        return dict(self.parameters).get(name, _DECLARED[name].default)

    @property
    def alpha(self) -> float:
        """The disturbance amplitude alpha of (3.16)-(3.17)."""
        return self.parameter("alpha")

    def plant_parameters(self) -> dict[str, float]:
        """The run-time plant parameters this configuration sets (a parameter set to None keeps its nominal)."""
        return {k: float(v) for k, v in self.parameters if v is not None}

    def problems(self) -> list[str]:
        out = []
        if type(self.gains) not in CONTROLLER_OF:
            out.append(f"gains: expected CACGains, AFCGains, HICGains, FLGains or NoController, got "
                       f"{type(self.gains).__name__}")
        if self.plant.grasp not in PLANTS:
            out.append(f"plant.grasp: unknown {self.plant.grasp!r}; valid: {', '.join(PLANTS)}")
        if not (math.isfinite(self.plant.k_c) and self.plant.k_c > 0):
            out.append(f"plant.k_c: must be > 0 N/m, got {self.plant.k_c}")
        r = self.run
        if r.start not in STARTS:
            out.append(f"run.start: unknown {r.start!r}; valid: {', '.join(STARTS)}")
        if not (math.isfinite(r.duration) and r.duration > 0):
            out.append(f"run.duration: must be > 0 s, got {r.duration}")
        if not (math.isfinite(r.dt) and 0 < r.dt <= r.duration):
            out.append(f"run.dt: must be in (0, duration], got {r.dt}")
        if not 1 <= r.substeps <= MAX_SUBSTEPS:
            out.append(f"run.substeps: must be in [1, {MAX_SUBSTEPS}] (a stiffer plant wants a smaller dt), got "
                       f"{r.substeps}")
        if r.backend not in BACKENDS:
            out.append(f"run.backend: 'c' or 'vm', got {r.backend!r}")
        if r.grasps not in GRASP_ASSIGNMENTS:
            out.append(f"run.grasps: one of {', '.join(GRASP_ASSIGNMENTS)}, got {r.grasps!r}")
        if r.grasps != "printed" and self.model is not None:
            out.append("run.grasps: the assignment of the held ends applies to the thesis system only")
        if r.elbows not in ELBOWS:
            out.append(f"run.elbows: one of {', '.join(ELBOWS)}, got {r.elbows!r}")
        if r.fuzzy_kernel not in FUZZY_KERNELS:
            out.append(f"run.fuzzy_kernel: one of {', '.join(FUZZY_KERNELS)}, got {r.fuzzy_kernel!r}")
        for name, value in self.parameters:
            if name not in _DECLARED:
                out.append(f"parameters: unknown run-time plant parameter {name!r}; valid: {', '.join(_DECLARED)}")
            elif (msg := _DECLARED[name].problem(value)) is not None:
                out.append(msg)
        if self.monitor and self.controller not in ("afc", "hic"):
            out.append(f"monitor: only the AFC and HIC carry Theta* (controller {self.controller!r})")
        return out

    def structural(self) -> "SimulationConfig":
        """This configuration without its run-time plant parameters: what a compiled loop depends on."""
        return dataclasses.replace(self, parameters=())

    def to_dict(self) -> dict:
        run = asdict(self.run)
        if run["fuzzy_kernel"] == "exact":  # it reproduces the runs before it bit for bit: their keys hold
            del run["fuzzy_kernel"]
        if run["elbows"] == "printed":  # likewise the printed IK branches and held ends
            del run["elbows"]
        if run["grasps"] == "printed":
            del run["grasps"]
        gains = asdict(self.gains)
        for g in (gains, gains.get("cac") or {}):  # the default f_d frame: the keys of the runs before it hold
            if g.get("fd_frame") == "grasp_line":
                del g["fd_frame"]
            if g.get("fd_angle") == 0.0:
                del g["fd_angle"]
        return {"controller": self.controller, "gains": gains, "plant": asdict(self.plant),
                "run": run, "model": self.model, "arm_gamma": self.arm_gamma, "adapt": self.adapt,
                "monitor": self.monitor, "parameters": dict(self.parameters)}


# ------------------------------------------------------------------------------------ configurations by name
_TOP = ("model", "arm_gamma", "adapt", "monitor")
_PLANT = tuple(f.name for f in dataclasses.fields(PlantOptions))
_RUN = tuple(f.name for f in dataclasses.fields(RunOptions))
_FL = {"fl_omega": "omega", "fl_model_scale": "model_scale", "fl_force": "force", "fl_force_scaled": "force_scaled",
       "fl_staircase_duration": "staircase_duration"}  # FL's gains by flat name (no effect on the others)
OPTION_NAMES = (*_TOP, *_PLANT, *_RUN, *_FL, *_DECLARED)


def with_options(config: SimulationConfig, **names) -> SimulationConfig:
    """``config`` with options changed by flat name: a field of :class:`PlantOptions` or :class:`RunOptions`,
    ``model``, ``arm_gamma``, ``adapt``, ``monitor``, FL's ``fl_omega`` and ``fl_model_scale``, or a run-time plant
    parameter (:data:`~coopsym.symbolic.closed_chain.PLANT_PARAMETERS`). Unknown names are one error."""
    unknown = [k for k in names if k not in OPTION_NAMES]
    if unknown:
        raise ConfigError(f"unknown option(s) {', '.join(map(repr, unknown))}; valid: {', '.join(OPTION_NAMES)}")
    rp = dataclasses.replace
    pick = lambda group: {k: v for k, v in names.items() if k in group}  # noqa: E731
    fl = {_FL[k]: v for k, v in pick(_FL).items()}
    gains = rp(config.gains, **fl) if fl and isinstance(config.gains, FLGains) else config.gains
    return rp(config, gains=gains, plant=rp(config.plant, **pick(_PLANT)), run=rp(config.run, **pick(_RUN)),
              parameters=(*config.parameters, *pick(_DECLARED).items()), **pick(_TOP))


def make_config(controller: str = "cac", *, gains=None, **names) -> SimulationConfig:
    """A configuration of ``controller`` with the thesis's gains (or ``gains``) and options by flat name (see
    :func:`with_options`), e.g. ``make_config("afc", duration=5.0, alpha=1.0, grasp="compliant")``."""
    if controller not in THESIS_GAINS:  # every problem at once: the options' too
        others = with_options(SimulationConfig(gains=NoController()), **names).problems()
        raise ConfigError("invalid simulation configuration:\n" + "\n".join(
            f"  - {p}" for p in [f"controller: unknown {controller!r}; valid: {', '.join(CONTROLLERS)}", *others]))
    gains = THESIS_GAINS[controller] if gains is None else gains
    if CONTROLLER_OF.get(type(gains)) != controller:
        raise ConfigError(f"gains: {type(gains).__name__} are not the gains of controller {controller!r}")
    return with_options(SimulationConfig(gains=gains), **names)


def with_gains(config: SimulationConfig, assignments: dict[str, str]) -> SimulationConfig:
    """``config`` with its controller's gains changed, e.g. {"K_s": "30,30,5", "gamma": "3"}; for the HIC,
    ``cac.<name>`` reaches its CAC part. Unknown names are one error that lists the valid ones."""
    gains = config.gains
    if isinstance(gains, NoController):
        raise ConfigError(f"controller {config.controller!r} has no gains; gains exist for cac, afc, hic, fl")

    def finite(text: str) -> float:
        v = float(text)
        if not math.isfinite(v):  # NaN or inf would reach the compiled loop: refused here, with the name
            raise ValueError
        return v

    def parse(value: str, current):
        if isinstance(current, tuple):
            return tuple(finite(v) for v in value.split(","))
        if isinstance(current, int) and not isinstance(current, bool):
            return int(value)
        return None if value.lower() == "none" else finite(value)

    hic = isinstance(gains, HICGains)
    problems, updates, nested = [], {}, {}
    valid = [f.name for f in dataclasses.fields(gains)]
    for name, value in assignments.items():
        target, key = (nested, name[4:]) if name.startswith("cac.") and hic else (updates, name)
        pool = [f.name for f in dataclasses.fields(gains.cac)] if target is nested else valid
        if key not in pool:
            problems.append(f"unknown gain {name!r} for {config.controller}; valid: {', '.join(pool)}"
                            + (" (and cac.<name> for the CAC part)" if hic else ""))
            continue
        current = getattr(gains.cac if target is nested else gains, key)
        try:
            target[key] = parse(value, current)
        except ValueError:
            kind = "finite numbers" if isinstance(current, tuple) else type(current).__name__
            kind = "a finite float" if kind == "float" or current is None else kind
            problems.append(f"gain {name!r}: expected {kind}, got {value!r}")
    if problems:
        raise ConfigError("invalid gains:\n" + "\n".join(f"  - {p}" for p in problems))
    if nested:
        updates["cac"] = dataclasses.replace(gains.cac, **nested)
    return dataclasses.replace(config, gains=dataclasses.replace(gains, **updates))


# ------------------------------------------------------------------------------- configurations read back
def _from_dict(cls, data: dict, where: str):
    """A dataclass ``cls`` from its :func:`dataclasses.asdict` form read back from JSON (lists -> tuples, nested
    dataclasses by their fields' defaults); unknown keys are an error that names them."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(fields)}")
    values = {}
    for name, value in data.items():
        f = fields[name]
        default = f.default if f.default is not dataclasses.MISSING else None
        if dataclasses.is_dataclass(default) or (name == "cac" and cls is HICGains):
            value = _from_dict(type(default) if default is not None else CACGains, value, f"{where}.{name}")
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        values[name] = value
    return cls(**values)


def config_from_dict(data: dict) -> SimulationConfig:
    """The configuration whose :meth:`SimulationConfig.to_dict` is ``data`` (e.g. read from a run's .json sidecar),
    checked: a configuration that does not hold is one error listing every problem."""
    if not isinstance(data, dict) or "controller" not in data:
        raise ConfigError("a run's configuration: expected a table with 'controller', 'gains', 'plant', 'run', ...")
    classes = {v: k for k, v in CONTROLLER_OF.items()}
    controller = data["controller"]
    if controller not in classes:
        raise ConfigError(f"a run's configuration: unknown controller {controller!r}; valid: {', '.join(classes)}")
    arm_gamma = data.get("arm_gamma")
    config = SimulationConfig(gains=_from_dict(classes[controller], data.get("gains", {}), "gains"),
                              plant=_from_dict(PlantOptions, data.get("plant", {}), "plant"),
                              run=_from_dict(RunOptions, data.get("run", {}), "run"), model=data.get("model"),
                              arm_gamma=tuple(arm_gamma) if arm_gamma is not None else None,
                              adapt=bool(data.get("adapt", True)), monitor=bool(data.get("monitor", False)),
                              parameters=tuple(dict(data.get("parameters", {})).items()))
    problems = config.problems()
    if problems:
        raise ConfigError("a run's configuration does not hold:\n" + "\n".join(f"  - {p}" for p in problems))
    return config
