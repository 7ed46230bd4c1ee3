"""Frame-time benchmark of the demo scene rendered headless (a benchmark, not a test).

``python -m app.cli.bench_render`` prints median / p95 frame times for MSAA 0, 2, 4 and FXAA.
A frame is the whole :meth:`FrameRunner.frame` (ImGui + implot UI, scene, resolve, UI render)
followed by ``ctx.finish()`` so the GPU (llvmpipe) work is included.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from app.cli.demo import DemoApp
from app.hosts.headless import HeadlessHost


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


def main(argv: list[str] | None = None) -> int:
    """Print a table of frame times for the anti-aliasing settings."""
    args = sys.argv[1:] if argv is None else argv
    n = int(args[0]) if args else 120
    print(f"demo frame at 1280x720, {n} frames (ms)")
    for msaa, fxaa in ((0, False), (2, False), (4, False), (0, True)):
        r = bench_frames(n=n, msaa=msaa, fxaa=fxaa)
        label = f"msaa={msaa}" + (" + fxaa" if fxaa else "")
        print(f"  {label:14s} median {r['median_ms']:6.2f}   p95 {r['p95_ms']:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
