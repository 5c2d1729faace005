"""Import a serial arm from a URDF file (Unified Robot Description Format), treating the file as untrusted.

    from coopsym.models.urdf import load_urdf
    desc = load_urdf("ur5_robot.urdf")                       # chain chosen automatically
    desc = load_urdf("panda.urdf", tip_link="panda_hand")     # or from base_link to tip_link
    desc = load_urdf("example-robot-data:ur_description/urdf/ur5_robot.urdf")   # a robot of example-robot-data

A path ``example-robot-data:<path>`` names a file of the example-robot-data package's ``robots`` folder
(``pip install 'coopsym[robots]'``); the same form is accepted wherever a URDF is (the CLI, system files).

Hardening
---------
* The XML is parsed with ``defusedxml.ElementTree``: a file that declares entities (the "billion laughs"
  expansion, external entities such as ``<!ENTITY x SYSTEM "file:///etc/passwd">``) is refused with a
  :class:`~coopsym.errors.ModelError` saying why. URDF never needs entities.
* Every link, joint and robot name becomes an identifier ``[A-Za-z_][A-Za-z0-9_]*`` before it reaches the model
  (and so the parameter names and the generated C): each invalid character is replaced by ``_``, a leading digit
  gets a ``_`` prefix, and clashes get the suffixes ``_2``, ``_3``, ... Names that are already valid and unique
  are kept. A joint called ``base`` or ``tool`` is renamed (``base_2``), since the model's own ``base.*`` and
  ``tool.*`` parameters have those prefixes.
  The robot's name (the description's, which prefixes the CasADi function names) is sanitized the same way,
  and further starts with a letter and has no runs of underscores (CasADi's rule for function names).
  The mapping is kept (:attr:`UrdfImport.link_names`, :attr:`UrdfImport.joint_names`); error messages show the
  original names escaped (``repr``).
* Numbers are parsed strictly (decimal literals only, finite); problems with numbers, missing attributes or
  elements, unknown joint types, zero axes, negative masses, the tree's structure (duplicate names, unknown links,
  a link with two parents, cycles, several roots) are collected over the whole file and raised once, each naming
  its element. The inertia of every body that enters the model must be physical (positive semidefinite, principal
  moments obeying the triangle inequality). ``<limit>`` is not required (limits are not modelled).
* The work is linear in the size of the tree (no recursion), whatever its shape.

What is modelled
----------------
* The serial chain from ``base_link`` (default: the tree's root link) to ``tip_link``. Without ``tip_link`` the
  chain ends at a leaf below ``base_link``: among the chains that can be modelled (see mimic joints below), the one
  with the most movable joints, then with the most links, then the first leaf in document order. A branching tree
  is therefore reduced to its longest movable chain; pass ``tip_link`` to choose another branch.
* ``revolute`` and ``continuous`` joints become revolute joints (limits are ignored), ``prismatic`` joints
  prismatic, ``fixed`` joints fixed; a ``floating`` or ``planar`` joint below ``base_link`` raises a ModelError
  naming it. The ``<axis xyz>`` defaults to ``1 0 0`` (URDF's default) and is normalized.
* Joint origins are ``xyz`` then ``rpy`` in the parent link's frame, as in the model (:mod:`coopsym.symbolic.bodies`);
  the derivation takes a rotation's entries within 1e-9 of 0 or +-1 as exact (URDFs write pi/2 as 1.57079632679:
  :func:`coopsym.symbolic.kinematics.snap_rotation`), so they fold like exact quarter turns.
  Each URDF link L whose parent joint is J becomes ``Link(name=L, joint=J)``.
* ``<inertial>``: ``mass``, the CoM ``origin xyz`` and the inertia ``ixx..izz`` about the CoM in the inertial frame,
  rotated into the link frame by the inertial ``origin rpy`` (I_link = R I R^T). A link without ``<inertial>``
  has no mass.
* Links and subtrees that hang off the chain (a gripper's fingers, a flange frame, a second branch) are welded to
  the chain link they hang from: their joints are locked at zero (a ``mimic`` joint at its offset) and their
  inertia is merged into that link's body (as ``pinocchio.buildReducedModel`` does with the neutral
  configuration). A chain that contains a ``mimic`` joint, or whose locked branches contain one that follows a
  chain joint, cannot be modelled (coupled coordinates are not supported) and raises a ModelError naming it.
  A ``<mimic>`` on a fixed joint couples nothing and is ignored, as Pinocchio ignores it (Talos's gripper).
* The base is fixed: the links between ``base_link`` and the first movable joint cannot move, so their inertia
  (and that of everything welded to them, ``base_link``'s own included) is dropped, and their fixed transforms
  compose into the description's ``base`` origin. The world frame is ``base_link``'s frame; the links above
  ``base_link``, if any, are not modelled.
* Fixed joints after the first movable joint (up to and including the tip) become fixed-joint links, so the
  end-effector frame (``tool`` is the identity) is the tip link's frame.
* ``<dynamics damping friction>`` of a movable chain joint become the coordinate's viscous and Coulomb friction.
* Gravity is (0, 0, -9.81) m/s^2 in the world frame.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping
from xml.etree.ElementTree import Element

import numpy as np

from ..errors import ModelError
from ..symbolic.bodies import ArmDescription, Coordinate, Inertia, Joint, Link, Origin
from .urdf_parse import (URDF_JOINT_TYPES, Body, UJoint, ULink, assign_identifiers, inertia_problems,  # noqa: F401
                         joint_transform, merge, model_name, moved, parse_joint, parse_link, read_xml, rpy_of, show,
                         transform)

GRAVITY = (0.0, 0.0, -9.81)
EXAMPLE_ROBOT_DATA = "example-robot-data:"
"""The prefix of a path into example-robot-data's ``robots`` folder (``example-robot-data:ur_description/...``)."""


# ------------------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class UrdfImport:
    """A URDF chain imported as an :class:`ArmDescription`, with what was done to get there.

    Attributes
    ----------
    description : ArmDescription
    source : str, the file
    link_names, joint_names : URDF name -> identifier, for every link and joint of the file
    chain : the URDF link names from ``base_link`` to ``tip_link``
    chain_joints : the URDF joint names along the chain
    welded : URDF link -> the URDF chain link whose body absorbed it (off-chain links, locked joints)
    locked : the off-chain movable joints, locked at zero (mimic joints at their offset)
    dropped : URDF links fixed to the base (base_link included), whose inertia cannot move
    """

    description: ArmDescription
    source: str
    link_names: Mapping[str, str]
    joint_names: Mapping[str, str]
    chain: tuple[str, ...]
    chain_joints: tuple[str, ...]
    welded: Mapping[str, str] = field(default_factory=dict)
    locked: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()

    @property
    def base_link(self) -> str:
        return self.chain[0]

    @property
    def tip_link(self) -> str:
        return self.chain[-1]


# ------------------------------------------------------------------------------------------------- import
class _Tree:
    """The URDF kinematic tree, checked."""

    def __init__(self, root: Element, path: str):
        problems: list[str] = []
        if root.tag != "robot":
            raise ModelError(f"{path}: expected a <robot> root element, got <{show(str(root.tag), 40)[1:-1]}>",
                             context="URDF file")
        self.robot_name = root.get("name") or ""
        self.links: dict[str, ULink] = {}
        self.joints: dict[str, UJoint] = {}
        for k, el in enumerate(root.findall("link")):
            link = parse_link(el, k, problems)
            if link is None:
                continue
            if link.name in self.links:
                problems.append(f"{link.where}: the link name is used twice")
            self.links[link.name] = link
        self.parent_joint: dict[str, UJoint] = {}
        self.children: dict[str, list[UJoint]] = {n: [] for n in self.links}
        for k, el in enumerate(root.findall("joint")):
            joint = parse_joint(el, k, problems)
            if joint is None:
                continue
            if joint.name in self.joints:
                problems.append(f"{joint.where}: the joint name is used twice")
                continue
            self.joints[joint.name] = joint
            bad = False
            for end in ("parent", "child"):
                ref = getattr(joint, end)
                if ref is not None and ref not in self.links:
                    problems.append(f"{joint.where} <{end}>: unknown link {ref!r}")
                    bad = True
            if joint.parent is None or joint.child is None or bad:
                continue
            if joint.parent == joint.child:
                problems.append(f"{joint.where}: parent and child are the same link {joint.child!r}")
                continue
            if joint.child in self.parent_joint:
                problems.append(f"{joint.where}: link {joint.child!r} already has the parent joint "
                                f"{self.parent_joint[joint.child].name!r} (a tree has one parent per link)")
                continue
            self.parent_joint[joint.child] = joint
            self.children[joint.parent].append(joint)
        for joint in self.joints.values():
            if joint.mimic is not None and joint.mimic[0] and joint.mimic[0] not in self.joints:
                problems.append(f"{joint.where} <mimic>: unknown joint {joint.mimic[0]!r}")
        if not self.links and not problems:
            problems.append("<robot>: no <link> elements")
        roots = [n for n in self.links if n not in self.parent_joint]
        if self.links and not problems:
            if not roots:
                problems.append("<robot>: every link has a parent joint: the joints form a cycle")
            elif len(roots) > 1:
                problems.append(f"<robot>: the links form {len(roots)} separate trees (roots "
                                f"{', '.join(repr(r) for r in roots)}); a URDF has one root link")
            else:
                reached = set(self.subtree_links(roots[0]))
                stray = [n for n in self.links if n not in reached]
                if stray:
                    problems.append(f"<robot>: links {', '.join(repr(s) for s in stray)} are not connected to "
                                    f"the root {roots[0]!r} (their joints form a cycle)")
        if problems:
            raise ModelError(problems, context=f"URDF file {path!r}")
        self.root = roots[0]

    def subtree_links(self, start: str) -> list[str]:
        """Links below ``start`` (itself included), depth first, in document order (iterative)."""
        out, stack = [], [start]
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(j.child for j in reversed(self.children[name]))
        return out

    def path(self, start: str, tip: str) -> list[UJoint] | None:
        """The joints from ``start`` down to ``tip``; None when ``tip`` is not below ``start``."""
        joints = []
        name = tip
        while name != start:
            joint = self.parent_joint.get(name)
            if joint is None:
                return None
            joints.append(joint)
            name = joint.parent
        return joints[::-1]

    def locked_value(self, joint: UJoint) -> float:
        """An off-chain joint's locked value: 0, or for a mimic joint its offset plus multiplier x the value of
        the joint it follows (itself locked)."""
        value, scale, seen = 0.0, 1.0, set()
        while joint.mimic is not None and joint.name not in seen:
            seen.add(joint.name)
            target, multiplier, offset = joint.mimic
            value += scale * offset
            scale *= multiplier
            joint = self.joints[target]
        return value

    def chain_problems(self, start: str, joints: list[UJoint]) -> list[str]:
        """Why the chain ``joints`` below ``start`` cannot be modelled (empty when it can)."""
        on_chain = {j.name for j in joints}
        out = []
        below = set(self.subtree_links(start))
        for joint in self.joints.values():
            if joint.child not in below or joint.child == start:
                continue
            if joint.type in ("floating", "planar"):
                out.append(f"{joint.where}: a {joint.type} joint cannot be part of a fixed-base serial arm "
                           f"(supported: revolute, continuous, prismatic, fixed)")
            elif joint.mimic is not None:
                if joint.name in on_chain:
                    out.append(f"{joint.where}: a mimic joint (it follows {joint.mimic[0]!r}) is on the chain; "
                               f"coupled joints are not supported (choose another tip_link)")
                else:
                    followed, seen = joint, set()
                    while followed.mimic is not None and followed.name not in seen:
                        seen.add(followed.name)
                        followed = self.joints[followed.mimic[0]]
                    if followed.name in on_chain:
                        out.append(f"{joint.where}: this mimic joint off the chain follows the chain joint "
                                   f"{followed.name!r}; it cannot be locked (choose another tip_link)")
        return out


def _best_leaf(tree: _Tree, start: str) -> str:
    """The automatic tip: the leaf below ``start`` whose chain can be modelled and has the most movable joints,
    then the most links, then comes first in document order; when no chain can be modelled, the best leaf
    regardless (its problems are then reported). One pass over the tree, so a huge file costs linear time."""
    # a chain cannot hold a mimic joint, nor a joint that a mimic joint follows (directly or through others)
    coupled: set[str] = set()
    for joint in tree.joints.values():
        seen = set()
        while joint.mimic is not None and joint.name not in seen:
            seen.add(joint.name)
            coupled.add(joint.name)
            joint = tree.joints[joint.mimic[0]]
            coupled.add(joint.name)
    best: dict[bool, tuple] = {}
    order = 0
    stack = [(start, 0, 0, False)]  # link, movable joints, links, coupled joint on the way
    while stack:
        name, movable, depth, bad = stack.pop()
        children = tree.children[name]
        if not children:
            key = (movable, depth, -order)
            order += 1
            if bad not in best or key > best[bad][0]:
                best[bad] = (key, name)
        for j in reversed(children):
            stack.append((j.child, movable + j.movable, depth + 1, bad or j.name in coupled))
    return (best.get(False) or best[True])[1]


def _resolve(tree: _Tree, name: str | None, option: str, link_ids: Mapping[str, str]) -> str | None:
    if name is None:
        return None
    if name in tree.links:
        return name
    by_id = {v: k for k, v in link_ids.items()}
    if name in by_id:
        return by_id[name]
    raise ModelError(f"{option}: no link {name!r} in the URDF; links: "
                     f"{', '.join(repr(n) for n in list(tree.links)[:40])}{' ...' if len(tree.links) > 40 else ''}",
                     context="URDF chain selection")


def import_urdf(path, *, base_link: str | None = None, tip_link: str | None = None,
                name: str | None = None) -> UrdfImport:
    """Read a URDF file into an :class:`ArmDescription` and a record of the import (see the module docstring).

    Parameters
    ----------
    path : the URDF file
    base_link : the chain's fixed base link (default: the root link); a URDF name or its identifier
    tip_link : the chain's last link (default: chosen automatically, see the module docstring)
    name : the description's name (default: the robot's name); sanitized into an identifier
    """
    path = str(resolve_robot_path(path))
    tree = _Tree(read_xml(path), path)
    link_ids, joint_ids = assign_identifiers(list(tree.links), list(tree.joints))
    start = _resolve(tree, base_link, "base_link", link_ids) or tree.root
    tip = _resolve(tree, tip_link, "tip_link", link_ids)
    context = f"URDF file {path!r}"

    if tip is not None:
        joints = tree.path(start, tip)
        if joints is None:
            raise ModelError(f"tip_link {tip!r} is not below base_link {start!r}", context="URDF chain selection")
        problems = tree.chain_problems(start, joints)
        if problems:
            raise ModelError(problems, context=f"{context}, chain {start!r} -> {tip!r}")
    else:
        tip = _best_leaf(tree, start)
        joints = tree.path(start, tip)
        problems = tree.chain_problems(start, joints)
        if problems:  # no chain can be modelled; these are the longest one's reasons
            raise ModelError(problems, context=f"{context}: no chain below {start!r} can be modelled")

    first_movable = next((i for i, j in enumerate(joints) if j.movable), None)
    if first_movable is None:
        raise ModelError(f"no movable joint between base_link {start!r} and tip_link {tip!r}",
                         context=f"{context}, chain selection")
    chain_links = [start] + [j.child for j in joints]
    on_chain = set(chain_links)

    # bodies: each chain link's own inertia plus the off-chain subtrees welded to it (joints locked)
    welded: dict[str, str] = {}
    locked: list[str] = []
    problems: list[str] = []
    bodies: dict[str, Body] = {}
    for index, link_name in enumerate(chain_links):
        moves = index > first_movable  # the others are fixed to the base: their inertia is dropped
        parts, stack = [], [(link_name, np.eye(4))]
        while stack:
            name_k, T = stack.pop()
            link = tree.links[name_k]
            if link.body is not None and moves:
                problems += inertia_problems(link)
                parts.append(moved(link.body, T))
            if name_k != link_name:
                welded[name_k] = link_name
            off_chain = [j for j in tree.children[name_k] if j.child not in on_chain]
            locked += [j.name for j in off_chain if j.movable]
            for j in reversed(off_chain):
                stack.append((j.child, T @ joint_transform(j, tree.locked_value(j) if j.movable else 0.0)))
        bodies[link_name] = merge(parts) if parts else Body(0.0, np.zeros(3), np.zeros((3, 3)))
    if problems:
        raise ModelError(problems, context=context)
    dropped = tuple(chain_links[: first_movable + 1]) + tuple(w for w, c in welded.items()
                                                              if c in chain_links[: first_movable + 1])
    # the fixed transforms up to the first movable joint: the description's base
    fixed = joints[:first_movable]
    if len(fixed) == 1:
        base = Origin(tuple(fixed[0].xyz), tuple(fixed[0].rpy))
    elif fixed:
        T = np.eye(4)
        for j in fixed:
            T = T @ transform(j.xyz, j.rpy)
        base = Origin(tuple(T[:3, 3]), rpy_of(T[:3, :3]))
    else:
        base = Origin()

    links, coords = [], []
    for j in joints[first_movable:]:
        jtype = {"continuous": "revolute"}.get(j.type, j.type)
        axis = tuple(float(a) for a in j.axis) if j.movable else (0.0, 0.0, 1.0)
        joint = Joint(joint_ids[j.name], jtype, axis, Origin(tuple(float(v) for v in j.xyz),
                                                             tuple(float(v) for v in j.rpy)))
        body = bodies[j.child]
        I = body.inertia
        inertia = Inertia(ixx=I[0, 0], iyy=I[1, 1], izz=I[2, 2], ixy=I[0, 1], ixz=I[0, 2], iyz=I[1, 2], about="com")
        links.append(Link(link_ids[j.child], joint, mass=float(body.mass), com=tuple(float(c) for c in body.com),
                          inertia=inertia))
        if j.movable:
            coords.append(Coordinate(joint_ids[j.name], viscous=float(j.damping), coulomb=float(j.friction)))
    arm_name = model_name(name if name is not None else (tree.robot_name or Path(path).stem))
    try:
        desc = ArmDescription(name=arm_name, links=tuple(links), coordinates=tuple(coords), gravity=GRAVITY,
                              base=base)
    except ModelError as err:
        raise ModelError(err.problems, context=f"{context}, chain {start!r} -> {tip!r}") from None
    return UrdfImport(desc, path, link_ids, joint_ids, tuple(chain_links), tuple(j.name for j in joints),
                      welded, tuple(locked), dropped)


def load_urdf(path, *, base_link: str | None = None, tip_link: str | None = None,
              name: str | None = None) -> ArmDescription:
    """The :class:`ArmDescription` of the serial chain in a URDF file (see :func:`import_urdf` and the module
    docstring for what is modelled and how the chain is chosen).

    Raises
    ------
    ModelError
        when the file is refused (entities, external references), is not well-formed, has invalid elements (all
        listed at once, each naming its element), or its chain cannot be modelled (floating, planar or mimic
        joints on it, no movable joint).
    """
    return import_urdf(path, base_link=base_link, tip_link=tip_link, name=name).description


def example_robot_data_dir() -> Path | None:
    """example-robot-data's ``robots`` folder (its wheel installs it under ``cmeel.prefix/share`` in
    site-packages), or None when the package is not installed."""
    import glob
    import sys
    import sysconfig

    roots = {sysconfig.get_paths()[k] for k in ("purelib", "platlib")} | {sys.prefix}
    for root in sorted(roots):
        for pattern in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots",
                        "lib/python*/site-packages/cmeel.prefix/share/example-robot-data/robots"):
            for hit in sorted(glob.glob(os.path.join(root, pattern))):
                if Path(hit).is_dir():
                    return Path(hit)
    return None


def resolve_robot_path(path) -> Path:
    """``path``, or for ``example-robot-data:<path>`` that file in example-robot-data's ``robots`` folder.

    Raises
    ------
    ModelError
        when the package is not installed (saying how to install it), or the file is not in it (with the closest
        URDF files it has).
    """
    text = str(path)
    if not text.startswith(EXAMPLE_ROBOT_DATA):
        return Path(text)
    robots = example_robot_data_dir()
    if robots is None:
        raise ModelError(f"{text}: example-robot-data is not installed: pip install -e '.[robots]' in coopsym's "
                         "checkout, or pip install example-robot-data", context="robot file")
    rel = text[len(EXAMPLE_ROBOT_DATA):].lstrip("/")
    target = (robots / rel).resolve()
    if not target.is_relative_to(robots.resolve()):
        raise ModelError(f"{text}: the path leaves example-robot-data's robots folder {robots}", context="robot file")
    if not target.is_file():
        import difflib

        known = sorted(str(f.relative_to(robots)) for f in robots.glob("*/*/*.urdf"))
        close = difflib.get_close_matches(rel, known, n=3, cutoff=0.5)
        hint = (f"; did you mean {', '.join(EXAMPLE_ROBOT_DATA + c for c in close)}?" if close
                else f"; it has {len(known)} URDF files, e.g. {', '.join(EXAMPLE_ROBOT_DATA + k for k in known[:3])}")
        raise ModelError(f"{text}: no such file in example-robot-data ({robots}){hint}", context="robot file")
    return target
