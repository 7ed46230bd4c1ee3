"""SRDF import: the semantic robot description (MoveIt's XML format) that travels beside a URDF.

An SRDF names what a URDF cannot: which links are end effectors, which are grippers, which
joint values make a named posture ("half_sitting", "standing", "home"). ikplay reads only that
(everything else — collision pairs, passive joints, rotor parameters — is ignored, never an
error):

* ``<end_effector name= parent_link= group=>`` → :class:`SrdfEndEffector` (the frame a goal
  should hold: a foot's sole, a hand's tool point);
* ``<gripper name=><link name=/>...</gripper>`` (Pinocchio / HPP's extension) →
  :class:`SrdfGripper` (its link: the frame a hand grasps from; the ``<position>`` handle offset
  is not used);
* ``<group_state name= group=><joint name= value=/>...`` → a posture ``{joint: (values...)}``
  (one value per 1-DOF joint; a free joint's 7 numbers ``x y z qx qy qz qw`` are kept as given);
* ``<virtual_joint type=>`` → :attr:`Srdf.floating` when it is floating (the robot's base moves).

The XML is parsed by the URDF importer's parser (:mod:`defusedxml`: no entities, no external
DTD; every problem located as ``file:line``), capped at :data:`~ikcore.io.MAX_FILE_BYTES`.
A malformed file or a required attribute missing raises
:class:`~ikcore.io.FileProblemsError` listing each problem with its line.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field

from ._problems import Problems
from ._reading import MAX_FILE_BYTES, read_text
from ._xml import _blank_late_declaration, _line, _parse_xml

__all__ = ["Srdf", "SrdfEndEffector", "SrdfGripper", "load_srdf", "parse_srdf"]


@dataclass(frozen=True)
class SrdfEndEffector:
    """``<end_effector>``: ``link`` is the URDF link whose frame the end effector is."""

    name: str
    link: str
    group: str = ""


@dataclass(frozen=True)
class SrdfGripper:
    """``<gripper>``: ``link`` is the URDF link the gripper's handle hangs from."""

    name: str
    link: str


@dataclass(frozen=True)
class Srdf:
    """What :func:`parse_srdf` returns (read-only)."""

    robot_name: str
    end_effectors: tuple[SrdfEndEffector, ...] = ()
    grippers: tuple[SrdfGripper, ...] = ()
    postures: Mapping[str, Mapping[str, tuple[float, ...]]] = field(default_factory=dict)
    """named postures in file order: ``{state name: {joint name: values}}`` (radians / metres)."""
    floating: bool = False
    """a floating ``<virtual_joint>`` attaches the robot to the world (a moving base)."""


def parse_srdf(text: str, name: str = "<srdf string>") -> Srdf:
    """Parse SRDF XML text (``name`` locates problems: ``name:line``)."""
    root = _parse_xml(_blank_late_declaration(text), name)
    p = Problems(name)
    if root.tag != "robot":
        p.add(_line(root), f"the root element is <{root.tag}>; an SRDF's root element is <robot>")
        p.raise_if_any()

    def need(e, attr: str) -> str | None:
        v = e.get(attr)
        if not v:
            p.add(_line(e), f"<{e.tag}> needs a non-empty {attr!r}")
            return None
        return v

    ees: list[SrdfEndEffector] = []
    for e in root.iter("end_effector"):
        n, link = need(e, "name"), need(e, "parent_link")
        if n and link:
            ees.append(SrdfEndEffector(n, link, e.get("group") or ""))
    grippers: list[SrdfGripper] = []
    for g in root.iter("gripper"):
        n = need(g, "name")
        le = g.find("link")
        if le is None:
            p.add(_line(g), f"<gripper name={n!r}> needs a <link name=...>")
            continue
        link = need(le, "name")
        if n and link:
            grippers.append(SrdfGripper(n, link))
    postures: dict[str, dict[str, tuple[float, ...]]] = {}
    for s in root.iter("group_state"):
        n = need(s, "name")
        values: dict[str, tuple[float, ...]] = {}
        for j in s.iter("joint"):
            jn, raw = need(j, "name"), j.get("value")
            if raw is None:
                p.add(_line(j), f"<joint name={jn!r}> in group_state {n!r} needs a value")
                continue
            try:
                values[jn or ""] = tuple(float(v) for v in raw.split())
            except ValueError:
                p.add(_line(j), f"<joint name={jn!r} value={raw!r}>: not a list of numbers")
        if n and n not in postures:  # the first of two states with one name wins
            postures[n] = values
    floating = any((v.get("type") or "") == "floating" for v in root.iter("virtual_joint"))
    p.raise_if_any()
    return Srdf(root.get("name") or "", tuple(ees), tuple(grippers), postures, floating)


def load_srdf(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> Srdf:
    """Read and parse an SRDF file (FileFormatError names the file and line of each problem)."""
    return parse_srdf(read_text(path, max_bytes=max_bytes, what="SRDF file"), str(path))
