"""Scene files: a model, its goals, the solver and its parameters, the camera and display options.

A scene file is UTF-8 JSON (at most 20 MB), one object, **schema version 1**::

    {
      "version": 1,                               # required; older versions are migrated
      "name": "two_link",                         # optional (default: the file's stem)
      "description": "The lecture's 2-segment arm",  # one line, shown in the preset menu
      "model": MODEL,                             # required, see below
      "goals": [GOAL, ...],                       # optional (default: none)
      "solver": {"name": "dls", "params": {...}}, # optional (default: {"name": "dls"})
      "problem": {"use_limits": true, "tol_position": 1e-4, "tol_orientation": 1e-3,
                  "max_iterations": 200, "time_budget": null, "rest_weight": 0.0,
                  "locked": ["joint1"]},          # optional Problem settings (any subset)
      "q": [0.1, 0.2],                            # optional start pose, nq numbers (rad / m)
      "camera": {"target": [x, y, z], "distance": 3.0, "azimuth": -60.0,
                 "elevation": 25.0, "fov": 45.0, "ortho": false,
                 "ortho_half_height": 1.0},       # optional; other keys kept as they are
      "display": {...}                            # optional, any JSON object (viewer options)
    }

Camera angles are in degrees (``azimuth`` from +x towards +y, ``elevation`` from the x–y plane
towards +z, as in :mod:`app.base.camera`, which works in radians).

``MODEL`` is a *reference* or an *explicit* model:

* ``{"preset": "panda", "args": {...}}`` — a model built in code (:data:`PRESET_MODELS`; ``args``
  are keyword arguments of that function, numbers / strings / booleans only).
* ``{"urdf": "robots/arm.urdf", "root_free": false, "root": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
  "sites": {"tool": {"link": "l7", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]}}}`` — a URDF file,
  relative to the scene file (``root``: where the root link sits in the world, e.g. to stand a
  Y-up robot upright; ``root_free``: float it on a 6-DOF free joint; ``sites``: extra named
  sites besides the automatic one at every leaf link).
  ``"up": "y"`` names the file's up axis (``x``, ``y`` or ``z``, the default): the robot is
  turned so that axis points up the world's +z (:func:`up_transform`; Y-up robots such as the
  Laikago as Unitree publishes it), before ``root`` places it.
* ``{"robot": "example-robot-data:talos"}`` — a robot of the gallery by name
  (:mod:`ikcore.robots`, ``pip install ikplay[robots]``): its URDF, SRDF end effectors, root
  and home pose as :func:`ikcore.robots.open_robot` sets them up. Saving writes the name back,
  never the robot's files or meshes.
* ``{"dh": "robots/panda.dh.json"}`` or ``{"dh": {...table...}}`` — a DH file or an inline DH
  table (see :mod:`ikcore.io.dh_file`).
* explicit::

    {"name": "four_bar", "planar": true,
     "bodies": [
       {"name": "crank", "parent": null, "mass": 0.4, "com": [0, 0, 0.2],
        "joint": {"name": "A", "kind": "revolute", "axis": [0, 1, 0],
                  "T_parent_joint": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},   # or a 4x4 matrix
                  "T_child_joint": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],  # optional
                  "lower": [-3.14], "upper": [3.14], "rest": [0.0]}},
       ...],
     "sites": [{"name": "tip", "body": "crank", "T_body_site": {"xyz": [0, 0, 0.4]}}]}

  ``kind`` is one of fixed, revolute (pin, hinge, continuous), prismatic (prism, slider), ball
  (spherical), free (floating; roots only). ``lower`` / ``upper`` / ``rest`` give one entry per
  DOF (a single number broadcasts); ``null`` means unlimited. Bodies may come in any order
  (parents are resolved by name); masses in kg, ``com`` in the body frame (m).

``GOAL`` (``weight`` > 0 defaults to 1; ``priority`` ≥ 0, 0 highest; ``name`` optional; ``hard``
marks a constraint):

* ``{"kind": "position", "site": "tip", "target": [x, y, z]}``
* ``{"kind": "orientation", "site": "tip", "target": 3x3 matrix | {"rpy": [...]}}``
* ``{"kind": "pose", "site": "tip", "target": 4x4 matrix | {"xyz": [...], "rpy": [...]}}``
* ``{"kind": "foot_plant", "site": "l_sole", "target": pose}`` — a hard pose at priority 0
* ``{"kind": "com", "target": [x, y, z], "axes": "xy"}`` — axes xyz, xy, z, x, y or xz
* ``{"kind": "loop", "site": "a", "other_site": "b", "pose": false}`` — site a meets site b
  (hard, priority 0 by default)

Saving writes the canonical form (matrices for rotated placements and targets; ``{"xyz": ...}``
for pure translations) so that ``save → load → save`` reproduces the same bytes, and floats are
written in their shortest exact form, so a round trip is lossless. References stay references
(relative paths are rewritten when the scene is saved to another folder).

Migration: :func:`migrate` upgrades older versions step by step (:data:`MIGRATIONS`); version 0
(pre-release files: ``"robot"`` instead of ``"model"``, ``"targets"`` of ``{"site",
"position"}``, ``"solver"`` a plain name with ``"solver_params"``) is read as version 1. A file
from a newer version is refused with a message saying so.

Every problem is reported as a :class:`~ikcore.io._common.FileProblemsError` (a
:class:`~ikcore.errors.FileFormatError`) listing *all* problems found, each located by a JSON path
such as ``scene.json: $.goals[2].site``. Loading is a pure function: nothing is executed, nothing
the caller holds is changed.
"""

from __future__ import annotations

import copy
import inspect
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import presets
from ..errors import FileFormatError, IkError
from ..model import MAX_BODIES, MAX_LENGTH, MAX_REACH, JointKind, Model
from ..model_builder import ModelBuilder
from ..problem import (
    Goal,
    GoalKind,
    Problem,
    com_goal,
    loop_closure,
    orientation_goal,
    pose_goal,
    position_goal,
)
from ..resources import shipped_dir
from ._common import (
    MAX_FILE_BYTES,
    FileProblemsError,
    Problems,
    atomic_write_text,
    dumps_json,
    parse_json,
    problems_of,
    read_text,
    tree_problem,
)
from .urdf import RobotVisuals

__all__ = [
    "ASSETS_DIR",
    "FOV_RANGE",
    "MIGRATIONS",
    "PRESET_MODELS",
    "SCENE_VERSION",
    "UP_AXES",
    "Scene",
    "file_kind",
    "list_presets",
    "load_scene",
    "migrate",
    "model_from_dict",
    "model_to_dict",
    "open_file",
    "preset_path",
    "robot_scene",
    "save_scene",
    "scene_from_dict",
    "scene_to_dict",
    "up_transform",
]

Array = NDArray[np.float64]

#: The scene schema version this build writes (and the newest it reads).
SCENE_VERSION = 1

#: The shipped assets folder (scenes in ``scenes/``, robot files in ``robots/``): package data of an
#: installed ikplay, the checkout's ``assets/`` in a source tree (:func:`ikcore.resources.shipped_dir`).
ASSETS_DIR = shipped_dir("assets")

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

#: Menu order of the shipped presets (files not listed come after, alphabetically).
PRESET_ORDER = (
    "two_link",
    "two_link_unequal",
    "three_link_planar",
    "chain10",
    "panda",
    "panda_dh",
    "ur5",
    "humanoid",
    "four_bar",
    "ball_joint",
    "ball_arm",
    "prism_arm",
    "gantry",
    "telescoping",
    "tentacle",
)

_SETTINGS = (
    "use_limits",
    "tol_position",
    "tol_orientation",
    "max_iterations",
    "time_budget",
    "rest_weight",
    "locked",
)
_CAMERA_NUMBERS = ("distance", "azimuth", "elevation", "fov", "ortho_half_height")

#: Vertical field of view a scene camera may ask for (degrees); the viewer's camera
#: (``app.base.camera.OrbitCamera``) accepts exactly this range.
FOV_RANGE = (1.0, 170.0)

#: Most iterations a scene's ``problem.max_iterations`` may ask for (one solve stays bounded).
MAX_ITERATIONS = 100_000
_GOAL_KINDS = ("position", "orientation", "pose", "foot_plant", "com", "loop")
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


@dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene. Immutable: change it with :func:`dataclasses.replace`.

    ``camera`` / ``display`` / ``solver_params`` / ``settings`` are plain JSON-like dicts (treat
    them as read-only; they are private copies of what the file held).
    """

    model: Model
    goals: tuple[Goal, ...] = ()
    solver: str = "dls"
    """solver name as in ``ikcore.solvers.SOLVERS`` ("dls", "lm", "ccd", "fabrik", ...)."""
    solver_params: Mapping[str, Any] = field(default_factory=dict)
    """keyword parameters of the solver's params dataclass."""
    camera: Mapping[str, Any] = field(default_factory=dict)
    """target (3,) m, distance m, azimuth / elevation / fov in **degrees** (azimuth from +x towards
    +y, elevation from the x–y plane up — app.base.camera's convention, which uses radians), ortho
    bool, ortho_half_height m, plus any other keys the viewer wrote."""
    display: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    """one line for the preset menu."""
    q: Array | None = None
    """(nq,) start configuration, or None for ``model.rest``."""
    source: Path | None = None
    """the file this scene was loaded from (None when built in memory)."""
    name: str = ""
    model_ref: Mapping[str, Any] | None = None
    """the model reference as written (``{"preset": ...}``, ``{"urdf": ...}``, ``{"dh": ...}``);
    None for an explicit model, which is then saved in full."""
    settings: Mapping[str, Any] = field(default_factory=dict)
    """Problem settings given in the file (keyword arguments of :class:`~ikcore.problem.Problem`)."""
    warnings: tuple[str, ...] = ()
    """non-fatal loader messages (e.g. URDF elements that were ignored)."""
    visuals: RobotVisuals | None = None
    """what the robot looks like (a URDF's visual shapes and mesh files, :mod:`ikcore.io.meshes`
    reads them); None for models without visuals (presets, DH tables, explicit models). Kept
    beside the model, never saved into the scene file (the URDF reference brings it back)."""

    @property
    def start_q(self) -> Array:
        """(nq,) the start configuration: ``q`` if given, else the model's rest pose."""
        return np.array(self.model.rest if self.q is None else self.q, dtype=float)

    def problem(self, goals: tuple[Goal, ...] | None = None) -> Problem:
        """The IK :class:`~ikcore.problem.Problem` of this scene (its goals and settings)."""
        kw = dict(self.settings)
        if "locked" in kw:
            kw["locked"] = tuple(_dof_index(self.model, k) for k in kw["locked"])
        return Problem(self.model, tuple(self.goals if goals is None else goals), **kw)


def _dof_index(model: Model, k: int | str) -> int:
    if isinstance(k, str):
        return model.dof_names.index(k)
    return int(k)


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
    :class:`~ikcore.io._common.FileProblemsError` listing every problem found.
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


# =====================================================================================================
# goals
# =====================================================================================================


def _goal(p: Problems, raw: Any, where: str, model: Model | None) -> Goal | None:
    g = p.mapping(raw, where)
    if g is None:
        return None
    kind = p.string(g.get("kind"), f"{where}.kind") if "kind" in g else None
    if "kind" not in g:
        p.add(f"{where}.kind", f"missing (required); valid kinds: {', '.join(_GOAL_KINDS)}")
        return None
    if kind is None:
        return None
    if kind not in _GOAL_KINDS:
        p.add(f"{where}.kind", f"unknown goal kind {kind!r}; valid kinds: {', '.join(_GOAL_KINDS)}")
        return None
    common = ("weight", "priority", "hard", "name")
    if kind == "com":
        p.keys(g, where, required=("kind", "target"), optional=("axes", *common))
    elif kind == "loop":
        p.keys(g, where, required=("kind", "site", "other_site"), optional=("pose", *common))
    else:
        p.keys(g, where, required=("kind", "site", "target"), optional=common)
    n0 = len(p.items)
    hard_default = kind in ("foot_plant", "loop")
    prio_default = 0 if hard_default else 1
    weight = p.number(g.get("weight", 1.0), f"{where}.weight", positive=True)
    priority = p.integer(g.get("priority", prio_default), f"{where}.priority", minimum=0)
    hard = p.boolean(g.get("hard", hard_default), f"{where}.hard")
    name = p.string(g.get("name", ""), f"{where}.name", nonempty=False)

    def site(key: str) -> str | None:
        if key not in g:
            return None
        s = p.string(g[key], f"{where}.{key}")
        if s is not None and model is not None and s not in model.site_names:
            shown = ", ".join(repr(n) for n in model.site_names[:30]) or "(none)"
            p.add(f"{where}.{key}", f"unknown site {s!r}; the model's sites: {shown}")
            return None
        return s

    s1 = site("site")
    target: Any = None
    if "target" in g:
        tw = f"{where}.target"
        if kind in ("position", "com"):
            target = p.vector(g["target"], tw, 3, bound=MAX_REACH)
        elif kind == "orientation":
            target = p.rotation(g["target"], tw)
        elif kind in ("pose", "foot_plant"):
            target = p.transform(g["target"], tw, target=True)
    if len(p.items) > n0:
        return None
    assert weight is not None and priority is not None and hard is not None and name is not None
    try:
        if kind == "position":
            goal = position_goal(s1, target, weight=weight, priority=priority, name=name)  # type: ignore[arg-type]
        elif kind == "orientation":
            goal = orientation_goal(s1, target, weight=weight, priority=priority, name=name)  # type: ignore[arg-type]
        elif kind in ("pose", "foot_plant"):
            goal = pose_goal(s1, target, weight=weight, priority=priority, name=name)  # type: ignore[arg-type]
        elif kind == "com":
            axes = p.string(g.get("axes", "xyz"), f"{where}.axes")
            if axes is None:
                return None
            goal = com_goal(target, axes=axes, weight=weight, priority=priority, name=name)
        else:
            s2 = site("other_site")
            pose = p.boolean(g.get("pose", False), f"{where}.pose")
            if s2 is None or pose is None or len(p.items) > n0:
                return None
            goal = replace(loop_closure(s1, s2, pose=pose, name=name), weight=weight, priority=priority)  # type: ignore[arg-type]
    except IkError as exc:
        p.add(where, str(exc))
        return None
    return replace(goal, hard=hard)


def _goal_out(g: Goal) -> dict[str, Any]:
    foot = g.kind is GoalKind.POSE and g.hard and g.priority == 0
    kind = "foot_plant" if foot else g.kind.value
    out: dict[str, Any] = {"kind": kind}
    if g.name:
        out["name"] = g.name
    if g.site is not None and g.kind is not GoalKind.COM:
        out["site"] = g.site
    if g.kind is GoalKind.LOOP:
        out["other_site"] = g.other_site
        if g.loop_pose:
            out["pose"] = True
    else:
        t = np.asarray(g.target, dtype=float)
        out["target"] = t.tolist()
    if g.kind is GoalKind.COM and g.axes != "xyz":
        out["axes"] = g.axes
    hard_default = foot or g.kind is GoalKind.LOOP
    if g.weight != 1.0:
        out["weight"] = float(g.weight)
    if g.priority != (0 if hard_default else 1):
        out["priority"] = int(g.priority)
    if g.hard != hard_default:
        out["hard"] = bool(g.hard)
    return out


# =====================================================================================================
# solver, settings, camera
# =====================================================================================================


def _solver_registry() -> Mapping[str, Any] | None:
    """``ikcore.solvers.SOLVERS`` when that registry exists in this build (else None)."""
    try:
        from .. import solvers
    except Exception:  # the solvers package may be absent or still under construction
        return None
    reg = getattr(solvers, "SOLVERS", None)
    return reg if isinstance(reg, Mapping) else None


def _params_type(entry: Any) -> type | None:
    for attr in ("params_type", "params_cls", "Params", "params"):
        t = getattr(entry, attr, None)
        if isinstance(t, type) and is_dataclass(t):
            return t
    if isinstance(entry, type) and is_dataclass(entry):
        return entry
    return None


def check_solver(p: Problems, name: str, params: Mapping[str, Any], where: str) -> None:
    """Validate a solver name and its parameters against the registry, when it exists."""
    reg = _solver_registry()
    if reg is None:
        return
    if name not in reg:
        p.add(f"{where}.name", f"unknown solver {name!r}; valid solvers: {', '.join(map(str, reg))}")
        return
    ptype = _params_type(reg[name])
    if ptype is None:
        return
    valid = [f.name for f in fields(ptype)]
    bad = False
    for k in params:
        if k not in valid:
            p.add(f"{where}.params.{k}", f"solver {name!r} has no parameter {k!r}; valid: {', '.join(valid)}")
            bad = True
    if bad:
        return
    try:
        ptype(**params)
    except IkError as exc:
        p.add(f"{where}.params", str(exc))
    except (TypeError, ValueError) as exc:
        p.add(f"{where}.params", f"solver {name!r} rejected its parameters: {exc}")


def _settings(p: Problems, raw: Any, where: str, model: Model | None) -> dict[str, Any]:
    d = p.mapping(raw, where)
    if d is None:
        return {}
    p.keys(d, where, required=(), optional=_SETTINGS)
    out: dict[str, Any] = {}
    for k, v in d.items():
        w = f"{where}.{k}"
        if k == "use_limits":
            b = p.boolean(v, w)
            if b is not None:
                out[k] = b
        elif k in ("tol_position", "tol_orientation"):
            x = p.number(v, w, positive=True)
            if x is not None:
                out[k] = x
        elif k == "rest_weight":
            x = p.number(v, w, minimum=0.0)
            if x is not None:
                out[k] = x
        elif k == "max_iterations":
            n = p.integer(v, w, minimum=1, maximum=MAX_ITERATIONS)
            if n is not None:
                out[k] = n
        elif k == "time_budget":
            if v is None:
                out[k] = None
            else:
                x = p.number(v, w, positive=True)
                if x is not None:
                    out[k] = x
        elif k == "locked":
            arr = p.array(v, w, max_len=MAX_BODIES * 6)
            if arr is None:
                continue
            ok = True
            for i, e in enumerate(arr):
                ew = f"{w}[{i}]"
                if isinstance(e, str):
                    if model is not None and e not in model.dof_names:
                        p.add(ew, f"unknown DOF {e!r}; DOF names: {', '.join(model.dof_names[:30])}")
                        ok = False
                else:
                    n = p.integer(e, ew, minimum=0)
                    if n is None:
                        ok = False
                    elif model is not None and n >= model.nq:
                        p.add(ew, f"DOF index {n} out of range 0..{model.nq - 1}")
                        ok = False
            if ok:
                out[k] = list(arr)
    return out


def check_camera(p: Problems, raw: Any, where: str) -> dict[str, Any]:
    """A scene file's ``camera`` object checked into ``p`` (located problems at ``where``): the
    dict of its valid entries ({} when it is not an object). Other formats that embed a camera
    (lesson steps) check theirs with it."""
    d = p.mapping(raw, where)
    if d is None:
        return {}
    ok = True
    if "target" in d and p.vector(d["target"], f"{where}.target", 3, bound=MAX_REACH) is None:
        ok = False
    for k in _CAMERA_NUMBERS:
        if k not in d:
            continue
        if k == "fov":
            v = p.number(d[k], f"{where}.fov", minimum=FOV_RANGE[0], maximum=FOV_RANGE[1])
        else:
            v = p.number(
                d[k], f"{where}.{k}", positive=k in ("distance", "ortho_half_height"), bound=MAX_REACH
            )
        if v is None:
            ok = False
    if "ortho" in d and p.boolean(d["ortho"], f"{where}.ortho") is None:
        ok = False
    return copy.deepcopy(d) if ok else {}


# =====================================================================================================
# scenes
# =====================================================================================================


def _v0_to_v1(d: dict[str, Any]) -> dict[str, Any]:
    """Version 0 (pre-release): "robot", "targets" [{site, position}], "solver" a name."""
    out = {k: v for k, v in d.items() if k not in ("robot", "targets", "solver", "solver_params")}
    out["version"] = 1
    if "robot" in d:
        out["model"] = d["robot"]
    targets = d.get("targets", [])
    if isinstance(targets, list):
        goals = []
        for t in targets:
            if isinstance(t, dict) and "position" in t:
                g = {k: v for k, v in t.items() if k != "position"}
                goals.append({"kind": "position", **g, "target": t["position"]})
            else:
                goals.append(t)
        out["goals"] = goals
    else:
        out["goals"] = targets
    if "solver" in d or "solver_params" in d:
        out["solver"] = {"name": d.get("solver", "dls"), "params": d.get("solver_params", {})}
    return out


#: ``MIGRATIONS[v]`` turns a version-v dict into a version-(v+1) dict.
MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {0: _v0_to_v1}


def migrate(data: Mapping[str, Any], *, location: str = "") -> dict[str, Any]:
    """Upgrade a scene dict of any known older version to :data:`SCENE_VERSION` (a new dict).

    Raises FileFormatError for a missing / invalid version or one newer than this build reads.
    """
    if not isinstance(data, Mapping):
        raise FileFormatError("a scene file must hold a JSON object {...}", _loc(location, "$"))
    if "version" not in data:
        raise FileFormatError(
            f"missing 'version' (this build writes version {SCENE_VERSION})", _loc(location, "$.version")
        )
    v = data["version"]
    if isinstance(v, bool) or not isinstance(v, int):
        raise FileFormatError(f"'version' must be an integer, got {v!r}", _loc(location, "$.version"))
    if v > SCENE_VERSION:
        raise FileFormatError(
            f"scene version {v} is newer than this build of ikplay reads (up to {SCENE_VERSION}); "
            "update ikplay",
            _loc(location, "$.version"),
        )
    if v < min(MIGRATIONS, default=SCENE_VERSION):
        raise FileFormatError(f"unknown scene version {v}", _loc(location, "$.version"))
    out = copy.deepcopy(dict(data))
    while out["version"] < SCENE_VERSION:
        out = MIGRATIONS[out["version"]](out)
    return out


def _loc(file: str, where: str) -> str:
    return f"{file}: {where}" if file else where


def _check_tree(data: Any, location: str, root: str = "$") -> None:
    """Refuse a tree nested too deeply or holding invalid Unicode (as :func:`parse_json` does for
    files), before anything walks it recursively."""
    bad = tree_problem(data, root)
    if bad is not None:
        raise FileFormatError(bad[1], _loc(location, bad[0]))


_TOP = ("version", "name", "description", "model", "goals", "solver", "problem", "q", "camera", "display")


def scene_from_dict(
    data: Mapping[str, Any],
    *,
    location: str = "",
    base_dir: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] | None = None,
) -> Scene:
    """Validate a scene dict (any known version) and build the :class:`Scene`.

    ``location`` names the source in messages; ``base_dir`` resolves the model's relative paths.
    Collects every problem it can find and raises one
    :class:`~ikcore.io._common.FileProblemsError` listing them all.
    """
    _check_tree(data, location)
    d = migrate(data, location=location)
    p = Problems(location)
    base = Path(base_dir) if base_dir is not None else (Path(source).parent if source else Path("."))
    p.keys(d, "$", required=("version", "model"), optional=[k for k in _TOP if k not in ("version", "model")])
    name = p.string(d.get("name", ""), "$.name", nonempty=False) or ""
    if not name and source is not None:
        name = Path(source).stem
    description = p.string(d.get("description", ""), "$.description", nonempty=False) or ""
    if "\n" in description:
        p.add("$.description", "must be one line (it is shown in the preset menu)")
    model, warnings, visuals = (
        (None, (), None) if "model" not in d else _model(p, d["model"], "$.model", base)
    )
    mdict = d.get("model")
    model_ref = None
    if isinstance(mdict, dict) and any(k in mdict for k in _MODEL_REFS):
        model_ref = copy.deepcopy(mdict)
    goals: list[Goal] = []
    graw = p.array(d.get("goals", []), "$.goals", max_len=10_000)
    for i, gr in enumerate(graw or []):
        g = _goal(p, gr, f"$.goals[{i}]", model)
        if g is not None:
            goals.append(g)
    solver, params = "dls", {}
    if "solver" in d:
        sd = p.mapping(d["solver"], "$.solver")
        if sd is not None:
            p.keys(sd, "$.solver", required=("name",), optional=("params",))
            solver = p.string(sd.get("name"), "$.solver.name") or "dls" if "name" in sd else "dls"
            params = p.mapping(sd.get("params", {}), "$.solver.params") or {}
            if isinstance(sd.get("name"), str):
                check_solver(p, solver, params, "$.solver")
    settings = _settings(p, d["problem"], "$.problem", model) if "problem" in d else {}
    q = None
    if "q" in d and d["q"] is not None:
        if model is not None:
            q = p.vector(d["q"], "$.q", model.nq, bound=MAX_LENGTH)
        else:
            p.array(d["q"], "$.q")
    camera = check_camera(p, d["camera"], "$.camera") if "camera" in d else {}
    display = copy.deepcopy(p.mapping(d["display"], "$.display") or {}) if "display" in d else {}
    if model is None and not p:
        p.add("$.model", "the model could not be built")
    p.raise_if_any()
    assert model is not None  # guaranteed: every path that yields no model records a problem
    if q is not None:
        q.flags.writeable = False
    scene = Scene(
        model=model,
        goals=tuple(goals),
        solver=solver,
        solver_params=copy.deepcopy(params),
        camera=camera,
        display=display,
        description=description,
        q=q,
        source=Path(source) if source is not None else None,
        name=name,
        model_ref=model_ref,
        settings=settings,
        warnings=tuple(warnings),
        visuals=visuals,
    )
    check_scene_solver(scene, location)
    return scene


def check_scene_solver(scene: Scene, location: str = "") -> None:
    """Refuse (FileProblemsError at ``$.solver.name``) a scene whose solver cannot take its goals
    and settings — the same test the solver makes before its first solve, so a scene that loads
    also solves. A scene without goals, or a solver this build does not register, passes."""
    reg = _solver_registry()
    if reg is None or scene.solver not in reg or not scene.goals:
        return
    check = getattr(reg[scene.solver], "check_problem", None)
    p = Problems(location)
    try:
        problem = scene.problem()
        if check is not None:
            check(problem)
    except IkError as exc:
        p.add("$.solver.name", f"solver {scene.solver!r} cannot solve this scene: {exc}")
    p.raise_if_any()


def load_scene(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> Scene:
    """Read and validate a scene file (see the module docstring for the schema).

    Raises :class:`~ikcore.errors.FileFormatError` (a
    :class:`~ikcore.io._common.FileProblemsError` when the content is invalid) naming the file and
    each place. Pure: nothing outside the returned Scene is created or changed.
    """
    p = Path(path)
    text = read_text(p, max_bytes=max_bytes, what="scene file")
    data = parse_json(text, str(p))
    return scene_from_dict(data, location=str(p), source=p, base_dir=p.parent)


def _rebase_ref(ref: Mapping[str, Any], old_dir: Path | None, new_dir: Path) -> dict[str, Any]:
    out = copy.deepcopy(dict(ref))
    if old_dir is None:
        return out
    for key in ("urdf", "dh"):
        v = out.get(key)
        if isinstance(v, str) and not Path(v).is_absolute():
            target = (old_dir / v).resolve()
            try:
                out[key] = Path(os.path.relpath(target, new_dir.resolve())).as_posix()
            except ValueError:  # different drives (Windows)
                out[key] = str(target)
    return out


def scene_to_dict(scene: Scene, *, relative_to: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The canonical JSON form of a scene (version :data:`SCENE_VERSION`).

    ``relative_to`` (a folder) rewrites relative model paths for a file saved there.
    """
    out: dict[str, Any] = {"version": SCENE_VERSION}
    if scene.name:
        out["name"] = scene.name
    if scene.description:
        out["description"] = scene.description
    if scene.model_ref is not None:
        old = scene.source.parent if scene.source is not None else None
        new = Path(relative_to) if relative_to is not None else old
        out["model"] = _rebase_ref(scene.model_ref, old, new) if new is not None else dict(scene.model_ref)
    else:
        out["model"] = model_to_dict(scene.model)
    out["goals"] = [_goal_out(g) for g in scene.goals]
    solver: dict[str, Any] = {"name": scene.solver}
    if scene.solver_params:
        solver["params"] = copy.deepcopy(dict(scene.solver_params))
    out["solver"] = solver
    if scene.settings:
        out["problem"] = copy.deepcopy(dict(scene.settings))
    if scene.q is not None:
        out["q"] = [float(v) for v in scene.q]
    if scene.camera:
        out["camera"] = copy.deepcopy(dict(scene.camera))
    if scene.display:
        out["display"] = copy.deepcopy(dict(scene.display))
    return out


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> None:
    """Write a scene file atomically (:func:`~ikcore.io._common.atomic_write_text`: temp file in
    the same folder, fsync, ``os.replace``; a symlink stays a link, the file keeps its mode).

    A crash or an exception mid-write leaves any previous file at ``path`` intact; an exception
    leaves no temporary file, and a killed save's is removed by a later save. Values that cannot
    be written (NaN in camera options, ...) raise FileFormatError and a missing folder SaveError,
    before anything is written.
    """
    p = Path(path)
    data = scene_to_dict(scene, relative_to=p.parent if str(p.parent) else Path("."))
    try:
        text = dumps_json(data)
    except ValueError as exc:
        raise FileFormatError(f"cannot save scene: {exc}", str(p)) from None
    bad = tree_problem(data)  # e.g. a goal named "\ud800" by a script: UTF-8 cannot hold it
    if bad is not None:
        raise FileFormatError(f"cannot save scene: {bad[0]}: {bad[1]}", str(p))
    atomic_write_text(p, text)


# =====================================================================================================
# one dispatch for every file a user may open: ikplay check, ikplay render and the window
# =====================================================================================================

#: Names ``file_kind`` gives, and what each is read as.
FILE_KINDS = {
    "scene": "a scene file (JSON)",
    "urdf": "a URDF robot (XML)",
    "dh": "a DH table (text)",
    "dh_json": "a DH table (JSON)",
}


def _sniff(text: str) -> str:
    head = text.lstrip()[:1]
    return "urdf" if head == "<" else "json" if head == "{" else "dh"


def file_kind(path: str | os.PathLike[str], text: str | None = None) -> str:
    """What a file is (a key of :data:`FILE_KINDS`), from its name and, where the name does not
    say, its content. Refuses (FileFormatError) kinds that are not read at all.

    ``.urdf`` / ``.xml`` → URDF; ``.dh`` → DH text table; ``.json`` → a DH table when it says
    ``"format": "dh"``, else a scene; ``.xacro``, ``.toml``, ``.yaml`` are refused with what to do;
    any other name is read (a regular file only, as every loader does) and decided by its first
    character: ``<`` URDF, ``{`` JSON, else a DH text table. ``text`` is the file's content when
    the caller has already read it.
    """
    p = Path(path)
    name = p.name.lower()
    suffix = p.suffix.lower()
    if name.endswith(".xacro"):
        raise FileFormatError(
            "xacro macros are not expanded here; expand the file first "
            f"(xacro {p.name} > {p.name[: -len('.xacro')] or 'robot'}.urdf) and open the .urdf",
            str(p),
        )
    if suffix in (".toml", ".yaml", ".yml"):
        raise FileFormatError(
            f"{suffix} files are not supported; scenes are JSON (.json), robots .urdf or .dh", str(p)
        )
    if suffix in (".urdf", ".xml"):
        return "urdf"
    if suffix == ".dh":
        return "dh"
    if text is None and suffix != ".json":
        text = read_text(p, what="file")
    kind = "json" if suffix == ".json" else _sniff(text or "")
    if kind != "json":
        return kind
    if text is None:
        text = read_text(p, what="file")
    data = parse_json(text, str(p))
    return "dh_json" if isinstance(data, dict) and data.get("format") == "dh" else "scene"


def open_file(path: str | os.PathLike[str], *, root_free: bool = False) -> Scene:
    """Open any file a user may give — scene, URDF or DH (JSON or text) — as a :class:`Scene`.

    The one loader behind ``ikplay check``, ``ikplay render`` and the window's File > Open, so
    what one accepts the others open, and what one refuses the others refuse with the same
    located message. A robot file (URDF / DH) becomes :func:`robot_scene`. Raises
    :class:`~ikcore.errors.FileFormatError` (FileProblemsError: every problem, located).
    """
    p = Path(path)
    kind = file_kind(p)
    if kind == "scene":
        return load_scene(p)
    return robot_scene(p, "urdf" if kind == "urdf" else "dh", root_free=root_free)


def robot_scene(path: str | os.PathLike[str], key: str, *, root_free: bool = False) -> Scene:
    """A URDF (``key="urdf"``) or DH (``key="dh"``) file opened on its own: the robot at rest, the
    LM solver, and a goal on its natural end effector
    (:func:`~ikcore.io.urdf.natural_end_effector`: the tip of the longest movable chain or the
    frame its gripper hangs from, never a finger) — a full pose goal when at least 6 degrees of
    freedom move that site, else a position goal (a 2-link arm cannot hold a 6-D pose) — placed
    where that site is, so the arm starts solved.

    The scene keeps the file as a reference (``{"urdf": name}``), so saving it writes a small
    scene that points at the robot file.
    """
    from ..kinematics import forward_kinematics, site_transforms
    from ..problem import position_goal
    from .dh_file import load_dh
    from .urdf import import_urdf, natural_end_effector

    p = Path(path)
    ref: dict[str, Any] = {key: p.name}
    warnings: tuple[str, ...] = ()
    visuals: RobotVisuals | None = None
    if key == "urdf":
        if root_free:
            ref["root_free"] = True
        imp = import_urdf(p, root_free=root_free)
        m, warnings, visuals = imp.model, tuple(imp.warnings), imp.visuals
    else:
        m = load_dh(p)
    goals: tuple[Goal, ...] = ()
    site = natural_end_effector(m)
    if site is not None:
        s = m.site_index(site)
        T = site_transforms(m, forward_kinematics(m, m.rest), [s])[0]
        full = int(m.dof_mask[m.site_body[s]].sum()) >= 6
        goals = (pose_goal(site, T) if full else position_goal(site, T[:3, 3]),)
    scene = Scene(
        model=m,
        goals=goals,
        solver="lm",
        description=f"{p.name} ({key.upper()})",
        source=p,
        name=p.stem,
        model_ref=ref,
        warnings=warnings,
        visuals=visuals,
    )
    check_scene_solver(scene, str(p))
    return scene


# =====================================================================================================
# presets
# =====================================================================================================


def preset_path(name: str) -> Path:
    """Path of a shipped preset scene by name (``"panda"`` → ``assets/scenes/panda.json``)."""
    path = ASSETS_DIR / "scenes" / f"{name}.json"
    if not path.is_file():
        from ..errors import unknown_name

        raise unknown_name("preset", name, [n for n, _, _ in list_presets()])
    return path


def list_presets(directory: str | os.PathLike[str] | None = None) -> list[tuple[str, str, Path]]:
    """``(name, description, path)`` of every scene in ``assets/scenes`` (menu order).

    Reads only each file's ``description`` (cheap: no model is built). A file that cannot be read
    is listed with its error as the description, so the menu shows why it is broken.
    """
    folder = Path(directory) if directory is not None else ASSETS_DIR / "scenes"
    if not folder.is_dir():
        return []
    files = sorted(folder.glob("*.json"))
    rank = {n: i for i, n in enumerate(PRESET_ORDER)}
    files.sort(key=lambda f: (rank.get(f.stem, len(rank)), f.stem))
    out = []
    for f in files:
        try:
            d = parse_json(read_text(f, what="scene file"), str(f))
            desc = d.get("description", "") if isinstance(d, dict) else ""
            desc = desc if isinstance(desc, str) else ""
        except FileFormatError as exc:
            desc = f"(unreadable: {exc})"
        out.append((f.stem, desc, f))
    return out


__all__ += ["FileProblemsError"]
