"""The ImGui renderer's cheap flat runs (app/render/imgui_renderer.py, issues 17/18: the panels'
fill on llvmpipe): the same pixels as one textured, blended draw per command, and the big flat
backgrounds really drawn the cheap way."""

from __future__ import annotations

import numpy as np
import pytest
from imgui_bundle import imgui

from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.render.imgui_renderer import MIN_SOLID_AREA, OPAQUE, SOLID, TEXTURED, plan_draws, white_blocks

from .conftest import H, W


def _vertices(quads: list[tuple[float, float, float, float, tuple, tuple]]) -> tuple[np.ndarray, np.ndarray]:
    """ImGui-layout vertices (20 bytes) and indices of axis-aligned quads
    ``(x0, y0, x1, y1, (u0, v0, u1, v1), rgba)``, two triangles each."""
    vt = np.dtype([("pos", "<f4", (2,)), ("uv", "<f4", (2,)), ("col", "u1", (4,))])
    v = np.zeros((len(quads), 4), dtype=vt)
    for k, (x0, y0, x1, y1, (u0, v0, u1, v1), rgba) in enumerate(quads):
        v[k]["pos"] = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        v[k]["uv"] = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
        v[k]["col"] = rgba
    idx = ((np.arange(len(quads)) * 4)[:, None] + np.array([0, 1, 2, 0, 2, 3])).astype(np.uint32).ravel()
    return v.ravel().view(np.uint8).reshape(-1, 20), idx


def _atlas() -> np.ndarray:
    """A 16×8 texture: black, with a white 3×3 block at texels x 4..6, y 2..4."""
    px = np.zeros((8, 16, 4), dtype=np.uint8)
    px[2:5, 4:7] = 255
    return px


WHITE = ((5 + 0.5) / 16, (3 + 0.5) / 8)
"""uv at the centre of the white block's middle texel."""
EDGE = ((6 + 0.5) / 16, (3 + 0.5) / 8)
"""uv at the centre of the block's last column: its bilinear footprint may touch x = 7 (black)."""


def test_white_blocks_mark_all_white_two_by_two_blocks_clamped_at_the_edge() -> None:
    b = white_blocks(_atlas())
    assert b.shape == (8, 16)
    assert np.array_equal(np.argwhere(b), [[2, 4], [2, 5], [3, 4], [3, 5]])
    full = white_blocks(np.full((2, 3, 4), 255, np.uint8))
    assert full.all()  # the last row and column are clamped onto themselves
    one = np.full((2, 3, 4), 255, np.uint8)
    one[1, 2, 3] = 254  # alpha 254 is not white
    assert not white_blocks(one)[1, 2] and not white_blocks(one)[0, 1] and white_blocks(one)[0, 0]


def test_plan_splits_big_flat_runs_in_draw_order() -> None:
    w, e = WHITE, EDGE
    quads = [
        (0, 0, 200, 100, (*w, *w), (30, 30, 30, 240)),  # a translucent window background: SOLID
        (10, 10, 190, 40, (*w, *w), (60, 60, 60, 255)),  # an opaque frame: OPAQUE
        (12, 12, 20, 26, (0.0, 0.0, 0.5, 1.0), (255, 255, 255, 255)),  # a glyph: TEXTURED
        (20, 12, 28, 26, (0.0, 0.0, 0.5, 1.0), (255, 255, 255, 255)),  # another glyph
        (30, 12, 34, 16, (*w, *w), (255, 0, 0, 255)),  # a small flat mark: stays textured
        (0, 50, 200, 100, (*e, *e), (90, 90, 90, 255)),  # flat uv beside black texels: TEXTURED
    ]
    verts, idx = _vertices(quads)
    blocks = [white_blocks(_atlas())]
    draws = plan_draws(verts, idx, np.array([[0, len(idx), 0]]), blocks)
    assert [(first, n, kind) for first, n, kind, _ in draws] == [
        (0, 6, SOLID),
        (6, 6, OPAQUE),
        (12, 24, TEXTURED),  # the glyphs, the small mark and the edge quad in one draw
    ]
    # a user image (no white blocks) is never flat; two commands are never merged
    assert [d[2] for d in plan_draws(verts, idx, np.array([[0, len(idx), 0]]), [None])] == [TEXTURED]
    two = plan_draws(verts, idx, np.array([[0, 12, 0], [12, len(idx) - 12, 0]]), blocks)
    assert [(d[0], d[1], d[2], d[3]) for d in two] == [
        (0, 6, SOLID, 0),
        (6, 6, OPAQUE, 0),
        (12, 24, TEXTURED, 1),
    ]
    # a skipped command (culled scissor) leaves its triangles out
    gap = plan_draws(verts, idx, np.array([[0, 6, 0], [12, 6, 0]]), blocks)
    assert [(d[0], d[1], d[2], d[3]) for d in gap] == [(0, 6, SOLID, 0), (12, 6, TEXTURED, 1)]
    # below the area threshold the background is not worth a draw of its own
    small = plan_draws(verts, idx, np.array([[0, len(idx), 0]]), blocks, min_area=1e9)
    assert [(d[0], d[1], d[2]) for d in small] == [(0, len(idx), TEXTURED)]
    assert MIN_SOLID_AREA <= 200 * 100 / 2


def _redraw(host: HeadlessHost, split: bool) -> np.ndarray:
    """Draw the last frame again (scene, then the same ImGui draw data) with or without the
    flat runs, and read it back (RGBA: the alpha channel must match too)."""
    runner, out = host.runner, host.last_output
    assert out is not None
    with runner.current():
        runner.imgui_renderer.split_flat = split
        runner.scene_renderer.render(out.scene, out.camera, runner.target)
        runner.target.present(host.fbo)
        runner.imgui_renderer.render(imgui.get_draw_data(), host.fbo)
    return host.read_pixels(4)


@pytest.mark.parametrize(("scene", "present"), [("two_link", False), ("panda", False), ("panda", True)])
def test_flat_runs_draw_the_same_pixels_as_textured_draws(gl_ctx, scene: str, present: bool) -> None:
    with HeadlessHost(W, H, ctx=gl_ctx, msaa=0) as host:
        app = Playground(open_scene(scene))
        app.state.ui.show_jacobian_panel = True  # the analysis window: plots, tables
        app.state.ui.present = present  # the projector theme: opaque window backgrounds
        host.run(app.build, 4)
        textured = _redraw(host, split=False)
        ir = host.runner.imgui_renderer
        assert ir.last_counts["draws"] == ir.last_counts["commands"]
        split = _redraw(host, split=True)
        counts = ir.last_counts
    assert np.array_equal(split, textured)
    # ... and the windows' backgrounds did go the cheap way
    assert counts["draws"] > counts["commands"]
    assert counts["solid_draws"] + counts["opaque_draws"] >= 4
