"""``ikplay render SCENE [-o out.png] [--size WxH] [--view NAME] [--panels on|off] [--ui-scale S]``: a headless picture.

Renders through EGL (no display needed) after solving the scene's default goals. Deterministic:
the same scene and build give the same pixels on the same renderer (no clock is read, timings
are left out of the status bar, the RNGs are seeded, ImGui keeps no ``imgui.ini``) — the
project's tests render twice in separate processes and compare the PNG bytes.

Views (``--view``): ``home`` (the scene's own camera, the default), ``front`` (looking along +y:
x right, z up), ``side`` (from +x looking along −x: y right, z up), ``top`` (looking down −z),
``iso`` (45° azimuth, 30° elevation) — perspective — and ``2d`` (orthographic front view, the
x–z plane of planar arms). Every view keeps the scene camera's target and distance.

``--ui-scale`` draws the panels (fonts, paddings, widths) that many times bigger in the same
``--size`` pixels, as on a HiDPI screen: ``--size 2560x1440 --ui-scale 2`` is the 1280x720
picture at twice the resolution. ``auto`` is 1 here (there is no screen to ask).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.base.camera import VIEWS, view_camera
from app.cli.options import parse_size, parse_step, parse_ui_scale

if TYPE_CHECKING:
    from app.base.state import AppState
    from app.features.lesson import Lesson


def render_state(
    state: AppState,
    size: tuple[int, int] = (1280, 720),
    *,
    frames: int = 3,
    msaa: int = 2,
    ui_scale: float = 1.0,
) -> np.ndarray:
    """Render an app state headless (solving its goals first) and return (H, W, 3) uint8."""
    from app.hosts.headless import HeadlessHost
    from app.loop.session import seed_everything
    from app.playground import Playground

    seed_everything(0)
    app = Playground(state)
    with HeadlessHost(*size, msaa=msaa, ui_scale=ui_scale) as host:
        host.run(app.build, frames=frames)
        return host.read_pixels(3)


def render_scene(
    scene: str,
    out: Path,
    size: tuple[int, int] = (1280, 720),
    panels: bool = True,
    frames: int = 3,
    view: str = "home",
    ui_scale: float = 1.0,
    present: bool = False,
) -> Path:
    """Render ``scene`` (a preset name or scene file) to the PNG ``out`` and return the path
    (``present``: in presentation mode, see :mod:`app.base.palette`)."""
    from PIL import Image

    from app.features.scenes import open_scene

    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; valid views: {', '.join(VIEWS)}")
    state = open_scene(scene)
    state.ui.panels = panels
    state.ui.present = present
    state.camera = view_camera(state.camera, view)
    Image.fromarray(render_state(state, size, frames=frames, ui_scale=ui_scale)).save(out)
    return out


# -- a lesson step (issue 14): ikplay render --lesson, ikplay lesson --export --------------------------


def prepared_state(lesson: Lesson, index: int, *, present: bool = False, panels: bool = True) -> Any:
    """Step ``index`` set up and its motion played to the end (what a picture shows)."""
    from app.base.state import UiToggles
    from app.features.lesson import step_state
    from app.loop.update import run_motion

    ui = UiToggles(panels=panels, present=present)
    state = step_state(lesson, index, ui)
    run_motion(state)
    return state


def render_step(
    lesson: Lesson,
    index: int,
    out: str | Path,
    size: tuple[int, int] = (1280, 720),
    *,
    panels: bool = True,
    present: bool = False,
    ui_scale: float = 1.0,
    host: Any = None,
    state: Any = None,
) -> Path:
    """One step to a PNG (headless). ``host``: a :class:`~app.hosts.headless.HeadlessHost` to
    reuse (else one is made and closed); ``state``: the step already prepared
    (:func:`prepared_state`)."""
    from PIL import Image

    from app.loop.session import seed_everything
    from app.playground import Playground

    if state is None:
        state = prepared_state(lesson, index, present=present, panels=panels)
    if host is None:
        img = render_state(state, size, ui_scale=ui_scale)
    else:
        seed_everything(0)
        host.resize(*size)
        app = Playground(state)
        host.run(app.build, frames=3)
        img = host.read_pixels(3)
    Image.fromarray(img).save(out)
    return Path(out)


def main(argv: list[str]) -> int:
    """Command-line entry."""
    ap = argparse.ArgumentParser(prog="ikplay render", description=__doc__)
    ap.add_argument("scene", nargs="?", default=None, help="preset name or scene file")
    ap.add_argument("--lesson", default=None, help="render a lesson's step instead (name or lesson file)")
    ap.add_argument("--step", default=None, help="with --lesson: the step, 1-based or its id (default 1)")
    ap.add_argument("-o", "--output", default=None, help="PNG path (default: SCENE.png)")
    ap.add_argument("--size", default="1280x720", help="WxH pixels")
    ap.add_argument("--panels", choices=["on", "off"], default="on")
    ap.add_argument("--view", default="home", help="camera: " + ", ".join(VIEWS))
    ap.add_argument(
        "--present", action="store_true", help="presentation mode (projector colours, large text)"
    )
    ap.add_argument(
        "--ui-scale",
        default="auto",
        metavar="S",
        help="draw the UI S times bigger (HiDPI); auto = 1 headless",
    )
    args = ap.parse_args(argv)
    from app.hosts.errors import HostError
    from ikcore import IkError

    if (args.scene is None) == (args.lesson is None):
        print("ikplay render: give a SCENE, or --lesson NAME [--step K]", file=sys.stderr)
        return 2
    try:
        size = parse_size(args.size)
        ui_scale = parse_ui_scale(args.ui_scale) or 1.0
        if args.lesson is not None:  # issue 14: a lesson step, after its scripted motion
            from app.features.lesson import load_lesson

            lesson = load_lesson(args.lesson)
            k = parse_step(lesson, args.step)
            out = Path(args.output or f"{lesson.name}-{k + 1:02d}-{lesson.steps[k].id}.png")
            path = render_step(
                lesson, k, out, size, panels=args.panels == "on", present=args.present, ui_scale=ui_scale
            )
            print(f"wrote {path}")
            return 0
        out = Path(args.output or f"{Path(args.scene).stem}.png")
        path = render_scene(
            args.scene,
            out,
            size,
            args.panels == "on",
            view=args.view,
            ui_scale=ui_scale,
            present=args.present,
        )
    except (IkError, HostError, ValueError) as exc:
        print(f"ikplay render: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {path}")
    return 0
