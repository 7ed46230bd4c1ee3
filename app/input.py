"""3D-view input → actions: pick and drag targets, orbit / pan / zoom, keyboard shortcuts.

Only the events ImGui did not capture reach here (see :mod:`app.frame_runner`).

Mouse: left-drag on a target moves it (on the model's plane for planar models, else on the plane
facing the camera); left-drag elsewhere orbits (pans in the 2D view); right- or middle-drag or
shift+left-drag pans; the wheel zooms. Keys: see :data:`SHORTCUTS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app import actions as A
from app.events import Event, Key, MouseButton, MouseMove, MouseWheel
from app.state import AppState

#: pixels within which a press grabs a target
PICK_RADIUS_PX = 16.0

#: key -> (description, action factory); ctrl-combinations are handled separately.
SHORTCUTS: dict[str, tuple[str, A.Action]] = {
    "r": ("reset the view", A.ResetView()),
    "o": ("perspective / orthographic (2D) view", A.ToggleOrtho()),
    "f": ("show joint and site frames", A.Toggle("show_frames")),
    "w": ("show the reachable workspace", A.Toggle("show_workspace")),
    "g": ("show every solution as ghosts", A.Toggle("show_solutions")),
    "c": ("show the centre of mass", A.Toggle("show_com")),
    "j": ("Jacobian inspector", A.Toggle("show_jacobian_panel")),
    "t": ("target gizmo: translate arrows / rotate rings", A.Toggle("gizmo_translate")),
    "space": ("solve again from the current pose", A.Solve()),
    "backspace": ("back to the rest pose", A.ResetPose()),
    "f1": ("this help", A.Toggle("show_help")),
    "tab": ("hide / show the panels", A.Toggle("panels")),
    "right": ("step mode: next iteration", A.StepForward()),
    "left": ("step mode: previous iteration", A.StepBack()),
    "f12": ("screenshot to a PNG file", A.Screenshot("ikplay-screenshot.png")),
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


def _pick(state: AppState, x: float, y: float, w: int, h: int) -> int | None:
    goals = state.draggable_goals()
    if not goals:
        return None
    pts = np.array([state.target_position(i) for i in goals])
    px, depth = state.camera.project(pts, w, h)
    d = np.hypot(px[:, 0] - x, px[:, 1] - y)
    d[depth <= 0] = np.inf
    k = int(np.argmin(d))
    return goals[k] if d[k] <= PICK_RADIUS_PX else None


def view_actions(
    state: AppState, ptr: PointerState, events: tuple[Event, ...], w: int, h: int
) -> list[A.Action]:
    """Turn this frame's uncaptured events into actions, updating the pointer state."""
    out: list[A.Action] = []
    for e in events:
        if isinstance(e, MouseMove):
            dx, dy = e.x - ptr.x, e.y - ptr.y
            ptr.x, ptr.y = e.x, e.y
            if ptr.mode == "target":
                o, d = state.camera.screen_ray(e.x, e.y, w, h)
                out.append(A.DragTo(tuple(o), tuple(d)))
            elif ptr.mode == "orbit":
                out.append(A.OrbitView(dx, dy))
            elif ptr.mode == "pan":
                out.append(A.PanView(dx, dy, h))
        elif isinstance(e, MouseButton):
            if e.pressed:
                ptr.buttons.add(e.button)
                if ptr.mode is not None:
                    continue
                if e.button == 0 and not ptr.shift:
                    goal = _pick(state, ptr.x, ptr.y, w, h)
                    if goal is not None:
                        o, d = state.camera.screen_ray(ptr.x, ptr.y, w, h)
                        out.append(A.BeginDrag(goal, tuple(o), tuple(d)))
                        ptr.mode = "target"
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
                table = CTRL_SHORTCUTS if ptr.ctrl else SHORTCUTS
                if e.key in table:
                    out.append(table[e.key][1])
    return out
