"""Named physical parameters: CasADi symbols with their nominal values.

Every number of a description that the dynamics may be asked to depend on (masses, centres of mass, inertias,
joint offsets, rotor inertias, friction coefficients) becomes a named SX symbol, so a regressor can be taken with
respect to any subset and a nonlinearity can be reported by name.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Iterable, Sequence

import casadi as ca
import numpy as np

from ..errors import ModelError

# A parameter's role, from the last part of its name as the derivation names it (``link2.izz``, ``q1.viscous``):
# what kind of physical quantity it is. Consumers (the plant's run-time scales) select parameters by role.
ROLES = {"mass": "mass", "ixx": "inertia", "iyy": "inertia", "izz": "inertia", "ixy": "inertia", "ixz": "inertia",
         "iyz": "inertia", "inertia": "rotor", "viscous": "friction", "coulomb": "friction",
         **{k: "barycentric" for k in ("m", "mcx", "mcy", "mcz", "Ioxx", "Ioxy", "Ioyy", "Ioxz", "Ioyz", "Iozz")}}
# geometry: joint offsets, centres of mass, radii of gyration; barycentric: m, m c, I_o of inertial='barycentric'
ROLE_NAMES = ("mass", "inertia", "rotor", "friction", "barycentric", "geometry")


def parameter_role(name: str) -> str:
    """The role of the parameter ``name`` (one of :data:`ROLE_NAMES`)."""
    return ROLES.get(name.rsplit(".", 1)[-1], "geometry")


@dataclass(frozen=True)
class ParameterSet:
    """An ordered set of named symbolic parameters.

    Attributes
    ----------
    names : tuple of str, length n_p
    symbols : casadi.SX, shape (n_p, 1)
    nominal : numpy.ndarray, shape (n_p,)
    """

    names: tuple[str, ...]
    symbols: ca.SX
    nominal: np.ndarray

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ModelError(f"parameter names must be unique; repeated: {', '.join(dup)}")
        # looked up by name many times per derivation: the positions once, the scalar symbols once
        object.__setattr__(self, "_lookup", {n: k for k, n in enumerate(self.names)})
        object.__setattr__(self, "_elements", ca.vertsplit(self.symbols) if self.names else [])

    def __len__(self) -> int:
        return len(self.names)

    @property
    def roles(self) -> tuple[str, ...]:
        """Each parameter's role (:data:`ROLE_NAMES`), in order."""
        return tuple(parameter_role(n) for n in self.names)

    def indices(self, names: Iterable[str]) -> list[int]:
        """Positions of ``names``; unknown names raise one error listing each with its closest matches."""
        names = list(names)
        lookup = self._lookup
        missing = [n for n in names if n not in lookup]
        if missing:
            lines = []
            for n in missing:
                close = difflib.get_close_matches(n, self.names, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                lines.append(f"unknown parameter {n!r}{hint}")
            lines.append(f"valid parameters: {', '.join(self.names)}")
            raise ModelError(lines, context="parameter selection")
        return [lookup[n] for n in names]

    def symbol(self, name: str) -> ca.SX:
        return self._elements[self.indices([name])[0]]

    def column(self, indices: Sequence[int]) -> ca.SX:
        """The symbols at ``indices`` as one column (SX (len, 1))."""
        return ca.vertcat(*[self._elements[k] for k in indices]) if len(indices) else ca.SX(0, 1)

    def value(self, name: str) -> float:
        return float(self.nominal[self.indices([name])[0]])

    def substitute(self, exprs: list, keep=()) -> list:
        """``exprs`` with every parameter at its nominal value except those named in ``keep`` (one pass)."""
        keep = set(keep)
        idx = [k for k, n in enumerate(self.names) if n not in keep]
        if not idx:
            return list(exprs)
        syms = self.symbols if len(idx) == len(self.names) else self.column(idx)
        return list(ca.substitute(list(exprs), [syms], [ca.SX(self.nominal[idx])]))

    def as_dict(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.nominal)}


class ParameterBuilder:
    """Collects named parameters while a model is being derived."""

    def __init__(self) -> None:
        self._names: list[str] = []
        self._symbols: list[ca.SX] = []
        self._values: list[float] = []

    def add(self, name: str, value: float) -> ca.SX:
        sym = ca.SX.sym(name)
        self._names.append(name)
        self._symbols.append(sym)
        self._values.append(float(value))
        return sym

    def vec3(self, prefix: str, values: Sequence[float], suffixes: Sequence[str] = ("x", "y", "z"),
             *, zeros_symbolic: bool = True) -> ca.SX:
        """Three named parameters; with ``zeros_symbolic=False`` a zero value stays the constant 0 (no symbol),
        which keeps expression graphs small when most offsets vanish."""
        return ca.vertcat(*[self.add(f"{prefix}{s}", v) if (v != 0.0 or zeros_symbolic) else ca.SX(0.0)
                            for s, v in zip(suffixes, values)])

    def build(self) -> ParameterSet:
        symbols = ca.vertcat(*self._symbols) if self._symbols else ca.SX(0, 1)
        return ParameterSet(tuple(self._names), symbols, np.array(self._values, dtype=float))
