"""Lesson mode: open a lesson, apply its steps, page through them, play their scripted motions.

The file format and its validation are :mod:`app.features.lesson_format` (re-exported here). Applying a
step (:func:`step_state`) is a pure function of the lesson, the step index and the user's own
view toggles (panels, presentation mode, help): the same step always gives the same state, so
"reset step" restores it exactly and a handout's pictures are reproducible. Inside a step
everything stays free (drag, orbit, change the solver); moving to another step drops those
edits. The navigation actions (:mod:`app.base.actions` ``OpenLesson``, ``LessonNext``, ...) reach
:func:`apply_action` through :func:`app.loop.update.apply`; the playground calls
:func:`motion_actions` once per frame with the frame's ``dt``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.features.lesson_format import *  # noqa: F403 (the format's names are lesson mode's names)
from app.features.lesson_format import _USER_TOGGLES, Lesson, Motion, Step, load_lesson
from ikcore.errors import IkError

# =====================================================================================================
# applying a step, navigation, scripted motions
# =====================================================================================================


@dataclass
class LessonState:
    """What :attr:`app.base.state.AppState.lesson` holds while a lesson is open."""

    lesson: Lesson
    index: int = 0
    clock: float = 0.0
    """seconds of frame time (the frames' ``dt``) since the step opened: drives its motion."""
    ticks: int = 0
    """motion ticks done (an "iterate" motion: iterations stepped so far)."""
    tab_request: str | None = None
    """an analysis tab the playground brings to the front at the next frame (then None)."""
    sweep_from: float | None = None
    """a sweep's start value (its joint's value when the step opened, unless the step gives it)."""

    @property
    def step(self) -> Step:
        return self.lesson.steps[self.index]

    @property
    def motion_running(self) -> bool:
        m = self.step.motion
        return m is not None and self.clock < m.duration


TIMELINE_RATE = 30
"""samples per second of a timeline motion's target path (its polyline, at equal time steps)."""


def step_state(lesson: Lesson, index: int, keep_ui: Any = None) -> Any:
    """A fresh :class:`~app.base.state.AppState` set up as step ``index`` says — a pure function of
    the lesson, the index and the user's own toggles in ``keep_ui`` (panels, presentation mode,
    fullscreen, help; default off), so opening or resetting a step gives the same state every
    time. The motion is not run yet (the frames run it); the goals are solved unless the step
    says ``"solve": false``."""
    from app.base import actions as A
    from app.base import solving
    from app.features import timeline
    from app.features.scenes import state_from_scene

    step = lesson.steps[index]
    state = state_from_scene(step.scene)
    if keep_ui is not None:
        for name in _USER_TOGGLES:
            setattr(state.ui, name, getattr(keep_ui, name))
    if step.solver is not None:
        state.solver = step.solver
        state.solver_params = {
            **solving.default_params(solving.solver_info(step.solver)),
            **step.solver_params,
        }
    if step.goals is not None:
        state.goals = tuple(state.goals[i] for i in step.goals)
        state.selected_goal = 0
    for k, t in enumerate(step.targets):
        if t is not None:
            timeline.set_goal_position(state, k, np.asarray(t, dtype=float))
    if step.q is not None:
        state.q = state.model.clip_to_limits(np.asarray(step.q, dtype=float))
    if step.use_limits is not None:
        state.use_limits = step.use_limits
    if step.rest_weight is not None:
        state.rest_weight = step.rest_weight
    state.camera = _step_camera(step, state)
    state.ui.show_formulas = bool(step.formulas)  # a step's formulas are on screen unless it says not
    for name, on in step.view.items():
        if name not in ("step_mode", "race"):
            setattr(state.ui, name, on)
    if step.tab is not None:
        state.ui.show_jacobian_panel = True
    state.formulas = tuple(step.formulas)
    state.lesson = LessonState(lesson, index, tab_request=step.tab)
    # below: what the update step (app.loop.update) does for SetStepMode(True), SetRace(True),
    # SetTimeline and TimelinePlay(True), called directly (features do not call the update step)
    if step.view.get("step_mode"):
        state.ui.step_mode = True
        solving.restart_stepper(state)
    elif step.solve:
        solving.solve_now(state)
    else:
        solving.pose_set(state, f"lesson step {step.id}")
    if step.view.get("race"):
        state.ui.race = True
        solving.solve_again(state)
    m = step.motion
    if m is not None and m.kind == "timeline":
        set_timeline = getattr(A, "SetTimeline", None)
        if set_timeline is None:
            state.message = "the timeline is not in this build: the step's motion does not run"
        else:
            n = max(len(m.path), round(m.duration * TIMELINE_RATE) + 1)  # frames at equal time steps
            path = tuple(_along(m.path, i / (n - 1)) for i in range(n))
            for act in (set_timeline(path, m.duration, goal=m.goal, fit=m.fit), A.TimelinePlay(True)):
                try:
                    timeline.apply_action(state, act)
                except IkError as exc:
                    state.message = f"{type(exc).__name__}: {exc}"
    state.undo_stack.clear()
    state.redo_stack.clear()
    state.dirty = False
    said = state.message  # a scene warning or a solver's trouble stays on the status line
    state.message = f"lesson: step {index + 1} of {len(lesson.steps)}: {step.title}" + (
        f" — {said}" if said else ""
    )
    return state


def _step_camera(step: Step, state: Any) -> Any:
    from app.base.camera import view_camera
    from app.features.scenes import camera_from_dict

    cam = state.camera
    extra = {k: v for k, v in step.camera.items() if k != "view"}
    if extra:
        base = {**dict(state.scene.camera), **extra} if state.scene is not None else extra
        cam = camera_from_dict(base, state.model, state.q)
    if "view" in step.camera:
        cam = view_camera(cam, step.camera["view"]).set_home()
    return cam


def open_step(state: Any, lesson: Lesson, index: int) -> None:
    """Replace ``state`` (in place) by step ``index`` of ``lesson`` (see :func:`step_state`);
    the edits made inside the previous step are dropped (they were never the user's document)."""
    index = max(0, min(int(index), len(lesson.steps) - 1))
    new = step_state(lesson, index, state.ui)
    keep = state.recording, state.recovery_offer, state.frame_count
    for f in dataclasses.fields(new):
        setattr(state, f.name, getattr(new, f.name))
    state.recording, state.recovery_offer, state.frame_count = keep
    state.framed_for = None  # framed again for the window at the next frame


def apply_action(state: Any, act: Any) -> bool:
    """The update step's lesson branch (:mod:`app.loop.update`): open / move / reset / close.
    Returns False (a step opens solved; nothing more to solve)."""
    from app.base import actions as A

    ls: LessonState | None = state.lesson
    if isinstance(act, A.OpenLesson):
        try:
            lesson = load_lesson(act.name)
            index = lesson.index_of(act.step)
        except IkError as exc:
            state.error = f"could not open the lesson {act.name!r}:\n{exc}"
            return False
        open_step(state, lesson, index)
        return False
    if ls is None:
        state.message = "no lesson is open (File › Lessons)"
        return False
    if isinstance(act, A.LessonGo):
        open_step(state, ls.lesson, act.index)
    elif isinstance(act, A.LessonNext):
        if ls.index + 1 < len(ls.lesson.steps):
            open_step(state, ls.lesson, ls.index + 1)
        else:
            state.message = "lesson: this is the last step"
    elif isinstance(act, A.LessonPrev):
        if ls.index > 0:
            open_step(state, ls.lesson, ls.index - 1)
        else:
            state.message = "lesson: this is the first step"
    elif isinstance(act, A.LessonReset):
        open_step(state, ls.lesson, ls.index)
    elif isinstance(act, A.CloseLesson):
        state.lesson = None
        state.formulas = ()
        state.message = "lesson closed: the scene stays as it is"
    return False


def motion_actions(state: Any, dt: float) -> list:
    """This frame's actions of the open step's scripted motion, advancing its clock by ``dt``
    (the frame's own time step; no clock is read). Empty when there is no motion running."""
    from app.base import actions as A

    ls: LessonState | None = state.lesson
    if ls is None or not ls.motion_running:
        return []
    m = ls.step.motion
    assert m is not None
    ls.clock = min(ls.clock + max(float(dt), 0.0), m.duration)
    if m.duration - ls.clock < 1e-9 * m.duration:  # k steps of duration/k end it (no rounding tick)
        ls.clock = m.duration
    s = ls.clock / m.duration
    if m.kind == "drag":
        return _drag_tick(state, m, s)
    if m.kind == "sweep":
        if ls.sweep_from is None:
            ls.sweep_from = float(state.q[m.joint]) if m.start is None else m.start
        ls.ticks += 1
        a = ls.sweep_from
        return [A.SetJoint(m.joint, a + (m.end - a) * s)]
    if m.kind == "iterate":
        due = min(m.count, math.floor(s * m.count + 1e-9))
        out = [A.StepForward()] * (due - ls.ticks)
        ls.ticks = due
        return out
    return []  # the timeline plays itself (app.features.timeline)


def _drag_tick(state: Any, m: Motion, s: float) -> list:
    """A scripted drag is a real drag (the drag's time budget and warm start, the branch check,
    one undo entry): the target is grabbed at the first tick and dragged by a ray that meets
    the drag plane exactly at the path's point; released at the end."""
    from app.base import actions as A
    from app.base.state import DragState

    if m.goal >= len(state.goals):
        return []
    point = np.asarray(_along(m.path, s))
    normal = np.array([0.0, 1.0, 0.0])
    if state.drag is None or state.drag.goal != m.goal:
        state.record_undo()
        state.drag = DragState(m.goal, point, normal, np.zeros(3))
    state.drag.plane_point, state.drag.plane_normal = point, normal  # the ray's hit is the point
    out: list = [A.DragTo(tuple(point + normal), tuple(-normal))]
    if s >= 1.0:
        out.append(A.EndDrag())
    return out


def _along(path: tuple[tuple[float, float, float], ...], s: float) -> tuple[float, float, float]:
    """The point at fraction ``s`` ∈ [0, 1] of a polyline, equal time per segment."""
    n = len(path) - 1
    x = min(max(s, 0.0), 1.0) * n
    k = min(int(x), n - 1)
    a, b = np.asarray(path[k]), np.asarray(path[k + 1])
    return tuple(float(v) for v in a + (b - a) * (x - k))  # type: ignore[return-value]
