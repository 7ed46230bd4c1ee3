"""Framing: the camera fits the model's reach and every target into the visible 3D region.

The 3D view is the part of the window the docked panels leave free (between the side panels,
under the menu bar, above the status bar and the analysis window). Whenever that region
changes (start, a resize, a UI-scale change, panels shown or hidden, the analysis window
opened or closed), a scene or robot is opened or the view is reset (``R``), the camera is framed
again: same view direction and projection, target and zoom chosen so that every point of
:func:`framing_points` lands inside the region (:meth:`app.base.camera.OrbitCamera.fit`). A target
is then never left under a panel by these events; orbiting, panning and zooming stay the user's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from app.base.camera import OrbitCamera
from app.base.model_scale import model_scale
from app.base.state import AppState
from app.view.overlays import ELLIPSOID_SIZE
from ikcore import forward_kinematics, site_positions
from ikcore.io.meshes import MeshData
from ikcore.kinematics import Kinematics, reach_sphere

MARGIN_PX = 24.0
"""free pixels (at UI scale 1) between what is framed and the edge of the 3D view."""
LABEL_MARGIN_PX = 56.0
"""the margin while the lecture's labels are drawn (angles, lengths, e, ∂p/∂θᵢ): a label such as
"θ₂ = 0.90 (52°)" starts beside its pin and runs up to ~50 px past the framed reach at UI scale 1 (measured on the lecture steps)."""


def framing_points(state: AppState, camera: OrbitCamera) -> np.ndarray:
    """What the camera must show, (N, 3) world metres.

    * the figure at its current pose (joint origins and sites, and the corners of each drawn
      mesh's box: :func:`robot_mesh_points`, so a robot's shell is not cut by the view's edge),
      and the primitives drawn for it — capsules, joint glyphs, site and target markers
      (:func:`app.view.scene_view.figure_spheres`) — as their spheres' extreme points along the
      camera's right and up axes (a head or a raised hand drawn as a ball is not cut by the
      view's top edge);
    * every goal's target (what the user drags);
    * with the analysis window open, the manipulability ellipsoid drawn at the selected goal's
      site: a ball of :data:`app.view.overlays.ELLIPSOID_SIZE` times the model's scale;
    * the reach of every goal's site: the ball of :func:`ikcore.kinematics.reach_sphere`
      (skipped when unbounded, e.g. below a free root), as its six extreme points along the
      camera's axes — exactly its silhouette's extent in an orthographic view. Planar models
      move in the x-z plane, so only its disc in that plane counts there.
    """
    from app.view.scene_view import figure_spheres  # late, as in robot_mesh_points

    model, q = state.model, state.q
    kin = forward_kinematics(model, q)
    parts = [kin.T_world_frame[:, :3, 3]]
    if model.ns:
        parts.append(site_positions(model, kin))
    parts.append(robot_mesh_points(state, kin))
    goals = state.draggable_goals()
    if goals:
        parts.append(np.array([state.target_position(i) for i in goals], dtype=np.float64).reshape(-1, 3))
    right, up, forward = camera.basis()
    axes = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])) if model.planar else (right, up, forward)
    balls = [figure_spheres(state, kin)]
    if state.ui.show_jacobian_panel and state.goals:
        goal = state.goals[min(state.selected_goal, len(state.goals) - 1)]
        if goal.site is not None:
            centre = site_positions(model, kin)[model.site_index(goal.site)]
            balls.append((centre[None], np.array([ELLIPSOID_SIZE * model_scale(model)])))
    for centres, radii in balls:
        for ax in axes[:2]:  # the silhouette's extent across the view
            for sign in (1.0, -1.0):
                parts.append(centres + sign * radii[:, None] * ax)
    sites = {state.goals[i].site for i in goals if state.goals[i].site is not None}
    for site in sorted(sites):
        centre, radius = reach_sphere(model, site)
        if np.isfinite(radius) and radius > 0:
            parts.append(np.array([centre + sign * radius * ax for ax in axes for sign in (1.0, -1.0)]))
    pts = np.concatenate(parts)
    return pts[np.all(np.isfinite(pts), axis=1)]


def mesh_box_corners(meshes: Sequence[MeshData], index: ArrayLike, T_world_mesh: ArrayLike) -> np.ndarray:
    """(8 M, 3) the corners of each mesh instance's box in the world: instance k draws
    ``meshes[index[k]]`` placed by ``T_world_mesh[k]`` (4 × 4, may scale)."""
    idx = np.asarray(index, dtype=int)
    if not len(idx):
        return np.zeros((0, 3))
    bit = (np.arange(8)[:, None] >> np.arange(3)) & 1  # (8, 3): which corner takes hi per axis
    boxes = []
    for mesh in meshes:
        v = np.asarray(mesh.vertices, dtype=np.float64)
        lo, hi = (v.min(axis=0), v.max(axis=0)) if len(v) else (np.zeros(3), np.zeros(3))
        boxes.append(np.where(bit == 1, hi, lo))
    corners = np.stack([boxes[i] for i in idx])  # (M, 8, 3)
    T = np.asarray(T_world_mesh, dtype=np.float64)
    return (np.einsum("mij,mkj->mki", T[:, :3, :3], corners) + T[:, None, :3, 3]).reshape(-1, 3)


def robot_mesh_points(state: AppState, kin: Kinematics | None = None) -> np.ndarray:
    """(N, 3) the corners of the boxes of the robot's meshes at ``state.q`` (empty when it is
    drawn as a skeleton: no visuals). The meshes are those the 3D view draws
    (:func:`app.view.scene_view.robot_meshes`, cached per scene)."""
    from app.view.scene_view import robot_meshes

    lv = robot_meshes(state)
    model = state.model
    index = {n: i for i, n in enumerate(model.body_names)}
    keep = [(index[p.link], p) for p in (lv.parts if lv is not None else ()) if p.link in index]
    if not keep:
        return np.zeros((0, 3))
    kin = forward_kinematics(model, state.q) if kin is None else kin
    bodies = np.array([b for b, _ in keep])
    T = np.einsum("nij,njk->nik", kin.T_world_body[bodies], np.stack([p.T_link_mesh for _, p in keep]))
    meshes = list(dict.fromkeys(p.mesh for _, p in keep))
    at = {m: i for i, m in enumerate(meshes)}
    return mesh_box_corners(meshes, [at[p.mesh] for _, p in keep], T)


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
    ui = state.ui
    labels = ui.show_angles or ui.show_error or ui.show_jacobian_columns
    return cam.fit(pts, size, rect, margin_px=(LABEL_MARGIN_PX if labels else MARGIN_PX) * ui_scale)
