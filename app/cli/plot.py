"""``ikplay plot``: headless plots drawn with ImPlot through the same EGL path as the viewer.

::

    ikplay plot convergence SCENE -o conv.png [--size 1000x600] [--solver my_solver.py]
    ikplay plot workspace   SCENE -o ws.png   [--samples 200000]

* ``convergence`` — error (sum of per-goal residual norms, m + rad) against iteration, log scale,
  for every registered solver that accepts the scene's goals, each solving from the scene's
  start pose with its default parameters (``--solver FILE`` adds yours). Analytic solvers show
  their one step. The legend gives each solver's final status.
* ``workspace`` — the reachable region of the first goal's site from ``ikcore.analysis``
  (sampled batched FK, seeded so the picture is reproducible): planar models in their x–z
  plane, spatial models as two slices through the target (x–z and x–y) coloured by dexterity
  (fraction of orientations reached); the target is marked.

Both run a few frames of a full-window ImGui / ImPlot layout on :class:`HeadlessHost` and save
the last one. Deterministic like ``ikplay render``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.base.state import AppState

ERROR_FLOOR = 1e-16
"""errors are clipped below to this for the log axis (an exact solve has error 0)."""

REACH_FLOOR = 0.2
"""workspace colour of a reachable cell with the least dexterity (unreachable cells are 0)."""
UNREACHABLE_RGBA = (0.07, 0.03, 0.16, 1.0)
NOT_SAMPLED_RGBA = (0.62, 0.62, 0.62, 1.0)
VERIFY_BUDGET_S = 20.0
"""seconds the plot may spend proving its empty cells (reach ball, IK from several seeds)."""


@dataclass
class Curve:
    """One solver's convergence: error per iteration."""

    key: str
    name: str
    iterations: np.ndarray
    error: np.ndarray
    status: str
    message: str = ""


@dataclass
class ConvergenceData:
    """What the convergence plot shows, computed without any GL."""

    scene: str
    curves: list[Curve] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    """solver key -> why it was left out (does not take the goals, raised...)."""


def convergence_data(state: AppState, max_iterations: int = 200) -> ConvergenceData:
    """Solve the state's goals from its pose with every solver that accepts them (trace on)."""
    from app.base import solving
    from ikcore import IkError, solvers
    from ikcore.solvers import evaluate

    problem = solving.make_problem(state, max_iterations=max_iterations)
    out = ConvergenceData(state.scene_name)
    ev = evaluate.Evaluator(problem)
    e0 = float(np.sum(ev.residuals(ev.error(state.q[None].copy()))[0]))
    for key, info in list(solvers.SOLVERS.items()):
        try:
            info.check_problem(problem)
            r = solvers.solve(problem, state.q, info.params_type(), trace=True)
        except IkError as exc:
            out.skipped[key] = str(exc)
            continue
        if r.trace is not None and len(r.trace.error):
            err = np.asarray(r.trace.error, dtype=float)
            its = np.arange(len(err), dtype=float)
        else:  # analytic: start and answer
            final = float(r.position_error + r.orientation_error)
            err = np.array([e0, final])
            its = np.array([0.0, float(max(r.iterations, 1))])
        ok = np.isfinite(err)
        out.curves.append(
            Curve(key, info.name, its[ok], np.maximum(err[ok], ERROR_FLOOR), r.status.value, r.message)
        )
    return out


def _full_window(title: str, w: float, h: float) -> bool:
    from imgui_bundle import imgui

    imgui.set_next_window_pos(imgui.ImVec2(0, 0), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = (
        imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_saved_settings
    )
    return imgui.begin(title, None, flags)[0]


def _render(draw: Callable[[float, float], None], out: Path, size: tuple[int, int], frames: int = 4) -> Path:
    """Run ``draw(w, h)`` inside a full-window ImGui frame ``frames`` times; save the last."""
    from app.base.camera import OrbitCamera
    from app.hosts.headless import HeadlessHost
    from app.loop.frame_runner import FrameInput, FrameOutput
    from app.render.draw_list import SceneDrawList

    def build(fi: FrameInput) -> FrameOutput:
        draw(float(fi.width), float(fi.height))
        return FrameOutput(SceneDrawList(show_grid=False, show_axes=False), OrbitCamera())

    with HeadlessHost(*size, msaa=0) as host:
        host.run(build, frames=frames)
        out.parent.mkdir(parents=True, exist_ok=True)
        return host.save_png(out)


def plot_convergence(state: AppState, out: Path, size: tuple[int, int] = (1000, 600)) -> Path:
    """Write the convergence plot of ``state``'s goals to the PNG ``out``."""
    from imgui_bundle import imgui, implot

    data = convergence_data(state)
    if not data.curves:
        from ikcore import IkError

        raise IkError(f"no solver accepts the goals of {state.scene_name!r}: {data.skipped}")
    x_max = max(float(c.iterations.max(initial=1.0)) for c in data.curves)
    lo = min(float(c.error.min()) for c in data.curves)
    hi = max(float(c.error.max()) for c in data.curves)

    def draw(w: float, h: float) -> None:
        _full_window("convergence", w, h)
        imgui.text(f"{data.scene}: error vs iteration from the start pose (default parameters)")
        if implot.begin_plot("##convergence", imgui.ImVec2(-1, -1)):
            implot.setup_axes("iteration", "error (m + rad)")
            implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
            implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, max(x_max, 1.0) * 1.02, imgui.Cond_.always)
            implot.setup_axis_limits(
                implot.ImAxis_.y1,
                10 ** (math.floor(math.log10(lo)) - 0.3),
                10 ** (math.ceil(math.log10(hi)) + 0.3),
                imgui.Cond_.always,
            )
            implot.setup_legend(implot.Location_.north_east)
            implot.push_colormap(implot.Colormap_.paired if len(data.curves) > 10 else implot.Colormap_.deep)
            for c in data.curves:
                label = f"{c.name} [{c.status}, {len(c.error) - 1} it]##{c.key}"
                spec = implot.Spec()
                spec.marker = implot.Marker_.circle
                spec.marker_size = 2.5
                spec.line_weight = 2.0
                implot.plot_line(
                    label, np.ascontiguousarray(c.iterations), np.ascontiguousarray(c.error), spec
                )
            implot.pop_colormap()
            implot.end_plot()
        imgui.end()

    return _render(draw, out, size)


@dataclass
class Slice:
    """One reachability map to draw."""

    title: str
    map: Any
    """an ``ikcore.analysis.ReachMap2D``."""
    target_uv: tuple[float, float] | None
    u_label: str
    v_label: str


def workspace_slices(state: AppState, n_samples: int = 200_000, resolution: int = 160) -> list[Slice]:
    """The maps the workspace plot shows (see the module docstring)."""
    from ikcore.analysis import reachability_map_2d, sample_site_points

    g = state.goals[0]
    site = g.site if g.site is not None else 0
    target = state.target_position(0) if state.draggable_goals() else None
    model = state.model
    planar = bool(model.planar)
    kw: dict[str, Any] = dict(n_samples=n_samples, resolution=resolution, rng=0, use_limits=state.use_limits)
    from ikcore.analysis import verify_empty_cells

    def verified(m: Any) -> Any:
        # an empty cell is drawn unreachable only when proven so (issue 13 item 12)
        return verify_empty_cells(
            model, site, m, use_limits=state.use_limits, rng=2, time_budget=VERIFY_BUDGET_S / 2
        )

    if planar:
        from ikcore.analysis import reach_extent

        kw["extent"] = reach_extent(model, site)  # the whole reach ball, not the samples' box
        m = verified(reachability_map_2d(model, site, **kw))
        tuv = tuple(m.to_plane(target)[0]) if target is not None else None
        return [Slice("x-z plane", m, tuv, "x (m)", "z (m)")]
    p = np.zeros(3) if target is None else np.asarray(target, dtype=float)
    # a slice of a 3D cloud: coarser cells and a slab 3 cells thick, else it is mostly speckle
    pts, _ = sample_site_points(model, site, 4000, rng=1, use_limits=state.use_limits)
    span = float(np.max(np.ptp(pts, axis=0))) or 1.0
    kw["resolution"] = max(resolution // 2, 24)
    kw["thickness"] = 3.0 * span / kw["resolution"]
    out = []
    # plane axes (ikcore.analysis): normal +y -> u = x, v = z; normal +z -> u = y, v = x
    for title, normal, origin, ul, vl in (
        (f"side: slice y = {p[1]:.2f} m", (0.0, 1.0, 0.0), (0.0, p[1], 0.0), "x (m)", "z (m)"),
        (f"top: slice z = {p[2]:.2f} m", (0.0, 0.0, 1.0), (0.0, 0.0, p[2]), "y (m)", "x (m)"),
    ):
        m = verified(reachability_map_2d(model, site, plane_origin=origin, plane_normal=normal, **kw))
        tuv = tuple(m.to_plane(p)[0]) if target is not None else None
        out.append(Slice(title, m, tuv, ul, vl))
    return out


_COLORMAP_KEYS = 18
"""keys of the workspace colormap: 0 unreachable, 1 not sampled, 2.. a viridis ramp."""


def cell_values(m: Any) -> np.ndarray:
    """Heatmap values (H, W) in [0, 1] of a verified map: 0 unreachable, 1/(K−1) not sampled
    (both exactly on a key of :func:`_reach_colormap`), reachable cells from 2/(K−1) to 1 by
    dexterity relative to the map's best cell (cells reached only by IK at the bottom)."""
    from ikcore.analysis import CELL_NOT_SAMPLED

    k = _COLORMAP_KEYS - 1
    dex = m.dexterity if m.dexterity is not None else np.ones(m.counts.shape)
    top = float(dex.max(initial=0.0)) or 1.0
    lo = 2.0 / k
    reach = lo + (1.0 - lo) * np.clip(dex / top, 0.0, 1.0)
    state = m.cell_state
    not_sampled = (m.counts == 0) if state is None else (state == CELL_NOT_SAMPLED)
    values = np.where(m.reachable | (m.counts > 0), reach, 0.0)
    return np.where(not_sampled & ~m.reachable, 1.0 / k, values)


def _reach_colormap() -> int:
    """An ImPlot colormap: unreachable (dark), not sampled (grey), then viridis (created once)."""
    from imgui_bundle import implot

    name = "ikplay_reach"
    idx = implot.get_colormap_index(name)
    if idx >= 0:
        return idx
    vir = implot.Colormap_.viridis.value
    n = _COLORMAP_KEYS - 2
    ramp = [implot.sample_colormap(0.25 + 0.75 * t / (n - 1), vir) for t in range(n)]
    cols = [UNREACHABLE_RGBA, NOT_SAMPLED_RGBA, *[(c.x, c.y, c.z, c.w) for c in ramp]]
    return implot.add_colormap(name, np.array(cols, dtype=np.float32), False)


def plot_workspace(
    state: AppState, out: Path, size: tuple[int, int] = (1000, 600), n_samples: int = 200_000
) -> Path:
    """Write the reachable-region plot of ``state``'s first goal site to the PNG ``out``."""
    from imgui_bundle import imgui, implot

    slices = workspace_slices(state, n_samples)

    def draw(w: float, h: float) -> None:
        _full_window("workspace", w, h)
        site = state.goals[0].site or "site 0"
        imgui.text(
            f"{state.scene_name}: reachable region of {site} ({slices[0].map.n_samples} sampled "
            "configurations, empty cells checked by IK); colour = dexterity (orientations reached)"
        )
        imgui.text_colored(imgui.ImVec4(*UNREACHABLE_RGBA[:3], 1.0), "■")
        imgui.same_line()
        imgui.text("unreachable (outside the reach ball, or IK from 8 seeds failed)   ")
        imgui.same_line()
        imgui.text_colored(imgui.ImVec4(*NOT_SAMPLED_RGBA), "■")
        imgui.same_line()
        imgui.text("not sampled (unknown)   ")
        imgui.same_line()
        imgui.text_colored(imgui.ImVec4(0.13, 0.57, 0.55, 1.0), "■")
        imgui.same_line()
        imgui.text("reachable (a sample, or IK)")
        avail = imgui.get_content_region_avail()
        n = len(slices)
        pw = min((avail.x - 110.0) / n, avail.y * 1.1)
        for s in slices:
            m = s.map
            u0, u1, v0, v1 = m.extent
            values = np.ascontiguousarray(np.flipud(cell_values(m)), dtype=np.float64)  # row 0 = top
            if implot.begin_plot(s.title, imgui.ImVec2(pw, avail.y), implot.Flags_.equal):
                implot.setup_axes(s.u_label, s.v_label)
                implot.setup_axes_limits(u0, u1, v0, v1, imgui.Cond_.always)
                implot.push_colormap(_reach_colormap())
                implot.plot_heatmap(
                    "##reach", values, 0.0, 1.0, "", implot.Point(u0, v0), implot.Point(u1, v1)
                )
                implot.pop_colormap()
                if s.target_uv is not None:
                    spec = implot.Spec()
                    spec.marker = implot.Marker_.cross
                    spec.marker_size = 9.0
                    spec.line_weight = 2.5
                    spec.marker_line_color = imgui.ImVec4(1.0, 0.3, 0.2, 1.0)
                    implot.plot_scatter(
                        "target", np.array([s.target_uv[0]]), np.array([s.target_uv[1]]), spec
                    )
                implot.end_plot()
            imgui.same_line()
        implot.push_colormap(implot.Colormap_.viridis)
        implot.colormap_scale("dexterity (relative)", 0.0, 1.0, imgui.ImVec2(100, avail.y))
        implot.pop_colormap()
        imgui.end()

    return _render(draw, out, size)


def main(argv: list[str]) -> int:
    """Command-line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(
        prog="ikplay plot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("kind", choices=["convergence", "workspace"])
    ap.add_argument("scene", help="preset name or scene file")
    ap.add_argument("-o", "--output", default=None, help="PNG path (default: SCENE-KIND.png)")
    ap.add_argument("--size", default="1000x600", help="WxH pixels")
    ap.add_argument("--samples", type=int, default=200_000, help="workspace: FK samples")
    ap.add_argument("--solver", metavar="FILE", action="append", default=[], help="add your own solver file")
    args = ap.parse_args(argv)

    from app.cli.options import parse_size
    from app.features.scenes import open_scene
    from app.hosts.errors import HostError
    from ikcore import IkError

    try:
        size = parse_size(args.size)
        if args.samples < 100:
            raise ValueError("--samples must be at least 100")
        if args.solver:
            from app.features import user_solver

            for f in args.solver:
                user_solver.load_solver_file(f)
        state = open_scene(args.scene)
        out = Path(args.output or f"{Path(args.scene).stem}-{args.kind}.png")
        if args.kind == "convergence":
            path = plot_convergence(state, out, size)
        else:
            path = plot_workspace(state, out, size, args.samples)
    except (IkError, HostError, ValueError, OSError) as exc:
        print(f"ikplay plot: {exc}", file=sys.stderr)
        return 1
    finally:
        if args.solver:
            from app.features import user_solver

            user_solver.unload_all()
    print(f"wrote {path}")
    return 0
