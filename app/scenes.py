"""Scenes the viewer can open: the presets (by name) and scene files.

A preset is a model from :mod:`ikcore.presets` with a default goal, solver and camera. Scene
files in ``assets/scenes`` (``ikcore.io``) extend this list when that loader is present.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.camera import OrbitCamera
from app.state import AppState
from ikcore import Model, forward_kinematics, presets, site_positions
from ikcore.errors import unknown_name
from ikcore.kinematics import site_transforms
from ikcore.problem import Goal, pose_goal, position_goal


@dataclass(frozen=True)
class Preset:
    """A named starting scene."""

    name: str
    description: str
    model: Callable[[], Model]
    goal: str = "position"
    """"position" or "pose" goal on the model's first site."""
    start: tuple[float, ...] | None = None
    """start pose (default: the model's rest pose)."""
    target_q: tuple[float, ...] | None = None
    """the default target is where the site is at this pose (reachable by construction)."""
    solver: str = "dls"


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in [
        Preset(
            "two_link",
            "The lecture's 2-segment arm (Z-up, x-z plane): analytic IK, elbow up/down",
            lambda: presets.two_link_arm(1.0, 0.8),
            start=(0.3, 0.6),
            target_q=(0.9, 1.2),
            solver="two_link",
        ),
        Preset(
            "three_link",
            "A 3-link planar arm: a whole family of solutions for a point",
            presets.three_link_planar,
            start=(0.2, 0.4, 0.4),
            target_q=(0.8, 0.9, 0.7),
        ),
        Preset(
            "chain10",
            "A 10-link planar chain of unit links (CCD / FABRIK comparisons)",
            lambda: presets.planar_chain(10, 0.3),
            start=tuple([0.15] * 10),
            target_q=tuple([0.3] * 10),
        ),
        Preset(
            "panda",
            "A Franka-Panda-like 7-DOF arm with its published limits (full pose)",
            presets.panda,
            goal="pose",
            start=(0, -0.785, 0, -2.356, 0, 1.571, 0.785),
            target_q=(0.4, -0.3, 0.2, -2.0, 0.1, 1.9, 0.5),
        ),
        Preset(
            "ur5",
            "A UR5-like 6-DOF industrial arm (standard DH)",
            presets.ur5,
            goal="pose",
            start=(0, -1.2, 1.4, -1.8, -1.57, 0),
            target_q=(0.5, -1.0, 1.2, -1.6, -1.3, 0.3),
        ),
        Preset(
            "ball_arm",
            "Shoulder (ball) - elbow (pin) - wrist (ball)",
            presets.ball_arm,
            start=(0.2, 0.1, 0, -0.6, 0, 0, 0),
            target_q=(0.6, 0.3, 0.1, -1.2, 0.2, 0, 0),
        ),
        Preset(
            "telescoping",
            "Pin - prism - pin - prism: a telescoping arm",
            presets.telescoping_arm,
            start=(0.3, 0.2, 0.3, 0.1),
            target_q=(0.8, 0.5, 0.9, 0.3),
        ),
    ]
}


def preset_names() -> list[str]:
    """Names for the preset menu."""
    return list(PRESETS)


def _camera_for(model: Model, q: np.ndarray) -> OrbitCamera:
    kin = forward_kinematics(model, q)
    pts = np.concatenate([kin.T_world_frame[:, :3, 3], site_positions(model, kin)])
    reach = float(np.max(np.linalg.norm(pts, axis=1))) * 1.1 + 0.05
    lo = np.minimum(pts.min(axis=0), -reach * 0.2)
    if model.planar:
        cam = OrbitCamera.planar_xz(target=(0.0, 0.0, reach * 0.35), half_height=reach * 1.15)
        return cam.set_home()
    cam = OrbitCamera(
        target=(0.0, 0.0, float(max(lo[2], 0.0) + reach * 0.4)),
        distance=reach * 2.6,
        azimuth=math.radians(-55),
        elevation=math.radians(22),
    )
    return cam.set_home()


def load_preset(name: str) -> AppState:
    """A fresh state for a preset (raises UnknownNameError listing the presets)."""
    if name not in PRESETS:
        raise unknown_name("preset", name, PRESETS)
    p = PRESETS[name]
    model = p.model()
    q0 = model.rest.copy() if p.start is None else model.clip_to_limits(np.array(p.start, float))
    qt = model.clip_to_limits(np.array(p.target_q if p.target_q else model.rest, float))
    T = site_transforms(model, forward_kinematics(model, qt), [0])[0]
    site = model.site_names[0]
    goal: Goal = pose_goal(site, T) if p.goal == "pose" else position_goal(site, T[:3, 3])
    from app import solving

    solver = p.solver if p.solver in solving.solver_names() else solving.solver_names()[0]
    return AppState(
        scene_name=name,
        description=p.description,
        model=model,
        goals=(goal,),
        q=q0,
        solver=solver,
        solver_params=solving.default_params(solving.solver_info(solver)),
        camera=_camera_for(model, q0),
    )
