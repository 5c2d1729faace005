"""Physical description of a serial arm: links, joints, generalized coordinates, rotors, friction.

A description is plain data (frozen dataclasses of floats and strings). It is validated when constructed, and
every problem is reported at once in one :class:`~coopsym.errors.ModelError` naming the link and the field.

Conventions
-----------
* Link k's frame is reached from link k-1's frame (the arm's ``base`` frame for k = 0) by the fixed transform
  ``joint.origin`` (translation ``xyz`` [m], then roll-pitch-yaw ``rpy`` [rad], URDF's convention), followed by
  the joint motion: a rotation by ``theta_k`` about ``joint.axis`` (revolute) or a translation by ``theta_k``
  along it (prismatic); fixed joints have no motion.
* The joint variables theta (one per movable joint) are a linear map of the generalized coordinates q:
  ``theta = joint_map @ q``. The identity is the usual relative-angle convention. A coordinate measured from the
  base instead of from the previous link (belt or parallel drives, as the thesis's arm has for q2) is a row such
  as ``theta_2 = q2 - q1``.
* Inertia is given about the centre of mass (``about="com"``) or about the link-frame origin, i.e. the joint
  (``about="joint"``), as a full tensor in the link frame or, for links that only rotate about the world z axis,
  as ``izz`` alone (``planar=True``).
* A rotor (motor armature, transmission column) is a body of inertia ``inertia`` [kg m^2] spinning at
  ``ratio * qd[coordinate]``.
* Friction acts on the generalized coordinates: ``viscous * qd + coulomb * sign(qd)`` [N m or N].
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ModelError

JOINT_TYPES = ("revolute", "prismatic", "fixed")
MAX_LINKS = 200
"""The most links an arm may have (a stated bound on the derivation's work). Measured on planar URDF chains, 2
shared cores (load ~4): 100 links derive in 7 s, 200 in 25 s (the recursive CRBA and Coriolis terms, ~n^1.8); the
checks at 2 states add 3 s and 9 s; ``coopsym derive``'s base parameters (a pivoted QR of the regressor stacked at
200 states, 200 n rows) add 9 s and 41 s."""
INERTIA_FRAMES = ("com", "joint")
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Arm names prefix the generated functions' names, which CasADi wants to start with a letter and hold no
# consecutive underscores ("arm_" + "_mass_matrix" would make one).
_FUNCTION_PREFIX = re.compile(r"^[A-Za-z](?:[A-Za-z0-9]|_(?=[A-Za-z0-9]))*$")


def _vec3_problems(value: Any, where: str) -> list[str]:
    if isinstance(value, (tuple, list)) and len(value) == 3 and all(type(v) in (float, int) for v in value):
        # the common case, without numpy (a description holds dozens of these; validation runs on every copy)
        if all(math.isfinite(v) for v in value):
            return []
        return [f"{where}: expected finite numbers, got {tuple(float(v) for v in value)}"]
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return [f"{where}: expected 3 numbers, got {value!r}"]
    if arr.shape != (3,):
        return [f"{where}: expected 3 numbers, got shape {arr.shape}"]
    if not np.all(np.isfinite(arr)):
        return [f"{where}: expected finite numbers, got {tuple(arr)}"]
    return []


def _scalar_problems(value: Any, where: str, *, nonnegative: bool = False) -> list[str]:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        return [f"{where}: expected a number, got {value!r}"]
    if not math.isfinite(float(value)):
        return [f"{where}: expected a finite number, got {value}"]
    if nonnegative and value < 0:
        return [f"{where}: must be >= 0, got {value}"]
    return []


@dataclass(frozen=True)
class Origin:
    """A fixed transform: translation ``xyz`` [m], then fixed-axis roll-pitch-yaw ``rpy`` [rad]."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def problems(self, where: str) -> list[str]:
        return _vec3_problems(self.xyz, f"{where}.xyz") + _vec3_problems(self.rpy, f"{where}.rpy")


@dataclass(frozen=True)
class Joint:
    """A joint: its type, axis (in the joint frame, normalized on use) and origin in the parent link frame."""

    name: str
    type: str = "revolute"
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    origin: Origin = field(default_factory=Origin)

    @property
    def movable(self) -> bool:
        return self.type != "fixed"

    def problems(self, where: str) -> list[str]:
        out = []
        if self.type not in JOINT_TYPES:
            out.append(f"{where}.type: unknown joint type {self.type!r}; expected one of {', '.join(JOINT_TYPES)}")
        axis_problems = _vec3_problems(self.axis, f"{where}.axis")
        with np.errstate(over="ignore"):
            norm = np.linalg.norm(np.asarray(self.axis, float)) if not axis_problems else 1.0
        if not axis_problems and not 1e-12 <= norm < 1e150:  # 1e300 components: the norm overflows, the axis NaN
            axis_problems.append(f"{where}.axis: must be a non-zero vector of moderate length (it is normalized), "
                                 f"got {tuple(self.axis)}")
        return out + axis_problems + self.origin.problems(f"{where}.origin")


@dataclass(frozen=True)
class Inertia:
    """Rotational inertia of a link [kg m^2], in the link frame.

    ``about`` is ``"com"`` (about the centre of mass) or ``"joint"`` (about the link-frame origin). With
    ``planar=True`` only ``izz`` is meaningful: the link must rotate about the world z axis only.
    """

    ixx: float = 0.0
    iyy: float = 0.0
    izz: float = 0.0
    ixy: float = 0.0
    ixz: float = 0.0
    iyz: float = 0.0
    about: str = "com"
    planar: bool = False

    @classmethod
    def planar_z(cls, izz: float, *, about: str = "com") -> "Inertia":
        """Inertia of a link moving in the xy plane, ``izz`` about the z axis through ``about``."""
        return cls(izz=izz, about=about, planar=True)

    @property
    def tensor(self) -> np.ndarray:
        """The 3x3 tensor (for planar inertia: diag(0, 0, izz))."""
        return np.array(
            [[self.ixx, self.ixy, self.ixz], [self.ixy, self.iyy, self.iyz], [self.ixz, self.iyz, self.izz]],
            dtype=float,
        )

    def about_com(self, mass: float, com: np.ndarray) -> np.ndarray:
        """The tensor about the centre of mass (parallel-axis theorem when given about the joint)."""
        tensor = self.tensor
        if self.about == "com":
            return tensor
        c = np.asarray(com, float)
        shift = mass * (c @ c * np.eye(3) - np.outer(c, c))
        if self.planar:
            shift = np.diag([0.0, 0.0, shift[2, 2]])
        return tensor - shift


def _link_inertia_problems(link: "Link", where: str) -> list[str]:
    inertia = link.inertia
    out = []
    if inertia.about not in INERTIA_FRAMES:
        return [f"{where}.inertia.about: expected one of {', '.join(INERTIA_FRAMES)}, got {inertia.about!r}"]
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    for name in names:
        out += _scalar_problems(getattr(inertia, name), f"{where}.inertia.{name}")
    if out:
        return out
    if inertia.planar:
        if any(getattr(inertia, n) != 0.0 for n in names if n != "izz"):
            out.append(f"{where}.inertia: a planar inertia has izz only; got non-zero off-axis entries")
        if inertia.izz < 0:
            out.append(f"{where}.inertia.izz: must be >= 0, got {inertia.izz}")
    tensor_c = inertia.about_com(float(link.mass), np.asarray(link.com, float))
    scale = float(np.abs(inertia.tensor).max())  # relative: an absolute floor let a tiny indefinite tensor pass
    tol = 1e-9 * scale
    if inertia.planar:
        if tensor_c[2, 2] < -tol:
            out.append(
                f"{where}.inertia.izz: about the joint it must be at least mass * |com_xy|^2 = "
                f"{inertia.izz - tensor_c[2, 2]:.6g}, got {inertia.izz} (the inertia about the CoM would be negative)"
            )
        return out
    eig = np.linalg.eigvalsh(tensor_c)
    frame = "about the CoM" if inertia.about == "com" else "about the CoM (after the parallel-axis shift)"
    if eig[0] < -tol:
        out.append(f"{where}.inertia: not positive semidefinite {frame}; principal moments {[float(f'{e:.4g}') for e in eig]}")
    else:
        a, b, c = eig
        if a + b < c - tol:
            out.append(
                f"{where}.inertia: principal moments {[float(f'{e:.4g}') for e in eig]} {frame} violate the triangle "
                f"inequality I1 + I2 >= I3 (no rigid body has this inertia)"
            )
    return out


@dataclass(frozen=True)
class Link:
    """A rigid link and the joint that moves it relative to its parent."""

    name: str
    joint: Joint
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: Inertia = field(default_factory=Inertia)

    def problems(self, where: str) -> list[str]:
        out = self.joint.problems(f"{where}.joint")
        out += _scalar_problems(self.mass, f"{where}.mass", nonnegative=True)
        com_problems = _vec3_problems(self.com, f"{where}.com")
        out += com_problems
        if not out:
            out += _link_inertia_problems(self, where)
        return out


@dataclass(frozen=True)
class Coordinate:
    """A generalized coordinate and the friction acting on it."""

    name: str
    viscous: float = 0.0
    coulomb: float = 0.0


@dataclass(frozen=True)
class Rotor:
    """A spinning body (motor armature, transmission column) turning at ``ratio * qd[coordinate]``."""

    name: str
    inertia: float
    coordinate: str
    ratio: float = 1.0


@dataclass(frozen=True)
class ArmDescription:
    """A serial arm, validated on construction (every problem reported at once).

    Attributes
    ----------
    name : str
    links : tuple of Link, base to tip
    coordinates : tuple of Coordinate, one per movable joint (``()``: one per movable joint, named after it,
        frictionless)
    joint_map : n x n nested tuple or None
        ``theta = joint_map @ q`` (None: identity).
    rotors : tuple of Rotor
    gravity : 3 numbers [m/s^2], in the world frame
    base : Origin of the first joint's parent frame in the world
    tool : Origin of the end-effector frame in the last link's frame
    method : the derivation route ``derive_arm(..., method="auto")`` takes for this arm: 'auto' (the route whose
        M, C, G have fewer instructions, measured), or 'recursive' / 'lagrange' (a description whose stored
        results were computed on one route keeps it: the routes agree to round-off, not bit for bit)
    """

    name: str
    links: tuple[Link, ...]
    coordinates: tuple[Coordinate, ...] = ()
    joint_map: tuple[tuple[float, ...], ...] | None = None
    rotors: tuple[Rotor, ...] = ()
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    base: Origin = field(default_factory=Origin)
    tool: Origin = field(default_factory=Origin)
    method: str = "auto"

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "rotors", tuple(self.rotors))
        coords = tuple(self.coordinates)
        if not coords:
            coords = tuple(Coordinate(link.joint.name) for link in self.links if link.joint.movable)
        object.__setattr__(self, "coordinates", coords)
        if self.joint_map is not None:
            object.__setattr__(self, "joint_map", tuple(tuple(float(v) for v in row) for row in self.joint_map))
        problems = self.problems()
        if problems:
            raise ModelError(problems, context=f"arm description {self.name!r}")

    @property
    def dof(self) -> int:
        return len(self.coordinates)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def movable_links(self) -> tuple[Link, ...]:
        return tuple(link for link in self.links if link.joint.movable)

    def joint_map_matrix(self) -> np.ndarray:
        n = len(self.movable_links)
        return np.eye(n) if self.joint_map is None else np.array(self.joint_map, dtype=float)

    def problems(self) -> list[str]:
        """Every problem of this description, one line each (empty when valid)."""
        out: list[str] = []
        if not isinstance(self.name, str) or not _FUNCTION_PREFIX.match(self.name):
            out.append(f"name: expected letters, digits and single underscores, starting with a letter and not "
                       f"ending with _ (it prefixes the generated functions' names), got {self.name!r}")
        if self.method not in ("auto", "recursive", "lagrange"):
            out.append(f"method: expected 'auto', 'recursive' or 'lagrange', got {self.method!r}")
        if not self.links:
            out.append("links: an arm needs at least one link, got none")
        if len(self.links) > MAX_LINKS:
            out.append(f"links: at most {MAX_LINKS} links, got {len(self.links)} (the derivation and the compiled "
                       f"functions grow with the chain: on 2 cores 100 links take ~10 s to derive and check, 200 "
                       f"~35 s, and `coopsym derive`'s base parameters 10 s and 40 s more)")
            return out
        seen: dict[str, str] = {}

        def claim(name: Any, what: str) -> None:
            if not isinstance(name, str) or not _IDENT.match(name):
                out.append(f"{what}: name must be an identifier (letters, digits, _), got {name!r}")
            elif name in seen:
                out.append(f"{what}: name {name!r} is already used by {seen[name]}")
            else:
                seen[name] = what

        for k, link in enumerate(self.links):
            where = f"links[{k}] ({link.name!r})"
            claim(link.name, f"links[{k}]")
            claim(link.joint.name, f"{where}.joint")
            out += link.problems(where)
        movable = self.movable_links
        if self.links and not movable:
            out.append("links: the arm has no movable joint (zero generalized coordinates)")
        if len(self.coordinates) != len(movable):
            out.append(
                f"coordinates: expected one per movable joint ({len(movable)}), got {len(self.coordinates)}"
            )
        coord_names: set[str] = set()
        joint_names = {link.joint.name for link in self.links}
        for k, coord in enumerate(self.coordinates):
            where = f"coordinates[{k}] ({coord.name!r})"
            if coord.name in coord_names:
                out.append(f"{where}: coordinate name {coord.name!r} is used twice")
            elif coord.name not in joint_names:  # a coordinate may share its joint's name
                claim(coord.name, f"coordinates[{k}]")
            coord_names.add(coord.name)
            out += _scalar_problems(coord.viscous, f"{where}.viscous", nonnegative=True)
            out += _scalar_problems(coord.coulomb, f"{where}.coulomb", nonnegative=True)
        if self.joint_map is not None:
            n = len(movable)
            rows = self.joint_map
            if len(rows) != n or any(len(r) != n for r in rows):
                out.append(f"joint_map: expected a {n} x {n} matrix (theta = joint_map @ q), got rows of lengths "
                           f"{[len(r) for r in rows]}")
            else:
                T = np.array(rows, dtype=float)
                if not np.all(np.isfinite(T)):
                    out.append("joint_map: entries must be finite")
                elif np.linalg.matrix_rank(T) < n:
                    out.append("joint_map: must be invertible, otherwise q are not independent coordinates")
        for k, rotor in enumerate(self.rotors):
            where = f"rotors[{k}] ({rotor.name!r})"
            claim(rotor.name, f"rotors[{k}]")
            out += _scalar_problems(rotor.inertia, f"{where}.inertia", nonnegative=True)
            out += _scalar_problems(rotor.ratio, f"{where}.ratio")
            if rotor.coordinate not in coord_names:
                out.append(f"{where}.coordinate: unknown coordinate {rotor.coordinate!r}; expected one of "
                           f"{', '.join(sorted(coord_names)) or '(none)'}")
        out += _vec3_problems(self.gravity, "gravity")
        out += self.base.problems("base")
        out += self.tool.problems("tool")
        return out
