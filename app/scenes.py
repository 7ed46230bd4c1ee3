"""Scenes the viewer opens: the shipped presets (``assets/scenes/*.json``) and any scene file.

A scene file (see :mod:`ikcore.io.scene`) gives the model, goals, solver, start pose, camera and
display options; :func:`state_from_scene` turns it into an :class:`~app.state.AppState`, and
:func:`scene_from_state` back (for Save and the autosave), so a round trip keeps the model
reference (preset / URDF / DH) and everything the user edited.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np

from app.camera import OrbitCamera
from app.state import AppState, UiToggles
from ikcore import Model, forward_kinematics, site_positions
from ikcore.io.scene import Scene, list_presets, load_scene, preset_path

DEFAULT_PRESET = "two_link"


@functools.cache
def preset_menu() -> tuple[tuple[str, str], ...]:
    """(name, one-line description) of every shipped preset, for the menu (read once)."""
    return tuple((name, desc) for name, desc, _ in list_presets())


def auto_camera(model: Model, q: np.ndarray) -> OrbitCamera:
    """A camera that frames the model at ``q`` (2D orthographic for planar models)."""
    kin = forward_kinematics(model, q)
    pts = kin.T_world_frame[:, :3, 3]
    if model.ns:
        pts = np.concatenate([pts, site_positions(model, kin)])
    reach = float(np.max(np.linalg.norm(pts, axis=1))) * 1.1 + 0.05
    if model.planar:
        return OrbitCamera.planar_xz(target=(0.0, 0.0, reach * 0.35), half_height=reach * 1.15).set_home()
    z = float(max(pts[:, 2].min(), 0.0) + reach * 0.4)
    cam = OrbitCamera(
        target=(0.0, 0.0, z), distance=reach * 2.6, azimuth=math.radians(-55), elevation=math.radians(22)
    )
    return cam.set_home()


def camera_from_dict(d: dict, model: Model, q: np.ndarray) -> OrbitCamera:
    """The scene file's camera (angles in degrees) or, when absent, :func:`auto_camera`."""
    if not d:
        return auto_camera(model, q)
    cam = OrbitCamera(
        target=tuple(float(v) for v in d.get("target", (0.0, 0.0, 0.0))),
        distance=float(d.get("distance", 3.0)),
        azimuth=math.radians(float(d.get("azimuth", -60.0))),
        elevation=math.radians(float(d.get("elevation", 25.0))),
        fov_y=float(d.get("fov", 45.0)),
        orthographic=bool(d.get("ortho", False)),
        ortho_half_height=float(d.get("ortho_half_height", 1.0)),
    )
    return cam.set_home()


def camera_to_dict(cam: OrbitCamera) -> dict:
    """The camera as a scene file stores it (angles in degrees)."""
    return {
        "target": [float(v) for v in cam.target],
        "distance": cam.distance,
        "azimuth": math.degrees(cam.azimuth),
        "elevation": math.degrees(cam.elevation),
        "fov": cam.fov_y,
        "ortho": cam.orthographic,
        "ortho_half_height": cam.ortho_half_height,
    }


_DISPLAY_TOGGLES = ("show_workspace", "show_solutions", "show_frames", "show_com")


def state_from_scene(scene: Scene, name: str | None = None) -> AppState:
    """A fresh app state for a loaded scene."""
    from app import solving

    q0 = scene.model.clip_to_limits(scene.start_q)
    solver = scene.solver if scene.solver in solving.solver_names() else "dls"
    params = solving.default_params(solving.solver_info(solver))
    params.update({k: v for k, v in scene.solver_params.items() if k in params})
    ui = UiToggles()
    for key in _DISPLAY_TOGGLES:
        if key in scene.display:
            setattr(ui, key, bool(scene.display[key]))
    settings = dict(scene.settings)
    soft = [i for i, g in enumerate(scene.goals) if not g.hard]
    return AppState(
        selected_goal=soft[0] if soft else 0,
        scene_name=name or scene.name or (scene.source.stem if scene.source else "scene"),
        description=scene.description,
        model=scene.model,
        goals=tuple(scene.goals),
        q=q0,
        solver=solver,
        solver_params=params,
        camera=camera_from_dict(dict(scene.camera), scene.model, q0),
        ui=ui,
        use_limits=bool(settings.get("use_limits", True)),
        rest_weight=float(settings.get("rest_weight", 0.0)),
        locked=tuple(
            scene.model.dof_names[k] if isinstance(k, int) else str(k) for k in settings.get("locked", ())
        ),
        scene=scene,
        message="; ".join(scene.warnings[:3]),
    )


def scene_from_state(state: AppState) -> Scene:
    """The scene to save for the current state (model reference and file settings kept)."""
    base = state.scene
    display = dict(base.display) if base is not None else {}
    for key in _DISPLAY_TOGGLES:
        display[key] = bool(getattr(state.ui, key))
    settings = dict(base.settings) if base is not None else {}
    settings["use_limits"] = bool(state.use_limits)
    if state.rest_weight or "rest_weight" in settings:
        settings["rest_weight"] = float(state.rest_weight)
    if state.locked or "locked" in settings:
        settings["locked"] = list(state.locked)
    fields = {
        "goals": tuple(state.goals),
        "solver": state.solver,
        "solver_params": dict(state.solver_params),
        "camera": camera_to_dict(state.camera),
        "display": display,
        "q": state.q.copy(),
        "settings": settings,
        "description": state.description,
        "name": state.scene_name,
    }
    if base is None:
        return Scene(model=state.model, **fields)
    if state.model is not base.model:  # edited in the UI: the scene now holds the model in full
        return dataclasses.replace(base, model=state.model, model_ref=None, **fields)
    return dataclasses.replace(base, **fields)


def load_preset(name: str) -> AppState:
    """A fresh state for a shipped preset (UnknownNameError lists the presets)."""
    return state_from_scene(load_scene(preset_path(name)), name)


def load_scene_file(path: str | Path) -> AppState:
    """A fresh state for a scene file (FileFormatError names every problem and where)."""
    return state_from_scene(load_scene(path))


def load_robot_file(path: str | Path) -> AppState:
    """A URDF or DH file opened on its own: the robot at rest with a goal on its natural end
    effector (:func:`~ikcore.io.urdf.natural_end_effector`: the tip of the longest movable chain or
    the frame its gripper hangs from, never a finger) — a full pose goal when at least 6 degrees
    of freedom move that site, else a position goal (a 2-link arm cannot hold a 6-D pose). The
    target is where that site is, so the arm starts solved; drag it from there."""
    from ikcore import site_transforms
    from ikcore.io.scene import scene_from_dict
    from ikcore.io.urdf import natural_end_effector
    from ikcore.problem import pose_goal, position_goal

    p = Path(path).resolve()
    key = "urdf" if p.suffix.lower() == ".urdf" else "dh"
    scene = scene_from_dict(
        {
            "version": 1,
            "name": p.stem,
            "description": f"{p.name} ({key.upper()})",
            "model": {key: p.name},
            "solver": {"name": "lm"},
        },
        location=str(p),
        base_dir=p.parent,
        source=p,
    )
    m = scene.model
    goals: tuple = ()
    site = natural_end_effector(m)
    if site is not None:
        s = m.site_index(site)
        T = site_transforms(m, forward_kinematics(m, m.rest), [s])[0]
        full = int(m.dof_mask[m.site_body[s]].sum()) >= 6
        goals = (pose_goal(site, T) if full else position_goal(site, T[:3, 3]),)
    return state_from_scene(dataclasses.replace(scene, goals=goals), p.stem)


def open_scene(name_or_path: str | Path) -> AppState:
    """A preset by name, a scene file (``.json``) or a robot file (``.urdf``, ``.dh``) by path."""
    p = Path(name_or_path)
    if p.suffix.lower() in (".urdf", ".dh") or p.name.endswith(".dh.json"):
        return load_robot_file(p)
    if p.suffix.lower() == ".json" or p.exists():
        state = load_scene_file(p)
        state.scene_path = str(p)
        return state
    return load_preset(str(name_or_path))
