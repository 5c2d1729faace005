"""What a run is: a :class:`SimulationConfig` names everything a run depends on, in four parts: the controller's
typed gains (an instance of a registered controller's gains type, :mod:`coopsym.control.registry`: the controller
is their type), the plant's options (:class:`PlantOptions`, compiled in), the run's options (:class:`RunOptions`)
and the run-time plant parameters (by name, as :data:`~coopsym.symbolic.closed_chain.PLANT_PARAMETERS` declares
them: inputs of the compiled loop). Numbers and names only: nothing here reads a file or builds a model
(:func:`coopsym.runs.setup.setup_run` does, once). :func:`make_config` and :func:`with_options` build one from
flat names (the CLI's options, a study file's ``[base]`` table and parameters).

Choices made here and reported with every result (the thesis's gains: :mod:`coopsym.thesis.gains`):

* Sampling and integration: the controller at 1 kHz with zero-order hold; the plant by fixed-step RK4 with one
  substep per sample (checked against smaller steps in the tests); adaptation by explicit Euler at 1 kHz.
* The rigid grasp is the default plant (Assumption 3.1.1), Baumgarte rate 50 rad/s; the compliant grasp's
  stiffness and damping come from the system (:func:`coopsym.runs.setup.compliance_for`): ``k_c`` (default
  300 N/m, Table 3.1) on the translations and, for the thesis's bar, the rotational stiffness its two end springs
  would give.
* Coulomb friction: sign(qd), as printed (no smoothing).
* Which end each arm holds, and the direction of f_d: see :mod:`coopsym.models.thesis` and
  :mod:`coopsym.control.cac`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field

from ..control.feedback_linearization import FLGains  # noqa: F401  (re-exported: coopsym.runs.FLGains)
from ..control.registry import (NoController, controller_names, controller_spec, default_spec, gains_from_dict,
                                spec_of, specs)
from ..control.spec import gain_field
from ..errors import ConfigError
from .limits import MAX_SUBSTEPS
from ..models import thesis as th
from ..symbolic.closed_chain import PLANT_PARAMETERS

PLANTS = ("rigid", "compliant")
DEFAULT_K_C = th.PAYLOAD["k_c"]  # the compliant grasp's stiffness [N/m] unless told (Table 3.1)
STARTS = ("thesis", "moving")
BACKENDS = ("c", "vm")
FUZZY_KERNELS = ("exact", "fast", "casadi")
ELBOWS = ("printed", "flip1", "flip2", "flip_both")
GRASP_ASSIGNMENTS = ("printed", "swapped")  # RunOptions.grasps: which end of the payload each arm holds


class _Names:
    """The registered controllers' names, read when asked (a registration later is seen): a tuple-like view."""

    def __iter__(self):
        return iter(controller_names())

    def __contains__(self, name) -> bool:
        return name in controller_names()

    def __len__(self) -> int:
        return len(controller_names())

    def __getitem__(self, k):
        return controller_names()[k]

    def __repr__(self) -> str:
        return repr(controller_names())


CONTROLLERS = _Names()


class _DefaultGains:
    """Each registered controller's default gains, by name (a read-only view of the registry)."""

    def __getitem__(self, name: str):
        return controller_spec(name).defaults

    def __contains__(self, name) -> bool:
        return name in controller_names()

    def __iter__(self):
        return iter(controller_names())

    def keys(self):
        return controller_names()

    def items(self):
        return [(s.name, s.defaults) for s in specs()]


DEFAULT_GAINS = _DefaultGains()


def _default_gains():
    return default_spec().defaults


@dataclass(frozen=True)
class PlantOptions:
    """The plant (compiled into the loop): the grasp model (Assumption 3.1.1's rigid grasp or the compliant one),
    the arms' friction on or off, the compliant grasp's stiffness ``k_c`` [N/m] and the rigid grasp's Baumgarte
    rate [rad/s]."""

    grasp: str = "rigid"
    friction: bool = True
    k_c: float = th.PAYLOAD["k_c"]  # Table 3.1's 300 N/m, unless the system's scenario gives its own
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

    ``gains``: the controller's (an instance of a registered controller's gains type; default: the default
    controller's, :data:`coopsym.control.registry.DEFAULT_CONTROLLER`); ``model``: the system (None: the thesis's; a cooperative-system file; or a
    built-in name, :data:`coopsym.runs.setup.BUILTIN_SYSTEMS`); ``arm_gamma``: a gamma per arm (else the gains');
    ``adapt``: False freezes the adaptation (ablation); ``monitor``: the AFC/HIC carry Theta* and log the
    parameter-error signals (:mod:`coopsym.lyapunov`); ``parameters``: the run-time plant parameters set, as
    (name, value) pairs in declaration order (a dict is accepted), the rest nominal.
    """

    gains: object = field(default_factory=_default_gains)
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
    def spec(self):
        """The registered :class:`~coopsym.control.spec.ControllerSpec` whose gains these are (None: none is)."""
        return spec_of(self.gains)

    @property
    def controller(self) -> str:
        """The controller's name: that of the registered spec whose gains type the gains are."""
        spec = self.spec
        return spec.name if spec is not None else "unknown"

    def __reduce_ex__(self, protocol):
        # A controller loaded from a file or module: another process (a study's worker) loads it again from there
        # and rebuilds the gains from their JSON form (the gains' class lives in a module only this process has).
        from ..control.registry import reference_of

        spec = self.spec
        ref = reference_of(spec) if spec is not None else None
        if ref is None:
            return super().__reduce_ex__(protocol)
        return _config_by_reference, (ref, self.to_dict())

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
        if self.spec is None:
            out.append(f"gains: expected the gains of a registered controller "
                       f"({', '.join(s.gains_type.__name__ for s in specs())}), got {type(self.gains).__name__}")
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
        if self.monitor and not (self.spec is not None and self.spec.monitor):
            out.append(f"monitor: controller {self.controller!r} carries no parameter-error monitor (controllers "
                       f"that do: {', '.join(s.name for s in specs() if s.monitor)})")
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
        spec = self.spec
        gains = spec.to_dict(self.gains) if spec is not None else asdict(self.gains)
        return {"controller": self.controller, "gains": gains, "plant": asdict(self.plant),
                "run": run, "model": self.model, "arm_gamma": self.arm_gamma, "adapt": self.adapt,
                "monitor": self.monitor, "parameters": dict(self.parameters)}


# ------------------------------------------------------------------------------------ configurations by name
_TOP = ("model", "arm_gamma", "adapt", "monitor")
_PLANT = tuple(f.name for f in dataclasses.fields(PlantOptions))
_RUN = tuple(f.name for f in dataclasses.fields(RunOptions))


def gain_options() -> dict[str, tuple[str, str]]:
    """Flat option names that set a controller's gain (its spec's ``options``): name -> (controller, field)."""
    return {flat: (s.name, name) for s in specs() for flat, name in s.options.items()}


class _OptionNames:
    """Every flat option name (a view: the registered controllers' gain options are read when asked)."""

    def _all(self) -> tuple[str, ...]:
        return (*_TOP, *_PLANT, *_RUN, *gain_options(), *_DECLARED)

    def __iter__(self):
        return iter(self._all())

    def __contains__(self, name) -> bool:
        return name in self._all()

    def __len__(self) -> int:
        return len(self._all())

    def __getitem__(self, k):
        return self._all()[k]


OPTION_NAMES = _OptionNames()


def with_options(config: SimulationConfig, **names) -> SimulationConfig:
    """``config`` with options changed by flat name: a field of :class:`PlantOptions` or :class:`RunOptions`,
    ``model``, ``arm_gamma``, ``adapt``, ``monitor``, a controller's gain option (its spec's ``options``, e.g. the
    FL's ``fl_omega``: no effect on the other controllers), or a run-time plant parameter
    (:data:`~coopsym.symbolic.closed_chain.PLANT_PARAMETERS`). Unknown names are one error."""
    valid = tuple(OPTION_NAMES)
    unknown = [k for k in names if k not in valid]
    if unknown:
        raise ConfigError(f"unknown option(s) {', '.join(map(repr, unknown))}; valid: {', '.join(valid)}")
    rp = dataclasses.replace
    pick = lambda group: {k: v for k, v in names.items() if k in group}  # noqa: E731
    mine = config.spec.options if config.spec is not None else {}
    own = {mine[k]: v for k, v in names.items() if k in mine}
    gains = rp(config.gains, **own) if own else config.gains
    return rp(config, gains=gains, plant=rp(config.plant, **pick(_PLANT)), run=rp(config.run, **pick(_RUN)),
              parameters=(*config.parameters, *pick(_DECLARED).items()), **pick(_TOP))


def make_config(controller=None, *, gains=None, **names) -> SimulationConfig:
    """A configuration of ``controller`` (a registered name, ``module:attribute``, ``file.py:ATTRIBUTE`` or a
    :class:`~coopsym.control.spec.ControllerSpec`; None: the default controller) with its spec's default gains (or
    ``gains``) and options by flat name (see :func:`with_options`), e.g.
    ``make_config(duration=5.0, alpha=1.0, grasp="compliant")`` or ``make_config("examples/own_controller.py:SPEC")``."""
    try:
        spec = default_spec() if controller is None else controller_spec(controller)
    except ConfigError as err:  # every problem at once: the options' too
        others = with_options(SimulationConfig(gains=NoController()), **names).problems()
        raise ConfigError("invalid simulation configuration:\n" + "\n".join(
            f"  - {p}" for p in [str(err), *others])) from None
    gains = spec.defaults if gains is None else gains
    if type(gains) is not spec.gains_type:
        raise ConfigError(f"gains: {type(gains).__name__} are not the gains of controller {spec.name!r} "
                          f"({spec.gains_type.__name__})")
    return with_options(SimulationConfig(gains=gains), **names)


def with_gains(config: SimulationConfig, assignments: dict[str, str]) -> SimulationConfig:
    """``config`` with its controller's gains changed, e.g. {"K_s": "30,30,5", "gamma": "3"}; ``part.<name>``
    reaches a nested gains dataclass (the HIC's ``cac.K_s``). Only the names the spec lets be set
    (``ControllerSpec.settable``); unknown names are one error that lists the valid ones."""
    gains, spec = config.gains, config.spec
    if spec is None or not spec.settable_names:
        with_any = ", ".join(s.name for s in specs() if s.settable_names)
        raise ConfigError(f"controller {config.controller!r} has no gains; gains exist for {with_any}")

    def finite(text: str) -> float:
        v = float(text)
        if not math.isfinite(v):  # NaN or inf would reach the compiled loop: refused here, with the name
            raise ValueError
        return v

    def parse(value: str, current):
        if isinstance(current, tuple):
            return tuple(finite(v) for v in value.split(","))
        if isinstance(current, bool):
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return value.lower() in ("true", "1")
        if isinstance(current, int):
            return int(value)
        if isinstance(current, str):
            return value
        return None if value.lower() == "none" else finite(value)

    settable = spec.settable_names
    top = [n for n in settable if "." not in n]
    parts = sorted({n.split(".", 1)[0] for n in settable if "." in n})
    problems, updates = [], {}
    for name, value in assignments.items():
        found = gain_field(gains, name) if name in settable else None
        if found is None:
            pool = [n for n in settable if n.startswith(name.split(".", 1)[0] + ".")] if "." in name else top
            problems.append(f"unknown gain {name!r} for {config.controller}; valid: {', '.join(pool or top)}"
                            + (f" (and {', '.join(p + '.<name>' for p in parts)} for "
                               f"{'its parts' if len(parts) > 1 else 'its ' + parts[0].upper() + ' part'})"
                               if parts and "." not in name else ""))
            continue
        owner, key = found
        current = getattr(owner, key)
        try:
            updates[name] = parse(value, current)
        except ValueError:
            kind = "finite numbers" if isinstance(current, tuple) else type(current).__name__
            kind = "a finite float" if kind == "float" or current is None else kind
            problems.append(f"gain {name!r}: expected {kind}, got {value!r}")
    if problems:
        raise ConfigError("invalid gains:\n" + "\n".join(f"  - {p}" for p in problems))
    return dataclasses.replace(config, gains=_assign(gains, updates))


def _assign(gains, updates: dict):
    """``gains`` with ``updates`` (dotted names reach nested dataclasses) applied."""
    top = {k: v for k, v in updates.items() if "." not in k}
    nested: dict = {}
    for k, v in updates.items():
        if "." in k:
            part, rest = k.split(".", 1)
            nested.setdefault(part, {})[rest] = v
    for part, inner in nested.items():
        top[part] = _assign(getattr(gains, part), inner)
    return dataclasses.replace(gains, **top)


# ------------------------------------------------------------------------------- configurations read back
def config_from_dict(data: dict) -> SimulationConfig:
    """The configuration whose :meth:`SimulationConfig.to_dict` is ``data`` (e.g. read from a run's .json sidecar),
    checked: a configuration that does not hold is one error listing every problem."""
    if not isinstance(data, dict) or "controller" not in data:
        raise ConfigError("a run's configuration: expected a table with 'controller', 'gains', 'plant', 'run', ...")
    try:
        spec = controller_spec(data["controller"])
    except ConfigError as err:
        raise ConfigError(f"a run's configuration: {err}") from None
    arm_gamma = data.get("arm_gamma")
    config = SimulationConfig(gains=gains_from_dict(spec, data.get("gains", {}), "gains"),
                              plant=gains_from_dict_of(PlantOptions, data.get("plant", {}), "plant"),
                              run=gains_from_dict_of(RunOptions, data.get("run", {}), "run"), model=data.get("model"),
                              arm_gamma=tuple(arm_gamma) if arm_gamma is not None else None,
                              adapt=bool(data.get("adapt", True)), monitor=bool(data.get("monitor", False)),
                              parameters=tuple(dict(data.get("parameters", {})).items()))
    problems = config.problems()
    if problems:
        raise ConfigError("a run's configuration does not hold:\n" + "\n".join(f"  - {p}" for p in problems))
    return config


def gains_from_dict_of(cls, data: dict, where: str):
    """A dataclass ``cls`` (the plant's or the run's options) from its JSON form; unknown keys are an error."""
    from ..control.registry import _from_dict

    return _from_dict(cls, data, where)


def _config_by_reference(ref: str, data: dict) -> SimulationConfig:
    """The configuration ``data`` of the controller that ``ref`` names (loaded and registered here first)."""
    controller_spec(ref)
    return config_from_dict(data)
