"""Framing: the camera fits the model's reach and every target into the visible 3D region.

The 3D view is the part of the window the docked panels leave free (between the side panels,
under the menu bar, above the status bar and the analysis window). Whenever that region
changes (start, a resize, a UI-scale change, panels shown or hidden, the analysis window
opened or closed), a scene or robot is opened or the view is reset (``R``), the camera is framed
again: same view direction and projection, target and zoom chosen so that every point of
:func:`framing_points` lands inside the region (:meth:`app.camera.OrbitCamera.fit`). A target
is then never left under a panel by these events; orbiting, panning and zooming stay the user's.
"""

from __future__ import annotations

import numpy as np

from app.camera import OrbitCamera
from app.state import AppState
from ikcore import forward_kinematics, site_positions
from ikcore.kinematics import reach_sphere

MARGIN_PX = 24.0
"""free pixels (at UI scale 1) between what is framed and the edge of the 3D view."""


def framing_points(state: AppState, camera: OrbitCamera) -> np.ndarray:
    """What the camera must show, (N, 3) world metres.

    * the figure at its current pose (joint origins and sites);
    * every goal's target (what the user drags);
    * the reach of every goal's site: the ball of :func:`ikcore.kinematics.reach_sphere`
      (skipped when unbounded, e.g. below a free root), as its six extreme points along the
      camera's axes — exactly its silhouette's extent in an orthographic view. Planar models
      move in the x-z plane, so only its disc in that plane counts there.
    """
    model, q = state.model, state.q
    kin = forward_kinematics(model, q)
    parts = [kin.T_world_frame[:, :3, 3]]
    if model.ns:
        parts.append(site_positions(model, kin))
    goals = state.draggable_goals()
    if goals:
        parts.append(np.array([state.target_position(i) for i in goals], dtype=np.float64).reshape(-1, 3))
    right, up, forward = camera.basis()
    axes = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])) if model.planar else (right, up, forward)
    sites = {state.goals[i].site for i in goals if state.goals[i].site is not None}
    for site in sorted(sites):
        centre, radius = reach_sphere(model, site)
        if np.isfinite(radius) and radius > 0:
            parts.append(np.array([centre + sign * radius * ax for ax in axes for sign in (1.0, -1.0)]))
    pts = np.concatenate(parts)
    return pts[np.all(np.isfinite(pts), axis=1)]


def frame_camera(
    state: AppState,
    size: tuple[int, int],
    rect: tuple[float, float, float, float] | None,
    ui_scale: float = 1.0,
) -> OrbitCamera:
    """The state's camera framed for a ``size`` framebuffer whose 3D view is ``rect`` (x, y, w,
    h pixels, top-left origin; ``None`` = the whole framebuffer). Its home view is the result."""
    cam = state.camera
    pts = framing_points(state, cam)
    if not len(pts):
        return cam
    return cam.fit(pts, size, rect, margin_px=MARGIN_PX * ui_scale)
