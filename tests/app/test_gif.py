"""GIF clips (``ikplay replay --gif``; the writer every clip export uses): one palette and delta
frames keep a 5 s 640x400 drag under 1 MB, and a long first dt (the app's start-up) never stalls
the clip. Before, every frame had its own palette (every pixel changed: 5.5 MB for 108 frames of a
2-link drag) and the first frame showed for its recorded dt (13.9 s). Headless (EGL)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from app.base.events import MouseButton, MouseMove
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop.gif import GifWriter
from app.playground import Playground

W, H = 640, 400
SECONDS = 5.0


def test_five_second_drag_clip_is_small_and_starts_at_once(tmp_path: Path) -> None:
    app = Playground(load_preset("two_link"))
    writer = GifWriter(every=2)
    n = int(SECONDS * 60)
    with HeadlessHost(W, H) as host:
        host.frame([], 1 / 60, app.build)  # the view is framed in the first frame
        host.frame([], 1 / 60, app.build)
        p0 = app.state.target_position(0)
        x0, y0 = app.state.camera.project(p0, W, H)[0][0]
        writer.add(host.read_pixels(3), 13.9, 0)  # the recorded first dt: the app's start-up
        path = [[MouseMove(float(x0), float(y0))], [MouseButton(0, True)]]
        for k in range(n - 4):  # a circle of radius 0.5 m around the start, drawn in 5 s
            a = 2 * np.pi * k / (n - 4)
            p = p0 + 0.5 * np.array([np.cos(a) - 1, 0.0, np.sin(a)])
            x, y = app.state.camera.project(p, W, H)[0][0]
            path.append([MouseMove(float(x), float(y))])
        path.append([MouseButton(0, False)])
        moved = 0.0
        for i, events in enumerate(path, start=1):
            host.frame(events, 1 / 60, app.build)
            moved = max(moved, float(np.linalg.norm(app.state.target_position(0) - p0)))
            writer.add(host.read_pixels(3), 1 / 60, i)
    assert moved > 0.9, "the scripted drag moved the target round the circle"
    gif = writer.save(tmp_path / "drag.gif")
    size = gif.stat().st_size
    print(f"{len(writer.frames)} frames, {size / 1e6:.2f} MB")
    assert size <= 1_000_000, f"a 5 s 640x400 clip is {size / 1e6:.2f} MB (> 1 MB)"
    with Image.open(gif) as im:
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    assert durations[0] <= 100, f"the first frame shows for {durations[0]} ms (start-up stall)"
    assert abs(sum(durations) - SECONDS * 1000) <= 60, sum(durations)  # frame-timed: 5 s
