"""The translate/rotate gizmo (ImGuizmo) on the selected pose or orientation target."""

from __future__ import annotations

import numpy as np
from imgui_bundle.imguizmo import im_guizmo

from app.base import actions as A
from app.base.state import AppState
from ikcore.problem import GoalKind

gz = im_guizmo


def _m16(M: np.ndarray) -> gz.Matrix16:
    """Row-major numpy 4×4 → ImGuizmo's column-major Matrix16."""
    return gz.Matrix16(np.asarray(M, dtype=np.float32).flatten(order="F").tolist())


def _from_m16(m: gz.Matrix16) -> np.ndarray:
    return np.asarray(m.values, dtype=np.float64).reshape(4, 4, order="F")


def target_gizmo(state: AppState, w: int, h: int) -> list[A.Action]:
    """Draw the gizmo on the selected goal when it has an orientation; emit its edits.

    Returns ``SetTargetPose`` with the new 4×4 (pose goals) or 3×3 (orientation goals, placed
    at the goal's site) when the user moved a handle.
    """
    if state.drag is not None or not state.goals:
        return []
    i = min(state.selected_goal, len(state.goals) - 1)
    g = state.goals[i]
    if g.kind not in (GoalKind.POSE, GoalKind.ORIENTATION):
        return []
    T = np.eye(4)
    if g.kind is GoalKind.POSE:
        T = np.array(g.target, dtype=float)
    else:
        from ikcore import forward_kinematics, site_positions

        T[:3, :3] = np.asarray(g.target)
        site = state.model.site_index(g.site or 0)
        T[:3, 3] = site_positions(state.model, forward_kinematics(state.model, state.q), [site])[0]
    cam = state.camera
    gz.set_orthographic(bool(cam.orthographic))
    gz.set_rect(0.0, 0.0, float(w), float(h))
    # the Python enum takes one member: rotate rings, or (pose goals, key T) translate arrows
    translate = state.ui.gizmo_translate and g.kind is GoalKind.POSE
    op = gz.OPERATION.translate if translate else gz.OPERATION.rotate
    obj = _m16(T)
    changed = gz.manipulate(
        _m16(cam.view_matrix()), _m16(cam.projection_matrix(w / max(h, 1))), op, gz.MODE.world, obj
    )
    if not changed:
        return []
    M = _from_m16(obj)
    # re-orthonormalise the float32 rotation (polar decomposition via SVD)
    U, _, Vt = np.linalg.svd(M[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    if g.kind is GoalKind.POSE:
        M[:3, :3] = R
        M[3] = (0, 0, 0, 1)
        return [A.SetTargetPose(i, tuple(tuple(r) for r in M.tolist()))]
    return [A.SetTargetPose(i, tuple(tuple(r) for r in R.tolist()))]


def gizmo_has_mouse() -> bool:
    """True while the pointer is over or dragging a gizmo handle (the 3D view must not pick)."""
    return bool(gz.is_over() or gz.is_using())
