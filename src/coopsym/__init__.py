"""coopsym: symbolic models, compiled simulation and proof-term checks for cooperative manipulators.

The stages, in the order a run goes through them (each a subpackage, every import pointing down):

1. **description** -> **model**: an arm (:class:`ArmDescription`, a TOML file, :func:`load_urdf`) and a cooperative
   system (``coopsym.models``) derived symbolically (``coopsym.symbolic``: CasADi SX) and compiled
   (``coopsym.codegen``);
2. **config**: what to run, :func:`config` (a :class:`~coopsym.runs.config.SimulationConfig`: the controller's
   gains, plant and run options, run-time plant parameters);
3. **setup**: the config built once into a ``RunSetup`` (model, trajectory, plant, controller, compiled loop;
   ``coopsym.runs``);
4. **loop** -> **result**: :func:`simulate` runs the loop in one compiled call (``coopsym.sim``) and returns a
   :class:`~coopsym.sim.results.SimResult` (named signals, per arm ``res.arm(1).q``);
5. **Lyapunov**: :func:`analyse` checks the controller's Lyapunov function along the run (``coopsym.lyapunov``),
   :func:`region_analysis` each of its claims over a region of the state space (``coopsym.region``);
6. **report**, with the ``coopsym`` command line on top.

A controller of one's own is a :class:`ControllerSpec` (its gains, per-arm laws as CasADi Functions, logged
signals, optionally a :class:`LyapunovSpec` with :class:`Claim` s), registered with :func:`register_controller`;
the thesis's four controllers are registered the same way (``coopsym.thesis``). See docs/extending.rst.
"""
from .errors import CompileError, ConfigError, CoopsymError, ModelError, NonlinearParameterError, SimulationDiverged
from .models.files import arm_from_dict, load_arm
from .symbolic.bodies import ArmDescription, Coordinate, Inertia, Joint, Link, Origin, Rotor
from .symbolic.lagrange import ArmModel, derive_arm
from .symbolic.regressor import BaseParameters, Regressor, base_parameters, regressor

__version__ = "0.1.0"

# The names a user starts from, imported on first use (``import coopsym`` stays light).
_LAZY = {
    "config": ("coopsym.runs.config", "make_config"),
    "simulate": ("coopsym.runs.simulate", "simulate"),
    "setup": ("coopsym.runs.setup", "setup_run"),
    "load_urdf": ("coopsym.models.urdf", "load_urdf"),
    "load_system": ("coopsym.models.system_file", "load_system"),
    "register_controller": ("coopsym.control.registry", "register_controller"),
    "controller_spec": ("coopsym.control.registry", "controller_spec"),
    "ControllerSpec": ("coopsym.control.spec", "ControllerSpec"),
    "ControllerContext": ("coopsym.control.spec", "ControllerContext"),
    "ArmLaw": ("coopsym.control.spec", "ArmLaw"),
    "LyapunovSpec": ("coopsym.lyapunov.spec", "LyapunovSpec"),
    "Claim": ("coopsym.lyapunov.spec", "Claim"),
    "analyse": ("coopsym.lyapunov.analysis", "analyse"),
    "region_analysis": ("coopsym.lyapunov.region", "region_analysis"),
    "study_from_dict": ("coopsym.study.plan", "study_from_dict"),
    "run_study": ("coopsym.study.execution", "run_study"),
    "SimResult": ("coopsym.sim.results", "SimResult"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'coopsym' has no attribute {name!r}")


__all__ = [
    "ArmDescription", "ArmModel", "BaseParameters", "CompileError", "ConfigError", "CoopsymError", "Coordinate",
    "Inertia", "Joint", "Link", "ModelError", "NonlinearParameterError", "Origin", "Regressor", "Rotor",
    "SimulationDiverged", "arm_from_dict", "base_parameters", "derive_arm", "load_arm", "regressor", *_LAZY,
]
