"""Intents: what the UI panels and the 3D-view input may ask for.

Each action is a small frozen dataclass; :func:`app.loop.update.apply` is the only place that turns
them into state changes (and calls ``ikcore``). Panels and the input mapping return lists of
these, so a test can script a session as a list of actions or of raw input events.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class OrbitView:
    """Rotate the camera by a mouse motion (pixels)."""

    dx: float
    dy: float


@dataclass(frozen=True)
class PanView:
    """Move the camera target by a mouse motion (pixels) in a viewport of height ``h``."""

    dx: float
    dy: float
    h: int


@dataclass(frozen=True)
class ZoomView:
    """Zoom by wheel steps (positive = closer)."""

    steps: float


@dataclass(frozen=True)
class ResetView:
    """Back to the scene's home view."""


@dataclass(frozen=True)
class ToggleOrtho:
    """Switch between perspective and the orthographic (2D) view."""


@dataclass(frozen=True)
class BeginDrag:
    """Start dragging goal ``goal``'s target; the mouse ray hit the drag plane at ``hit``."""

    goal: int
    ray_origin: tuple[float, float, float]
    ray_dir: tuple[float, float, float]


@dataclass(frozen=True)
class DragTo:
    """Move the dragged target to where the mouse ray meets the drag plane."""

    ray_origin: tuple[float, float, float]
    ray_dir: tuple[float, float, float]


@dataclass(frozen=True)
class EndDrag:
    """Release the dragged target."""


@dataclass(frozen=True)
class SetTarget:
    """Put goal ``goal``'s target at a world position (metres); pose goals keep orientation."""

    goal: int
    position: tuple[float, float, float]


@dataclass(frozen=True)
class SetTargetPose:
    """Set a goal's full target (a 4×4 for pose goals, 3×3 for orientation goals), as nested lists."""

    goal: int
    target: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class SelectSolver:
    """Switch the solver (a registry key)."""

    name: str


@dataclass(frozen=True)
class SetSolverParam:
    """Change one solver parameter."""

    name: str
    value: Any


@dataclass(frozen=True)
class SetJoint:
    """Forward-kinematics mode: set one q entry (radians or metres)."""

    index: int
    value: float


@dataclass(frozen=True)
class SetPose:
    """Jump to a whole configuration (e.g. a clicked solution ghost); ``source`` says how (the
    solver panel shows it with the goals evaluated at the new pose)."""

    q: tuple[float, ...]
    source: str = "pose set"


@dataclass(frozen=True)
class Solve:
    """Solve the current goals from the current pose now."""


@dataclass(frozen=True)
class ResetPose:
    """Back to the model's rest pose."""


@dataclass(frozen=True)
class LoadPreset:
    """Open a preset scene by name."""

    name: str


@dataclass(frozen=True)
class Toggle:
    """Flip a boolean UI toggle of :class:`app.base.state.UiToggles` by field name."""

    name: str


@dataclass(frozen=True)
class SetUseLimits:
    """Joint limits on / off for solving."""

    enabled: bool


@dataclass(frozen=True)
class Undo:
    """Undo the last edit."""


@dataclass(frozen=True)
class Redo:
    """Redo the last undone edit."""


@dataclass(frozen=True)
class Screenshot:
    """Save the next frame to a PNG file (default: ``ikplay-SCENE-FRAME.png`` in the pictures
    folder, see :func:`app.cli.run.screenshot_path`)."""

    path: str | None = None


@dataclass(frozen=True)
class ExportClip:
    """File › Export clip: a GIF of the last motion (a drag, a step or race playback) at
    ``size`` pixels, with the panels or the 3D view alone (see :mod:`app.loop.clip`)."""

    path: str
    size: tuple[int, int] = (640, 400)
    panels: bool = False


@dataclass(frozen=True)
class ExportFigure:
    """File › Export figure: the current view as a PNG (see :class:`app.loop.export.Figure`)."""

    path: str
    size: tuple[int, int] | float = 1.0
    panels: bool = True
    transparent: bool = False


@dataclass(frozen=True)
class SetStepMode:
    """Step mode on: solve one iteration at a time (and back); off: solve at once."""

    enabled: bool


@dataclass(frozen=True)
class StepForward:
    """Step mode: the next iteration (computed the first time, replayed after going back)."""


@dataclass(frozen=True)
class StepBack:
    """Step mode: the previous iteration."""


@dataclass(frozen=True)
class StepTo:
    """Step mode: show iteration ``index`` of those computed so far."""

    index: int


@dataclass(frozen=True)
class OpenSceneFile:
    """Open a scene file; on any problem the current scene stays and the error is shown."""

    path: str


@dataclass(frozen=True)
class SaveScene:
    """Save the scene (atomically) to ``path``, or to where it was opened / last saved."""

    path: str | None = None


@dataclass(frozen=True)
class RequestQuit:
    """The user asked to close the window: quit now, or ask first when there are unsaved edits."""


@dataclass(frozen=True)
class ConfirmQuit:
    """Quit after the unsaved-edits question: ``save`` first or discard."""

    save: bool


@dataclass(frozen=True)
class CancelQuit:
    """Keep working (the unsaved-edits question was cancelled)."""


@dataclass(frozen=True)
class ConfirmOpen:
    """Open the scene waiting on the unsaved-edits question: ``save`` the current one first, or
    discard its edits."""

    save: bool


@dataclass(frozen=True)
class CancelOpen:
    """Keep the current scene (the unsaved-edits question before opening was cancelled)."""


@dataclass(frozen=True)
class RestoreRecovery:
    """Reopen the autosaved scene found at start (after a crash)."""


@dataclass(frozen=True)
class DiscardRecovery:
    """Forget the autosaved scene found at start."""


@dataclass(frozen=True)
class SetRace:
    """Race mode: run every solver that accepts the goals on the current target, side by side."""

    enabled: bool


@dataclass(frozen=True)
class RacePlay:
    """Race playback: play every solver's iterations in step (from the start when at the end),
    or pause."""

    playing: bool


@dataclass(frozen=True)
class RaceSeek:
    """Race playback: show every solver after ``step`` iterations (``None`` = their answers)."""

    step: int | None


@dataclass(frozen=True)
class AddGoal:
    """Add a goal on a site at its current pose: kind "position", "orientation", "pose",
    "foot_plant" (hard, priority 0) or "com" (site ignored; axes "xy")."""

    kind: str
    site: str | None = None


@dataclass(frozen=True)
class RemoveGoal:
    """Remove goal ``index``."""

    index: int


@dataclass(frozen=True)
class SetGoalWeight:
    """Change a goal's weight (> 0)."""

    index: int
    weight: float


@dataclass(frozen=True)
class SetGoalPriority:
    """Change a goal's priority level (0 = highest)."""

    index: int
    priority: int


@dataclass(frozen=True)
class SelectGoal:
    """Make goal ``index`` the selected one (gizmo, highlight)."""

    index: int


@dataclass(frozen=True)
class SetRestWeight:
    """Strength of the rest-pose prior pursued in the null space of the goals (>= 0)."""

    weight: float


@dataclass(frozen=True)
class SetLinkLength:
    """Model edit: the link of body ``body`` (index) gets ``length`` metres."""

    body: int
    length: float


@dataclass(frozen=True)
class SetJointLimits:
    """Model edit: q entry ``index`` gets limits [lower, upper]."""

    index: int
    lower: float
    upper: float


@dataclass(frozen=True)
class SetJointKind:
    """Model edit: joint ``body`` becomes "revolute", "prismatic", "ball" or "fixed"."""

    body: int
    kind: str


@dataclass(frozen=True)
class AddLink:
    """Model edit: one more revolute link at the end of the first site's chain."""


@dataclass(frozen=True)
class RemoveLink:
    """Model edit: remove the last link of the first site's chain."""


@dataclass(frozen=True)
class ToggleLock:
    """Lock / unlock q entry ``index`` (a locked joint never moves while solving)."""

    index: int


@dataclass(frozen=True)
class DismissError:
    """Close the error popup."""


# -- issue 8: bring-your-own solver (app/features/user_solver.py) ------------------------------------------
@dataclass(frozen=True)
class LoadUserSolver:
    """Load (or reload) a user's solver file by path, register it and (``select``) select it."""

    path: str
    select: bool = True


@dataclass(frozen=True)
class UnloadUserSolver:
    """Stop a user's solver file and remove its solvers from the list."""

    path: str


@dataclass(frozen=True)
class PollUserSolvers:
    """Per-frame check: reload changed solver files; leave a user solver whose last call failed."""


Action = (
    OrbitView
    | PanView
    | ZoomView
    | ResetView
    | ToggleOrtho
    | BeginDrag
    | DragTo
    | EndDrag
    | SetTarget
    | SetTargetPose
    | SelectSolver
    | SetSolverParam
    | SetJoint
    | SetPose
    | Solve
    | ResetPose
    | LoadPreset
    | Toggle
    | SetUseLimits
    | Undo
    | Redo
    | Screenshot
    | DismissError
    | SetStepMode
    | StepForward
    | StepBack
    | StepTo
    | OpenSceneFile
    | SaveScene
    | RequestQuit
    | ConfirmQuit
    | CancelQuit
    | ConfirmOpen
    | CancelOpen
    | RestoreRecovery
    | DiscardRecovery
    | SetRace
    | ExportFigure
    | ExportClip
    | RacePlay
    | RaceSeek
    | LoadUserSolver
    | UnloadUserSolver
    | PollUserSolvers
)


# -- issue 14, lesson mode (L1, app/features/lesson.py) ----------------------------------------------------
@dataclass(frozen=True)
class OpenLesson:
    """Open a lesson (a shipped name or a lesson file) at step ``step`` (index or id)."""

    name: str
    step: int | str = 0


@dataclass(frozen=True)
class LessonGo:
    """Open step ``index`` (0-based) of the open lesson."""

    index: int


@dataclass(frozen=True)
class LessonNext:
    """The open lesson's next step (PageDown; Right when step mode is off)."""


@dataclass(frozen=True)
class LessonPrev:
    """The open lesson's previous step (PageUp; Left when step mode is off)."""


@dataclass(frozen=True)
class LessonReset:
    """Set the current step up again exactly as it opened (its motion plays again)."""


@dataclass(frozen=True)
class CloseLesson:
    """Leave lesson mode; the scene stays as it is."""


LESSON_ACTIONS = (OpenLesson, LessonGo, LessonNext, LessonPrev, LessonReset, CloseLesson)
"""the lesson actions (:func:`app.features.lesson.apply_action` applies them)."""


# -- issue 14, section (L3): the c-space section, the timeline (app/features/timeline.py) -------------------
@dataclass(frozen=True)
class SetSectionMethod:
    """The analysis window's section direction θ*: "newton" (J⁻¹Δp, pseudo-inverse) or
    "transpose" (Jᵀe) — :data:`ikcore.analysis.lecture.SECTION_METHODS`."""

    method: str


@dataclass(frozen=True)
class SetTimeline:
    """Open a timeline: ``path`` target positions (x, y, z) of goal ``goal`` at equal time steps
    over ``duration`` seconds, solved by ``fit`` "track" (frame by frame, warm-started) or
    "spline" (control-point fit); ``max_joint_step`` (rad or m per frame, None = unbounded)
    bounds a track's joint change per frame. See :mod:`app.features.timeline`."""

    path: tuple[tuple[float, float, float], ...]
    duration: float
    goal: int = 0
    fit: str = "track"
    max_joint_step: float | None = None


@dataclass(frozen=True)
class TimelinePlay:
    """Play (True) or pause (False) the timeline; it advances by each frame's dt. ``loop``
    (None = unchanged): start again at 0 after the end, or stop there."""

    on: bool
    loop: bool | None = None


@dataclass(frozen=True)
class TimelineSeek:
    """Show the timeline at time ``t`` seconds (scrubbing; pauses playback)."""

    t: float


@dataclass(frozen=True)
class ClearTimeline:
    """Close the timeline: the pose and target from before it come back."""


@dataclass(frozen=True)
class TimelineRecord:
    """Arm (True) the recording of the next drag as a timeline (letting go opens it), or stop."""

    on: bool


TIMELINE_ACTIONS = (SetTimeline, TimelinePlay, TimelineSeek, ClearTimeline, TimelineRecord)
"""the actions :func:`app.features.timeline.apply_action` handles."""
