"""Scene files: a model, its goals, the solver and its parameters, the camera and display options.

This module holds the :class:`Scene` value and its round trip (:func:`scene_from_dict`,
:func:`load_scene`, :func:`scene_to_dict`, :func:`save_scene`, :func:`migrate`); the ``model``
entry is read and written by :mod:`ikcore.io.scene_model`, the goals, solver, settings and camera
by :mod:`ikcore.io.scene_fields`, and any file a user opens (scene, URDF, DH) and the shipped
presets are found by :mod:`ikcore.io.opening`.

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

* ``{"preset": "panda", "args": {...}}`` — a model built in code
  (:data:`~ikcore.io.scene_model.PRESET_MODELS`; ``args`` are keyword arguments of that
  function, numbers / strings / booleans only).
* ``{"urdf": "robots/arm.urdf", "root_free": false, "root": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
  "sites": {"tool": {"link": "l7", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]}}}`` — a URDF file,
  relative to the scene file (``root``: where the root link sits in the world, e.g. to stand a
  Y-up robot upright; ``root_free``: float it on a 6-DOF free joint; ``sites``: extra named
  sites besides the automatic one at every leaf link).
  ``"up": "y"`` names the file's up axis (``x``, ``y`` or ``z``, the default): the robot is
  turned so that axis points up the world's +z (:func:`~ikcore.io.scene_model.up_transform`;
  Y-up robots such as the Laikago as Unitree publishes it), before ``root`` places it.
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

Every problem is reported as a :class:`~ikcore.io.FileProblemsError` (a
:class:`~ikcore.errors.FileFormatError`) listing *all* problems found, each located by a JSON path
such as ``scene.json: $.goals[2].site``. Loading is a pure function: nothing is executed, nothing
the caller holds is changed.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError
from ..model import MAX_LENGTH, Model
from ..problem import (
    Goal,
    Problem,
)
from ._problems import Problems, tree_problem
from ._reading import MAX_FILE_BYTES, parse_json, read_text
from ._writing import atomic_write_text, dumps_json
from .scene_fields import _goal, _goal_out, _settings, check_camera, check_scene_solver, check_solver
from .scene_model import _MODEL_REFS, _check_tree, _loc, _model, model_to_dict
from .visuals import RobotVisuals

__all__ = [
    "MIGRATIONS",
    "SCENE_VERSION",
    "Scene",
    "load_scene",
    "migrate",
    "save_scene",
    "scene_from_dict",
    "scene_to_dict",
]


Array = NDArray[np.float64]


#: The scene schema version this build writes (and the newest it reads).
SCENE_VERSION = 1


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
    :class:`~ikcore.io.FileProblemsError` listing them all.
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


def load_scene(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> Scene:
    """Read and validate a scene file (see the module docstring for the schema).

    Raises :class:`~ikcore.errors.FileFormatError` (a
    :class:`~ikcore.io.FileProblemsError` when the content is invalid) naming the file and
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
    """Write a scene file atomically (:func:`~ikcore.io._writing.atomic_write_text`: temp file in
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
