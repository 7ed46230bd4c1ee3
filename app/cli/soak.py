"""Soak run (a script, not part of the test suite): many headless frames of random dragging,
solver switching and preset loading; reports memory growth, GL errors and NaN in the state.

    python -m app.cli.soak --frames 100000 [--size 640x400] [--seed 0] [--probe-every 1000]
                       [--trace-memory]

Goals (issue 7): memory growth < 5 MB after warm-up, 0 GL errors, 0 NaN.

How memory is measured
----------------------
The resident set size (RSS) of the process depends on *what is on screen*: the humanoid's
solution set, a spatial arm's sampled reach map or a 32-link tentacle hold tens of MB that a
2-link arm does not, and glibc's malloc keeps freed memory mapped (per-thread arenas, the heap
top) until it is trimmed. Comparing the RSS at two arbitrary moments of a random session
therefore mostly measures which preset happened to be open. So the soak reports two figures:

* **growth at the reference state** (the goal figure): at the end of the warm-up, every
  ``--probe-every`` frames and at the end, the soak opens the reference preset
  (:data:`REFERENCE_PRESET`, its default solver, no drag), draws :data:`SETTLE_FRAMES`
  frames with the cursor parked at a fixed point, runs the garbage collector and
  ``malloc_trim(0)`` (glibc), then reads the RSS. The growth is the last probe minus the
  warm-up probe: memory that stays alive in the same state, i.e. a leak.
* **raw growth**: the RSS at the end of the warm-up minus the RSS at the end, where they are
  (whatever preset is open, no trim) — the figure earlier runs reported.

Each probe also prints glibc's live heap (``mallinfo2``: bytes in use), the anonymous vs
file-backed RSS (``/proc/self/smaps_rollup``; file-backed pages are shared-library code such as
LLVM's, paged in as llvmpipe compiles new shader variants) and how many GL buffers, textures,
renderbuffers, framebuffers and vertex arrays were created since the warm-up (Mesa hands out GL
names in increasing order, so a probe object's name tells how many were created; persistent
renderers create none per frame) and how many objects Python's garbage collector tracks.
Probe frames are extra: ``--frames`` counts soak frames only.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import gc
import resource
import sys
import time
from dataclasses import dataclass

import numpy as np

REFERENCE_PRESET = "two_link"
"""the preset every memory probe opens (the state the growth is measured at)."""
SETTLE_FRAMES = 30
"""frames drawn at the reference state before a probe reads the memory."""


def _rss_mb() -> float:
    """Current resident set size (MB), from /proc (Linux), else the peak from getrusage."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _smaps_mb() -> tuple[float | None, float | None]:
    """(anonymous, file-backed) resident MB from ``/proc/self/smaps_rollup``; None if absent."""
    try:
        with open("/proc/self/smaps_rollup") as f:
            fields = {ln.split(":")[0]: ln.split()[1] for ln in f if ":" in ln and ln.split()[1].isdigit()}
        rss, anon = int(fields["Rss"]) / 1024, int(fields["Anonymous"]) / 1024
        return anon, rss - anon
    except (OSError, KeyError, ValueError):
        return None, None


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name) if name else None
    except OSError:
        return None


_LIBC = _libc()


def malloc_trim() -> bool:
    """Return freed heap memory to the OS (glibc ``malloc_trim(0)``); False if unavailable."""
    fn = getattr(_LIBC, "malloc_trim", None)
    if fn is None:
        return False
    fn.argtypes = [ctypes.c_size_t]
    fn(0)
    return True


def heap_in_use_mb() -> float | None:
    """Bytes glibc's malloc has handed out and not got back (all arenas + mmapped chunks), MB."""
    fn = getattr(_LIBC, "mallinfo2", None)
    if fn is None:
        return None
    fn.restype = _MallInfo2
    m = fn()
    return (m.uordblks + m.hblkhd) / 2**20


@dataclass
class Probe:
    """Memory at the reference state (see the module docstring)."""

    frame: int
    rss_raw_mb: float
    """RSS just before the probe (whatever was open), no trim."""
    rss_mb: float
    """RSS at the reference state after gc + malloc_trim."""
    heap_mb: float | None
    anon_mb: float | None
    file_mb: float | None
    gl_names: dict[str, int]
    py_objects: int = 0
    """objects the garbage collector tracks (a Python-level leak makes this climb)."""
    py_traced_mb: float | None = None


class _GlNames:
    """The next GL name of each object kind (Mesa allocates names in increasing order)."""

    def __init__(self, ctx: object) -> None:
        from app.render.shaders import load_program

        self.ctx = ctx
        self.prog = load_program(ctx, "imgui")  # type: ignore[arg-type]

    def sample(self) -> dict[str, int]:
        from app.render.gpu import release_framebuffers

        ctx = self.ctx
        buf = ctx.buffer(reserve=64)  # type: ignore[attr-defined]
        tex = ctx.texture((4, 4), 4)  # type: ignore[attr-defined]
        rb = ctx.renderbuffer((4, 4), 4)  # type: ignore[attr-defined]
        fbo = ctx.framebuffer(color_attachments=[rb])  # type: ignore[attr-defined]
        vao = ctx.vertex_array(self.prog, [(buf, "2f 2f 4f1", "in_pos", "in_uv", "in_color")])  # type: ignore[attr-defined]
        out = {
            "buffers": buf.glo,
            "textures": tex.glo,
            "renderbuffers": rb.glo,
            "framebuffers": fbo.glo,
            "vertex arrays": vao.glo,
        }
        vao.release()
        release_framebuffers(ctx, [fbo, rb])  # type: ignore[arg-type]
        tex.release()
        buf.release()
        return out

    def release(self) -> None:
        self.prog.release()


def soak(
    frames: int,
    size: tuple[int, int] = (640, 400),
    seed: int = 0,
    report_every: int = 1000,
    trace_memory: bool = False,
    probe_every: int | None = None,
    warmup: int | None = None,
) -> dict:
    """Run the soak; returns the figures (and prints progress lines).

    ``probe_every``: frames between memory probes at the reference state (default
    ``report_every``; 0 = only after the warm-up and at the end). ``warmup``: frames before the
    first probe (default min(2000, frames // 10)). ``trace_memory`` prints where Python memory
    grew between the warm-up probe and the last one (tracemalloc)."""
    import tracemalloc

    if trace_memory:
        tracemalloc.start(12)
    snapshot = None
    from app.base import actions as A
    from app.base import solving
    from app.base.events import MouseButton, MouseMove
    from app.features.scenes import load_preset, preset_menu
    from app.hosts.headless import HeadlessHost
    from app.playground import Playground

    rng = np.random.default_rng(seed)
    w, h = size
    presets = [n for n, _ in preset_menu()]
    names = solving.solver_names()
    gl_errors = nan_frames = extra_frames = 0
    probe_every = report_every if probe_every is None else probe_every
    warm = min(2000, max(frames // 10, 1)) if warmup is None else max(1, min(warmup, frames))
    probes: list[Probe] = []
    with HeadlessHost(w, h) as host:
        app = Playground(load_preset("two_link"))
        gl_names = _GlNames(host.ctx)
        dragging = False
        t0 = time.perf_counter()

        def check() -> None:
            nonlocal gl_errors, nan_frames
            if host.ctx.error != "GL_NO_ERROR":
                gl_errors += 1
            s = app.state
            if not (
                np.all(np.isfinite(s.q)) and all(np.all(np.isfinite(np.asarray(g.target))) for g in s.goals)
            ):
                nan_frames += 1

        def probe(frame: int) -> Probe:
            nonlocal dragging, extra_frames
            rss_raw = _rss_mb()
            park = [MouseMove(w * 0.5, h - 60.0)]
            if dragging:
                host.frame([MouseButton(0, False)], 1 / 60, app.build)
                extra_frames += 1
                dragging = False
            app.dispatch(A.LoadPreset(REFERENCE_PRESET))
            for k in range(SETTLE_FRAMES):
                host.frame(park if k == 0 else [], 1 / 60, app.build)
                check()
            extra_frames += SETTLE_FRAMES
            gc.collect()
            malloc_trim()
            anon, file = _smaps_mb()
            p = Probe(
                frame=frame,
                rss_raw_mb=rss_raw,
                rss_mb=_rss_mb(),
                heap_mb=heap_in_use_mb(),
                anon_mb=anon,
                file_mb=file,
                gl_names=gl_names.sample(),
                py_objects=len(gc.get_objects()),
                py_traced_mb=tracemalloc.get_traced_memory()[0] / 2**20 if trace_memory else None,
            )
            probes.append(p)
            return p

        def fmt(v: float | None) -> str:
            return "n/a" if v is None else f"{v:.1f}"

        for i in range(frames):
            events: list[object] = []
            r = rng.random()
            if r < 0.002:
                app.dispatch(A.LoadPreset(presets[int(rng.integers(len(presets)))]))
                dragging = False
            elif r < 0.01:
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
            check()
            n = i + 1
            due = n == warm or n == frames or (probe_every and n > warm and (n - warm) % probe_every == 0)
            if due:
                p = probe(n)
                if n == warm and trace_memory:
                    snapshot = tracemalloc.take_snapshot()
                base = probes[0]
                created = {k: v - base.gl_names[k] - (len(probes) - 1) for k, v in p.gl_names.items()}
                print(
                    f"frame {n}: rss {p.rss_raw_mb:.1f} MB raw, {p.rss_mb:.1f} MB at the reference state "
                    f"after malloc_trim ({p.rss_mb - base.rss_mb:+.1f} since warm-up); heap in use "
                    f"{fmt(p.heap_mb)} MB, anon {fmt(p.anon_mb)} / file {fmt(p.file_mb)} MB"
                    + (f", python {p.py_traced_mb:.1f} MB" if p.py_traced_mb is not None else "")
                    + f"; python objects {p.py_objects}; gl objects created since warm-up {sum(created.values())}; "
                    f"gl errors {gl_errors}, nan frames {nan_frames}",
                    flush=True,
                )
            elif report_every and n % report_every == 0:
                print(
                    f"frame {n}: rss {_rss_mb():.1f} MB raw, gl errors {gl_errors}, nan frames {nan_frames}",
                    flush=True,
                )
            if n == warm:
                rss_warm_raw = probes[-1].rss_raw_mb
        rss_end_raw = probes[-1].rss_raw_mb
        elapsed = time.perf_counter() - t0
        gl_names.release()
    if trace_memory and snapshot is not None:
        for stat in tracemalloc.take_snapshot().compare_to(snapshot, "traceback")[:5]:
            print(stat)
            for line in stat.traceback.format()[-8:]:
                print("   ", line)
    first, last = probes[0], probes[-1]
    created = {k: v - first.gl_names[k] - (len(probes) - 1) for k, v in last.gl_names.items()}
    after = probes[1:] or probes
    return {
        "frames": frames,
        "size": f"{w}x{h}",
        "probe_frames": extra_frames,
        "seconds": elapsed,
        "warmup_frames": warm,
        "rss_after_warmup_raw_mb": rss_warm_raw,
        "rss_end_raw_mb": rss_end_raw,
        "growth_raw_mb": rss_end_raw - rss_warm_raw,
        "rss_ref_after_warmup_mb": first.rss_mb,
        "rss_ref_end_mb": last.rss_mb,
        "rss_ref_max_mb": max(p.rss_mb for p in after),
        "growth_mb": last.rss_mb - first.rss_mb,
        "heap_growth_mb": None if first.heap_mb is None else last.heap_mb - first.heap_mb,  # type: ignore[operator]
        "anon_growth_mb": None if first.anon_mb is None else last.anon_mb - first.anon_mb,  # type: ignore[operator]
        "file_growth_mb": None if first.file_mb is None else last.file_mb - first.file_mb,  # type: ignore[operator]
        "python_objects_growth": last.py_objects - first.py_objects,
        "gl_objects_created_after_warmup": created,
        "gl_errors": gl_errors,
        "nan_frames": nan_frames,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry; exit 1 when a goal is missed."""
    ap = argparse.ArgumentParser(
        prog="python -m app.cli.soak",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--size", default="640x400")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--probe-every", type=int, default=None, help="frames between memory probes (1000)")
    ap.add_argument("--warmup", type=int, default=None, help="frames before the first probe")
    ap.add_argument("--trace-memory", action="store_true", help="print where Python memory grew")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    res = soak(
        args.frames,
        (w, h),
        args.seed,
        trace_memory=args.trace_memory,
        probe_every=args.probe_every,
        warmup=args.warmup,
    )
    print(
        f"memory: growth_mb = RSS at the reference state ({REFERENCE_PRESET}, {SETTLE_FRAMES} settle frames, "
        "after gc + malloc_trim) at the end minus after the warm-up; growth_raw_mb = RSS at the end minus "
        "after the warm-up, wherever the session was (no trim)"
    )
    for k, v in res.items():
        print(f"{k}: {v:.2f}" if isinstance(v, float) else f"{k}: {v}")
    ok = res["gl_errors"] == 0 and res["nan_frames"] == 0 and res["growth_mb"] < 5
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
