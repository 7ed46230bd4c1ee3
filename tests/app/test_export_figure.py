"""File › Export figure (issue 15): the current view at a chosen size, with the panels or the 3D
view alone, on a transparent background if asked; the app's state is untouched. Headless (EGL)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from app.base import actions as A
from app.cli.run import export_requested_figure
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop.export import Figure, render_figure, straight_alpha
from app.playground import Playground
from app.testing.golden import compare_images

W, H = 960, 540


def test_2x_figure_is_the_window_at_twice_the_resolution() -> None:
    with HeadlessHost(W, H) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=3)
        keep = (app.state.camera, app.state.framed_for, app.state.ui.panels)
        fig = render_figure(host.runner, app, (W, H), Figure("x.png", 2.0))
        assert (app.state.camera, app.state.framed_for, app.state.ui.panels) == keep, "state untouched"
        assert host.runner.ui_scale == 1.0
    assert fig.shape == (2 * H, 2 * W, 3)
    with HeadlessHost(2 * W, 2 * H, ui_scale=2.0) as big:
        ref = Playground(load_preset("two_link"))
        big.run(ref.build, frames=3)
        expected = big.read_pixels(3)
    diff = compare_images(fig, expected)
    assert diff.ok, diff.summary()


def test_transparent_figure_of_the_3d_view_alone() -> None:
    with HeadlessHost(W, H) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=3)
        opaque = render_figure(host.runner, app, (W, H), Figure("x.png", (W, H), panels=False))
        clear = render_figure(
            host.runner, app, (W, H), Figure("x.png", (W, H), panels=False, transparent=True)
        )
        assert app.state.ui.panels, "the panels come back"
    assert clear.shape == (H, W, 4) and opaque.shape == (H, W, 3)
    alpha = clear[..., 3]
    assert (alpha == 0).mean() > 0.3, "the background is transparent"
    # the arm (opaque links) keeps its colour, fully opaque: the pixels at the target marker
    solid = alpha == 255
    assert solid.sum() > 1000  # the links and joints
    d = np.abs(clear[..., :3].astype(int) - opaque.astype(int)).max(axis=2)
    assert np.percentile(d[solid], 95) <= 3
    # no panel is drawn: the top-left corner (the Model panel) is transparent
    assert (alpha[60:200, 10:200] == 0).mean() > 0.95  # (a grid line may cross it)


def test_straight_alpha_undoes_premultiplication() -> None:
    px = np.array([[[50, 100, 0, 128], [0, 0, 0, 0], [200, 10, 30, 255]]], dtype=np.uint8)
    out = straight_alpha(px)
    np.testing.assert_array_equal(out[0, 0], [100, 199, 0, 128])
    np.testing.assert_array_equal(out[0, 1], [0, 0, 0, 0])
    np.testing.assert_array_equal(out[0, 2], [200, 10, 30, 255])


def test_the_menu_action_writes_the_file_and_names_it(tmp_path: Path) -> None:
    with HeadlessHost(W, H) as host:
        app = Playground(load_preset("panda"))
        host.run(app.build, frames=2)
        out = tmp_path / "fig.png"
        app.dispatch(A.ExportFigure(str(out), (640, 360), panels=False, transparent=True))
        host.run(app.build, frames=1)
        export_requested_figure(SimpleNamespace(runner=host.runner, framebuffer_size=host.size), app)
    assert app.state.message == f"figure saved to {out}"
    with Image.open(out) as im:
        assert im.size == (640, 360) and im.mode == "RGBA"


def test_a_figure_size_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="pixels a side"):
        Figure("x.png", (20000, 10)).pixels((W, H))
