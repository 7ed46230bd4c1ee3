"""3D-view input → actions: pick and drag targets, orbit / pan / zoom, keyboard shortcuts.

Only the events ImGui did not capture reach here (see :mod:`app.loop.frame_runner`).

Mouse: a click on a ghost (another solution) makes it the current pose; left-drag on a target
moves it (on the model's plane for planar models, else on the plane
facing the camera); left-drag elsewhere orbits (pans in the 2D view); right- or middle-drag or
shift+left-drag pans; the wheel zooms. Keys: see :data:`SHORTCUTS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.base import actions as A
from app.base.events import Event, Key, MouseButton, MouseMove, MouseWheel
from app.base.state import AppState

#: pixels within which a press grabs a target (at UI scale 1; times the UI scale on HiDPI)
PICK_RADIUS_PX = 16.0

#: key -> (description, action factory); ctrl-combinations are handled separately.
SHORTCUTS: dict[str, tuple[str, A.Action]] = {
    "r": ("reset the view", A.ResetView()),
    "o": ("perspective / orthographic (2D) view", A.ToggleOrtho()),
    "f": ("show joint and site frames", A.Toggle("show_frames")),
    "w": ("show the reachable workspace", A.Toggle("show_workspace")),
    "g": ("show every solution as ghosts", A.Toggle("show_solutions")),
    "c": ("show the centre of mass", A.Toggle("show_com")),
    "k": ("skeleton: capsules and joints instead of the robot's meshes", A.Toggle("skeleton")),
    "j": ("analysis window: solutions, Jacobian, c-space", A.Toggle("show_jacobian_panel")),
    "t": ("target gizmo: translate arrows / rotate rings", A.Toggle("gizmo_translate")),
    "space": ("solve again from the current pose", A.Solve()),
    "backspace": ("back to the rest pose", A.ResetPose()),
    "f1": ("this help", A.Toggle("show_help")),
    "tab": ("hide / show the panels", A.Toggle("panels")),
    "right": ("step mode: next iteration; else, in a lesson: next step", A.StepForward()),
    "left": ("step mode: previous iteration; else, in a lesson: previous step", A.StepBack()),
    "page_down": ("lesson: next step (a presenter's clicker)", A.LessonNext()),
    "page_up": ("lesson: previous step", A.LessonPrev()),
    "p": ("presentation mode: projector colours, large text, a toolbar", A.Toggle("present")),
    "f11": ("fullscreen on / off", A.Toggle("fullscreen")),
    "f12": ("screenshot to a PNG file (ikplay-SCENE-FRAME.png)", A.Screenshot()),
}
CTRL_SHORTCUTS: dict[str, tuple[str, A.Action]] = {
    "z": ("undo", A.Undo()),
    "y": ("redo", A.Redo()),
}


@dataclass
class PointerState:
    """Transient mouse state of one view (not part of the scene; owned by the app object)."""

    x: float = 0.0
    y: float = 0.0
    buttons: set[int] = field(default_factory=set)
    mode: str | None = None
    """what the current drag does: "target", "orbit", "pan" or None."""
    shift: bool = False
    ctrl: bool = False
    ghosts: list[np.ndarray] = field(default_factory=list)
    """the ghost poses drawn last frame (clicking one makes it the current pose)."""


def _lesson_key(state: AppState, key: str) -> A.Action | None:
    """Right / Left page through a lesson's steps while step mode is off (a presenter's clicker
    sends PageDown / PageUp or the arrows); in step mode they keep stepping the solver's
    iterations, and PageDown / PageUp still change the step."""
    if state.lesson is None or state.ui.step_mode or key not in ("right", "left"):
        return None
    return A.LessonNext() if key == "right" else A.LessonPrev()


def _pick(state: AppState, x: float, y: float, w: int, h: int, radius: float = PICK_RADIUS_PX) -> int | None:
    goals = state.draggable_goals()
    if not goals:
        return None
    pts = np.array([state.target_position(i) for i in goals])
    px, depth = state.camera.project(pts, w, h)
    d = np.hypot(px[:, 0] - x, px[:, 1] - y)
    d[depth <= 0] = np.inf
    k = int(np.argmin(d))
    return goals[k] if d[k] <= radius else None


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (px) from the point p (2,) to each segment a→b (k, 2)."""
    ab = b - a
    t = np.clip(np.einsum("ki,ki->k", p - a, ab) / np.maximum(np.einsum("ki,ki->k", ab, ab), 1e-12), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _pick_ghost(
    state: AppState,
    ghosts: list[np.ndarray],
    x: float,
    y: float,
    w: int,
    h: int,
    radius: float = PICK_RADIUS_PX,
) -> int | None:
    """Index of the ghost pose whose links pass within ``radius`` pixels of (x, y)."""
    from ikcore import forward_kinematics, site_positions

    m = state.model
    best, best_d = None, radius
    for k, q in enumerate(ghosts):
        kin = forward_kinematics(m, q)
        pts = kin.T_world_frame[:, :3, 3]
        ends = [(b, c) for b in range(m.nb) for c in m.children[b]]
        ends += [(int(m.site_body[s]), m.nb + s) for s in range(m.ns)]
        if not ends:
            continue
        allp = np.concatenate([pts, site_positions(m, kin)]) if m.ns else pts
        px, depth = state.camera.project(allp, w, h)
        idx = np.array(ends)
        ok = (depth[idx[:, 0]] > 0) & (depth[idx[:, 1]] > 0)
        if not ok.any():
            continue
        d = _segment_distance(np.array([x, y]), px[idx[ok, 0]], px[idx[ok, 1]])
        if float(d.min()) < best_d:
            best, best_d = k, float(d.min())
    return best


def view_actions(
    state: AppState, ptr: PointerState, events: tuple[Event, ...], w: int, h: int, scale: float = 1.0
) -> list[A.Action]:
    """Turn this frame's uncaptured events into actions, updating the pointer state.

    Positions are framebuffer pixels; ``scale`` is the UI scale (HiDPI): the pick radius grows
    with it and an orbit turns by the same angle per physical mouse movement."""
    out: list[A.Action] = []
    radius = PICK_RADIUS_PX * scale
    for e in events:
        if isinstance(e, MouseMove):
            dx, dy = e.x - ptr.x, e.y - ptr.y
            ptr.x, ptr.y = e.x, e.y
            if ptr.mode == "target":
                o, d = state.camera.screen_ray(e.x, e.y, w, h)
                out.append(A.DragTo(tuple(o), tuple(d)))
            elif ptr.mode == "orbit":
                out.append(A.OrbitView(dx / scale, dy / scale))
            elif ptr.mode == "pan":
                out.append(A.PanView(dx, dy, h))
        elif isinstance(e, MouseButton):
            if e.pressed:
                ptr.buttons.add(e.button)
                if ptr.mode is not None:
                    continue
                if e.button == 0 and not ptr.shift:
                    goal = _pick(state, ptr.x, ptr.y, w, h, radius)
                    ghost = (
                        None
                        if goal is not None
                        else _pick_ghost(state, ptr.ghosts, ptr.x, ptr.y, w, h, radius)
                    )
                    if goal is not None:
                        o, d = state.camera.screen_ray(ptr.x, ptr.y, w, h)
                        out.append(A.BeginDrag(goal, tuple(o), tuple(d)))
                        ptr.mode = "target"
                    elif ghost is not None:
                        out.append(
                            A.SetPose(tuple(float(v) for v in ptr.ghosts[ghost]), source="a clicked ghost")
                        )
                        ptr.mode = "ghost"
                    else:
                        ptr.mode = "pan" if state.camera.orthographic else "orbit"
                else:
                    ptr.mode = "pan"
            else:
                ptr.buttons.discard(e.button)
                if not ptr.buttons:
                    if ptr.mode == "target":
                        out.append(A.EndDrag())
                    ptr.mode = None
        elif isinstance(e, MouseWheel):
            out.append(A.ZoomView(e.dy))
        elif isinstance(e, Key):
            if e.key in ("left_shift", "right_shift"):
                ptr.shift = e.pressed
            elif e.key in ("left_ctrl", "right_ctrl"):
                ptr.ctrl = e.pressed
            elif e.pressed:
                lesson = _lesson_key(state, e.key) if not ptr.ctrl else None
                table = CTRL_SHORTCUTS if ptr.ctrl else SHORTCUTS
                if lesson is not None:
                    out.append(lesson)
                elif e.key in table:
                    out.append(table[e.key][1])
    return out
