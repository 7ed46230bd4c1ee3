"""Scenes the viewer opens: the shipped presets (``assets/scenes/*.json``) and any scene file.

A scene file (see :mod:`ikcore.io.scene`) gives the model, goals, solver, start pose, camera and
display options; :func:`state_from_scene` turns it into an :class:`~app.base.state.AppState`, and
:func:`scene_from_state` back (for Save and the autosave), so a round trip keeps the model
reference (preset / URDF / DH) and everything the user edited.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from pathlib import Path

import numpy as np

from app.base.camera import OrbitCamera
from app.base.state import AppState, UiToggles
from ikcore import Model, forward_kinematics, site_positions
from ikcore.io.opening import file_kind, list_presets, open_file, preset_path, robot_scene
from ikcore.io.scene import Scene, load_scene
from ikcore.resources import shipped_dir
from ikcore.robots import PREFIX as ROBOT_PREFIX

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
    from app.base import solving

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
        # a shipped preset's or a gallery robot's loader notes are expected (the Panda's mimic
        # finger, the Talos grippers' mimic joints, ignored <collision> elements): the model panel
        # lists them; a user's file shows them here too
        message="" if _shipped(scene) or _gallery(scene) else "; ".join(scene.warnings[:3]),
    )


def _gallery(scene: Scene) -> bool:
    """The scene's robot is a gallery robot (``{"robot": "example-robot-data:NAME"}``)."""
    return isinstance(scene.model_ref, dict) and "robot" in scene.model_ref


def _shipped(scene: Scene) -> bool:
    """The scene is one of ikplay's own files (``assets/``)."""
    if scene.source is None:
        return False
    try:
        Path(scene.source).resolve().relative_to(shipped_dir("assets").resolve())
    except ValueError:
        return False
    return True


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
    """A fresh state for a scene, URDF or DH file, read by :func:`ikcore.io.opening.open_file` —
    the loader ``ikplay check`` uses (FileFormatError names every problem and where; the caller
    keeps its current scene). The state has no ``scene_path`` (e.g. a restored autosave)."""
    return state_from_scene(open_file(Path(path)))


def open_path(path: str | Path) -> AppState:
    """File > Open: :func:`load_scene_file`, and Save then writes back to the file if it is a
    scene (never over a URDF or DH file)."""
    p = Path(path)
    state = load_scene_file(p)
    if file_kind(p) == "scene":
        state.scene_path = str(p)
    return state


def load_robot_file(path: str | Path) -> AppState:
    """A URDF or DH file opened on its own: the robot at rest with a goal on its natural end
    effector (see :func:`ikcore.io.opening.robot_scene`; drag the target from there)."""
    p = Path(path)
    return state_from_scene(robot_scene(p, "urdf" if file_kind(p) == "urdf" else "dh"), p.stem)


def open_scene(name_or_path: str | Path) -> AppState:
    """A preset by name, a gallery robot (``example-robot-data:NAME``), or any file ``ikplay
    check`` reads (scene, URDF, DH) by path.

    Files go through :func:`ikcore.io.opening.open_file`, the loader ``ikplay check`` uses, so
    what check accepts opens here and what it refuses raises the same located
    :class:`~ikcore.errors.FileFormatError` (the caller keeps its current scene). A name that is
    not an existing path and has no file suffix is a preset name.
    """
    if str(name_or_path).startswith(ROBOT_PREFIX):  # a gallery robot: example-robot-data:talos
        return load_gallery_robot(str(name_or_path))
    p = Path(name_or_path)
    if p.suffix or os.path.lexists(p) or len(p.parts) > 1:
        return open_path(p)
    return load_preset(str(name_or_path))


def load_gallery_robot(name: str) -> AppState:
    """A gallery robot (``talos`` or ``example-robot-data:talos``) set up for IK
    (:func:`ikcore.robots.gallery_scene`); MissingExtraError without ``ikplay[robots]``."""
    from ikcore.robots import entry, gallery_scene

    return state_from_scene(gallery_scene(name), entry(name).name)
