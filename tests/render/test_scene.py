"""SceneRenderer tests on EGL: primitives, passes, blending, validation, shaders, meshes."""

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest

from app.base.camera import OrbitCamera
from app.render.draw_list import DEFAULT_BACKGROUND, SceneBuilder, SceneDataError, SceneDrawList
from app.render.meshes import capsule_mesh, cylinder_mesh, sphere_mesh
from app.render.scene import SceneRenderer
from app.render.shaders import SHADER_DIR, ShaderError, load_program, load_source
from app.render.target import SceneTarget

W, H = 320, 240
BG = np.round(np.asarray(DEFAULT_BACKGROUND) * 255).astype(int)
CAM = OrbitCamera(target=(0.0, 0.0, 0.0), distance=2.0, azimuth=-np.pi / 2, elevation=0.0)
"""Looks along +y at the origin: x right, z up."""


@pytest.fixture(scope="module")
def renderer(gl_ctx: moderngl.Context) -> Iterator[SceneRenderer]:
    r = SceneRenderer(gl_ctx)
    yield r
    r.release()


@pytest.fixture(params=[0, 2], ids=["msaa0", "msaa2"])
def target(request: pytest.FixtureRequest, gl_ctx: moderngl.Context) -> Iterator[SceneTarget]:
    t = SceneTarget(gl_ctx, msaa=request.param)
    t.ensure((W, H))
    yield t
    t.release()


def _render(
    renderer: SceneRenderer, target: SceneTarget, scene: SceneDrawList, cam: OrbitCamera = CAM
) -> np.ndarray:
    renderer.render(scene, cam, target)
    data = target.fbo.read(components=3, alignment=1)
    return np.frombuffer(data, np.uint8).reshape(H, W, 3)[::-1].astype(int)


def _at(img: np.ndarray, p, cam: OrbitCamera = CAM) -> np.ndarray:
    x, y = cam.project(np.asarray(p, dtype=float), W, H)[0][0]
    return img[int(y), int(x)]


def _bare(**kw) -> dict:
    return {"show_grid": False, "show_axes": False, **kw}


def test_empty_scene_is_background(renderer: SceneRenderer, target: SceneTarget) -> None:
    img = _render(renderer, target, SceneDrawList(**_bare()))
    assert np.abs(img - BG).max() <= 1
    assert renderer.last_mesh_rect is None


@pytest.mark.parametrize("kind", ["capsule", "sphere", "cylinder"])
def test_each_mesh_kind_draws_shaded(renderer: SceneRenderer, target: SceneTarget, kind: str) -> None:
    b = SceneBuilder()
    red = (0.9, 0.2, 0.2)
    if kind == "capsule":
        b.capsule([-0.3, 0, 0], [0.3, 0, 0], 0.1, red)
    elif kind == "sphere":
        b.sphere([0, 0, 0], 0.2, red)
    else:
        b.cylinder([0, 0, 0], [0, 0, 1], 0.15, 0.2, red)
    img = _render(renderer, target, b.build(**_bare()))
    c = _at(img, [0, 0, 0])
    assert c[0] > 120 and c[0] > 2 * c[1], c
    mask = np.abs(img - BG).max(axis=2) > 10
    assert 500 < mask.sum() < W * H / 2
    vals = img[mask][:, 0]
    assert vals.max() - vals.min() > 40, "lit surfaces vary in brightness"
    assert renderer.last_counts[f"{kind}_opaque"] == 1


def test_depth_order_nearer_wins(renderer: SceneRenderer, target: SceneTarget) -> None:
    b = SceneBuilder()
    b.sphere([0, 0.0, 0], 0.2, (0.9, 0.2, 0.2))  # far (the eye is at y = -2)
    b.sphere([0, -0.5, 0], 0.1, (0.2, 0.2, 0.9))  # near, drawn second
    img = _render(renderer, target, b.build(**_bare()))
    c = _at(img, [0, -0.5, 0])
    assert c[2] > c[0], c
    b2 = SceneBuilder().sphere([0, -0.5, 0], 0.1, (0.2, 0.2, 0.9)).sphere([0, 0, 0], 0.2, (0.9, 0.2, 0.2))
    assert np.array_equal(img, _render(renderer, target, b2.build(**_bare()))), "order-independent"


def test_ghost_instances_blend(renderer: SceneRenderer, target: SceneTarget) -> None:
    solid = _render(renderer, target, SceneBuilder().sphere([0, 0, 0], 0.2, (1.0, 1.0, 1.0)).build(**_bare()))
    ghost = _render(
        renderer, target, SceneBuilder().sphere([0, 0, 0], 0.2, (1.0, 1.0, 1.0, 0.3)).build(**_bare())
    )
    c_s, c_g = _at(solid, [0, 0, 0]), _at(ghost, [0, 0, 0])
    assert np.all(c_g > BG + 20) and np.all(c_g < c_s - 40), (c_g, c_s)
    assert renderer.last_counts["sphere_ghost"] == 1 and renderer.last_counts["sphere_opaque"] == 0
    # a ghost in front of an opaque sphere tints it; an opaque sphere in front hides the ghost
    b = SceneBuilder().sphere([0, 0, 0], 0.2, (0.9, 0.2, 0.2)).sphere([0, -0.5, 0], 0.1, (0.2, 0.9, 0.2, 0.4))
    front_ghost = _at(_render(renderer, target, b.build(**_bare())), [0, -0.5, 0])
    assert front_ghost[1] > 60 and front_ghost[0] > 60
    b = SceneBuilder().sphere([0, 0.5, 0], 0.1, (0.2, 0.9, 0.2, 0.4)).sphere([0, 0, 0], 0.25, (0.9, 0.2, 0.2))
    hidden = _at(_render(renderer, target, b.build(**_bare())), [0, 0, 0])
    assert hidden[0] > 2 * hidden[1]


def test_translucent_triangles_blend_and_respect_depth(renderer: SceneRenderer, target: SceneTarget) -> None:
    quad = np.array(
        [[-0.5, 0, -0.5], [0.5, 0, -0.5], [0.5, 0, 0.5], [-0.5, 0, -0.5], [0.5, 0, 0.5], [-0.5, 0, 0.5]]
    )
    img = _render(renderer, target, SceneBuilder().triangles(quad, (0.0, 0.0, 1.0, 0.5)).build(**_bare()))
    c = _at(img, [0.2, 0, 0.2])
    assert c[2] > BG[2] + 60 and abs(int(c[0]) - int(BG[0] * 0.5)) <= 3, c
    # an opaque sphere in front of the quad is not tinted
    b = SceneBuilder().triangles(quad, (0.0, 0.0, 1.0, 0.5)).sphere([0, -0.4, 0], 0.1, (0.9, 0.2, 0.2))
    s = _at(_render(renderer, target, b.build(**_bare())), [0, -0.4, 0])
    assert s[0] > 2 * s[2]


def test_lines_depth_tested_or_on_top(renderer: SceneRenderer, target: SceneTarget) -> None:
    def scene(on_top: bool) -> SceneDrawList:
        b = SceneBuilder().sphere([0, -0.3, 0], 0.2, (0.9, 0.2, 0.2))
        b.line([-0.6, 0.2, 0], [0.6, 0.2, 0], (0.1, 1.0, 0.1), width=5, on_top=on_top)
        return b.build(**_bare())

    hidden = _at(_render(renderer, target, scene(False)), [0, -0.3, 0])
    top = _at(_render(renderer, target, scene(True)), [0, -0.3, 0])
    assert hidden[0] > 2 * hidden[1]
    assert top[1] > 200 and top[0] < 120
    img = _render(renderer, target, scene(False))
    assert _at(img, [0.5, 0.2, 0])[1] > 150, "visible part of the line"
    # width in pixels: about 5 px of line across
    col = img[:, int(CAM.project(np.array([0.5, 0.2, 0.0]), W, H)[0][0, 0])]
    assert 4 <= (col[:, 1] > 150).sum() <= 7


def test_grid_and_axes(renderer: SceneRenderer, target: SceneTarget) -> None:
    cam = OrbitCamera(target=(0, 0, 0), distance=2.0, elevation=0.6)
    img = _render(renderer, target, SceneDrawList(show_grid=True, show_axes=False), cam)
    assert renderer.last_counts["grid_segments"] > 50
    grid = np.abs(img - BG).max(axis=2) > 8
    assert 0.01 < grid.mean() < 0.5
    # the grid fades with distance: more grid pixels near the target than at the top of the image
    assert grid[H // 2 :].mean() > grid[: H // 8].mean()
    axes = _render(renderer, target, SceneDrawList(show_grid=False, show_axes=True), cam)
    x_tip = _at(axes, [0.2, 0, 0], cam)
    assert x_tip[0] > 150 and x_tip[0] > x_tip[1] + 60, x_tip
    planar = OrbitCamera.planar_xz(half_height=1.0)
    img = _render(renderer, target, SceneDrawList(grid_plane="xz", show_axes=False), planar)
    assert renderer.last_counts["grid_segments"] > 50
    assert (np.abs(img - BG).max(axis=2) > 8).mean() > 0.01


def test_the_grid_is_kept_while_the_camera_stays_and_follows_it_when_it_moves(
    renderer: SceneRenderer, target: SceneTarget
) -> None:
    # issue 18: a drag does not move the camera, so the grid's per-segment fade is reused; an
    # orbit (or a zoom, or a colour change) recomputes it, and the pixels match a fresh renderer
    cam = OrbitCamera(target=(0, 0, 0), distance=2.0, elevation=0.6)
    scene = SceneDrawList(show_grid=True, show_axes=False)
    first = _render(renderer, target, scene, cam)
    rows = renderer._grid_rows_cache
    assert np.array_equal(_render(renderer, target, scene, cam), first)
    assert renderer._grid_rows_cache is rows, "same camera: the rows are reused"
    orbited = OrbitCamera(target=(0, 0, 0), distance=2.0, elevation=0.6, azimuth=0.7)
    moved = _render(renderer, target, scene, orbited)
    assert renderer._grid_rows_cache is not rows
    fresh = SceneRenderer(renderer.ctx)
    try:
        assert np.array_equal(_render(fresh, target, scene, orbited), moved)
        zoomed = OrbitCamera(target=(0, 0, 0), distance=1.2, elevation=0.6, azimuth=0.7)
        assert np.array_equal(_render(renderer, target, scene, zoomed), _render(fresh, target, scene, zoomed))
    finally:
        fresh.release()


def test_mesh_rect_bounds_the_meshes(renderer: SceneRenderer, gl_ctx: moderngl.Context) -> None:
    t = SceneTarget(gl_ctx, msaa=2)
    t.ensure((W, H))
    try:
        img = _render(renderer, t, SceneBuilder().sphere([0.3, 0, 0.2], 0.1, (1, 1, 1)).build(**_bare()))
        x, y, w, h = renderer.last_mesh_rect  # type: ignore[misc]
        assert 0 < w < W / 2 and 0 < h < H / 2
        ys, xs = np.nonzero(np.abs(img - BG).max(axis=2) > 0)
        gl_y = H - 1 - ys
        assert xs.min() >= x and xs.max() < x + w and gl_y.min() >= y and gl_y.max() < y + h
    finally:
        t.release()


def test_msaa_smooths_edges(renderer: SceneRenderer, gl_ctx: moderngl.Context) -> None:
    imgs = {}
    for msaa in (0, 4):
        t = SceneTarget(gl_ctx, msaa=msaa)
        t.ensure((W, H))
        imgs[msaa] = _render(renderer, t, SceneBuilder().sphere([0, 0, 0], 0.3, (1, 1, 1)).build(**_bare()))
        t.release()
    # interior triangle edges may shift by 1-2 levels (samples shaded by neighbouring triangles)
    changed = np.abs(imgs[4] - imgs[0]).max(axis=2) > 2
    ys, xs = np.nonzero(changed)
    cx, cy = CAM.project(np.zeros(3), W, H)[0][0]
    r = np.hypot(xs + 0.5 - cx, ys + 0.5 - cy)
    silhouette = np.abs(imgs[0] - BG).max(axis=2) > 0
    radius_px = np.sqrt(silhouette.sum() / np.pi)
    assert changed.sum() > 0.7 * 2 * np.pi * radius_px, "MSAA changes the silhouette pixels"
    assert np.all(np.abs(r - radius_px) < 3), "and nothing else"


def test_validation_names_the_field(renderer: SceneRenderer, target: SceneTarget) -> None:
    with pytest.raises(SceneDataError, match="capsule_radius"):
        SceneDrawList(
            capsule_ends=np.zeros((2, 2, 3)), capsule_radius=np.zeros(3), capsule_rgba=np.zeros((2, 4))
        ).validate()
    with pytest.raises(SceneDataError, match=r"sphere_centre must have shape \(N, 3\)"):
        SceneDrawList(sphere_centre=np.zeros((2, 2))).validate()
    with pytest.raises(SceneDataError, match="multiple of 3"):
        SceneDrawList(tri_vertices=np.zeros((4, 3)), tri_rgba=np.zeros((4, 4))).validate()
    with pytest.raises(SceneDataError, match="grid_plane"):
        SceneDrawList(grid_plane="yz").validate()  # type: ignore[arg-type]
    with pytest.raises(SceneDataError):
        renderer.render(SceneDrawList(line_segments=np.zeros((1, 3))), CAM, target)


def test_builder_matches_manual_draw_list() -> None:
    b = (
        SceneBuilder()
        .capsule([0, 0, 0], [1, 0, 0], 0.1, (1, 0, 0))
        .cylinder([0, 0, 0], [0, 0, 2], 0.1, 0.05, (0, 1, 0, 0.5))
    )
    s = b.line([0, 0, 0], [0, 1, 0], (1, 1, 1), 2.0, on_top=True).build(show_grid=False)
    s.validate()
    assert s.capsule_ends.shape == (1, 2, 3) and s.capsule_rgba[0, 3] == 1.0
    np.testing.assert_allclose(s.cylinder_axis[0], [0, 0, 1])
    assert s.line_on_top.tolist() == [True] and s.line_width[0] == 2.0 and not s.show_grid
    assert s.capsule_ends.dtype == np.float32


@pytest.mark.parametrize("make", [capsule_mesh, sphere_mesh, cylinder_mesh])
def test_unit_meshes_face_outwards(make) -> None:
    m = make()
    v, t = m.vertices, m.indices
    assert v.dtype == np.float32 and t.dtype == np.uint32 and v.shape[1] == 7
    pos = v[:, :3] + np.outer(v[:, 6] * 2.0, [0, 0, 1])
    centre = np.array([0, 0, 1.0])
    tri = pos[t]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    out = tri.mean(axis=1) - centre
    assert np.all((n * out).sum(axis=1) > -1e-9), "counter-clockwise seen from outside"


def test_shader_loader(gl_ctx: moderngl.Context) -> None:
    assert SHADER_DIR.name == "shaders" and (SHADER_DIR / "mesh.vert.glsl").is_file()
    assert "#version 330 core" in load_source("mesh", "vert")
    with pytest.raises(ShaderError, match=r"shader file not found: .*nope\.vert\.glsl"):
        load_source("nope", "vert")
    prog = load_program(gl_ctx, "fxaa", vertex="fullscreen")
    prog.release()
