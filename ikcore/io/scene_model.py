"""A scene's ``model`` entry: the explicit JSON form of a model, and the references it may name.

:func:`model_to_dict` / :func:`model_from_dict` (every body, joint, limit, rest value, mass and
site; lengths in m, masses in kg, angles in rad) and the readers of the references
``{"preset": ...}`` (:data:`PRESET_MODELS`), ``{"urdf": ...}`` (with :func:`up_transform` for a
Y- or X-up file), ``{"robot": ...}`` (the gallery) and ``{"dh": ...}``. The schema is in
:mod:`ikcore.io.scene`; every problem is collected with its JSON path.
"""

from __future__ import annotations

import inspect
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import presets
from ..errors import FileFormatError, IkError
from ..model import MAX_BODIES, JointKind, Model
from ..model_builder import ModelBuilder
from ._problems import Problems, problems_of, tree_problem
from .visuals import RobotVisuals

__all__ = ["PRESET_MODELS", "UP_AXES", "model_from_dict", "model_to_dict", "up_transform"]


Array = NDArray[np.float64]


#: Models built in code that a scene may reference as ``{"preset": NAME}``. Only these functions
#: can be called from a file — a file never names arbitrary code.
PRESET_MODELS: dict[str, Callable[..., Model]] = {
    "two_link_arm": presets.two_link_arm,
    "three_link_planar": presets.three_link_planar,
    "planar_chain": presets.planar_chain,
    "panda": presets.panda,
    "ur5": presets.ur5,
    "ball_arm": presets.ball_arm,
    "telescoping_arm": presets.telescoping_arm,
    "humanoid": presets.humanoid,
    "ball_joint": presets.ball_joint,
    "prism_arm": presets.prism_arm,
    "gantry": presets.gantry,
}


for _name in ("four_bar_linkage", "tentacle"):
    if hasattr(presets, _name):
        PRESET_MODELS[_name] = getattr(presets, _name)


_MODEL_REFS = ("preset", "urdf", "dh", "robot")


#: a robot file's up axis -> the rotation (world <- file) that turns it to point up +z, the
#: other axes following right-handedly: y-up: Rx(+90°) (file +y -> world +z, file +z -> world -y);
#: x-up: Ry(-90°) (file +x -> world +z, file +z -> world -x).
UP_AXES: dict[str, tuple[tuple[float, ...], ...]] = {
    "z": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "y": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "x": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)),
}


def up_transform(axis: str) -> Array:
    """(4, 4) the rotation of :data:`UP_AXES` for a file whose up axis is ``axis``.

    UnknownNameError lists the valid axes."""
    if axis not in UP_AXES:
        from ..errors import unknown_name

        raise unknown_name("up axis", axis, UP_AXES)
    T = np.eye(4)
    T[:3, :3] = UP_AXES[axis]
    return T


# =====================================================================================================
# models
# =====================================================================================================


def _limits_out(a: Array) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in a]


def _placement_out(T: Array) -> Any:
    T = np.asarray(T, dtype=float)
    if np.array_equal(T[:3, :3], np.eye(3)):
        return {"xyz": [float(v) for v in T[:3, 3]]}
    return [[float(v) for v in row] for row in T]


def model_to_dict(model: Model) -> dict[str, Any]:
    """The explicit JSON form of a model (every body, joint, limit, rest value, mass and site).

    Inverse of :func:`model_from_dict`: ``model_from_dict(model_to_dict(m))`` has the same arrays.
    """
    bodies = []
    for i in range(model.nb):
        kind = JointKind(int(model.joint_kind[i]))
        s = slice(int(model.q_start[i]), int(model.q_start[i] + model.q_width[i]))
        joint: dict[str, Any] = {"name": model.joint_names[i], "kind": kind.name.lower()}
        if kind in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            joint["axis"] = [float(v) for v in model.joint_axis[i]]
        joint["T_parent_joint"] = _placement_out(model.T_parent_joint[i])
        if not np.array_equal(model.T_child_joint[i], np.eye(4)):
            joint["T_child_joint"] = _placement_out(model.T_child_joint[i])
        if kind.dof:
            joint["lower"] = _limits_out(model.lower[s])
            joint["upper"] = _limits_out(model.upper[s])
            joint["rest"] = [float(v) for v in model.rest[s]]
        p = int(model.parent[i])
        bodies.append(
            {
                "name": model.body_names[i],
                "parent": None if p < 0 else model.body_names[p],
                "joint": joint,
                "mass": float(model.body_mass[i]),
                "com": [float(v) for v in model.body_com[i]],
            }
        )
    sites = [
        {
            "name": model.site_names[k],
            "body": model.body_names[int(model.site_body[k])],
            "T_body_site": _placement_out(model.T_body_site[k]),
        }
        for k in range(model.ns)
    ]
    out: dict[str, Any] = {"name": model.name}
    if model.planar:
        out["planar"] = True
    out["bodies"] = bodies
    out["sites"] = sites
    return out


def model_from_dict(
    data: Mapping[str, Any],
    *,
    location: str = "",
    base_dir: str | os.PathLike[str] | None = None,
) -> Model:
    """Build a model from its JSON form: explicit, or a ``preset`` / ``urdf`` / ``dh`` reference.

    ``location`` names the source in error messages (e.g. a file name); ``base_dir`` resolves
    relative paths of references (default: the current directory). Raises
    :class:`~ikcore.io.FileProblemsError` listing every problem found.
    """
    _check_tree(data, location)
    p = Problems(location)
    model, _, _ = _model(p, data, "$", Path(base_dir) if base_dir is not None else Path("."))
    p.raise_if_any()
    assert model is not None
    return model


def _model(
    p: Problems, data: Any, where: str, base: Path
) -> tuple[Model | None, tuple[str, ...], RobotVisuals | None]:
    """``(model, loader warnings, visuals)`` of a scene's ``model`` entry."""
    d = p.mapping(data, where)
    if d is None:
        return None, (), None
    refs = [k for k in _MODEL_REFS if k in d]
    if len(refs) > 1:
        p.add(where, f"give one model reference, not {' and '.join(refs)}")
        return None, (), None
    if refs == ["preset"]:
        return _preset_model(p, d, where), (), None
    if refs == ["urdf"]:
        return _urdf_model(p, d, where, base)
    if refs == ["dh"]:
        return _dh_model(p, d, where, base), (), None
    if refs == ["robot"]:
        return _gallery_model(p, d, where)
    if "bodies" not in d:
        p.add(where, "a model needs 'bodies' (an explicit model) or one of 'preset', 'urdf', 'dh', 'robot'")
        return None, (), None
    return _explicit_model(p, d, where), (), None


def _preset_model(p: Problems, d: Mapping[str, Any], where: str) -> Model | None:
    p.keys(d, where, required=("preset",), optional=("args",))
    name = p.string(d["preset"], f"{where}.preset")
    if name is None:
        return None
    fn = PRESET_MODELS.get(name)
    if fn is None:
        p.add(f"{where}.preset", f"unknown preset {name!r}; valid presets: {', '.join(PRESET_MODELS)}")
        return None
    args = p.mapping(d.get("args", {}), f"{where}.args")
    if args is None:
        return None
    params = inspect.signature(fn).parameters
    ok = True
    for k, v in args.items():
        if k not in params:
            p.add(
                f"{where}.args.{k}", f"{name}() has no argument {k!r}; valid: {', '.join(params) or '(none)'}"
            )
            ok = False
        elif not isinstance(v, (int, float, str, bool, list)):
            p.add(f"{where}.args.{k}", "must be a number, string, boolean or array of numbers")
            ok = False
        elif isinstance(v, float) and not math.isfinite(v):
            p.add(f"{where}.args.{k}", "must be finite")
            ok = False
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) > MAX_BODIES:
            # (compared as given: float() of a 400-digit JSON integer would overflow)
            # (a count such as n = 3.2e7 would build 10 000 bodies before the builder refused)
            shown = (
                f"{v:.3g}"
                if isinstance(v, float) or abs(v) < 10**12
                else f"an integer of {len(str(abs(v)))} digits"
            )
            p.add(f"{where}.args.{k}", f"{shown} is out of range (at most {MAX_BODIES})")
            ok = False
        elif isinstance(v, list):
            if len(v) > MAX_BODIES or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v
            ):
                p.add(f"{where}.args.{k}", "must be an array of at most 10000 numbers")
                ok = False
    if not ok:
        return None
    try:
        call_args = {k: tuple(v) if isinstance(v, list) else v for k, v in args.items()}
        return fn(**call_args)
    except IkError as exc:
        p.add(where, f"preset {name!r}: {exc}")
    except (TypeError, ValueError, OverflowError, ZeroDivisionError, IndexError, MemoryError) as exc:
        p.add(where, f"preset {name!r} rejected its arguments: {exc}")
    return None


def _ref_path(p: Problems, value: Any, where: str, base: Path) -> Path | None:
    s = p.string(value, where)
    if s is None:
        return None
    if "://" in s:
        p.add(where, f"{s!r}: only local file paths are supported (nothing is fetched)")
        return None
    if "\x00" in s:
        p.add(where, f"{s!r}: a file path cannot hold a NUL character")
        return None
    path = Path(s)
    # normalised ("scenes/../robots/x.urdf" -> "robots/x.urdf"): the path shows in messages
    return path if path.is_absolute() else Path(os.path.normpath(base / path))


def _urdf_model(
    p: Problems, d: Mapping[str, Any], where: str, base: Path
) -> tuple[Model | None, tuple[str, ...], RobotVisuals | None]:
    from .urdf import import_urdf

    if not p.keys(d, where, required=("urdf",), optional=("root_free", "root", "sites", "up")):
        return None, (), None
    path = _ref_path(p, d["urdf"], f"{where}.urdf", base)
    root_free = p.boolean(d.get("root_free", False), f"{where}.root_free")
    sites_in = p.mapping(d.get("sites", {}), f"{where}.sites")
    T_root = p.transform(d["root"], f"{where}.root") if "root" in d else np.eye(4)
    up = p.string(d.get("up", "z"), f"{where}.up")
    if up is not None and up not in UP_AXES:
        p.add(f"{where}.up", f"unknown up axis {up!r}; valid: {', '.join(UP_AXES)}")
        up = None
    if path is None or root_free is None or sites_in is None or T_root is None or up is None:
        return None, (), None
    T_root = T_root @ up_transform(up)  # turned up first, then placed
    sites: dict[str, tuple[str, Array]] = {}
    for sname, sd in sites_in.items():
        sw = f"{where}.sites.{sname}"
        sdict = p.mapping(sd, sw)
        if sdict is None or not p.keys(sdict, sw, required=("link",), optional=("xyz", "rpy")):
            continue
        link = p.string(sdict["link"], f"{sw}.link")
        T = p.transform({k: v for k, v in sdict.items() if k != "link"}, sw)
        if link is not None and T is not None:
            sites[sname] = (link, T)
    try:
        imp = import_urdf(path, root_free=root_free, sites=sites, root=T_root)
    except FileFormatError as exc:
        n = len(problems_of(exc))
        p.add(f"{where}.urdf", f"the URDF {str(d['urdf'])!r} cannot be loaded ({n} problem{'s' * (n != 1)}):")
        p.extend(exc)
        return None, (), None
    except IkError as exc:
        p.add(f"{where}.urdf", str(exc))
        return None, (), None
    return imp.model, tuple(imp.warnings), imp.visuals


def _gallery_model(
    p: Problems, d: Mapping[str, Any], where: str
) -> tuple[Model | None, tuple[str, ...], RobotVisuals | None]:
    """``{"robot": "example-robot-data:NAME"}``: a gallery robot (its model, warnings and
    visuals as :func:`ikcore.robots.open_robot` sets them up). Without the extra installed this
    raises :class:`~ikcore.errors.MissingExtraError` (the file is fine: the machine lacks a
    package, and the message names the command that installs it)."""
    from ..errors import UnknownNameError
    from ..robots import open_robot, parse_reference

    if not p.keys(d, where, required=("robot",), optional=()):
        return None, (), None
    ref = p.string(d["robot"], f"{where}.robot")
    if ref is None:
        return None, (), None
    try:
        setup = open_robot(parse_reference(ref))
    except UnknownNameError as exc:
        p.add(f"{where}.robot", str(exc))
        return None, (), None
    return setup.model, setup.warnings, setup.visuals


def _dh_model(p: Problems, d: Mapping[str, Any], where: str, base: Path) -> Model | None:
    from .dh_file import dh_from_dict, load_dh

    p.keys(d, where, required=("dh",), optional=())
    ref = d["dh"]
    try:
        if isinstance(ref, dict):
            return dh_from_dict(ref, location=p.file, path=f"{where}.dh")
        path = _ref_path(p, ref, f"{where}.dh", base)
        return None if path is None else load_dh(path)
    except FileFormatError as exc:
        if isinstance(ref, str):
            p.add(f"{where}.dh", f"the DH file {ref!r} cannot be loaded:")
        p.extend(exc)
    except IkError as exc:
        p.add(f"{where}.dh", str(exc))
    return None


def _per_dof(p: Problems, value: Any, where: str, n: int, default: float) -> Array | None:
    """Limits / rest: a number, null, or an array of n numbers / nulls (null → ``default``)."""
    if value is None:
        return np.full(n, default)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = p.number(value, where)
        return None if v is None else np.full(n, v)
    arr = p.array(value, where)
    if arr is None:
        return None
    if len(arr) != n:
        p.add(where, f"needs {n} entries (one per DOF of the joint), got {len(arr)}")
        return None
    out = np.empty(n)
    for i, x in enumerate(arr):
        if x is None:
            out[i] = default
        else:
            v = p.number(x, f"{where}[{i}]")
            if v is None:
                return None
            out[i] = v
    return out


def _explicit_model(p: Problems, d: Mapping[str, Any], where: str) -> Model | None:
    n_before = len(p.items)
    p.keys(d, where, required=("bodies",), optional=("name", "planar", "sites"))
    name = p.string(d.get("name", "model"), f"{where}.name") or "model"
    planar = p.boolean(d.get("planar", False), f"{where}.planar")
    bodies = p.array(d["bodies"], f"{where}.bodies", max_len=MAX_BODIES)
    sites = p.array(d.get("sites", []), f"{where}.sites", max_len=MAX_BODIES)
    if bodies is None:
        return None
    if not bodies:
        p.add(f"{where}.bodies", "a model needs at least one body")
        return None
    builder = ModelBuilder(name)
    names: dict[str, int] = {}
    parents: list[tuple[int, str | None]] = []
    given_axes: dict[str, Array] = {}
    for i, braw in enumerate(bodies):
        bw = f"{where}.bodies[{i}]"
        b = p.mapping(braw, bw)
        if b is None:
            continue
        p.keys(b, bw, required=("name",), optional=("parent", "joint", "mass", "com"))
        bname = p.string(b.get("name"), f"{bw}.name") if "name" in b else None
        parent = b.get("parent")
        if parent is not None:
            parent = p.string(parent, f"{bw}.parent")
        if bname is not None:
            if bname in names:
                p.add(f"{bw}.name", f"duplicate body name {bname!r} (also bodies[{names[bname]}])")
            else:
                names[bname] = i
                parents.append((i, parent))
        mass = p.number(b.get("mass", 0.0), f"{bw}.mass", minimum=0.0)
        com = p.vector(b.get("com", [0.0, 0.0, 0.0]), f"{bw}.com", 3)
        jraw = b.get("joint", {"kind": "fixed"})
        jw = f"{bw}.joint"
        j = p.mapping(jraw, jw)
        if j is None:
            continue
        p.keys(
            j,
            jw,
            required=("kind",),
            optional=("name", "axis", "T_parent_joint", "T_child_joint", "lower", "upper", "rest"),
        )
        kind = None
        if "kind" in j:
            kstr = p.string(j["kind"], f"{jw}.kind")
            if kstr is not None:
                try:
                    kind = JointKind.parse(kstr)
                except IkError as exc:
                    p.add(f"{jw}.kind", str(exc))
        jname = p.string(j["name"], f"{jw}.name") if "name" in j else bname
        axis = p.vector(j.get("axis", [0.0, 0.0, 1.0]), f"{jw}.axis", 3)
        if (
            axis is not None
            and kind in (JointKind.REVOLUTE, JointKind.PRISMATIC)
            and np.linalg.norm(axis) < 1e-9
        ):
            p.add(f"{jw}.axis", f"axis {axis.tolist()} must be non-zero (e.g. [0, 0, 1])")
            axis = None
        Tp = p.transform(j.get("T_parent_joint", {}), f"{jw}.T_parent_joint")
        Tc = p.transform(j.get("T_child_joint", {}), f"{jw}.T_child_joint")
        if kind is None:
            continue
        if axis is not None and bname is not None and kind in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            given_axes[bname] = axis
        n = kind.dof
        lo = _per_dof(p, j.get("lower"), f"{jw}.lower", n, -np.inf)
        hi = _per_dof(p, j.get("upper"), f"{jw}.upper", n, np.inf)
        rest = None
        if "rest" in j and j["rest"] is not None:
            rest = _per_dof(p, j["rest"], f"{jw}.rest", n, 0.0)
            if rest is None:
                continue
        if lo is not None and hi is not None and np.any(lo > hi):
            p.add(jw, f"lower limit {_limits_out(lo)} exceeds upper limit {_limits_out(hi)}")
            continue
        if (
            rest is not None
            and lo is not None
            and hi is not None
            and (np.any(rest < lo) or np.any(rest > hi))
        ):
            p.add(f"{jw}.rest", f"rest {rest.tolist()} lies outside the limits")
            continue
        if kind is JointKind.FREE and parent is not None:
            p.add(f"{jw}.kind", "a free joint may only attach a root body (parent null) to the world")
            continue
        if any(x is None for x in (bname, jname, axis, Tp, Tc, lo, hi, mass, com)) or len(p.items) > n_before:
            continue
        try:
            builder.add_body(
                bname,
                parent,
                kind,
                axis=axis,
                T_parent_joint=Tp,
                T_child_joint=Tc,  # type: ignore[arg-type]
                lower=lo,
                upper=hi,
                rest=rest,
                mass=mass,
                com=com,
                joint_name=jname,  # type: ignore[arg-type]
            )
        except IkError as exc:
            p.add(bw, str(exc))
    # structure: parents exist, no cycles
    for i, parent in parents:
        if parent is not None and parent not in names:
            p.add(
                f"{where}.bodies[{i}].parent",
                f"unknown parent {parent!r}; known bodies: {', '.join(sorted(names)[:30])} "
                "(null = the world)",
            )
    parent_of = {bodies[i]["name"]: par for i, par in parents}
    reported: set[str] = set()
    for start in parent_of:
        seen: list[str] = []
        cur: str | None = start
        while cur is not None and cur in parent_of and cur not in seen:
            seen.append(cur)
            cur = parent_of[cur]
        if cur is not None and cur in seen and cur not in reported:
            cyc = seen[seen.index(cur) :]
            reported.update(cyc)
            p.add(
                f"{where}.bodies[{names[cur]}].parent",
                f"the bodies form a cycle ({' -> '.join([*cyc, cur])}); a kinematic tree needs none",
            )
    if sites is not None:
        for k, sraw in enumerate(sites):
            sw = f"{where}.sites[{k}]"
            s = p.mapping(sraw, sw)
            if s is None:
                continue
            p.keys(s, sw, required=("name", "body"), optional=("T_body_site",))
            sname = p.string(s.get("name"), f"{sw}.name") if "name" in s else None
            sbody = p.string(s.get("body"), f"{sw}.body") if "body" in s else None
            T = p.transform(s.get("T_body_site", {}), f"{sw}.T_body_site")
            if sbody is not None and sbody not in names:
                p.add(f"{sw}.body", f"unknown body {sbody!r}; known bodies: {', '.join(sorted(names)[:30])}")
                continue
            if sname is None or sbody is None or T is None:
                continue
            try:
                builder.add_site(sname, sbody, T_body_site=T)
            except IkError as exc:  # e.g. a name with a control character
                p.add(f"{sw}.name", str(exc))
    if planar:
        builder.set_planar()
    if len(p.items) > n_before:
        return None
    try:
        model = builder.build()
    except IkError as exc:
        p.add(where, str(exc))
        return None
    return _keep_exact_axes(model, given_axes)


def _keep_exact_axes(model: Model, given: Mapping[str, Array]) -> Model:
    """Keep axes exactly as written when they were already unit vectors.

    The builder normalises every axis; re-normalising a unit vector can move its last bit, which
    would make save → load → save drift. Axes within 1e-12 of the normalised ones are kept as
    written (a harmless ≤ 1-ulp difference), so the round trip is exact.
    """
    axes = np.array(model.joint_axis)
    changed = False
    for i, bname in enumerate(model.body_names):
        a = given.get(bname)
        if a is not None and not np.array_equal(a, axes[i]) and np.allclose(a, axes[i], rtol=0, atol=1e-12):
            axes[i] = a
            changed = True
    if not changed:
        return model
    axes.flags.writeable = False
    return replace(model, joint_axis=axes)


def _loc(file: str, where: str) -> str:
    return f"{file}: {where}" if file else where


def _check_tree(data: Any, location: str, root: str = "$") -> None:
    """Refuse a tree nested too deeply or holding invalid Unicode (as
    :func:`~ikcore.io._reading.parse_json` does for files), before anything walks it recursively."""
    bad = tree_problem(data, root)
    if bad is not None:
        raise FileFormatError(bad[1], _loc(location, bad[0]))
