"""``ikplay bench viewer``: whole-frame cost headless (EGL) at 1280×720 with a drag in progress.

Each measured frame is the real frame function: ImGui panels (model, goals, solver with its
convergence plot, status bar), the update step with a solve warm-started from the previous
frame, the 3D scene and the ImGui draw, then ``ctx.finish()`` so the GPU (llvmpipe) work is
counted. The app is the live window's (``Playground(live=True)``: its analysis and per-frame
drag budgets), and without MSAA the scene is drawn straight into the host's framebuffer, as the
window draws into its own (:mod:`app.render.target`, direct mode): the rows time the window's
frame less its ``swap_buffers``. Target: median ≤ 16.7 ms (60 fps); the humanoid (40 DOF, a far
drag): ≥ 30 fps.

Columns: frame time median / p95 (ms) and fps, the fastest frame (``best_ms``: on a loaded
machine the closest to what a quiet one measures), the process's CPU time per frame
(``cpu_ms_median``: every thread's, llvmpipe's rasteriser threads included, so on 2 cores it can
exceed the frame's wall time; other processes inflate it much less than the wall time, which
makes it the figure to compare on a shared machine), the solve's share of the frame (``solve_ms``),
the number of re-solves, the last status, how far the target was dragged from where the press
grabbed it (``drag_span_m``, the largest distance over the frames), how far the dragged site is from
its target after each frame's solve (``drag_error_m_median``: a solve cut short by the live
window's per-frame budget, ``app.playground.LIVE_DRAG_TIME_BUDGET``, lags; a target out of reach
leaves the closest reach), and for scenes with hard goals (the humanoid's foot
plants) ``max_hard_error_m``: the largest hard-goal position residual over every frame's answer
(issue 13: hard goals hold while dragging, ≤ 1e-6 m). ``mesh_triangles``: the triangles of the
robot's meshes drawn in the last frame, ghosts included (0 for robots drawn as skeletons);
``ghost_instances``: the instances of the last frame's ghost pass (other solutions, raced solvers),
the release frame's: while the drag moves the target the solution search waits and no solution
ghosts are drawn (:meth:`app.view.overlays.OverlayCache.solution_set`), the search at release
has a small time budget, so how many ghosts it finds depends on the machine's load
(``python -m app.cli.bench_render scenes`` times the scene alone with fixed ghosts).

The ``panda`` rows are the shipped Panda with its meshes (issue 17); ``panda (skeleton)`` is the
same drag with the skeleton toggle (K) on, for comparison; the last row is the gallery's Talos
with its meshes (its left gripper dragged, the feet held), when the ikplay[robots] extra is installed.
"""

from __future__ import annotations

import math
import time

import numpy as np

from app.base.events import MouseButton, MouseMove
from ikcore.errors import MissingExtraError

TALOS = "example-robot-data:talos"
"""the gallery's Talos (38 DOF, meshes, feet held): its left gripper is dragged (the ikplay[robots] extra)."""
#: The target each scene's drag moves (goal index): the first, except the humanoid's left hand
#: (its feet stay planted, as a user would leave them).
_DRAG_GOAL = {"humanoid": 2, TALOS: 3}
#: Size of the drag loop (px: x, y): a small circle, except the humanoid's hand, dragged FAR — a
#: loop about 1.7 m across and 1.2 m high at its depth (≈ 190 px per m since the framing counts
#: the drawn balls and the ellipsoid; 200 × 150 px at the earlier ≈ 240), from the reachable start
#: across the body and above the head, mostly out of reach (issue 13).
_DRAG_SIZE = {"humanoid": (162.0, 121.0)}


def _drag_script(
    app: object, w: int, h: int, frames: int, goal: int = 0, size: tuple[float, float] | None = None
) -> list[list[object]]:
    """Events of a drag of target ``goal``: press, ``frames`` moves, release.

    Default: a circle of 40 × 30 px below the target; ``size=(rx, ry)``: the loop
    ``(x0 − rx(1 − cos a), y0 + ry sin a)`` — towards the left and above, back through the start.
    """
    state = app.state  # type: ignore[attr-defined]
    p = state.target_position(goal)
    px, _ = state.camera.project(p, w, h)
    x0, y0 = float(px[0, 0]), float(px[0, 1])
    script: list[list[object]] = [[MouseMove(x0, y0)], [MouseButton(0, True)]]
    for k in range(frames):
        a = 2 * math.pi * k / 120
        if size is None:
            script.append([MouseMove(x0 + 40 * math.sin(a), y0 + 30 * (1 - math.cos(a)))])
        else:
            rx, ry = size
            script.append([MouseMove(x0 - rx * (1 - math.cos(a)), y0 - ry * math.sin(a))])
    script.append([MouseButton(0, False)])
    return script


def _goal_error(result: object, goal: int) -> float:
    """Position residual (m) of goal ``goal`` in a solve result (how far the dragged site lags
    its target: a frame's solve cut short by its time budget leaves it behind)."""
    reports = getattr(result, "goals", ()) or ()
    return float(reports[goal].position_residual) if goal < len(reports) else float("nan")


def _hard_error(result: object) -> float:
    """Largest position residual (m) of the hard goals in a solve result (0 without any)."""
    reports = getattr(result, "goals", ()) or ()
    return max((r.position_residual for r in reports if r.hard), default=0.0)


def bench_scene(
    scene: str,
    *,
    frames: int = 240,
    size: tuple[int, int] = (1280, 720),
    msaa: int | None = None,
    mode: str = "panels",
) -> dict:
    """Median / p95 frame time (ms) of ``frames`` frames of a drag on ``scene``; ``mode``:
    ``"panels"`` (the desk layout with the analysis window), ``"present"`` (presentation mode),
    ``"race"`` (every solver re-solved each frame, ghosts and trails drawn) or ``"skeleton"``
    (the desk layout with the robot drawn as capsules instead of its meshes)."""
    from app.features.scenes import open_scene
    from app.hosts.headless import HeadlessHost
    from app.playground import Playground

    opts = {} if msaa is None else {"msaa": msaa}
    w, h = size
    with HeadlessHost(w, h, **opts) as host:
        app = Playground(open_scene(scene), live=True)  # as in the window (time-budgeted analysis)
        app.state.ui.show_jacobian_panel = mode in ("panels", "skeleton")
        app.state.ui.present = mode == "present"
        app.state.ui.skeleton = mode == "skeleton"
        if mode == "race":
            from app.base import actions as A

            app.dispatch(A.SetRace(True))
        goal = _DRAG_GOAL.get(scene, 0)
        for _ in range(10):  # warm-up: shader compilation, first allocations, the UI's first layout
            host.frame([], 1 / 60, app.build)
        # after the first frame framed the camera
        script = _drag_script(app, w, h, frames, goal, _DRAG_SIZE.get(scene))
        for ev in script[:2]:
            host.frame(ev, 1 / 60, app.build)
        if app.state.drag is None or app.state.drag.goal != goal:  # frames without a drag would mislead
            raise RuntimeError(f"bench viewer: the press did not grab target {goal} of {scene!r}")
        times, solve_ms, lag = [], [], []
        revision = app.state.result
        solves = 0
        hard = any(g.hard for g in app.state.goals)
        hard_err = span = 0.0
        p_start = np.array(app.state.target_position(goal), dtype=float)
        cpu = []
        for ev in script[2:-1]:
            t0, c0 = time.perf_counter(), time.process_time()
            host.frame(ev, 1 / 60, app.build)
            host.ctx.finish()
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            solve_ms.append(app.state.solve_ms)
            solves += app.state.result is not revision
            revision = app.state.result
            hard_err = max(hard_err, _hard_error(revision))
            lag.append(_goal_error(revision, goal))
            span = max(span, float(np.linalg.norm(app.state.target_position(goal) - p_start)))
        host.frame(script[-1], 1 / 60, app.build)
        t = np.array(times) * 1e3
        res = app.state.result
        counts = host.runner.scene_renderer.last_counts
        return {
            "scene": scene if mode == "panels" else f"{scene} ({mode})",
            "size": f"{w}x{h}",
            "msaa": host.runner.target.msaa,
            "frames": len(t),
            "median_ms": float(np.median(t)),
            "best_ms": float(np.min(t)),
            "p95_ms": float(np.percentile(t, 95)),
            "fps_median": float(1e3 / np.median(t)),
            "cpu_ms_median": float(np.median(cpu) * 1e3),
            "solve_ms_median": float(np.median(solve_ms)),
            "solves": solves,
            "final_status": res.status.value if res is not None else "none",
            "drag_span_m": span,
            "drag_error_m_median": float(np.median(lag)),
            "max_hard_error_m": hard_err if hard else "",
            "mesh_triangles": counts.get("mesh_triangles", 0),
            "ghost_instances": sum(v for k, v in counts.items() if k.endswith("_ghost")),
        }


def run(quick: bool = False) -> list[dict]:
    """The viewer rows: the 2-link arm (2D, analytic), the Panda (3D, full pose), the humanoid,
    each without MSAA (what the window picks on llvmpipe) and with 2× MSAA (the default on a GPU
    and for headless renders); then presentation mode (2-link, Panda), a race (2-link, Panda) and
    the Panda as a skeleton without MSAA."""
    frames = 60 if quick else 240
    rows = [bench_scene(s, frames=frames, msaa=m) for m in (0, 2) for s in ("two_link", "panda", "humanoid")]
    rows += [
        bench_scene(s, frames=frames, msaa=0, mode=m)
        for m in ("present", "race")
        for s in ("two_link", "panda")
    ]
    rows.append(bench_scene("panda", frames=frames, msaa=0, mode="skeleton"))
    try:
        rows.append(bench_scene(TALOS, frames=frames, msaa=0))
    except MissingExtraError as exc:  # the gallery is an optional extra: the row says how to get it
        rows.append({"scene": TALOS, "note": str(exc)[:100]})
    return rows
