"""coopsym: symbolic models, compiled simulation and proof-term checks for cooperative manipulators.

Stages, each a subpackage or module, every import pointing down:
``symbolic`` (CasADi SX) -> ``codegen`` (named Functions, compiled C) -> ``checks`` -> ``models``
-> ``cli``.
"""
from .errors import CompileError, ConfigError, CoopsymError, ModelError, NonlinearParameterError, SimulationDiverged
from .models.files import arm_from_dict, load_arm
from .symbolic.bodies import ArmDescription, Coordinate, Inertia, Joint, Link, Origin, Rotor
from .symbolic.lagrange import ArmModel, derive_arm
from .symbolic.regressor import BaseParameters, Regressor, base_parameters, regressor

__version__ = "0.1.0"

__all__ = [
    "ArmDescription", "ArmModel", "BaseParameters", "CompileError", "ConfigError", "CoopsymError", "Coordinate",
    "Inertia", "Joint", "Link", "ModelError", "NonlinearParameterError", "Origin", "Regressor", "Rotor",
    "SimulationDiverged", "arm_from_dict", "base_parameters", "derive_arm", "load_arm", "regressor",
]
