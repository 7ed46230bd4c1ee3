"""The one update step: apply actions to the state, call ``ikcore``, keep the result.

Errors from ``ikcore`` (a bad target, a broken solver, a bad file) never escape: they become
``state.message`` / ``state.error`` and the previous scene, pose and solver stay as they were.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from app.base import actions as A
from app.base import solving
from app.base.camera import ray_plane_intersection
from app.base.state import AppState, DragState, Snapshot
from app.features import lesson, model_edit, timeline
from ikcore import IkError


def apply(state: AppState, actions: Iterable[A.Action]) -> AppState:
    """Apply ``actions`` in order to ``state`` (in place) and return it.

    Any action that changes a target, the pose or the solver re-solves the goals from the
    current pose (a drag solves once per frame, warm-started from the previous answer).
    """
    needs_solve = False
    for act in actions:
        if not isinstance(act, _KEEPS_BRANCH_NOTE):
            state.branch_note = ""  # the arm moved some other way: the jump is history
        try:
            needs_solve |= _apply_one(state, act)
        except IkError as exc:
            state.message = f"{type(exc).__name__}: {exc}"
    if needs_solve:
        solving.solve_again(state)
    return state


_KEEPS_BRANCH_NOTE = (
    A.DragTo,
    A.EndDrag,
    A.OrbitView,
    A.PanView,
    A.ZoomView,
    A.ResetView,
    A.ToggleOrtho,
    A.Toggle,
    A.Screenshot,
    A.SelectGoal,
    A.DismissError,
    A.PollUserSolvers,
)
"""actions that leave a "branch switched" note true (they do not move the arm)."""


def _apply_one(state: AppState, act: A.Action) -> bool:
    """Apply one action; return True when the goals must be solved again."""
    cam = state.camera
    match act:
        case A.OrbitView(dx, dy):
            state.camera = cam.orbit(dx, dy)
        case A.PanView(dx, dy, h):
            state.camera = cam.pan(dx, dy, h)
        case A.ZoomView(steps):
            state.camera = cam.zoom(steps)
        case A.ResetView():
            state.camera = cam.reset()
            state.framed_for = None  # framed again (reach and targets) at the next frame
        case A.ToggleOrtho():
            state.camera = cam.with_projection(not cam.orthographic)
        case A.BeginDrag(goal, origin, direction):
            p = state.target_position(goal)
            _, _, forward = state.camera.basis()
            normal = np.array([0.0, 1.0, 0.0]) if state.model.planar else -np.asarray(forward)
            hit = ray_plane_intersection(origin, direction, p, normal)
            if hit is None:
                return False
            state.record_undo()
            state.drag = DragState(goal, p, normal, p - hit)
            state.selected_goal = goal
        case A.DragTo(origin, direction):
            d = state.drag
            if d is None:
                return False
            hit = ray_plane_intersection(origin, direction, d.plane_point, d.plane_normal)
            if hit is None:
                return False
            timeline.set_goal_position(state, d.goal, hit + d.grab_offset)
            state.revision += 1
            return True
        case A.EndDrag():
            state.drag = None
        case A.SetTarget(goal, position):
            state.record_undo()
            timeline.set_goal_position(state, goal, np.asarray(position, dtype=float))
            return True
        case A.SetTargetPose(goal, target):
            state.record_undo()
            goals = list(state.goals)
            goals[goal] = goals[goal].with_target(np.asarray(target, dtype=float))
            state.goals = tuple(goals)
            return True
        case A.SelectSolver(name):
            info = solving.solver_info(name)  # raises UnknownNameError listing the valid names
            state.record_undo()
            state.solver = name
            state.solver_params = solving.default_params(info)
            return True
        case A.SetSolverParam(name, value):
            params = dict(state.solver_params)
            params[name] = value
            solving.make_params(state.solver, params)  # validates; raises InputError
            state.record_undo()
            state.solver_params = params
            return True
        case A.SetJoint(index, value):
            q = state.q.copy()
            q[index] = float(np.clip(value, state.model.lower[index], state.model.upper[index]))
            state.record_undo()
            state.q = q
            from app.base.words import dof_label  # the panels' name for the entry (θ₁ for joint1)

            solving.pose_set(state, f"joint slider ({dof_label(state.model, index)})")
        case A.SetPose(q, source):
            arr = state.model.check_q(np.asarray(q, dtype=float))
            state.record_undo()
            state.q = arr.copy()
            solving.pose_set(state, source)
        case A.Solve():
            return True
        case A.ResetPose():
            state.record_undo()
            state.q = state.model.rest.copy()
            return True
        case A.LoadPreset() | A.OpenSceneFile():
            if state.dirty:  # the same question as quitting: save, discard or cancel
                state.open_asked = act
                return False
            return _open(state, act)
        case A.Toggle(name):
            if not hasattr(state.ui, name):
                state.message = f"unknown toggle {name!r}"
                return False
            setattr(state.ui, name, not getattr(state.ui, name))
        case A.SetUseLimits(enabled):
            state.use_limits = bool(enabled)
            return True
        case A.Undo():
            if state.undo_stack:
                state.redo_stack.append(state.snapshot())
                _restore(state, state.undo_stack.pop())
                solving.pose_set(state, "undo")
        case A.Redo():
            if state.redo_stack:
                state.undo_stack.append(state.snapshot())
                _restore(state, state.redo_stack.pop())
                solving.pose_set(state, "redo")
        case A.ExportClip(path):
            if not str(path).strip():
                state.error = "choose a file name for the clip"
                return False
            state.clip_requested = act
        case A.ExportFigure(path, size, panels, transparent):
            from app.loop.export import Figure

            if not str(path).strip():
                state.error = "choose a file name for the figure"
                return False
            state.figure_requested = Figure(str(path), size, bool(panels), bool(transparent))
        case A.Screenshot(path):
            state.screenshot_requested = path or f"ikplay-{state.scene_name}-{state.frame_count:06d}.png"
        case A.AddGoal(kind, site):
            goal = _new_goal(state, kind, site)
            state.record_undo()
            state.goals = (*state.goals, goal)
            state.selected_goal = len(state.goals) - 1
            return True
        case A.RemoveGoal(index):
            if len(state.goals) <= 1:
                state.message = "a scene keeps at least one goal"
                return False
            state.record_undo()
            state.goals = tuple(g for i, g in enumerate(state.goals) if i != index)
            state.selected_goal = min(state.selected_goal, len(state.goals) - 1)
            return True
        case A.SetGoalWeight(index, weight):
            if not (np.isfinite(weight) and weight > 0):
                state.message = "a goal's weight must be > 0"
                return False
            state.record_undo()
            state.goals = _replace_goal(state, index, weight=float(weight))
            return True
        case A.SetGoalPriority(index, priority):
            state.record_undo()
            state.goals = _replace_goal(state, index, priority=max(0, int(priority)))
            return True
        case A.SelectGoal(index):
            state.selected_goal = int(np.clip(index, 0, len(state.goals) - 1))
        case A.SetRestWeight(weight):
            if not (np.isfinite(weight) and weight >= 0):
                state.message = "the rest-pose weight must be >= 0"
                return False
            state.record_undo()
            state.rest_weight = float(weight)
            return True
        case A.SetLinkLength(body, length):
            return _edit_model(state, lambda m: model_edit.set_link_length(m, body, float(length)))
        case A.SetJointLimits(index, lower, upper):
            return _edit_model(state, lambda m: model_edit.set_joint_limits(m, index, lower, upper))
        case A.SetJointKind(body, kind):
            return _edit_model(state, lambda m: model_edit.set_joint_kind(m, body, kind))
        case A.AddLink():
            return _edit_model(state, model_edit.add_link)
        case A.RemoveLink():
            return _edit_model(state, model_edit.remove_link)
        case A.ToggleLock(index):
            name = state.model.dof_names[index]
            state.record_undo()
            state.locked = (
                tuple(n for n in state.locked if n != name) if name in state.locked else (*state.locked, name)
            )
            return True
        case A.DismissError():
            state.error = ""
        case A.SaveScene(path):
            target = path or state.scene_path
            if not target:
                state.error = "choose a file name to save to (File > Save as...)"
                return False
            from app.features.scenes import scene_from_state
            from ikcore.io.scene import save_scene

            try:
                save_scene(scene_from_state(state), target)
            except (IkError, OSError) as exc:
                state.error = f"could not save {target}:\n{exc}"
                return False
            state.scene_path = str(target)
            state.dirty = False
            state.message = f"saved {Path(target).resolve()}"
        case A.RequestQuit():
            if state.dirty:
                state.quit_asked = True
            else:
                state.quit_now = True
        case A.ConfirmQuit(save):
            if save:
                _apply_one(state, A.SaveScene())
                if state.dirty:  # saving failed or no file name: keep the window open
                    state.quit_asked = False
                    return False
            state.quit_now = True
        case A.CancelQuit():
            state.quit_asked = False
        case A.ConfirmOpen(save):
            pending, state.open_asked = state.open_asked, None
            if pending is None:
                return False
            if save:
                _apply_one(state, A.SaveScene())
                if state.dirty:  # saving failed or no file name: keep the scene
                    return False
            return _open(state, pending)  # a failed open keeps the scene, its edits and dirty
        case A.CancelOpen():
            state.open_asked = None
        case A.RestoreRecovery():
            path = state.recovery_offer
            state.recovery_offer = None
            if path:
                from app.features.scenes import load_scene_file

                try:
                    new = load_scene_file(path)
                except IkError as exc:
                    state.error = f"the autosaved scene could not be read:\n{exc}"
                    return False
                _replace_scene(state, new)
                state.dirty = True
                state.message = f"restored the autosaved scene from {Path(path).resolve()}"
                return True
        case A.DiscardRecovery():
            state.recovery_offer = None
        case A.SetRace(enabled):
            state.ui.race = bool(enabled)
            if not enabled:
                state.race = {}
                state.race_step, state.race_playing = None, False
            return enabled
        case A.RacePlay(playing):
            from app.features.race import PLAYBACK_ITERATIONS_PER_S, race_length

            state.race_playing = bool(playing) and bool(state.race)
            if state.race_playing:
                step = state.race_step if state.race_step is not None else 0
                if step >= race_length(state):
                    step = 0  # at the end: play from the start
                state.race_step = step
                state.race_clock = step / PLAYBACK_ITERATIONS_PER_S
        case A.RaceSeek(step):
            from app.features.race import PLAYBACK_ITERATIONS_PER_S

            state.race_playing = False
            state.race_step = None if step is None else max(int(step), 0)
            state.race_clock = (state.race_step or 0) / PLAYBACK_ITERATIONS_PER_S
        case A.SetStepMode(enabled):
            state.ui.step_mode = bool(enabled)
            if enabled:
                solving.restart_stepper(state)
            else:
                state.stepper = None
                return True
        case A.StepForward():
            _step(state, +1)
        case A.StepBack():
            _step(state, -1)
        case A.StepTo(index):
            if state.stepper is not None:
                state.stepper.index = int(np.clip(index, 0, len(state.stepper.history) - 1))
                solving.show_step(state)
        # -- issue 8: user solvers (app/features/user_solver.py) --------------------------------------------
        case A.LoadUserSolver(path, select):
            from app.features import user_solver

            return user_solver.load_user_solver(state, path, select=select, record=AppState.record_undo)
        case A.UnloadUserSolver(path):
            from app.features import user_solver

            user_solver.unload_solver_file(path)
            return user_solver.poll(state)
        case A.PollUserSolvers():
            from app.features import user_solver

            return user_solver.poll(state)
        # -- issue 14: lesson mode (app/features/lesson.py) ------------------------------------------------
        case (
            A.OpenLesson()
            | A.LessonGo()
            | A.LessonNext()
            | A.LessonPrev()
            | A.LessonReset()
            | A.CloseLesson()
        ):
            return lesson.apply_action(state, act)
        # -- issue 14, section (L3): the c-space section's direction, the timeline -------------------
        case A.SetSectionMethod(method):
            from ikcore.analysis.lecture import SECTION_METHODS

            if method not in SECTION_METHODS:
                state.message = f"unknown section method {method!r}; valid: {', '.join(SECTION_METHODS)}"
                return False
            state.section_method = method
        case A.SetTimeline() | A.TimelinePlay() | A.TimelineSeek() | A.ClearTimeline() | A.TimelineRecord():
            timeline.apply_action(state, act)
        case _:
            state.message = f"unknown action {act!r}"
    return False


def _edit_model(state: AppState, edit: object) -> bool:
    """Apply a model edit (a function Model -> Model): the pose carries over by DOF name and
    goals on sites that no longer exist are dropped; on a ModelError nothing changes."""
    try:
        new = edit(state.model)  # type: ignore[operator]
    except IkError as exc:
        state.message = f"model edit refused: {exc}"
        return False
    state.record_undo()
    old = state.model
    state.q = model_edit.remap_q(old, state.q, new)
    state.goals = tuple(
        g for g in state.goals if all(s is None or s in new.site_names for s in (g.site, g.other_site))
    )
    state.model = new
    state.locked = tuple(n for n in state.locked if n in new.dof_names)
    state.result = None
    state.stepper = None
    state.selected_goal = min(state.selected_goal, max(len(state.goals) - 1, 0))
    if state.goals:
        try:
            solving.solve(state, trace=False)  # does the solver still take this model?
        except IkError:  # e.g. the analytic 2-link solver after a link was added
            fallback = "dls"
            state.message = f"{state.solver} does not take the edited model; switched to {fallback}"
            state.solver = fallback
            state.solver_params = solving.default_params(solving.solver_info(fallback))
    return bool(state.goals)


def _replace_goal(state: AppState, index: int, **changes: object) -> tuple:
    goals = list(state.goals)
    goals[index] = dataclasses.replace(goals[index], **changes)
    return tuple(goals)


def _new_goal(state: AppState, kind: str, site: str | None) -> object:
    """A goal of ``kind`` whose target is where the site (or the COM) is now."""
    from ikcore import center_of_mass, forward_kinematics, site_transforms
    from ikcore import problem as P

    model = state.model
    kin = forward_kinematics(model, state.q)
    if kind == "com":
        return P.com_goal(center_of_mass(model, kin), axes="xy", name="centre of mass")
    s = model.site_index(site if site is not None else 0)  # UnknownNameError lists the sites
    T = site_transforms(model, kin, [s])[0]
    name = model.site_names[s]
    makers = {
        "position": lambda: P.position_goal(name, T[:3, 3]),
        "orientation": lambda: P.orientation_goal(name, T[:3, :3]),
        "pose": lambda: P.pose_goal(name, T),
        "foot_plant": lambda: P.foot_plant(name, T, name=f"plant({name})"),
    }
    if kind not in makers:
        from ikcore.errors import InputError

        raise InputError(f"unknown goal kind {kind!r}; valid: {', '.join([*makers, 'com'])}")
    return makers[kind]()


def _replace_scene(state: AppState, new: AppState) -> None:
    """Take over a freshly opened scene, keeping the session's UI toggles and recovery offer."""
    keep_ui, keep_offer, recording = state.ui, state.recovery_offer, state.recording
    for f in dataclasses.fields(AppState):
        setattr(state, f.name, getattr(new, f.name))
    for name in (
        "panels",
        "show_help",
        "show_solver_panel",
        "show_model_panel",
        "show_jacobian_panel",
        "fullscreen",
        "present",
    ):
        setattr(state.ui, name, getattr(keep_ui, name))
    state.recovery_offer = keep_offer
    state.recording = recording


def _open(state: AppState, act: A.LoadPreset | A.OpenSceneFile) -> bool:
    """Replace the scene by a preset or a scene file; on any problem the current one stays."""
    from app.features.scenes import open_path, open_scene

    if isinstance(act, A.LoadPreset):
        try:
            new = open_scene(act.name)
        except IkError as exc:
            state.error = f"could not open {act.name!r}: {exc}"
            return False
        _replace_scene(state, new)
        state.message = f"opened {act.name}"
        return True
    if lesson.is_lesson_file(act.path):  # a lesson file opens the lesson (issue 14)
        return lesson.apply_action(state, A.OpenLesson(str(act.path)))
    try:
        new = open_path(act.path)  # the loader of ikplay check; scene_path only for scene files
    except IkError as exc:
        state.error = f"could not open {act.path}:\n{exc}"
        return False
    _replace_scene(state, new)
    state.message = f"opened {Path(act.path).resolve()}"
    return True


def _restore(state: AppState, snap: Snapshot) -> None:
    if snap.model is not None:
        state.model = snap.model  # model edits are undone too (q below matches this model)
    state.locked, state.rest_weight = snap.locked, snap.rest_weight
    state.stepper = None
    state.q = snap.q.copy()
    state.goals = snap.goals
    state.solver = snap.solver
    state.solver_params = dict(snap.solver_params)
    state.result = None


def _step(state: AppState, direction: int) -> None:
    st = state.stepper
    if st is None:
        return
    if direction < 0:
        st.index = max(0, st.index - 1)
    elif st.index < len(st.history) - 1:
        st.index += 1
    elif not st.history[-1].done:
        st.history.append(solving.step(state, st.history[-1]))
        st.index += 1
    solving.show_step(state)


def run_motion(state: AppState, dt: float = 1 / 20, max_ticks: int = 100_000) -> int:
    """Play the open step's motion to its end without drawing (renders, handouts, tests): the
    same :func:`app.features.lesson.motion_actions` ticks the frames make, applied by :func:`apply`.
    Returns the number of ticks."""
    n = 0
    while state.lesson is not None and state.lesson.motion_running and n < max_ticks:
        apply(state, lesson.motion_actions(state, dt))
        if state.lesson.step.motion.kind == "timeline":  # the timeline plays itself, by the frame's dt
            timeline.advance(state, dt)
        n += 1
    m = state.lesson.step.motion if state.lesson is not None else None
    if m is not None and m.kind == "timeline" and n:  # a looping timeline
        apply(state, [A.TimelineSeek(m.duration)])  # wrapped to its start: show its end, paused
    return n
