"""URDF import: a robot description (ROS's XML format) → :class:`~ikcore.model.Model`.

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
* :attr:`UrdfImport.end_effector` names the natural end effector (:func:`natural_end_effector`:
  the tip of the longest movable chain, or the frame a gripper hangs from; never a finger).
* ``<visual>`` shapes — boxes, cylinders, spheres and meshes, each with its ``<origin>``, a
  mesh's ``scale`` and the ``<material>`` colour (given inline or by the name of a robot-level
  ``<material>``) — become :attr:`UrdfImport.visuals`, a :class:`RobotVisuals` (plain data; the
  viewer draws it, :mod:`ikcore.io.meshes` reads the mesh files). A mesh ``filename`` is resolved
  on the local disk only (:func:`resolve_mesh`: ``package://``, ``file://``, relative and
  absolute paths; never fetched from the network); a mesh that is not found is listed in
  :attr:`RobotVisuals.missing` and its link is drawn as capsules. Visual geometry never changes
  the kinematics, so a problem in it (a mesh ``scale="1 1 1 1"``, a box with two sizes) is a
  warning and never refuses the robot; everything the model uses is validated.

Everything else (``<transmission>``, ``<gazebo>``, ``<safety_controller>``, ``<dynamics>``,
``<calibration>``, PyBullet's ``<contact>``, ...) is ignored with one warning per element name,
listing the lines. Warnings are strings ``"file:line: message"``.

Whitespace or a byte-order mark before the ``<?xml ...?>`` declaration (a leading newline, as
in PyBullet's ``diff_ring.urdf``) is accepted, with every reported line still the file's own.

Safety: the XML is parsed with :mod:`defusedxml` (entity declarations, entity expansion bombs and
external entities / DTDs are refused), the file is capped at 20 MB and must be UTF-8 text, and
a robot with more than :data:`~ikcore.model.MAX_BODIES` links is refused before any model is
allocated. Every problem found raises a :class:`~ikcore.io._common.FileProblemsError` (a
:class:`~ikcore.errors.FileFormatError`) listing each problem with its line.

``.xacro`` files must be expanded first (``xacro robot.urdf.xacro > robot.urdf``); a xacro file
is recognised and refused with that advice.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple
from xml.etree.ElementTree import Element, ParseError, TreeBuilder

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser
from numpy.typing import ArrayLike, NDArray

from ..errors import FileFormatError, IkError
from ..model import MAX_BODIES, JointKind, Model
from ..model_builder import ModelBuilder
from ..spatial import make_transform, rotation_aligning_z
from ._common import MAX_FILE_BYTES, Problems, decode_text, read_text

__all__ = [
    "MimicJoint",
    "RobotVisuals",
    "UrdfGeometry",
    "UrdfImport",
    "apply_mimic",
    "chain_tips",
    "import_urdf",
    "load_urdf",
    "natural_end_effector",
    "resolve_mesh",
]

Array = NDArray[np.float64]

_LINE = "\x00line"  # attribute key holding an element's line (cannot occur in real XML)
_XACRO_NS = "{http://www.ros.org/wiki/xacro}"
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_IGNORED_JOINT_CHILDREN = ("calibration", "dynamics", "safety_controller", "joint_properties")
_IGNORED_ROBOT_CHILDREN = ("transmission", "gazebo")
_LEADING = string.whitespace + "\ufeff"  # what may precede the first "<" of a URDF given as text
_LATE_DECLARATION = re.compile(r"[ \t\r\n\ufeff]+(<\?xml\b.*?\?>)", re.S)


@dataclass(frozen=True)
class MimicJoint:
    """``q[joint] = multiplier · q[leader] + offset`` (URDF ``<mimic>``)."""

    joint: str
    leader: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class UrdfGeometry:
    """One visual shape of a link: ``kind`` box (size = x, y, z edge lengths, m), cylinder
    (radius, length along the geometry frame's z, m), sphere (radius, m) or mesh (size = scale
    x, y, z, unitless; ``filename`` as written, ``path`` where it was found on disk)."""

    link: str
    kind: str
    size: tuple[float, ...]
    T_link_geom: Array
    """(4, 4) geometry frame in the link frame (the visual ``<origin>``)."""
    filename: str | None = None
    rgba: tuple[float, float, float, float] | None = None
    """the ``<material>`` colour (r, g, b, a in [0, 1], as written), None when none is given."""
    path: str | None = None
    """a mesh's file, resolved by :func:`resolve_mesh`; None when not found (or not a mesh)."""
    line: str = "0"
    """the ``<visual>`` element's line in the URDF."""


@dataclass(frozen=True, eq=False)
class RobotVisuals:
    """What a robot looks like: every link's visual shapes (plain data; no file is read here).

    Kept beside the model (on :class:`~ikcore.io.scene.Scene`), never inside it: the kinematics do
    not depend on it. Compared and hashed by identity, so a loader's cache can key on it.
    """

    shapes: tuple[UrdfGeometry, ...]
    """every link's ``<visual>`` shapes, in file order."""
    source: str
    """the URDF (path or ``<urdf string>``), for messages."""
    missing: tuple[str, ...] = ()
    """``"file:line: link 'x': mesh 'y' not found (looked in ...)"`` for each unresolved mesh."""

    def for_link(self, link: str) -> tuple[UrdfGeometry, ...]:
        """The shapes of one link (may be empty)."""
        return tuple(g for g in self.shapes if g.link == link)

    @property
    def meshes(self) -> tuple[UrdfGeometry, ...]:
        """The mesh shapes."""
        return tuple(g for g in self.shapes if g.kind == "mesh")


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
    """the site a default goal should hold (:func:`natural_end_effector`): the tip of the longest
    movable chain, or the frame the gripper hangs from; never a finger."""
    visuals: RobotVisuals | None = None
    """the links' visual shapes with their mesh files resolved (:class:`RobotVisuals`)."""


class _LineTreeBuilder(TreeBuilder):
    """A TreeBuilder that records each element's source line in a private attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.expat: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> Element:  # type: ignore[override]
        line = self.expat.CurrentLineNumber if self.expat is not None else 0
        return super().start(tag, {**attrs, _LINE: str(line)})


def _line(e: Element) -> str:
    return e.get(_LINE, "0")


class _ExternalDTDError(Exception):
    pass


def _blank_late_declaration(text: str) -> str:
    """``text`` with an XML declaration that whitespace or a byte-order mark precedes blanked out.

    XML allows nothing before ``<?xml ...?>``, but real files start with a newline (PyBullet's
    ``diff_ring.urdf``) or a BOM after an editor's blank line; expat refuses them ("XML or text
    declaration not at start of entity"). The text is already decoded, so the declaration says
    nothing we need: it is replaced by spaces (its own newlines kept) and a BOM by a space, so
    every line and column the parser reports is still the file's.
    """
    text = text.removeprefix("\ufeff")  # a str given directly may still hold the BOM
    m = _LATE_DECLARATION.match(text)
    if m is None:
        return text
    lead = m.group(0)[: m.start(1)].replace("\ufeff", " ")
    decl = re.sub(r"[^\n]", " ", m.group(1))
    return lead + decl + text[m.end() :]


def _parse_xml(text: str, name: str) -> Element:
    target = _LineTreeBuilder()
    parser = DefusedXMLParser(target=target, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    target.expat = parser.parser

    def doctype(_name: str, sysid: str | None, pubid: str | None, _internal: bool) -> None:
        if sysid or pubid:
            raise _ExternalDTDError(sysid or pubid or "")

    parser.parser.StartDoctypeDeclHandler = doctype
    try:
        parser.feed(text)
        return parser.close()
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else 0
        msg = str(exc).split(": line")[0]
        raise FileFormatError(f"malformed XML: {msg}", f"{name}:{line}") from None
    except _ExternalDTDError as exc:
        line = getattr(parser.parser, "CurrentLineNumber", 0)
        raise FileFormatError(
            f"unsafe XML refused: external DTD {exc.args[0]!r} (nothing is fetched)", f"{name}:{line}"
        ) from None
    except DefusedXmlException as exc:
        line = getattr(parser.parser, "CurrentLineNumber", 0)
        kind = type(exc).__name__
        why = {
            "EntitiesForbidden": "entity declarations are not allowed (entity bombs, external entities)",
            "ExternalReferenceForbidden": "external entities / references are not allowed",
            "DTDForbidden": "a DTD (<!DOCTYPE ...>) is not allowed in a URDF",
        }.get(kind, str(exc))
        raise FileFormatError(f"unsafe XML refused: {why}", f"{name}:{line}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise FileFormatError(f"cannot parse XML: {exc}", name) from None


def _floats(p: Problems, e: Element, attr: str, n: int, default: tuple[float, ...] | None) -> Array | None:
    raw = e.get(attr)
    where = _line(e)
    if raw is None:
        if default is None:
            p.add(where, f"<{e.tag}> needs attribute {attr!r}")
            return None
        return np.array(default, dtype=float)
    parts = raw.split()
    if len(parts) != n:
        p.add(where, f"<{e.tag} {attr}={raw!r}>: expected {n} numbers, got {len(parts)}")
        return None
    try:
        vals = np.array([float(s) for s in parts])
    except ValueError:
        p.add(where, f"<{e.tag} {attr}={raw!r}>: not a list of numbers")
        return None
    if not np.all(np.isfinite(vals)):
        p.add(where, f"<{e.tag} {attr}={raw!r}>: numbers must be finite (no nan / inf)")
        return None
    return vals


def _float(p: Problems, e: Element, attr: str, default: float | None) -> float | None:
    v = _floats(p, e, attr, 1, None if default is None else (default,))
    return None if v is None else float(v[0])


def _origin(p: Problems, parent: Element) -> Array | None:
    o = parent.find("origin")
    if o is None:
        return np.eye(4)
    xyz = _floats(p, o, "xyz", 3, (0.0, 0.0, 0.0))
    rpy = _floats(p, o, "rpy", 3, (0.0, 0.0, 0.0))
    if xyz is None or rpy is None:
        return None
    return make_transform(xyz, rpy)


class _Ignored:
    """Collects ignored elements by name (one warning per name, listing lines)."""

    def __init__(self) -> None:
        self.lines: dict[str, list[str]] = {}

    def add(self, what: str, line: str) -> None:
        self.lines.setdefault(what, []).append(line)

    def warnings(self, name: str, why: Mapping[str, str]) -> list[str]:
        out = []
        for what, lines in self.lines.items():
            shown = ", ".join(lines[:8]) + (f", ... ({len(lines)} in all)" if len(lines) > 8 else "")
            out.append(
                f"{name}:{lines[0]}: {what} ignored ({why.get(what, 'not used by ikplay')}); lines {shown}"
            )
        return out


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
    ``mesh_path``: more folders to find visual meshes in (:func:`resolve_mesh`), after the URDF's
    own folder and its parents.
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


def _tag(e: Element) -> str:
    return e.tag if isinstance(e.tag, str) else "?"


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


# ---- the natural end effector ------------------------------------------------------------------------
_FINGER_NAME = re.compile(r"finger|thumb|knuckle|jaw", re.I)
_TOOL_NAME = re.compile(r"tcp|tool|grasp|endpoint|end_?effector|eef|(^|_)ee($|_)|gripper|hand|flange", re.I)
_SENSOR_NAME = re.compile(r"camera|optical|sensor|imu|range|sonar|laser|lidar|accel|visual|collision", re.I)


def natural_end_effector(model: Model) -> str | None:
    """The site a default goal should hold: the tip of the longest movable chain, fingers ignored.

    The rule (it reads only the model, so a robot opened from a scene file gets the same answer as
    the importer's :attr:`UrdfImport.end_effector`):

    1. **Finger joints** are moving joints that are short (at most 3 moving joints in the subtree
       they start, themselves included) and either are named like a finger (the joint's or the
       child link's name contains ``finger``, ``thumb``, ``knuckle`` or ``jaw``, any case), or are
       *jaws*: two or more sibling joints of one kind with finite limits and nothing moving below
       them, which are everything that moves below their parent (the Panda's and Baxter's
       prismatic fingers, R2-D2's revolute gripper; wheels are unlimited, so never jaws). The link
       a finger hangs from is a **hand**; finger links and everything below them are never
       candidates — unless nothing else moves at all (a gripper on its own: then its fingers are
       the only chains there are).
    2. **Candidates** are the model's sites outside fingers, plus (in the importer) each hand
       without a site of its own; when such a hand wins, the importer adds a site there named like
       the hand link (so a later call on the model finds it again).
    3. The best candidate has, in this order: the most degrees of freedom from the world (finger
       joints not counted) — the tip of the longest movable chain; then sits at or below a hand;
       then has a tool-like name (``tcp``, ``tool``, ``grasp``, ``endpoint``, ``end_effector``,
       ``eef``, ``ee``, ``gripper``, ``hand``, ``flange``: +1) rather than a sensor's (``camera``,
       ``optical``, ``sensor``, ``imu``, ``range``, ``sonar``, ``laser``, ``lidar``, ``accel``,
       ``visual``, ``collision``: −1); then hangs furthest beyond the last moving joint (most fixed
       joints after it: a TCP beyond a flange); then comes first in site order.

    Results on real robots: Panda → ``panda_grasptarget`` (the TCP below ``panda_hand``, not
    ``panda_leftfinger``); Sawyer → ``right_l6``; Baxter → ``right_gripper`` (its ``right_endpoint``
    frame); Laikago → ``FR_lower_leg`` (four equal legs: the first); Atlas → ``l_hand``; a bare
    gripper → its first finger tip. None when the model has no sites.
    """
    pick = _end_effector(model, hand_sites=False)
    return None if pick is None else pick[0]


def chain_tips(model: Model) -> tuple[tuple[str, int, bool], ...]:
    """The tips of the movable chains, fingers excluded: ``(name, body, is_site)`` per tip.

    A *tip* is a moving joint's body with no moving joint below it other than fingers (the
    finger rule of :func:`natural_end_effector`); each tip's frame is the best-ranked candidate
    (same ranking) among the sites on it or on the fixed frames below it — or, for a hand without
    a site of its own, the hand link (``is_site`` False: the caller adds a site named like it).
    Order: as the tips come in the model. A robot that moves nothing but fingers (a bare hand)
    gets its finger tips. Empty when nothing moves.
    """
    return _end_effector(model, hand_sites=True, tips=True)  # type: ignore[return-value]


def _end_effector(model: Model, *, hand_sites: bool, tips: bool = False):
    """``(site name, body)`` of :func:`natural_end_effector`; with ``hand_sites`` a hand without a
    site may win under its link's name (the caller then adds that site). With ``tips`` the best
    candidate of every chain tip instead (:func:`chain_tips`)."""
    nb = model.nb
    kids = model.children
    moving = np.asarray(model.joint_kind) != int(JointKind.FIXED)
    width = np.asarray(model.q_width)
    n_sub = moving.astype(int)  # moving joints in the subtree a body starts (itself included)
    for bi in range(nb - 1, -1, -1):  # bodies are in topological order
        if model.parent[bi] >= 0:
            n_sub[model.parent[bi]] += n_sub[bi]

    def limited(bi: int) -> bool:
        k = slice(int(model.q_start[bi]), int(model.q_start[bi] + width[bi]))
        return bool(np.all(np.isfinite(model.lower[k])) and np.all(np.isfinite(model.upper[k])))

    finger = np.zeros(nb, dtype=bool)  # the inboard joint is a finger joint
    for bi in range(nb):
        named = _FINGER_NAME.search(model.joint_names[bi]) or _FINGER_NAME.search(model.body_names[bi])
        finger[bi] = moving[bi] and n_sub[bi] <= 3 and bool(named)
    for h in range(nb):  # jaws: everything that moves below h is >= 2 limited, same-kind, bare joints
        below = [c for c in kids[h] if n_sub[c] > 0]
        if (
            len(below) >= 2
            and all(moving[c] and n_sub[c] == 1 and limited(c) for c in below)
            and len({int(model.joint_kind[c]) for c in below}) == 1
        ):
            finger[below] = True

    def choose(fingers: NDArray[np.bool_]) -> tuple[tuple[int, int, int, int, int], str, int] | None:
        in_finger = np.zeros(nb, dtype=bool)
        dof = np.zeros(nb, dtype=int)  # degrees of freedom from the world, fingers not counted
        under_hand = np.zeros(nb, dtype=bool)
        fixed_run = np.zeros(nb, dtype=int)  # fixed joints since the last moving one
        hands: list[int] = []
        for bi in range(nb):
            par = int(model.parent[bi])
            up_in = par >= 0 and in_finger[par]
            in_finger[bi] = up_in or fingers[bi]
            if fingers[bi] and not up_in and par >= 0 and par not in hands:
                hands.append(par)
            dof[bi] = (dof[par] if par >= 0 else 0) + (0 if in_finger[bi] else int(width[bi]))
            fixed_run[bi] = 0 if moving[bi] else (fixed_run[par] + 1 if par >= 0 else 1)
        for h in hands:  # hands and the fixed frames below them (fingers excluded)
            stack = [h]
            while stack:
                bi = stack.pop()
                under_hand[bi] = True
                stack.extend(c for c in kids[bi] if not in_finger[c])
        cands = [
            (sn, int(sb))
            for sn, sb in zip(model.site_names, model.site_body, strict=True)
            if not in_finger[sb]
        ]
        if hand_sites:
            cands += [
                (model.body_names[h], h)
                for h in hands
                if model.body_names[h] not in model.site_names and h not in model.site_body
            ]
        best = None
        # the chain tip a body belongs to: its last moving (non-finger) joint's body, when nothing
        # but fingers moves below that one (-1: no tip)
        last = np.full(nb, -1)
        moves_below = np.zeros(nb, dtype=bool)
        for bi in range(nb - 1, -1, -1):
            par = int(model.parent[bi])
            if par >= 0 and not in_finger[bi] and (moving[bi] or moves_below[bi]):
                moves_below[par] = True
        for bi in range(nb):
            par = int(model.parent[bi])
            if in_finger[bi]:
                continue
            last[bi] = bi if moving[bi] else (last[par] if par >= 0 else -1)
        per_tip: dict[int, tuple[tuple[int, int, int, int, int], str, int]] = {}
        for order, (sn, bi) in enumerate(cands):
            score = (1 if _TOOL_NAME.search(sn) else 0) - (1 if _SENSOR_NAME.search(sn) else 0)
            key = (int(dof[bi]), int(under_hand[bi]), score, int(fixed_run[bi]), -order)
            if best is None or key > best[0]:
                best = (key, sn, bi)
            t = int(last[bi])
            if t >= 0 and not moves_below[t] and (t not in per_tip or key > per_tip[t][0]):
                per_tip[t] = (key, sn, bi)
        if tips:
            return [per_tip[t] for t in sorted(per_tip)]
        return best

    if tips:
        found = choose(finger)
        if not found and finger.any():  # nothing but fingers moves: a bare hand's finger tips
            found = choose(np.zeros(nb, dtype=bool))
        return tuple((sn, bi, sn in model.site_names) for _, sn, bi in found)
    best = choose(finger)
    if (best is None or best[0][0] == 0) and finger.any():  # nothing but fingers moves
        best = choose(np.zeros(nb, dtype=bool))
    return None if best is None else (best[1], best[2])


def _material_rgba(
    p: Problems, mat: Element | None, named: Mapping[str, tuple[float, float, float, float]]
) -> tuple[float, float, float, float] | None:
    """The colour of a ``<material>``: its ``<color rgba>``, else the robot-level material of the
    same name; None when neither (a texture-only material)."""
    if mat is None:
        return None
    c = mat.find("color")
    if c is not None:
        v = _floats(p, c, "rgba", 4, None)
        if v is not None:
            return tuple(float(x) for x in np.clip(v, 0.0, 1.0))  # type: ignore[return-value]
    return named.get(mat.get("name") or "")


def _geometry(
    p: Problems,
    link: str,
    vis: Element,
    ignored: _Ignored,
    materials: Mapping[str, tuple[float, float, float, float]],
) -> UrdfGeometry | None:
    T = _origin(p, vis)
    g = vis.find("geometry")
    if g is None or T is None:
        return None
    rgba = _material_rgba(p, vis.find("material"), materials)
    line = _line(vis)
    for shape in g:
        t = _tag(shape)
        if t == "box":
            s = _floats(p, shape, "size", 3, None)
            return (
                None
                if s is None
                else UrdfGeometry(link, "box", tuple(map(float, s)), T, None, rgba, None, line)
            )
        if t == "cylinder":
            r, length = _float(p, shape, "radius", None), _float(p, shape, "length", None)
            if r is None or length is None:
                return None
            return UrdfGeometry(link, "cylinder", (r, length), T, None, rgba, None, line)
        if t == "sphere":
            r = _float(p, shape, "radius", None)
            return None if r is None else UrdfGeometry(link, "sphere", (r,), T, None, rgba, None, line)
        if t == "mesh":  # an unusual scale (PyBullet writes "1 1 1 1") is only noted
            raw = (shape.get("scale") or "1 1 1").split()
            scale = (1.0, 1.0, 1.0)
            try:
                vals = [float(v) for v in raw]
            except ValueError:
                vals = []
            if len(vals) in (1, 3) and all(math.isfinite(v) for v in vals):
                scale = tuple(vals * 3 if len(vals) == 1 else vals)
            else:
                p.add(
                    _line(shape),
                    f"<mesh scale={shape.get('scale')!r}>: expected 3 finite numbers (1 1 1 recorded)",
                )
            return UrdfGeometry(link, "mesh", scale, T, shape.get("filename"), rgba, None, line)
        ignored.add(f"<{t}>", _line(shape))
    return None


# ---- mesh files ----------------------------------------------------------------------------------
_ANCESTORS = 3  # how many folders above the URDF's a package:// path may be found in
_REMOTE = re.compile(r"^[a-z][a-z0-9+.-]*://", re.I)


def resolve_mesh(filename: str, search: Sequence[str | os.PathLike[str]]) -> Path | None:
    """The local file a visual's ``filename`` names, or None (nothing is ever fetched).

    ``search`` is the list of folders to look in: the URDF's folder first, then the folders the
    caller passes. ``file:///abs/x.stl`` and absolute paths are taken as they are. A relative
    path is looked up in each folder. ``package://pkg/dir/x.stl`` names a file inside a ROS
    package, whose folder is not known without ROS: it is looked up as every tail of
    ``pkg/dir/x.stl`` (``pkg/dir/x.stl``, ``dir/x.stl``, ``x.stl``), longest first, in each search
    folder and in up to three folders above each — so a robot folder copied out of its package
    (``robot/urdf/r.urdf`` beside ``robot/meshes/x.stl``) still finds its meshes. Any other
    scheme (``http://`` …) is never resolved.
    """
    name = filename.strip()
    if name.lower().startswith("file://"):
        p = Path(name[len("file://") :])
        return p if p.is_absolute() and p.is_file() else None
    package = name.lower().startswith("package://")
    if package:
        name = name[len("package://") :]
    elif _REMOTE.match(name):
        return None
    if not package and Path(name).is_absolute():
        return Path(name) if Path(name).is_file() else None
    parts = [s for s in name.replace("\\", "/").split("/") if s not in ("", ".")]
    if not parts or (".." in parts and package):
        return None
    bases: list[Path] = []
    for d in search:
        b = Path(d)
        for _ in range(_ANCESTORS + 1 if package else 1):
            if b not in bases:
                bases.append(b)
            b = b.parent
    tails = [parts[k:] for k in range(len(parts))] if package else [parts]
    for tail in tails:
        for b in bases:
            f = b.joinpath(*tail)
            if f.is_file():
                return f
    return None


def _with_visuals(imp: UrdfImport, name: str, search: Sequence[Path]) -> UrdfImport:
    """``imp`` with its :class:`RobotVisuals`: every mesh's file looked up on disk."""
    shapes: list[UrdfGeometry] = []
    missing: list[str] = []
    looked = ", ".join(str(d) for d in search) or "no folder (a URDF given as text: pass mesh_path)"
    for link_shapes in imp.geometry.values():
        for g in link_shapes:
            if g.kind == "mesh":
                f = resolve_mesh(g.filename or "", search) if g.filename else None
                if f is None:
                    remote = bool(_REMOTE.match(g.filename or "")) and not (
                        g.filename or ""
                    ).lower().startswith(("package://", "file://"))
                    why = (
                        "is not fetched (remote files never are)"
                        if remote
                        else f"not found (looked in {looked})"
                    )
                    missing.append(f"{name}:{g.line}: link {g.link!r}: mesh {g.filename!r} {why}")
                else:
                    g = dataclasses.replace(g, path=str(f))
            shapes.append(g)
    geometry = {k: tuple(x for x in shapes if x.link == k) for k in imp.geometry}
    visuals = RobotVisuals(tuple(shapes), name, tuple(missing))
    return imp._replace(geometry=geometry, visuals=visuals)
