"""A scene's other entries: its goals, its solver and parameters, its Problem settings, its camera.

The readers and writers of ``goals``, ``solver``, ``problem`` and ``camera`` (the schema is in
:mod:`ikcore.io.scene`), each collecting its problems with their JSON paths, and
:func:`check_scene_solver`, which refuses a scene whose solver cannot take its goals — the same
test the solver makes before its first solve.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import IkError
from ..model import MAX_BODIES, MAX_REACH, Model
from ..problem import (
    Goal,
    GoalKind,
    com_goal,
    loop_closure,
    orientation_goal,
    pose_goal,
    position_goal,
)
from ._problems import Problems

if TYPE_CHECKING:
    from .scene import Scene

__all__ = ["FOV_RANGE", "MAX_ITERATIONS", "check_camera", "check_scene_solver", "check_solver"]


Array = NDArray[np.float64]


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
