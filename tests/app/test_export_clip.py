"""File › Export clip (issue 15): a GIF of the last motion (a drag here), rendered offscreen at
the clip's size a few frames per window frame, small and frame-timed; nothing of the app's
state changes. Headless (EGL)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
from PIL import Image

from app.base import actions as A
from app.base.events import MouseButton, MouseMove
from app.cli.run import export_requested_clip
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop.clip import STILL_S
from app.playground import Playground

W, H = 960, 540


def _drag(host: HeadlessHost, app: Playground, seconds: float) -> np.ndarray:
    host.run(app.build, frames=2)
    p0 = app.state.target_position(0)
    x0, y0 = app.state.camera.project(p0, W, H)[0][0]
    host.frame([MouseMove(float(x0), float(y0))], 1 / 60, app.build)
    host.frame([MouseButton(0, True)], 1 / 60, app.build)
    n = int(seconds * 60)
    for k in range(n):
        a = 2 * np.pi * k / n
        x, y = app.state.camera.project(p0 + 0.6 * np.array([np.cos(a) - 1, 0.0, np.sin(a)]), W, H)[0][0]
        host.frame([MouseMove(float(x), float(y))], 1 / 60, app.build)
    host.frame([MouseButton(0, False)], 1 / 60, app.build)
    for _ in range(int(STILL_S * 60) + 5):  # still: the motion (the clip) ends
        host.frame([], 1 / 60, app.build)
    return p0


def test_the_last_drag_exports_as_a_small_timed_gif(tmp_path: Path) -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        _drag(host, app, 2.0)
        assert 1.9 <= app.clip.seconds <= 2.2, app.clip.seconds
        q, camera, goals = app.state.q.copy(), app.state.camera, app.state.goals
        out = tmp_path / "drag.gif"
        app.dispatch(A.ExportClip(str(out), (640, 400), panels=False))
        host.frame([], 1 / 60, app.build)
        fake = SimpleNamespace(runner=host.runner, framebuffer_size=host.size)
        job, steps = export_requested_clip(fake, app), 1
        while job is not None:  # a few frames per window frame, the progress in the status bar
            assert "exporting the clip" in app.state.message
            job, steps = export_requested_clip(fake, app, job), steps + 1
        assert steps > 5, "the export was spread over window frames"
        assert app.state.message.startswith(f"clip saved to {out}")
        np.testing.assert_array_equal(app.state.q, q)
        assert app.state.camera == camera and app.state.goals == goals, "the app's state is untouched"
    assert out.stat().st_size < 400_000
    with Image.open(out) as im:
        assert im.size == (640, 400) and im.n_frames >= 30
        durations, firsts = [], []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
            if k in (0, im.n_frames // 2):
                firsts.append(np.asarray(im.convert("RGB")).astype(int))
    assert durations[0] <= 100 and abs(sum(durations) - 2000) <= 80, (durations[0], sum(durations))
    assert np.abs(firsts[0] - firsts[1]).max(axis=2).mean() > 1, "the arm moves in the clip"


def test_no_motion_yet_says_so(tmp_path: Path) -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=2)
        app.dispatch(A.ExportClip(str(tmp_path / "x.gif")))
        host.frame([], 1 / 60, app.build)
        assert (
            export_requested_clip(SimpleNamespace(runner=host.runner, framebuffer_size=host.size), app)
            is None
        )
        assert app.state.message.startswith("clip not saved: no motion recorded yet")


def test_a_race_is_recorded_without_comparing_results_by_value() -> None:
    # results and race dicts hold arrays: comparing them with == raised inside the frame
    with HeadlessHost(W, H, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=2)
        app.dispatch(A.SetRace(True))
        host.run(app.build, frames=2)
        app.dispatch(A.RacePlay(True))
        host.run(app.build, frames=20)
        assert app.state.error == "" and app.state.race
        assert len(app.clip.frames) >= 3, "the playback is a motion"
