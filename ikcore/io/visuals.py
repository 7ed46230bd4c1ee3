"""What a robot looks like: a URDF's ``<visual>`` shapes as plain data, their mesh files found on disk.

:class:`UrdfGeometry` (one box, cylinder, sphere or mesh of a link, with its origin and colour),
:class:`RobotVisuals` (every link's shapes, kept beside the model), the ``<visual>`` /
``<material>`` reader the URDF importer calls, and :func:`resolve_mesh` (``package://``,
``file://``, relative and absolute mesh paths on the local disk only; nothing is fetched).
:mod:`ikcore.io.meshes` reads the mesh files themselves.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from xml.etree.ElementTree import Element

import numpy as np
from numpy.typing import NDArray

from ._problems import Problems
from ._xml import _float, _floats, _Ignored, _line, _origin, _tag

if TYPE_CHECKING:
    from .urdf import UrdfImport

__all__ = ["RobotVisuals", "UrdfGeometry", "resolve_mesh"]


Array = NDArray[np.float64]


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
