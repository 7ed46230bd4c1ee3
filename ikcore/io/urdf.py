"""URDF import: a robot description (ROS's XML format) → :class:`~ikcore.model.Model`.

This module builds the model (:func:`import_urdf`, :func:`load_urdf`, mimic joints); the safe
line-numbered XML parse it shares with the SRDF reader is :mod:`ikcore.io._xml`, the visual
shapes and mesh lookup :mod:`ikcore.io.visuals`, the end-effector rule :mod:`ikcore.io.end_effector`.

What is read (lengths in metres, angles in radians, masses in kg):

* every ``<link>`` becomes a body with the link's name; its frame is the URDF link frame. The
  ``<inertial>`` mass and origin xyz give the body's mass and centre of mass (the inertia tensor
  and the inertial rpy are not needed for kinematics or the COM).
* every ``<joint>`` becomes the child body's inboard joint, with the same name:
  ``T_parent_joint`` = the joint ``<origin xyz rpy>`` (rpy = fixed-axis roll, pitch, yaw:
  ``R = Rz(y) Ry(p) Rx(r)``), ``T_child_joint`` = identity (URDF puts the child link frame on the
  joint frame), the ``<axis>`` (default (1, 0, 0), normalised).

  ========== ===================================================================================
  URDF type  model
  ========== ===================================================================================
  revolute   revolute, limits from ``<limit lower upper>``
  continuous revolute, unlimited
  prismatic  prismatic, limits from ``<limit>``
  fixed      fixed
  floating   **fixed** (locked, with a warning): free joints may only attach a root to the world;
             pass ``root_free=True`` to float the root link instead
  planar     expanded (with a warning) into two prismatic joints in the plane normal to the axis
             and a revolute joint about it, through two massless bodies
             ``<child>__planar_u`` / ``<child>__planar_v``
  ========== ===================================================================================

* the root link (the one link that is no joint's child) hangs from the world at the origin by a
  fixed joint named ``<root>_root`` — or a free joint (6 DOF: translation, rotation vector) with
  ``root_free=True`` (floating-base robots such as the Laikago quadruped).
* ``<mimic joint= multiplier= offset=>``: the model has no coupled joints, so a mimic joint is
  kept as an **independent DOF** (with a warning) and recorded in :attr:`UrdfImport.mimic`;
  :func:`apply_mimic` sets the mimic entries of a configuration from their leaders (call it after
  a solve to move the Panda's second finger with the first; the viewer does not call it yet).
* sites: one at every leaf link's frame (links without children: end effectors, feet, cameras),
  named like the link, plus the named ones passed in ``sites``, plus one at a gripper's hand link
  when that hand is the natural end effector and has no frame of its own.
* :attr:`UrdfImport.end_effector` names the natural end effector
  (:func:`~ikcore.io.end_effector.natural_end_effector`: the tip of the longest movable chain,
  or the frame a gripper hangs from; never a finger).
* ``<visual>`` shapes — boxes, cylinders, spheres and meshes, each with its ``<origin>``, a
  mesh's ``scale`` and the ``<material>`` colour (given inline or by the name of a robot-level
  ``<material>``) — become :attr:`UrdfImport.visuals`, a :class:`~ikcore.io.visuals.RobotVisuals`
  (plain data; the viewer draws it, :mod:`ikcore.io.meshes` reads the mesh files). A mesh
  ``filename`` is resolved on the local disk only (:func:`~ikcore.io.visuals.resolve_mesh`:
  ``package://``, ``file://``, relative and absolute paths; never fetched from the network); a
  mesh that is not found is listed in :attr:`~ikcore.io.visuals.RobotVisuals.missing` and its
  link is drawn as capsules. Visual geometry never changes the kinematics, so a problem in it (a
  mesh ``scale="1 1 1 1"``, a box with two sizes) is a warning and never refuses the robot;
  everything the model uses is validated.

Everything else (``<transmission>``, ``<gazebo>``, ``<safety_controller>``, ``<dynamics>``,
``<calibration>``, PyBullet's ``<contact>``, ...) is ignored with one warning per element name,
listing the lines. Warnings are strings ``"file:line: message"``.

Whitespace or a byte-order mark before the ``<?xml ...?>`` declaration (a leading newline, as
in PyBullet's ``diff_ring.urdf``) is accepted, with every reported line still the file's own.

Safety: the XML is parsed with :mod:`defusedxml` (entity declarations, entity expansion bombs and
external entities / DTDs are refused), the file is capped at 20 MB and must be UTF-8 text, and
a robot with more than :data:`~ikcore.model.MAX_BODIES` links is refused before any model is
allocated. Every problem found raises a :class:`~ikcore.io.FileProblemsError` (a
:class:`~ikcore.errors.FileFormatError`) listing each problem with its line.

``.xacro`` files must be expanded first (``xacro robot.urdf.xacro > robot.urdf``); a xacro file
is recognised and refused with that advice.
"""

from __future__ import annotations

import math
import os
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple
from xml.etree.ElementTree import Element

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import FileFormatError, IkError
from ..model import MAX_BODIES, JointKind, Model
from ..model_builder import ModelBuilder
from ..spatial import make_transform, rotation_aligning_z
from ._problems import Problems
from ._reading import MAX_FILE_BYTES, decode_text, read_text
from ._xml import _blank_late_declaration, _float, _floats, _Ignored, _line, _origin, _parse_xml, _tag
from .end_effector import _end_effector
from .visuals import RobotVisuals, UrdfGeometry, _geometry, _material_rgba, _with_visuals

__all__ = ["MimicJoint", "UrdfImport", "apply_mimic", "import_urdf", "load_urdf"]


Array = NDArray[np.float64]


_XACRO_NS = "{http://www.ros.org/wiki/xacro}"


_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


_IGNORED_JOINT_CHILDREN = ("calibration", "dynamics", "safety_controller", "joint_properties")


_IGNORED_ROBOT_CHILDREN = ("transmission", "gazebo")


_LEADING = string.whitespace + "\ufeff"  # what may precede the first "<" of a URDF given as text


@dataclass(frozen=True)
class MimicJoint:
    """``q[joint] = multiplier · q[leader] + offset`` (URDF ``<mimic>``)."""

    joint: str
    leader: str
    multiplier: float = 1.0
    offset: float = 0.0


class UrdfImport(NamedTuple):
    """What :func:`import_urdf` returns."""

    model: Model
    warnings: list[str]
    """non-fatal messages, ``"file:line: ..."``."""
    mimic: dict[str, MimicJoint]
    """mimic joints by name (each kept as an independent DOF of the model)."""
    robot_name: str
    geometry: dict[str, tuple[UrdfGeometry, ...]]
    """visual primitives by link name."""
    end_effector: str | None = None
    """the site a default goal should hold (:func:`~ikcore.io.end_effector.natural_end_effector`):
    the tip of the longest movable chain, or the frame the gripper hangs from; never a finger."""
    visuals: RobotVisuals | None = None
    """the links' visual shapes with their mesh files resolved (:class:`~ikcore.io.visuals.RobotVisuals`)."""


_WHY = {
    "<transmission>": "actuation is not needed for kinematics",
    "<gazebo>": "simulator settings",
    "<safety_controller>": "soft limits are not used; <limit> is",
    "<dynamics>": "damping / friction are not used",
    "<calibration>": "not used",
    "<joint_properties>": "PyBullet joint settings, not used",
    "<contact>": "PyBullet contact settings, not used",
    "<collision>": "collision geometry is not used",
}


def import_urdf(
    source: str | bytes | os.PathLike[str],
    *,
    root_free: bool = False,
    sites: Mapping[str, tuple[str, ArrayLike]] | None = None,
    root: ArrayLike | None = None,
    max_bytes: int = MAX_FILE_BYTES,
    mesh_path: Sequence[str | os.PathLike[str]] = (),
) -> UrdfImport:
    """Import a URDF from a path, or from XML text (a str starting with ``<``) or bytes.

    ``root_free`` attaches the root link to the world by a free (6-DOF) joint instead of a fixed
    one. ``sites`` adds named sites: ``{"tool": ("panda_link8", T_link_site 4x4 | xyz (3,))}``.
    ``root`` (4×4, default identity) places the root link in the world — e.g. to stand a Y-up
    robot upright in ikplay's Z-up world (the Laikago file needs ``rpy = (π/2, 0, π)``). With
    ``root_free`` the free joint's axes stay world-aligned and q = 0 is this pose.
    ``mesh_path``: more folders to find visual meshes in (:func:`~ikcore.io.visuals.resolve_mesh`),
    after the URDF's own folder and its parents.
    Returns an :class:`UrdfImport`; raises :class:`~ikcore.errors.FileFormatError` for a file that
    cannot be read, is not well-formed / safe XML or is not a valid URDF (every problem listed).
    """
    if isinstance(source, bytes):
        name = "<urdf bytes>"
        text = decode_text(source[: max_bytes + 1], name, what="URDF")
        if len(source) > max_bytes:
            raise FileFormatError(f"URDF is larger than the {max_bytes / 2**20:g} MiB limit", name)
    elif isinstance(source, str) and source.lstrip(_LEADING).startswith("<"):
        name = "<urdf string>"
        if len(source) > max_bytes:
            raise FileFormatError(f"URDF is larger than the {max_bytes / 2**20:g} MiB limit", name)
        text = source
    else:
        name = str(source)
        text = read_text(source, max_bytes=max_bytes, what="URDF file")
    base = Path(name).parent if name != "<urdf bytes>" and name != "<urdf string>" else None
    search = (*([base] if base is not None else []), *(Path(d) for d in mesh_path))
    T_root = np.eye(4)
    if root is not None:
        try:
            T_root = np.asarray(root, dtype=float).reshape(4, 4)
        except (TypeError, ValueError):
            raise FileFormatError(f"root must be a 4x4 transform, got {root!r}", name) from None
    tree = _parse_xml(_blank_late_declaration(text), name)
    imp = _build(tree, name, root_free=bool(root_free), extra_sites=sites or {}, T_root=T_root)
    return _with_visuals(imp, name, search)


def load_urdf(
    source: str | bytes | os.PathLike[str],
    *,
    root_free: bool = False,
    sites: Mapping[str, tuple[str, ArrayLike]] | None = None,
    root: ArrayLike | None = None,
) -> tuple[Model, list[str]]:
    """``(model, warnings)`` of a URDF — :func:`import_urdf` without the extra information."""
    imp = import_urdf(source, root_free=root_free, sites=sites, root=root)
    return imp.model, imp.warnings


def apply_mimic(model: Model, mimic: Mapping[str, MimicJoint], q: ArrayLike) -> Array:
    """A copy of ``q`` (nq,) or (B, nq) whose mimic joints follow their leaders.

    ``q[joint] = multiplier · q[leader] + offset``, then clipped to the joint's limits; chains of
    mimics are resolved in order. Mimics whose joints are not 1-DOF model joints are skipped.
    """
    out = np.array(q, dtype=float, copy=True)
    for _ in range(len(mimic) or 1):
        for m in mimic.values():
            try:
                j, lead = model.joint_index(m.joint), model.joint_index(m.leader)
            except IkError:
                continue
            if model.q_width[j] != 1 or model.q_width[lead] != 1:
                continue
            k, kl = int(model.q_start[j]), int(model.q_start[lead])
            out[..., k] = np.clip(m.multiplier * out[..., kl] + m.offset, model.lower[k], model.upper[k])
    return out


def _build(
    robot: Element, name: str, *, root_free: bool, extra_sites: Mapping[str, Any], T_root: Array
) -> UrdfImport:
    p = Problems(name)
    warnings: list[str] = []
    ignored = _Ignored()
    if any(isinstance(el.tag, str) and el.tag.startswith(_XACRO_NS) for el in robot.iter()):
        raise FileFormatError(
            "this is a xacro file (it uses xacro: elements); expand it first: "
            "`xacro robot.urdf.xacro > robot.urdf`",
            f"{name}:{_line(robot)}",
        )
    if robot.tag != "robot":
        raise FileFormatError(
            f"the root element is <{_tag(robot)}>; a URDF's root element is <robot>", f"{name}:{_line(robot)}"
        )
    robot_name = robot.get("name") or "robot"
    links_el = robot.findall("link")
    joints_el = robot.findall("joint")
    if len(links_el) > MAX_BODIES:
        raise FileFormatError(
            f"the robot has {len(links_el)} links; at most {MAX_BODIES} are supported",
            f"{name}:{_line(robot)}",
        )
    if not links_el:
        raise FileFormatError("the robot has no <link> elements", f"{name}:{_line(robot)}")
    for el in robot:
        t = _tag(el)
        if t in ("link", "joint", "material"):
            continue
        ignored.add(f"<{t}>", _line(el))

    # ---- links ------------------------------------------------------------------------------
    links: dict[str, Element] = {}
    # visual geometry is recorded for a viewer but drawn by nothing yet: a problem in it drops that
    # shape with a warning instead of refusing the robot (only what the model uses is validated)
    visual_problems = Problems(name)
    mass: dict[str, float] = {}
    com: dict[str, Array] = {}
    geometry: dict[str, list[UrdfGeometry]] = {}
    materials: dict[str, tuple[float, float, float, float]] = {}  # robot-level, by name
    for mat in robot.findall("material"):
        rgba = _material_rgba(visual_problems, mat, {})
        if mat.get("name") and rgba is not None:
            materials[mat.get("name", "")] = rgba
    for el in links_el:
        ln = el.get("name")
        if not ln:
            p.add(_line(el), "<link> needs a non-empty name")
            continue
        if ln in links:
            p.add(_line(el), f"duplicate link name {ln!r} (first at line {_line(links[ln])})")
            continue
        links[ln] = el
        m, c = 0.0, np.zeros(3)
        inertial = el.find("inertial")
        if inertial is not None:
            me = inertial.find("mass")
            if me is not None:
                mv = _float(p, me, "value", None)
                if mv is not None and mv < 0:
                    p.add(_line(me), f"link {ln!r}: mass {mv} must be >= 0")
                elif mv is not None:
                    m = mv
            o = inertial.find("origin")
            if o is not None:
                xyz = _floats(p, o, "xyz", 3, (0.0, 0.0, 0.0))
                if xyz is not None:
                    c = xyz
        mass[ln], com[ln] = m, c
        for child in el:
            t = _tag(child)
            if t in ("inertial", "visual"):
                continue
            ignored.add(f"<{t}>", _line(child))
        for vis in el.findall("visual"):
            g = _geometry(visual_problems, ln, vis, ignored, materials)
            if g is not None:
                geometry.setdefault(ln, []).append(g)

    # ---- joints -----------------------------------------------------------------------------
    @dataclass
    class J:
        name: str
        type: str
        parent: str
        child: str
        T: Array
        axis: Array
        lower: float
        upper: float
        line: str

    joints: dict[str, J] = {}
    parent_joint: dict[str, str] = {}  # child link -> joint
    mimic: dict[str, MimicJoint] = {}
    for el in joints_el:
        line = _line(el)
        jn = el.get("name")
        jt = el.get("type")
        n0 = len(p.items)
        if not jn:
            p.add(line, "<joint> needs a non-empty name")
            continue
        if jn in joints:
            p.add(line, f"duplicate joint name {jn!r} (first at line {joints[jn].line})")
            continue
        if jt not in _JOINT_TYPES:
            p.add(line, f"joint {jn!r}: unknown type {jt!r}; valid types: {', '.join(_JOINT_TYPES)}")
            continue
        pe, ce = el.find("parent"), el.find("child")
        par = pe.get("link") if pe is not None else None
        chi = ce.get("link") if ce is not None else None
        if not par:
            p.add(line, f"joint {jn!r} needs <parent link=...>")
        elif par not in links:
            p.add(
                _line(pe) if pe is not None else line,
                f"joint {jn!r}: unknown parent link {par!r}; links: {', '.join(sorted(links)[:30])}",
            )
        if not chi:
            p.add(line, f"joint {jn!r} needs <child link=...>")
        elif chi not in links:
            p.add(
                _line(ce) if ce is not None else line,
                f"joint {jn!r}: unknown child link {chi!r}; links: {', '.join(sorted(links)[:30])}",
            )
        elif chi in parent_joint:
            p.add(
                line,
                f"link {chi!r} is the child of two joints ({parent_joint[chi]!r} and {jn!r}); "
                "a URDF is a tree",
            )
        T = _origin(p, el)
        axis = np.array([1.0, 0.0, 0.0])
        ae = el.find("axis")
        if ae is not None and jt != "fixed":
            a = _floats(p, ae, "xyz", 3, (1.0, 0.0, 0.0))
            if a is not None:
                nrm = float(np.linalg.norm(a))
                if nrm < 1e-9 and jt in ("revolute", "continuous", "prismatic", "planar"):
                    p.add(_line(ae), f"joint {jn!r}: axis {a.tolist()} must be non-zero")
                elif nrm >= 1e-9:
                    axis = a / nrm
        lo, hi = -math.inf, math.inf
        le = el.find("limit")
        if jt in ("revolute", "prismatic"):
            if le is None:
                warnings.append(
                    f"{name}:{line}: {jt} joint {jn!r} has no <limit> (required by URDF); "
                    "treated as unlimited"
                )
            elif le.get("lower") is None and le.get("upper") is None:
                warnings.append(
                    f"{name}:{_line(le)}: joint {jn!r}: <limit> has no lower/upper "
                    "(URDF's default 0..0 would lock it); treated as unlimited"
                )
            else:
                lov = _float(p, le, "lower", 0.0)
                hiv = _float(p, le, "upper", 0.0)
                if lov is not None and hiv is not None:
                    if lov > hiv:
                        p.add(_line(le), f"joint {jn!r}: lower limit {lov} exceeds upper limit {hiv}")
                    else:
                        lo, hi = lov, hiv
        me = el.find("mimic")
        if me is not None:
            leader = me.get("joint")
            mult = _float(p, me, "multiplier", 1.0)
            off = _float(p, me, "offset", 0.0)
            if not leader:
                p.add(_line(me), f"joint {jn!r}: <mimic> needs joint=...")
            elif mult is not None and off is not None:
                mimic[jn] = MimicJoint(jn, leader, mult, off)
        for child in el:
            t = _tag(child)
            if t in _IGNORED_JOINT_CHILDREN:
                ignored.add(f"<{t}>", _line(child))
            elif t not in ("origin", "parent", "child", "axis", "limit", "mimic"):
                ignored.add(f"<{t}>", _line(child))
        if len(p.items) > n0 or T is None or not par or not chi:
            continue
        joints[jn] = J(jn, jt, par, chi, T, axis, lo, hi, line)
        parent_joint[chi] = jn

    for jn, m in mimic.items():
        if m.leader not in joints:
            warnings.append(
                f"{name}:{joints[jn].line if jn in joints else '?'}: joint {jn!r} mimics "
                f"unknown joint {m.leader!r}; the mimic is ignored"
            )
        else:
            warnings.append(
                f"{name}:{joints[jn].line if jn in joints else '?'}: joint {jn!r} mimics {m.leader!r} "
                f"(q = {m.multiplier:g}·q[{m.leader}] + {m.offset:g}); kept as an independent DOF "
                "(apply_mimic() couples it)"
            )
    p.raise_if_any()
    warnings.extend(
        f"{loc}: {msg}; visual geometry only, so the robot loads" for loc, msg in visual_problems.items
    )

    # ---- tree structure ---------------------------------------------------------------------------
    roots = [ln for ln in links if ln not in parent_joint]
    # cycles: follow parents from every link
    state: dict[str, int] = {}
    for start in links:
        path: list[str] = []
        cur: str | None = start
        while cur is not None and state.get(cur, 0) == 0:
            state[cur] = 1
            path.append(cur)
            j = parent_joint.get(cur)
            cur = joints[j].parent if j is not None else None
            if cur is not None and state.get(cur) == 1:
                cyc = [*path[path.index(cur) :], cur]
                p.add(
                    joints[parent_joint[cur]].line,
                    f"the links form a cycle ({' <- '.join(cyc)}); a URDF must be a tree",
                )
                break
        for ln in path:
            state[ln] = 2
    p.raise_if_any()
    if not roots:  # pragma: no cover - a finite graph without cycles has a root
        raise FileFormatError("the robot has no root link", name)
    if len(roots) > 1:
        warnings.append(
            f"{name}:{_line(robot)}: {len(roots)} root links ({', '.join(roots[:10])}); "
            "each is attached to the world at the origin"
        )

    children: dict[str, list[str]] = {ln: [] for ln in links}
    for j in joints.values():
        children[j.parent].append(j.child)

    n_planar = sum(1 for j in joints.values() if j.type == "planar")
    if len(links) + 2 * n_planar > MAX_BODIES:
        raise FileFormatError(
            f"the robot needs {len(links) + 2 * n_planar} bodies; at most {MAX_BODIES}", name
        )

    b = ModelBuilder(robot_name)
    used_joint_names = set(joints)
    try:
        order: list[str] = []
        stack = list(reversed(roots))
        while stack:
            ln = stack.pop()
            order.append(ln)
            stack.extend(reversed(children[ln]))
        for ln in order:
            jn = parent_joint.get(ln)
            if jn is None:
                rj = f"{ln}_root"
                while rj in used_joint_names:
                    rj += "_"
                used_joint_names.add(rj)
                if root_free:  # world-aligned free joint at the root's origin; q = 0 is T_root
                    Tp = make_transform(T_root[:3, 3])
                    Tc = make_transform(R=T_root[:3, :3].T)
                    b.add_body(
                        ln,
                        None,
                        JointKind.FREE,
                        T_parent_joint=Tp,
                        T_child_joint=Tc,
                        mass=mass[ln],
                        com=com[ln],
                        joint_name=rj,
                    )
                else:
                    b.add_body(
                        ln,
                        None,
                        JointKind.FIXED,
                        T_parent_joint=T_root,
                        mass=mass[ln],
                        com=com[ln],
                        joint_name=rj,
                    )
                continue
            j = joints[jn]
            if j.type in ("revolute", "continuous", "prismatic"):
                kind = JointKind.PRISMATIC if j.type == "prismatic" else JointKind.REVOLUTE
                lo, hi = (j.lower, j.upper) if j.type != "continuous" else (-math.inf, math.inf)
                b.add_body(
                    ln,
                    j.parent,
                    kind,
                    axis=j.axis,
                    T_parent_joint=j.T,
                    lower=lo,
                    upper=hi,
                    mass=mass[ln],
                    com=com[ln],
                    joint_name=jn,
                )
            elif j.type in ("fixed", "floating"):
                if j.type == "floating":
                    warnings.append(
                        f"{name}:{j.line}: floating joint {jn!r} locked (treated as fixed): free "
                        "joints may only attach a root to the world; use root_free=True to float "
                        "the root link"
                    )
                b.add_body(
                    ln,
                    j.parent,
                    JointKind.FIXED,
                    T_parent_joint=j.T,
                    mass=mass[ln],
                    com=com[ln],
                    joint_name=jn,
                )
            else:  # planar
                C = rotation_aligning_z(j.axis)
                bu, bv = f"{ln}__planar_u", f"{ln}__planar_v"
                warnings.append(
                    f"{name}:{j.line}: planar joint {jn!r} expanded into prismatic {jn}.u, "
                    f"prismatic {jn}.v and revolute {jn} (bodies {bu!r}, {bv!r})"
                )
                b.add_body(
                    bu, j.parent, JointKind.PRISMATIC, axis=C[:, 0], T_parent_joint=j.T, joint_name=f"{jn}.u"
                )
                b.add_body(bv, bu, JointKind.PRISMATIC, axis=C[:, 1], joint_name=f"{jn}.v")
                b.add_body(ln, bv, JointKind.REVOLUTE, axis=j.axis, mass=mass[ln], com=com[ln], joint_name=jn)
        for ln in order:
            if not children[ln]:
                b.add_site(ln, ln)
        for sname, spec in extra_sites.items():
            try:
                link, placement = spec
            except (TypeError, ValueError):
                raise FileFormatError(f"site {sname!r}: give (link, transform or xyz)", name) from None
            if link not in links:
                raise FileFormatError(
                    f"site {sname!r}: unknown link {link!r}; links: {', '.join(sorted(links)[:30])}", name
                )
            if sname in links and not children[sname]:
                raise FileFormatError(
                    f"site {sname!r} clashes with the leaf-link site of the same name", name
                )
            P = np.asarray(placement, dtype=float)
            if P.shape == (3,):
                b.add_site(sname, link, position=P)
            else:
                b.add_site(sname, link, T_body_site=P)
        model = b.build()
        pick = _end_effector(model, hand_sites=True)
        if pick is not None and pick[0] not in model.site_names:  # a gripper's hand without a frame
            b.add_site(pick[0], model.body_names[pick[1]])
            model = b.build()
    except FileFormatError:
        raise
    except IkError as exc:
        raise FileFormatError(str(exc), name) from None
    warnings.extend(ignored.warnings(name, _WHY))
    return UrdfImport(
        model,
        warnings,
        mimic,
        robot_name,
        {k: tuple(v) for k, v in geometry.items()},
        None if pick is None else pick[0],
    )
