"""The playground: one object holding the app state, whose :meth:`Playground.build` is the
frame callback every host calls (window, headless EGL, replays, tests).

Per frame: panels → actions, 3D-view input → actions, :func:`app.loop.update.apply`, then the draw
list from the new state. Nothing here reads a clock or a window; the host passes ``dt``.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
from imgui_bundle import imgui
from imgui_bundle.imgui import internal as imgui_internal

from app.base import actions as A
from app.base import solving
from app.base.events import MouseButton
from app.base.palette import palette_for
from app.base.state import AppState
from app.features import lesson, race, timeline, user_solver
from app.features.scenes import load_preset
from app.loop import update
from app.loop.clip import ClipRecorder
from app.loop.frame_runner import FrameInput, FrameOutput
from app.loop.input import PointerState, view_actions
from app.render.draw_list import SceneDrawList
from app.ui import (
    analysis_lecture,
    analysis_panel,
    analysis_widgets,
    bars,
    common,
    formula_panel,
    gizmo,
    lesson_panel,
    menus,
    model_panel,
    solver_panel,
    timeline_panel,
)
from app.ui import gallery as gallery_ui
from app.ui.common import Scratch
from app.view import framing, overlays
from app.view.scene_view import build_draw_list
from ikcore import IkError

MENU_H = 22.0
STATUS_H = 26.0
ANALYSIS_H = 300.0
TOOLBAR_H = 40.0
"""presentation mode's toolbar (at UI scale 1; it is drawn at the presentation scale)."""
PRESENT_SCALE_AT_1080P = 1.875
"""presentation mode's UI scale at a 1080-pixel-high frame: 16 px text x 1.875 = 30 px."""
ANALYSIS_FRACTION = 0.45
"""the analysis window's height: ANALYSIS_H pixels, at most this fraction of the frame.
Pixel sizes here (and ``app.ui.common.PANEL_W``, capped by :func:`app.ui.common.panel_width`) are at UI scale 1; the layout multiplies them by
``FrameInput.ui_scale`` (HiDPI, see :mod:`app.loop.frame_runner`)."""
SOLUTIONS_EVERY = 3
"""while a timeline plays, every how many frames the solution set (ghosts, list) is recomputed
(a drag waits until the target holds still: see :meth:`app.view.overlays.OverlayCache.solution_set`)."""
LIVE_DRAG_TIME_BUDGET = 0.010
"""seconds a live window's solve may take in each frame of a drag (the frame is 16.7 ms; the
humanoid's prioritized solve needs 15-35 ms to converge a frame's move on this 2-core machine,
the gallery's Talos ran into the 0.1 s drag budget). A solve cut short (TIME_BUDGET; the hard
goals still held: every iterate of the prioritized solver is projected back onto them) goes on
from its answer in the next frame, also while the pointer holds still, and a drag that ends cut
short is finished with the full interactive budget. A solve whose set-up alone used the budget
(no iteration: a loaded machine) is redone at once with :data:`app.base.state.DRAG_TIME_BUDGET`, so
a drag always makes progress. Headless hosts keep ``DRAG_TIME_BUDGET`` (renders and tests stay
reproducible)."""
AUTOSAVE_SECONDS = 3.0
"""seconds of (host-reported) time after an edit before the recovery file is written."""


class Playground:
    """App state + the per-frame callback.

    Args:
        state: the starting state (default: the lecture's 2-link arm preset).
        live: True in an interactive window (shows timings; they are not deterministic, so
            headless renders and screenshot tests leave them out).
    """

    def __init__(
        self, state: AppState | None = None, *, live: bool = False, recovery_path: str | Path | None = None
    ) -> None:
        self.state = state if state is not None else load_preset("two_link")
        self.pointer = PointerState()
        self.scratch = Scratch()
        self.overlays = (
            overlays.OverlayCache(
                time_budget=overlays.SOLUTION_BUDGET_S,
                verify_budget=overlays.VERIFY_BUDGET_S,
                sampling_budget=overlays.SAMPLING_BUDGET_S,
                drag_verify_budget=overlays.DRAG_VERIFY_BUDGET_S,
            )
            if live
            else overlays.OverlayCache()
        )
        self.cspace = analysis_widgets.CSpaceView(
            budget=analysis_widgets.CSPACE_BUDGET_S if live else analysis_widgets.HEADLESS_CSPACE_BUDGET_S
        )
        self.trails = race.TrailCache()
        self.timeline_view = timeline_panel.TimelineView()
        self.live = live
        self.recovery_path = Path(recovery_path) if recovery_path is not None else None
        """where the working scene is autosaved (None = no autosave, e.g. headless renders)."""
        self._autosaved_revision = self.state.revision
        self._since_edit = 0.0
        if self.recovery_path is not None and self.recovery_path.is_file():
            self.state.recovery_offer = str(self.recovery_path)
        self.figure = False
        """drawing a figure (:mod:`app.loop.export`): the 3D view without the gizmo, help or popups."""
        self.offscreen = False
        """drawing a frame the user does not see (a figure, a clip): it is not recorded."""
        self.clip = ClipRecorder()
        """the frames of the last motion, for File › Export clip (:mod:`app.loop.clip`)."""
        self.ghost_labels: list[tuple[str, float, float]] = []
        self.ghost_legend: list[str] = []
        """the rows of the ghost legend drawn last frame (see :meth:`_ghost_legend`)."""
        """the ghost labels written last frame (text, x, y in pixels), for tests and scripts."""
        self.formulas_shown: list = []
        """the :class:`app.features.formulas.Formula` objects the formula panel drew last frame."""
        self.lecture_labels: list[tuple[str, float, float]] = []
        """the lecture overlays' labels written last frame (text, x, y in pixels)."""
        self.pending: list[A.Action] = []
        """actions queued by code (tests, CLI, replays); applied at the start of the next frame."""
        if self.state.result is None and self.state.pose_check is None:  # (a pose shown as set stays)
            solving.solve_now(self.state)

    def dispatch(self, *acts: A.Action) -> None:
        """Queue actions for the next frame."""
        self.pending.extend(acts)

    def build(self, frame: FrameInput) -> FrameOutput:
        """The frame callback (see :mod:`app.loop.frame_runner`).

        A bug in a panel or in an update step must not take the user's scene with it: the
        exception is shown in the error popup, ImGui's window stack is recovered, and the
        frame still draws the (unchanged) scene.
        """
        state = self.state
        recovery = imgui_internal.ErrorRecoveryState()
        imgui_internal.error_recovery_store_state(recovery)
        try:
            self._frame(frame)
        except Exception as exc:  # the app keeps running; the error is shown
            io = imgui.get_io()
            asserts, io.config_error_recovery_enable_assert = io.config_error_recovery_enable_assert, False
            try:
                imgui_internal.error_recovery_try_to_recover_state(recovery)
            finally:
                io.config_error_recovery_enable_assert = asserts
            state.error = f"internal error, the scene is kept: {type(exc).__name__}: {exc}"
            self.pointer = PointerState()
            state.drag = None
        rect = self.view_rect(frame.width, frame.height, frame.ui_scale)
        self._frame_camera(frame, self._framing_rect(rect, frame.ui_scale))
        pal = palette_for(state.ui.present)
        # presentation mode: text of about 30 px at 1080p (16 px x 1.875), 20 px at 720p
        least = max(1.25, PRESENT_SCALE_AT_1080P * frame.height / 1080.0) if state.ui.present else 0.0
        return FrameOutput(self._draw_list(rect), state.camera, theme=pal.ui_theme, min_ui_scale=least)

    def _framing_rect(
        self, rect: tuple[int, int, int, int] | None, scale: float
    ) -> tuple[int, int, int, int] | None:
        """The part of the 3D view the figure is framed into: the view less the windows that
        float over it — the formula panel's column at its left and the timeline window at its
        bottom (a lesson step that opens them must not draw the figure under them)."""
        ui = self.state.ui
        if rect is None or not (ui.show_formulas or ui.show_timeline):
            return rect
        x, y, w, h = rect
        if ui.show_timeline:  # the same height the timeline window is given below
            h = max(int(h - min(timeline_panel.window_height(self.state, scale), 0.6 * h)), 1)
        if ui.show_formulas:
            fx, _, fw, _ = formula_panel.formula_panel_rect(rect, float(w), float(h), scale)
            cut = int(fx + fw + 8 * scale - x)
            x, w = x + cut, max(w - cut, 1)
        return (x, y, w, h)

    def _frame_camera(self, frame: FrameInput, rect: tuple[int, int, int, int] | None) -> None:
        """Frame the camera (see :mod:`app.view.framing`) when the 3D view's region changed (start,
        resize, UI scale, panels) or the state asks for it (a new scene, Reset view)."""
        state = self.state
        key = (frame.width, frame.height, rect)
        if state.framed_for == key:
            return
        try:
            state.camera = framing.frame_camera(state, (frame.width, frame.height), rect, frame.ui_scale)
        except (IkError, ValueError) as exc:  # an unframeable scene keeps its camera
            state.message = f"could not frame the view: {exc}"
        state.framed_for = key

    def _layout(self, w: float, h: float, scale: float) -> tuple[float, float, float, float]:
        """(side panel width, top of the 3D view, height of the status bar, height of the
        analysis window) in pixels. Presentation mode has no side panels: a toolbar under the
        menu bar instead."""
        ui = self.state.ui
        panel_w = 0.0 if ui.present else common.panel_width(w, scale)
        top = (MENU_H + (TOOLBAR_H if ui.present else 0.0)) * scale
        analysis_h = min(ANALYSIS_H * scale, ANALYSIS_FRACTION * h) if analysis_panel.window_open(ui) else 0.0
        return panel_w, top, STATUS_H * scale, analysis_h

    def _left_w(self, w: float, panel_w: float) -> float:
        """Width of the left column: the side panel, or in presentation mode the lesson panel
        (when a lesson is open; else nothing)."""
        if self.state.ui.present and self.state.lesson is not None:
            return lesson_panel.PRESENT_FRACTION * w
        return panel_w

    def view_rect(self, w: int, h: int, scale: float = 1.0) -> tuple[int, int, int, int] | None:
        """Where the 3D view shows (between the docked panels, above the analysis window)."""
        if not self.state.ui.panels:
            return None
        panel_w, top, status_h, analysis_h = self._layout(w, h, scale)
        bottom = h - status_h - analysis_h
        left = self._left_w(w, panel_w)
        return (int(left), int(top), int(w - left - panel_w), int(bottom - top))

    def _draw_list(self, view_rect: tuple[int, int, int, int] | None = None) -> SceneDrawList:
        """The 3D view: the arm, ghosts (raced solvers, or every other solution), overlays."""
        state = self.state
        ws = ellipse = None
        try:
            if state.ui.show_workspace:
                ws = self.overlays.workspace(state)
            if state.ui.show_jacobian_panel:
                ellipse = overlays.ellipse_lines(state)
        except IkError as exc:
            state.message = str(exc)
        ghosts = self._ghosts()
        self.pointer.ghosts = [g.q for g in ghosts]
        trails = None
        if state.race:
            trails = [
                (points, race.race_colour(n, palette_for(state.ui.present)), state.race_step)
                for n, points in self.trails.trails(state).items()
            ]
        if state.timeline is not None or state.ui.show_section:  # issue 14: paths over time / along c
            pal = palette_for(state.ui.present)
            trails = (trails or []) + timeline.trails(state, pal.target[:3], pal.site[:3])
            trails += analysis_lecture.section_trails(
                state, self.cspace, analysis_widgets.SECTION_RGB, pal.ellipsoid[:3]
            )
        return build_draw_list(
            state, ghosts=ghosts, workspace=ws, extra_lines=ellipse, view_rect=view_rect, trails=trails
        )

    def _ghosts(self) -> list[overlays.Ghost]:
        """What the 3D view draws as ghosts: the raced solvers' answers, or every other solution
        of the scene's goals (those outside the joint limits flagged)."""
        state = self.state
        if state.race:
            # every raced solver in its colour: its pose at the playback iteration (all of them,
            # the selected one too) or its answer (the others; the arm shows the selected one's)
            return [
                overlays.Ghost(
                    race.race_pose(r, state.race_step),
                    rgb=race.race_colour(name, palette_for(state.ui.present)),
                )
                for name, r in state.race.items()
                if state.race_step is not None or name != state.solver
            ]
        if state.ui.show_solutions and not self.overlays.stale:  # (stale: found for an earlier target)
            return overlays.ghost_poses(self.overlays.solutions, state.q)
        return []

    def _ghost_labels(self, ghosts: list[overlays.Ghost], w: float, h: float) -> None:
        """Write "solution k: violates limits" next to each ghost outside the joint limits (on
        the ImGui background layer: over the 3D view, under the panels)."""
        from ikcore import forward_kinematics, site_positions

        state = self.state
        bad = [g for g in ghosts if not g.limits_ok]
        self.ghost_labels = []
        if not bad or not state.goals:
            return
        site = state.model.site_index(state.goals[0].site or 0)
        dl = imgui.get_background_draw_list()
        for g in bad:
            tip = site_positions(state.model, forward_kinematics(state.model, g.q), [site])[0]
            px, _ = state.camera.project(tip, int(w), int(h))
            x, y = float(px[0, 0]) + 8.0, float(px[0, 1]) - 8.0
            dl.add_text(imgui.ImVec2(x, y), imgui.get_color_u32(imgui.ImVec4(1.0, 0.45, 0.4, 1.0)), g.label)
            self.ghost_labels.append((g.label, x, y))

    def _lecture_labels(self, w: float, h: float, view_rect: tuple[int, int, int, int] | None = None) -> None:
        """The lecture overlays' text (θᵢ at the arcs, lᵢ, e, ∂p/∂θᵢ) at their 3D points, on the
        ImGui background layer (see :func:`app.view.scene_view.lecture_overlay`), placed greedily so no two
        overlap: a label that would overlap one already written moves to the nearest free line
        below or above it. Notes (the arrows' scale) go to the 3D view's bottom-right corner."""
        from app.view.scene_view import lecture_overlay

        self.lecture_labels = []
        ov = lecture_overlay(self.state)
        if ov is None:
            return
        dl = imgui.get_background_draw_list()
        placed: list[tuple[float, float, float, float]] = []
        if ov.labels:
            pts = np.array([p for _, p, _ in ov.labels], dtype=float)
            px, _ = self.state.camera.project(pts, int(w), int(h))
            for (text, _, rgba), (x, y) in zip(ov.labels, px[:, :2], strict=True):
                size = imgui.calc_text_size(text)
                x0, y0 = float(x) + 6.0, float(y) - 0.5 * size.y
                step = size.y + 2.0
                # beside its point if free, else the nearest free line above or below (a crowd of
                # labels, e.g. a 7-joint arm's, ends up as a column beside it)
                for k in (
                    *(j * sg for j in range(13) for sg in ((1,) if j == 0 else (1, -1))),
                    *range(13, 200),
                ):
                    yy = y0 + k * step
                    box = (x0, yy, x0 + size.x, yy + size.y)
                    if not any(
                        box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed
                    ):
                        break
                placed.append(box)
                dl.add_text(imgui.ImVec2(box[0], box[1]), imgui.get_color_u32(imgui.ImVec4(*rgba)), text)
                self.lecture_labels.append((text, box[0], box[1]))
        vx, vy, vw, vh = view_rect or (0, 0, int(w), int(h))
        line = imgui.get_text_line_height_with_spacing()
        for k, (text, rgba) in enumerate(reversed(ov.legend)):
            size = imgui.calc_text_size(text)
            x, y = vx + vw - size.x - 10.0, vy + vh - 10.0 - (k + 1) * line
            dl.add_text(imgui.ImVec2(x, y), imgui.get_color_u32(imgui.ImVec4(*rgba)), text)
            self.lecture_labels.append((text, x, y))

    def _ghost_legend(self, ghosts: list[overlays.Ghost], w: int, h: int, scale: float) -> None:
        """What the ghosts' colours mean, in the 3D view's bottom-left corner (when solutions
        are shown as ghosts; in a race the race table is the legend)."""
        state = self.state
        self.ghost_legend = []
        if state.race or not ghosts or self.figure:
            return
        pal = palette_for(state.ui.present)
        rows = [("current pose", pal.link[:3]), ("other solutions", pal.ghosts[0])]
        if any(not g.limits_ok for g in ghosts):
            rows.append(("violates the joint limits (dashed)", pal.ghost_limits))
        rect = self.view_rect(w, h, scale) or (0, 0, w, h)
        line = imgui.get_text_line_height_with_spacing()
        x, y = rect[0] + 10 * scale, rect[1] + rect[3] - 10 * scale - line * len(rows)
        dl = imgui.get_background_draw_list()
        text = imgui.get_color_u32(imgui.get_style().color_(imgui.Col_.text))
        box = imgui.get_text_line_height() * 0.8
        for k, (label, rgb) in enumerate(rows):
            top = y + k * line
            dl.add_rect_filled(
                imgui.ImVec2(x, top + 0.1 * box),
                imgui.ImVec2(x + box, top + 1.1 * box),
                imgui.get_color_u32(imgui.ImVec4(*rgb, 1.0)),
            )
            dl.add_text(imgui.ImVec2(x + 1.5 * box, top), text, label)
            self.ghost_legend.append(label)

    def _frame(self, frame: FrameInput) -> None:
        state = self.state
        w, h = float(frame.width), float(frame.height)
        s = frame.ui_scale
        panel_w, top, status_h, ah = self._layout(w, h, s)
        acts: list[A.Action] = list(self.pending)
        self.pending.clear()
        if user_solver.loaded_files():  # reload edited solver files (an mtime check per file)
            acts.append(A.PollUserSolvers())
        if state.ui.panels:
            acts += menus.main_menu(state, self.scratch)
            body_h = h - top - status_h
            left_w = self._left_w(w, panel_w)
            if state.ui.present:
                acts += bars.toolbar(state, MENU_H * s, w, top - MENU_H * s)
                if state.lesson is not None:  # readable from the back of the room: full height
                    acts += lesson_panel.lesson_panel(state, 0.0, top, left_w, body_h)
            else:
                model_top = top
                if state.lesson is not None:  # the lesson over the model panel, in the left column
                    lesson_h = lesson_panel.PANEL_FRACTION * body_h
                    acts += lesson_panel.lesson_panel(state, 0.0, top, panel_w, lesson_h)
                    model_top = top + lesson_h
                acts += model_panel.model_panel(state, 0.0, model_top, panel_w, top + body_h - model_top)
                acts += solver_panel.solver_panel(state, w - panel_w, top, panel_w, body_h)
            bars.status_bar(state, w, h, self.live)
        else:
            left_w = panel_w
        if state.ui.panels and analysis_panel.window_open(state.ui):
            acts += analysis_panel.analysis_window(
                state,
                self.overlays.solutions,
                self.cspace,
                left_w,
                h - status_h - ah,
                w - left_w - panel_w,
                ah,
                stale=self.overlays.stale,
            )
        if state.ui.panels and state.ui.show_timeline:  # issue 14: at the bottom of the 3D view
            vx, vy, vw, vh = self.view_rect(frame.width, frame.height, s) or (
                0,
                0,
                frame.width,
                frame.height,
            )
            th = min(timeline_panel.window_height(state, s), 0.6 * vh)
            acts += timeline_panel.timeline_window(state, self.timeline_view, vx, vy + vh - th, vw, th)
        if state.ui.panels and state.ui.show_big_plot:
            vx, vy, vw, vh = self.view_rect(frame.width, frame.height, s) or (
                0,
                0,
                frame.width,
                frame.height,
            )
            acts += solver_panel.big_plot_window(state, vx, vy, vw, vh)
        if not self.figure:
            acts += bars.help_overlay(state, w, h)
            acts += menus.file_popups(state, self.scratch, self.clip.seconds)
            acts += gallery_ui.robots_window(self.scratch)
            acts += menus.error_popup(state)
            acts += gizmo.target_gizmo(state, frame.width, frame.height)
        view_events = frame.view_events
        if gizmo.gizmo_has_mouse() and self.pointer.mode is None:
            view_events = tuple(e for e in view_events if not isinstance(e, MouseButton))
        acts += view_actions(state, self.pointer, view_events, frame.width, frame.height, scale=s)
        q_before = state.q.copy()
        model_before = state.model
        drag_before, result_before = state.drag, state.result
        if self.live:  # per frame: a scene switch brings the state's default back
            state.drag_time_budget = LIVE_DRAG_TIME_BUDGET
        update.apply(state, acts)
        self._finish_cut_short_solve(drag_before, result_before)
        if drag_before is not None and state.drag is None:  # the drag ended: racers cut short go on
            solving.finish_race(state)
        if state.lesson is not None:  # the step's scripted motion, by this frame's dt
            update.apply(state, lesson.motion_actions(state, frame.dt))
            if state.lesson is not None and state.lesson.tab_request:
                self.cspace.select_tab, state.lesson.tab_request = state.lesson.tab_request, None
        wants_solutions = state.ui.show_solutions or state.ui.show_jacobian_panel or state.ui.keep_branch
        # while a drag moves the target, the multi-start search waits until it holds still or is
        # let go (OverlayCache.solution_set: the set it keeps meanwhile is stale, so no ghosts are
        # drawn from it); keep-branch needs it every frame. A timeline playing runs the search
        # every SOLUTIONS_EVERY-th frame only (its ghosts lag a frame or two).
        throttled = (
            timeline.playing(state)
            and state.drag is None
            and state.frame_count % SOLUTIONS_EVERY
            # stale solutions of another model (a lesson step that opens with a drag) are redone
            and getattr(getattr(self.overlays.solutions, "problem", None), "model", None) is state.model
        )
        if wants_solutions:
            wait = state.drag is not None and not state.ui.keep_branch
            sols = (
                self.overlays.solutions
                if throttled
                else self.overlays.solution_set(state, wait_while_moving=wait)
            )
            if state.drag is not None and state.model is model_before and not state.ui.step_mode:
                self._check_branch(q_before, sols)
        race.advance(state, frame.dt)
        timeline.advance(state, frame.dt)
        if not self.offscreen:
            self.clip.record(state, frame.dt)
        ghosts = self._ghosts()  # after the update step: what this frame draws
        self._ghost_labels(ghosts, w, h)
        # lesson mode (formulas helper): the formula panel and the overlays' labels, after the
        # update step so their numbers are this frame's pose
        self._lecture_labels(w, h, self.view_rect(frame.width, frame.height, s))
        if state.ui.panels and not self.figure:
            close, self.formulas_shown = formula_panel.formula_panel(
                state, self.view_rect(frame.width, frame.height, s), w, h
            )
            self.pending.extend(close)
        else:
            self.formulas_shown = []
        self._ghost_legend(ghosts, frame.width, frame.height, frame.ui_scale)
        state.frame_count += 1
        if self.live:
            state.frame_ms = 0.9 * state.frame_ms + 0.1 * frame.dt * 1e3 if state.frame_ms else frame.dt * 1e3
        self._autosave(frame.dt)

    def _finish_cut_short_solve(self, drag_before: object, result_before: object) -> None:
        """A drag's solve that ran out of its per-frame budget goes on (warm-started from its
        answer) in a frame without a move of the target, and once more with the full interactive
        budget when the drag ends: the arm catches up with a target held still or let go. One
        that ran out before its first iteration is redone at once with the drag budget."""
        from app.base.state import DRAG_TIME_BUDGET
        from ikcore.problem import Status

        state = self.state
        res = state.result
        if res is None or res.status is not Status.TIME_BUDGET or state.ui.step_mode:
            return
        released = drag_before is not None and state.drag is None
        if state.drag is not None and res is not result_before and res.iterations == 0:
            state.drag_time_budget = DRAG_TIME_BUDGET  # no progress in the frame's budget
            solving.solve_now(state)
        elif released or (state.drag is not None and res is result_before):
            solving.solve_now(state)

    def _check_branch(self, q_prev: np.ndarray, sols: object) -> None:
        """While dragging: warn when the solve jumped to another solution branch; with "keep
        branch" on, go to the solution nearest the previous pose instead."""
        from ikcore import analysis as an

        state = self.state
        jump = an.detect_branch_jump(q_prev, state.q, state.model, use_limits=state.use_limits)
        if not jump.jumped:
            return
        if state.ui.keep_branch and sols is not None and sols.count:  # type: ignore[attr-defined]
            Q = np.array([s.q for s in sols.solutions if s.converged])  # type: ignore[attr-defined]
            if len(Q):
                state.q = Q[an.nearest_solution(Q, q_prev, state.model, use_limits=state.use_limits)].copy()
                state.branch_note = f"kept the branch ({jump.message})"
                return
        state.branch_note = f"branch switched: {jump.message}"

    def _autosave(self, dt: float) -> None:
        """Write the working scene to the recovery file a few seconds after an edit (atomic);
        remove it on a clean quit. Failures go to the status line, never stop the app."""
        if self.recovery_path is None:
            return
        state = self.state
        if state.quit_now:
            with contextlib.suppress(OSError):
                self.recovery_path.unlink(missing_ok=True)
            return
        if state.revision == self._autosaved_revision or state.recovery_offer:
            self._since_edit = 0.0
            return
        self._since_edit += dt
        if self._since_edit < AUTOSAVE_SECONDS:
            return
        from app.features.scenes import scene_from_state
        from ikcore import IkError
        from ikcore.io.scene import save_scene

        try:
            self.recovery_path.parent.mkdir(parents=True, exist_ok=True)
            save_scene(scene_from_state(state), self.recovery_path)
        except (IkError, OSError) as exc:
            state.message = f"autosave failed: {exc}"
        self._autosaved_revision = state.revision
        self._since_edit = 0.0

    def end_effector(self) -> np.ndarray:
        """World position of the first goal's site (for tests and scripts)."""
        from ikcore import forward_kinematics, site_positions

        site = self.state.model.site_index(self.state.goals[0].site or 0)
        return site_positions(self.state.model, forward_kinematics(self.state.model, self.state.q), [site])[0]
