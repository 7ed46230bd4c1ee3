"""The timeline window (View › Timeline, ``ui.show_timeline``): play / pause, the scrubber, the
fit (track or spline), the per-frame error and the largest joint step, and a plot of both over
time with the current time marked. The trajectory itself is :mod:`app.features.timeline`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui, implot

from app.base import actions as A
from app.base.state import AppState
from app.features import timeline
from app.ui.common import fixed_window
from app.ui.scale import px
from ikcore import IkError

TIMELINE_H = 250.0
"""the window's height at UI scale 1 (it sits at the bottom of the 3D view)."""
EMPTY_H = 110.0
"""its height while no trajectory is open (the demo buttons only)."""


def window_height(state: AppState, scale: float) -> float:
    """The window's height in pixels at UI scale ``scale``."""
    return (EMPTY_H if timeline.current(state) is None else TIMELINE_H) * scale


DEMO_SECONDS = 4.0
"""duration of the demo loop offered when no trajectory is open."""


@dataclass
class TimelineView:
    """What the window remembers between frames (owned by the Playground)."""

    hit_boxes: dict = field(default_factory=dict)
    """screen rectangles (x0, y0, x1, y1) of the buttons drawn last frame ("play", "demo track"...),
    so scripted sessions and tests can click them like a person would."""


def _remember(view: TimelineView, name: str) -> None:
    a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    view.hit_boxes[name] = (a.x, a.y, b.x, b.y)


def _demo(state: AppState, fit: str) -> A.Action | None:
    goal = next((i for i in [state.selected_goal, *range(len(state.goals))] if _movable(state, i)), None)
    if goal is None:
        return None
    path = timeline.demo_path(state, goal)
    return A.SetTimeline(tuple(tuple(float(v) for v in p) for p in path), DEMO_SECONDS, goal, fit)


def _movable(state: AppState, i: int) -> bool:
    if not 0 <= i < len(state.goals):
        return False
    g = state.goals[i]
    return i in state.draggable_goals() and g.site is not None


def timeline_window(
    state: AppState, view: TimelineView, x: float, y: float, w: float, h: float
) -> list[A.Action]:
    """The window itself, at (x, y) with size (w, h) in pixels."""
    out: list[A.Action] = []
    if not state.ui.show_timeline:
        return out
    view.hit_boxes.clear()
    opened = fixed_window("Timeline", x, y, w, h, closable=True)
    if opened is False:
        out.append(A.Toggle("show_timeline"))
    if isinstance(state.timeline, timeline.Recording):
        rec = state.timeline
        imgui.text_wrapped(
            "Recording: drag a target in the 3D view; when you let go its path opens as a timeline "
            f"(solved frame by frame). {len(rec.points)} frames, {rec.clock:.2f} s so far."
        )
        if imgui.button("stop"):
            out.append(A.TimelineRecord(False))
        _remember(view, "stop recording")
        imgui.end()
        return out
    tl = timeline.current(state)
    if tl is None:
        imgui.text_wrapped(
            "A target trajectory over time, solved frame by frame (each frame warm-started from the "
            "previous one) or as a spline whose control points are the unknowns. A lesson step "
            "sets one; or try a loop the arm can follow:"
        )
        for fit, label in (("track", "demo loop: track"), ("spline", "demo loop: spline")):
            if imgui.button(label):
                try:
                    act = _demo(state, fit)
                except IkError as exc:
                    state.message = str(exc)
                    act = None
                if act is not None:
                    out.append(act)
                else:
                    state.message = state.message or "no position goal on a site to move"
            _remember(view, f"demo {fit}")
            imgui.same_line()
        if imgui.button("record a drag"):
            out.append(A.TimelineRecord(True))
        _remember(view, "record")
        imgui.end()
        return out
    if imgui.button("pause" if tl.playing else "play", imgui.ImVec2(px(60), 0)):
        out.append(A.TimelinePlay(not tl.playing))
    _remember(view, "play")
    imgui.same_line()
    imgui.set_next_item_width(max(w * 0.35, px(120)))
    changed, t = imgui.slider_float("t (s)", tl.t, 0.0, tl.duration, "%.2f")
    if changed:
        out.append(A.TimelineSeek(float(t)))
    _remember(view, "scrubber")
    imgui.same_line()
    imgui.set_next_item_width(px(90))
    cur = timeline.FITS.index(tl.fit)
    ch, cur = imgui.combo("fit", cur, ["track", "spline"])
    if imgui.is_item_hovered():
        imgui.set_tooltip(
            "track: solve frame by frame, warm-started from the previous frame\n"
            f"spline: {timeline.SPLINE_CONTROL} control points of a joint-space cubic B-spline are the unknowns"
        )
    if ch:
        path = tuple(tuple(float(v) for v in p) for p in tl.path)
        out.append(A.SetTimeline(path, tl.duration, tl.goal, timeline.FITS[cur]))
    imgui.same_line()
    ch_loop, loop = imgui.checkbox("loop", tl.loop)
    if ch_loop:
        out.append(A.TimelinePlay(tl.playing, bool(loop)))
    imgui.same_line()
    if imgui.button("close"):
        out.append(A.ClearTimeline())
    _remember(view, "close")
    k = tl.frame
    # the error of the pose shown (a spline's curve between samples too), as the solver panel has it
    pc = state.pose_check
    now = pc.goals[tl.goal] if pc is not None and tl.goal < len(pc.goals) else None
    err, ok = (now[2], now[1]) if now is not None else (float(tl.errors[k]), bool(tl.met[k]))
    colour = imgui.ImVec4(0.5, 0.9, 0.5, 1.0) if ok else imgui.ImVec4(1.0, 0.55, 0.4, 1.0)
    imgui.text(f"frame {k + 1}/{tl.n}   t = {tl.t:.2f} s   error {err:.2e} m")
    imgui.same_line()
    imgui.text_colored(colour, "met" if ok else "NOT met")
    per = "/frame" if tl.fit == "track" else ""
    imgui.text(
        f"worst frame {float(tl.errors.max()):.2e} m   max joint step {tl.max_step:.4f} rad (or m) per frame   "
        f"fit {tl.wall_time * 1e3:.0f} ms (budget {tl.budget:.3g} s{per})"
    )
    imgui.text_disabled(tl.message)
    avail = imgui.get_content_region_avail()
    if avail.y > px(50) and implot.begin_plot("##timeline", imgui.ImVec2(avail.x, avail.y)):
        implot.setup_axes("", "", implot.AxisFlags_.none, implot.AxisFlags_.auto_fit)
        implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
        implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, tl.duration, imgui.Cond_.always)
        implot.setup_legend(implot.Location_.north_west, implot.LegendFlags_.horizontal)
        times = np.ascontiguousarray(tl.times, dtype=np.float64)
        implot.plot_line("error (m)", times, np.ascontiguousarray(np.maximum(tl.errors, 1e-12)))
        if tl.n > 1:
            steps = np.ascontiguousarray(np.maximum(tl.steps, 1e-12), dtype=np.float64)
            implot.plot_line("joint step (rad or m)", np.ascontiguousarray(times[1:]), steps)
        implot.plot_inf_lines("t", np.array([tl.t], dtype=np.float64))
        implot.end_plot()
    imgui.end()
    return out
