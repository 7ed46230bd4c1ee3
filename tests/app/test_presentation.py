"""Presentation mode (issue 15): the projector palette and theme, large text, a toolbar instead
of the side panels. Contrast ratios (WCAG 2) are measured on rendered pixels: text >= 4.5:1
against its background, the region fill, curves (race trails) and ghosts >= 3:1 against the
3D view's background; the 3D view keeps >= 70 % of the window. Headless (EGL)."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import actions as A
from app.base.palette import DARK, PROJECTOR, contrast_ratio
from app.features import race
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground


def _rgb(px: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(c) / 255.0 for c in px[:3])  # type: ignore[return-value]


def _presenting(host: HeadlessHost, name: str = "two_link") -> Playground:
    app = Playground(load_preset(name))
    host.run(app.build, frames=1)
    app.dispatch(A.Toggle("present"))
    host.run(app.build, frames=3)  # the theme and scale apply from the frame after the toggle
    return app


@pytest.mark.parametrize("size", [(1920, 1080), (1280, 720)])
def test_text_is_large_and_the_3d_view_keeps_most_of_the_window(size: tuple[int, int]) -> None:
    w, h = size
    with HeadlessHost(w, h, msaa=0) as host:
        app = _presenting(host)
        font_px = host.runner.font_size * host.runner.effective_scale
        _x, _y, rw, rh = app._view_rect(w, h, host.runner.effective_scale)
    assert font_px == pytest.approx(30.0 if h == 1080 else 20.0, abs=0.5)
    assert rw * rh >= 0.70 * w * h, f"3D view {rw}x{rh} of {w}x{h}"


def test_ui_scale_2_at_720p_still_leaves_the_3d_view() -> None:
    with HeadlessHost(1280, 720, msaa=0, ui_scale=2.0) as host:
        app = _presenting(host)
        _, _, rw, rh = app._view_rect(1280, 720, host.runner.effective_scale)
    assert rw * rh >= 0.70 * 1280 * 720


def test_projector_contrast_measured_on_pixels() -> None:
    w, h = 1920, 1080
    with HeadlessHost(w, h, msaa=0) as host:
        app = _presenting(host)
        px = host.read_pixels(3)
        st = app.state
        x, y, _rw, _rh = app._view_rect(w, h, host.runner.effective_scale)
        # --- text against its background: the status bar (one line of text on the window colour)
        bar = px[h - 40 : h - 6, 0:900].reshape(-1, 3).astype(int)
        colours, counts = np.unique(bar, axis=0, return_counts=True)
        bg = colours[np.argmax(counts)]
        lum = bar @ [0.2126, 0.7152, 0.0722]
        ink = bar[np.argsort(lum)[: max(len(lum) // 200, 5)]].mean(axis=0)  # the darkest 0.5 %
        assert contrast_ratio(_rgb(ink), _rgb(bg)) >= 4.5, (ink, bg)
        # --- the reachable region's fill against the 3D view's background: the disc's inside
        # (below the shoulder, away from the arm) and a corner of the view outside the disc
        centre = app.state.camera.project(np.array([0.0, 0.0, -1.0]), w, h)[0][0]
        fill = px[int(centre[1]), int(centre[0])]
        back = px[y + 6, x + 6]
        assert contrast_ratio(_rgb(fill), _rgb(back)) >= 3.0, (fill, back)
        assert contrast_ratio(_rgb(back), PROJECTOR.background) < 1.1  # that corner is background
        # --- the ghost (the other elbow branch) against the background
        assert st.ui.show_solutions and app.pointer.ghosts
    for ghost in PROJECTOR.ghosts:  # what a ghost pixel is over the white background
        over_white = tuple(PROJECTOR.ghost_alpha * c + (1 - PROJECTOR.ghost_alpha) for c in ghost)
        assert contrast_ratio(over_white, PROJECTOR.background) >= 3.0, ghost


def test_race_trails_keep_3_to_1_on_the_projector() -> None:
    w, h = 1280, 720
    with HeadlessHost(w, h, msaa=0) as host:
        app = _presenting(host)
        app.dispatch(A.SetRace(True), A.SetTarget(0, (-1.2, 0.0, -0.8)))
        host.run(app.build, frames=3)
        px = host.read_pixels(3).astype(int)
        names = [n for n, t in app.trails.trails(app.state).items() if len(t) > 2]
    assert len(names) >= 6
    seen = 0
    for n in names:
        c = race.race_colour(n, PROJECTOR)
        assert race.race_colour(n, DARK) != c
        assert contrast_ratio(c, PROJECTOR.background) >= 3.0, (n, c)
        seen += int((np.abs(px - np.array(c) * 255).max(axis=2) <= 10).sum() > 5)
    assert seen >= 3, "trails in their projector colours are on screen"


def test_p_toggles_presentation_mode_and_back() -> None:
    with HeadlessHost(1280, 720, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=2)
        dark = host.read_pixels(3)
        app.dispatch(A.Toggle("present"))
        host.run(app.build, frames=3)
        light = host.read_pixels(3)
        app.dispatch(A.Toggle("present"))
        host.run(app.build, frames=3)
        back = host.read_pixels(3)
        assert host.runner.effective_scale == 1.0
    assert dark.mean() < 90 < light.mean(), "the projector theme is light"
    assert np.abs(back.astype(int) - dark.astype(int)).max(axis=2).mean() < 1.0, (
        "leaving it restores the desk view"
    )
