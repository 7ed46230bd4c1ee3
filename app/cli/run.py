"""``ikplay`` (no subcommand): open the playground window."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from app.cli.doctor import has_display


def run_robot(argv: list[str]) -> int:
    """``ikplay robot NAME [window options]``: the window on a gallery robot (``ikplay robots``
    lists them); an unknown name or a missing ``ikplay[robots]`` says what to do."""
    from ikcore import IkError
    from ikcore.robots import PREFIX, entry

    if not argv or argv[0].startswith("-"):
        print("usage: ikplay robot NAME [window options]  (`ikplay robots` lists the names)", file=sys.stderr)
        return 2
    try:
        name = entry(argv[0]).name
    except IkError as exc:
        print(f"ikplay robot: {exc}", file=sys.stderr)
        return 2
    return run_window([PREFIX + name, *argv[1:]])


def run_window(argv: list[str]) -> int:
    """Open the playground on a preset; without a display, say so and suggest ``ikplay render``."""
    ap = argparse.ArgumentParser(prog="ikplay", description="open the playground window")
    ap.add_argument("scene", nargs="?", default="two_link", help="preset name (see the File menu)")
    ap.add_argument("--solver", metavar="FILE", action="append", default=[], help="load your own solver file")
    ap.add_argument("--size", default="1280x760", help="window size WxH")
    ap.add_argument(
        "--msaa",
        default="auto",
        choices=["auto", "0", "2", "4"],
        help="scene anti-aliasing samples; auto = 2, or 0 on a software renderer (llvmpipe)",
    )
    ap.add_argument(
        "--ui-scale",
        default="auto",
        metavar="S",
        help="UI size factor (fonts, panels); auto = the screen's content scale (2 on a 200%% screen)",
    )
    ap.add_argument(
        "--present", action="store_true", help="start in presentation mode (projector colours, large text; P)"
    )
    ap.add_argument("--lesson", default=None, help=argparse.SUPPRESS)  # ikplay lesson NAME
    ap.add_argument("--step", default=None, help=argparse.SUPPRESS)
    ap.add_argument(
        "--record",
        metavar="FILE",
        default=None,
        help="record the session (input, timing, scene, solver) for `ikplay replay FILE`",
    )
    args = ap.parse_args(argv)
    if not has_display() and args.lesson is not None:
        print(
            "ikplay: no display found (DISPLAY / WAYLAND_DISPLAY unset), so the lesson window cannot\n"
            "open here. Render its steps headless instead:\n"
            f"    ikplay lesson {args.lesson} --export {Path(args.lesson).stem}-handout",
            file=sys.stderr,
        )
        return 1
    if not has_display():
        print(
            "ikplay: no display found (DISPLAY / WAYLAND_DISPLAY unset), so the playground window cannot\n"
            "open here. Render a picture headless instead:\n"
            f"    ikplay render {args.scene} -o {args.scene}.png",
            file=sys.stderr,
        )
        return 1
    from app.cli.options import parse_step, parse_ui_scale
    from app.features.scenes import open_scene
    from app.hosts.errors import HostError
    from app.playground import Playground
    from ikcore import IkError

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print(f"ikplay: --size must look like 1280x760, got {args.size!r}", file=sys.stderr)
        return 2
    try:
        ui_scale = parse_ui_scale(args.ui_scale)
    except ValueError as exc:
        print(f"ikplay: --ui-scale: {exc}", file=sys.stderr)
        return 2
    try:
        from app.features import lesson as L

        if args.lesson is None and L.is_lesson_file(args.scene):
            args.lesson = args.scene  # ikplay LESSON.json
        lesson, step_index, state = None, 0, None
        if args.lesson is not None:  # issue 14: the window on a lesson step (solved once the
            lesson = L.load_lesson(args.lesson)  # kernels are ready: see prepare_solvers)
            step_index = parse_step(lesson, args.step)
            args.scene = lesson.name
        else:
            state = open_scene(args.scene)  # reads and checks the file; solves nothing
    except IkError as exc:
        print(f"ikplay: {exc}", file=sys.stderr)
        return 2
    try:
        from app.hosts.window import WindowHost

        with WindowHost(w, h, title=f"ikplay — {args.scene}", ui_scale=ui_scale) as host:
            host.runner.set_msaa(choose_msaa(args.msaa, host.ctx.info.get("GL_RENDERER", "")))
            if not prepare_solvers(host, present=bool(args.present)):
                return 0  # closed while the kernels compiled
            if lesson is not None:
                from app.base.state import UiToggles

                try:
                    state = L.step_state(lesson, step_index, UiToggles(present=bool(args.present)))
                except IkError as exc:
                    print(f"ikplay: {exc}", file=sys.stderr)
                    return 2
            assert state is not None
            state.ui.present = bool(args.present)
            recorder = None
            if args.record:  # issue 8: the header is the fresh state, before the first solve
                from app.loop.session import Recorder

                recorder = Recorder(args.record, state, size=host.framebuffer_size)
                state.recording = str(Path(args.record).resolve())
            app = Playground(state, live=True, recovery_path=recovery_file())
            if args.solver:  # issue 8: your solver files, loaded (and recorded) in the first frame
                from app.base import actions as A

                app.dispatch(
                    *(
                        A.LoadUserSolver(str(Path(p).resolve()), select=i == 0)
                        for i, p in enumerate(args.solver)
                    )
                )
            try:
                window_loop(host, app, recorder.wrap(app.build, app) if recorder else None)
            finally:
                if recorder is not None:
                    recorder.close()
                    print(f"ikplay: recorded {recorder.frames} frames to {args.record}", file=sys.stderr)
    except HostError as exc:
        print(
            f"ikplay: {exc}\nHeadless instead: ikplay render {args.scene} -o {args.scene}.png",
            file=sys.stderr,
        )
        return 1
    return 0


def prepare_solvers(host: Any, present: bool = False) -> bool:
    """On a first start (ikcore's compiled kernels not in the cache), show "preparing solvers
    (once)" in the window while they compile in a thread, instead of freezing in the first solve.
    Returns False when the user closed the window meanwhile. A warm cache loads them at once."""
    from app.loop.warmup import Warmup
    from app.ui.preparing import preparing_build

    if not Warmup.needed():
        # loaded from the cache now (~0.7 s, numba's import included, no dialog): else the first
        # solve paid it, and the status bar showed "solve 799 ms" for a 4-iteration LM solve
        from ikcore.compiled import kernels

        kernels()
        return True
    warmup = Warmup().start()
    build = preparing_build(warmup, present)
    while not warmup.finished:
        if host.should_close():
            return False
        host.step(build)
        # 4 frames a second: the compile (Python under the GIL), not the screen, gets the CPU
        warmup.wait(0.25)
    if warmup.error is not None:
        print(f"ikplay: compiling the solver kernels failed: {warmup.error}", file=sys.stderr)
    return True


def recovery_file() -> Path:
    """Where the working scene is autosaved: ``$XDG_STATE_HOME/ikplay/recovery.json``."""
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "ikplay" / "recovery.json"


def screenshot_path(name: str | Path) -> Path:
    """Where a screenshot named ``name`` goes, as an absolute path: a bare file name (F12's
    ``ikplay-SCENE-FRAME.png``) into ``$XDG_PICTURES_DIR/ikplay`` (``~/Pictures/ikplay``), not
    wherever ikplay was started; a path with a folder as given."""
    p = Path(name).expanduser()
    if p.is_absolute() or p.parent != Path("."):
        return p.resolve()
    base = os.environ.get("XDG_PICTURES_DIR") or str(Path.home() / "Pictures")
    return (Path(base) / "ikplay" / p).resolve()


def window_loop(host: Any, app: Any, build: Any = None) -> None:
    """Frames until the user quits: a close request asks first when edits are unsaved; the
    window follows the fullscreen toggle; a requested screenshot is rendered offscreen (same
    pixels as the headless host) and saved.
    ``build`` replaces ``app.build`` (e.g. a :class:`~app.loop.session.Recorder`'s wrapped one)."""
    build = app.build if build is None else build
    import glfw
    from PIL import Image

    from app.base import actions as A
    from app.view.thumbnails import ThumbnailBook

    clip = None
    thumbs = ThumbnailBook()  # File › Robots: thumbnails filled in while it is open
    while not app.state.quit_now:
        if host.should_close():
            glfw.set_window_should_close(host.window, False)
            app.dispatch(A.RequestQuit())
        host.step(build)
        follow_window_toggles(host, app)
        export_requested_figure(host, app)
        thumbs.step(host.runner, app.scratch)
        clip = export_requested_clip(host, app, clip)
        name = app.state.screenshot_requested
        if name:
            app.state.screenshot_requested = None
            try:
                path = screenshot_path(name)
                path.parent.mkdir(parents=True, exist_ok=True)
                Image.fromarray(host.capture(build)).save(path)
                app.state.message = f"screenshot saved to {path}"
            except OSError as exc:
                app.state.message = f"screenshot failed: {exc}"
    thumbs.release(host.runner)


def export_requested_figure(host: Any, app: Any) -> None:
    """Draw and save the figure File › Export figure asked for (see :mod:`app.loop.export`); the
    status bar names the file, or says why it could not be written."""
    figure = app.state.figure_requested
    if figure is None:
        return
    app.state.figure_requested = None
    from app.loop.export import render_figure, save_figure

    try:
        path = save_figure(
            render_figure(host.runner, app, host.framebuffer_size, figure), screenshot_path(figure.path)
        )
        app.state.message = f"figure saved to {path}"
    except (OSError, ValueError) as exc:
        app.state.message = f"figure not saved: {exc}"


def export_requested_clip(host: Any, app: Any, job: Any = None) -> Any:
    """File › Export clip: start a :class:`app.loop.clip.ClipExport` of the last motion when asked,
    render a few of its frames per window frame (the window stays responsive; the status bar
    shows the progress), and name the GIF when it is written. Returns the job still running."""
    from app.loop.clip import ClipExport

    request = app.state.clip_requested
    if request is not None:
        app.state.clip_requested = None
        try:
            job = ClipExport(
                app, list(app.clip.frames), screenshot_path(request.path), request.size, request.panels
            )
        except ValueError as exc:
            app.state.message = f"clip not saved: {exc}"
            return None
    if job is None:
        return None
    try:
        path = job.step(host.runner, host.framebuffer_size)
    except (OSError, ValueError) as exc:
        app.state.message = f"clip not saved: {exc}"
        return None
    if path is None:
        app.state.message = f"exporting the clip: frame {job.done} of {len(job.frames)}"
        return job
    kb = path.stat().st_size / 1024
    app.state.message = f"clip saved to {path} ({len(job.writer.frames)} frames, {kb:.0f} KB)"
    return None


def follow_window_toggles(host: Any, app: Any) -> None:
    """Make the window follow the state's window toggles: fullscreen (F11). The next frame
    sees the new framebuffer size, and the camera is framed again for it."""
    if app.state.ui.fullscreen != host.fullscreen:
        host.set_fullscreen(app.state.ui.fullscreen)


def choose_msaa(option: str, renderer: str) -> int:
    """MSAA samples for the window: the option, or for "auto" 2 — except 0 on a software
    renderer (Mesa llvmpipe / softpipe), where 2× MSAA costs about 5–20 ms per frame."""
    if option != "auto":
        return int(option)
    return 0 if any(s in renderer.lower() for s in ("llvmpipe", "softpipe", "swrast")) else 2
