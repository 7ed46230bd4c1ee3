"""Frame-time benchmark of the demo scene rendered headless (a benchmark, not a test).

``python -m app.cli.bench_render`` prints median / p95 frame times for MSAA 0, 2, 4 and FXAA.
A frame is the whole :meth:`FrameRunner.frame` (ImGui + implot UI, scene, resolve, UI render)
followed by ``ctx.finish()`` so the GPU (llvmpipe) work is included.

``python -m app.cli.bench_render scenes [N]`` times the 3D half alone for the scenes of
``ikplay bench viewer`` (:func:`bench_scene_passes`): one fixed draw list per scene (the same
ghosts every run, unlike a live drag whose time-budgeted solution search finds more or fewer),
rendered ``N`` times, then pass by pass.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from app.cli.demo import DemoApp
from app.hosts.headless import HeadlessHost
from ikcore.errors import MissingExtraError


def bench_frames(
    n: int = 120,
    size: tuple[int, int] = (1280, 720),
    msaa: int = 2,
    fxaa: bool = False,
    warmup: int = 10,
    planar: bool = False,
) -> dict[str, float]:
    """Render the demo ``n`` times headless; returns frame-time statistics in milliseconds.

    Returns:
        ``{"median_ms", "p95_ms", "mean_ms", "min_ms", "frames", "msaa", "fxaa", "width",
        "height"}``.
    """
    demo = DemoApp(planar=planar)
    with HeadlessHost(*size, msaa=msaa, fxaa=fxaa) as host:
        host.run(demo.build, warmup)
        host.ctx.finish()
        times = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            host.frame((), 1 / 60, demo.build)
            host.ctx.finish()
            times[i] = (time.perf_counter() - t0) * 1000.0
    return {
        "median_ms": float(np.median(times)),
        "p95_ms": float(np.percentile(times, 95)),
        "mean_ms": float(times.mean()),
        "min_ms": float(times.min()),
        "frames": float(n),
        "msaa": float(msaa),
        "fxaa": float(fxaa),
        "width": float(size[0]),
        "height": float(size[1]),
    }


SCENE_ROWS = (
    ("two_link", "panels"),
    ("panda", "panels"),
    ("panda", "skeleton"),
    ("humanoid", "panels"),
    ("panda", "race"),
    ("example-robot-data:talos", "panels"),
)
"""The scenes of :func:`bench_scene_passes` (the ``ikplay bench viewer`` rows' scenes)."""


def scene_draw_list(scene: str, mode: str = "panels", size: tuple[int, int] = (1280, 720)):  # type: ignore[no-untyped-def]
    """The 3D view of ``scene`` as the window shows it after opening (one frame of the real
    ``Playground.build`` headless, its analysis at the headless budgets, so the ghosts — up to
    six other solutions, or one per raced solver — are the same every run): ``(draw list,
    camera)``. ``mode`` as in :func:`app.cli.bench_viewer.bench_scene`."""
    from app.features.scenes import open_scene
    from app.playground import Playground

    app = Playground(open_scene(scene))
    app.state.ui.show_jacobian_panel = mode in ("panels", "skeleton")
    app.state.ui.skeleton = mode == "skeleton"
    if mode == "race":
        from app.base import actions as A

        app.dispatch(A.SetRace(True))
    with HeadlessHost(*size, msaa=0) as host:
        host.run(app.build, 3)
        out = host.last_output
        assert out is not None
        return out.scene, out.camera


def bench_scene_passes(scene: str, mode: str = "panels", n: int = 60, msaa: int = 0) -> dict:
    """The 3D scene alone (no UI, no solve): ``n`` renders of one fixed draw list
    (:func:`scene_draw_list`) into a 1280×720 framebuffer with ``ctx.finish()`` after each
    (``median_ms``, ``best_ms``), then ``n`` more with a wait after every pass
    (:attr:`~app.render.scene.SceneRenderer.profile_passes`) for each pass's median (ms; the
    waits themselves add a little). Counts: the instances drawn in the ghost pass and the mesh
    triangles (robot and ghosts)."""
    from app.render.scene import SceneRenderer
    from app.render.target import SceneTarget

    draw, camera = scene_draw_list(scene, mode)
    with HeadlessHost(1280, 720) as host:
        ctx = host.ctx
        target = SceneTarget(ctx, msaa=msaa)
        renderer = SceneRenderer(ctx)
        target.ensure((1280, 720), host.fbo if msaa == 0 else None)
        for _ in range(5):
            renderer.render(draw, camera, target)
        ctx.finish()
        times = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            renderer.render(draw, camera, target)
            ctx.finish()
            times[i] = (time.perf_counter() - t0) * 1e3
        renderer.profile_passes = True
        passes: dict[str, list[float]] = {}
        for _ in range(n):
            renderer.render(draw, camera, target)
            for k, v in renderer.last_pass_ms.items():
                passes.setdefault(k, []).append(v)
        counts = renderer.last_counts
        renderer.release()
        target.release()
    row: dict = {
        "scene": scene if mode == "panels" else f"{scene} ({mode})",
        "median_ms": float(np.median(times)),
        "best_ms": float(times.min()),
        "ghost_instances": sum(v for k, v in counts.items() if k.endswith("_ghost")),
        "mesh_triangles": counts.get("mesh_triangles", 0),
    }
    row.update({f"{k}_ms": float(np.median(v)) for k, v in passes.items()})
    return row


def main(argv: list[str] | None = None) -> int:
    """Print a table of frame times for the anti-aliasing settings (``scenes``: the 3D scene
    of each viewer bench scene alone, pass by pass)."""
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "scenes":
        from ikcore.benchmarks import print_table

        rows = []
        for scene, mode in SCENE_ROWS:
            try:
                rows.append(bench_scene_passes(scene, mode, n=int(args[1]) if len(args) > 1 else 60))
            except MissingExtraError as exc:  # the gallery is optional: the row says how to get it
                rows.append({"scene": scene, "note": str(exc)[:100]})
        print_table(rows, title="== the 3D scene alone at 1280x720, msaa 0 (ms)")
        return 0
    n = int(args[0]) if args else 120
    print(f"demo frame at 1280x720, {n} frames (ms)")
    for msaa, fxaa in ((0, False), (2, False), (4, False), (0, True)):
        r = bench_frames(n=n, msaa=msaa, fxaa=fxaa)
        label = f"msaa={msaa}" + (" + fxaa" if fxaa else "")
        print(f"  {label:14s} median {r['median_ms']:6.2f}   p95 {r['p95_ms']:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
