"""The coopsym error hierarchy.

Every error says what was expected, what was found and, where it can, what to do. Validation collects all
problems first and raises once, so a user fixes a model file in one pass.
"""
from __future__ import annotations

from collections.abc import Iterable


class CoopsymError(Exception):
    """Base class of every error coopsym raises on purpose."""


class ModelError(CoopsymError):
    """A model description is invalid or cannot be derived (bad mass, inertia, joint type, ...).

    Parameters
    ----------
    problems : iterable of str
        One line per problem, each naming the link or joint and the field.
    """

    def __init__(self, problems: Iterable[str] | str, *, context: str = "model description"):
        if isinstance(problems, str):
            problems = [problems]
        self.problems: tuple[str, ...] = tuple(problems)
        n = len(self.problems)
        head = f"invalid {context}: {n} problem{'s' if n != 1 else ''}"
        super().__init__(head + "\n" + "\n".join(f"  - {p}" for p in self.problems))


class NonlinearParameterError(ModelError):
    """The dynamics are not linear in some of the parameters a regressor was asked for.

    ``names`` enter nonlinearly on their own (e.g. a link length, squared); ``products`` are pairs that are each
    linear but multiply one another (e.g. a mass and a centre of mass), so they cannot both be in phi.
    """

    def __init__(self, names: Iterable[str], products: Iterable[tuple[str, str]] = ()):
        self.names: tuple[str, ...] = tuple(names)
        self.products: tuple[tuple[str, str], ...] = tuple(products)
        lines = [
            f"the dynamics are nonlinear in parameter {n!r}: it cannot be in phi of tau = Y_known + Y phi "
            f"(keep it known, or re-parameterize: derive_arm(..., inertial='barycentric') makes the first moment "
            f"m*c a linear parameter)"
            for n in self.names
        ]
        lines += [f"parameters {a!r} and {b!r} multiply each other: phi may hold one of them, not both"
                  for a, b in self.products]
        super().__init__(lines, context="regressor request")


class ConfigError(CoopsymError):
    """A configuration value or command-line option is invalid."""


class CompileError(CoopsymError):
    """Generated C code failed to compile."""


class SimulationDiverged(CoopsymError):
    """A simulation produced a non-finite state or left its bounds; carries the partial result."""


class OutputError(ConfigError):
    """An output location cannot be written (a folder where a file goes, a full disk, no permission, ...)."""
