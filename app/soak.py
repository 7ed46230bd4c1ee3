"""Soak run (a script, not part of the test suite): many headless frames of random dragging,
solver switching and preset loading; reports memory growth, GL errors and NaN in the state.

    python -m app.soak --frames 100000 [--size 640x400] [--seed 0]

Goals (issue 7): memory growth < 5 MB after warm-up, 0 GL errors, 0 NaN.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np


def _rss_mb() -> float:
    """Current resident set size (MB), from /proc (Linux), else the peak from getrusage."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def soak(
    frames: int,
    size: tuple[int, int] = (640, 400),
    seed: int = 0,
    report_every: int = 1000,
    trace_memory: bool = False,
) -> dict:
    """Run the soak; returns the figures (and prints progress lines). ``trace_memory`` prints
    where Python memory grew between the end of the warm-up and the end (tracemalloc)."""
    import tracemalloc

    if trace_memory:
        tracemalloc.start(12)
    snapshot = None
    from app import actions as A
    from app import solving
    from app.events import MouseButton, MouseMove
    from app.hosts.headless import HeadlessHost
    from app.playground import Playground
    from app.scenes import load_preset, preset_menu

    rng = np.random.default_rng(seed)
    w, h = size
    presets = [n for n, _ in preset_menu()]
    gl_errors = nan_frames = 0
    with HeadlessHost(w, h) as host:
        app = Playground(load_preset("two_link"))
        warm = min(2000, max(frames // 10, 1))
        rss_warm = None
        t0 = time.perf_counter()
        dragging = False
        for i in range(frames):
            events: list[object] = []
            r = rng.random()
            if r < 0.002:
                app.dispatch(A.LoadPreset(presets[int(rng.integers(len(presets)))]))
                dragging = False
            elif r < 0.01:
                names = solving.solver_names()
                app.dispatch(A.SelectSolver(names[int(rng.integers(len(names)))]))
            elif r < 0.03 and not dragging:
                p = app.state.target_position(0) if app.state.draggable_goals() else np.zeros(3)
                px, _ = app.state.camera.project(p, w, h)
                events = [MouseMove(float(px[0, 0]), float(px[0, 1]))]
                host.frame(events, 1 / 60, app.build)
                events = [MouseButton(0, True)]
                dragging = True
            elif dragging and r < 0.05:
                events = [MouseButton(0, False)]
                dragging = False
            elif dragging:
                x, y = app.pointer.x + rng.normal(0, 6), app.pointer.y + rng.normal(0, 6)
                events = [MouseMove(float(np.clip(x, 0, w - 1)), float(np.clip(y, 0, h - 1)))]
            host.frame(events, 1 / 60, app.build)
            if host.ctx.error != "GL_NO_ERROR":
                gl_errors += 1
            s = app.state
            if not (
                np.all(np.isfinite(s.q)) and all(np.all(np.isfinite(np.asarray(g.target))) for g in s.goals)
            ):
                nan_frames += 1
            if i + 1 == warm:
                rss_warm = _rss_mb()
                if trace_memory:
                    snapshot = tracemalloc.take_snapshot()
            if report_every and (i + 1) % report_every == 0:
                print(
                    f"frame {i + 1}: rss {_rss_mb():.1f} MB, gl errors {gl_errors}, nan frames {nan_frames}",
                    flush=True,
                )
        elapsed = time.perf_counter() - t0
    if trace_memory and snapshot is not None:
        for stat in tracemalloc.take_snapshot().compare_to(snapshot, "traceback")[:5]:
            print(stat)
            for line in stat.traceback.format()[-8:]:
                print("   ", line)
    rss_end = _rss_mb()
    return {
        "frames": frames,
        "seconds": elapsed,
        "rss_after_warmup_mb": rss_warm,
        "rss_end_mb": rss_end,
        "growth_mb": None if rss_warm is None else rss_end - rss_warm,
        "gl_errors": gl_errors,
        "nan_frames": nan_frames,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry; exit 1 when a goal is missed."""
    ap = argparse.ArgumentParser(prog="python -m app.soak", description=__doc__)
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--size", default="640x400")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trace-memory", action="store_true", help="print where Python memory grew")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    res = soak(args.frames, (w, h), args.seed, trace_memory=args.trace_memory)
    for k, v in res.items():
        print(f"{k}: {v:.2f}" if isinstance(v, float) else f"{k}: {v}")
    ok = res["gl_errors"] == 0 and res["nan_frames"] == 0 and (res["growth_mb"] or 0) < 5
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
