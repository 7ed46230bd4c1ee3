"""Issue 13 / 18: opaque capsules, spheres and cylinders that are small on screen are drawn with
the coarse unit meshes (``app.render.scene.LOD_MAX_ERROR_PX``: their silhouette moves by at most
0.3 px), which llvmpipe sets up and bins in fewer triangles; the picture stays the same within
the goldens' tolerance."""

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest

from app.base.camera import OrbitCamera
from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.render.draw_list import SceneBuilder
from app.render.scene import SceneRenderer, coarse_radius_px, radius_px
from app.render.target import SceneTarget
from app.testing.golden import compare_images

W, H = 1280, 720
FINE_TRIANGLES = {"capsule": 400, "sphere": 360, "cylinder": 96}
GHOST_TRIANGLES = {"capsule": 144, "sphere": 120, "cylinder": 64}


@pytest.fixture
def target(gl_ctx: moderngl.Context) -> Iterator[SceneTarget]:
    t = SceneTarget(gl_ctx, msaa=0)
    t.ensure((W, H))
    yield t
    t.release()


def _humanoid(ctx: moderngl.Context):  # type: ignore[no-untyped-def]
    """The humanoid's 3D view as the window shows it after opening, at 1280×720: (draw list, camera)."""
    app = Playground(open_scene("humanoid"))
    app.state.ui.show_jacobian_panel = True
    with HeadlessHost(W, H, msaa=0, ctx=ctx) as host:
        host.run(app.build, 3)
        out = host.last_output
    return out.scene, out.camera


def _picture(renderer: SceneRenderer, target: SceneTarget, scene, cam: OrbitCamera) -> np.ndarray:  # type: ignore[no-untyped-def]
    renderer.render(scene, cam, target)
    return np.frombuffer(target.fbo.read(components=3), np.uint8).reshape(H, W, 3)[::-1]


def test_the_humanoids_small_primitives_are_drawn_coarse_and_look_the_same(
    gl_ctx: moderngl.Context, target: SceneTarget
) -> None:
    scene, cam = _humanoid(gl_ctx)
    cheap = SceneRenderer(gl_ctx)
    img = _picture(cheap, target, scene, cam)
    counts = cheap.last_counts
    cheap.release()
    fine = SceneRenderer(gl_ctx)
    fine.lod = False
    ref = _picture(fine, target, scene, cam)
    full = fine.last_counts
    fine.release()
    # the humanoid's capsules are ~7-8 px in radius here: most of them coarse
    assert counts["capsule_coarse"] >= 10 and full["capsule_coarse"] == 0
    assert counts["capsule_opaque"] == full["capsule_opaque"]
    ghosts = sum(counts[f"{k}_ghost"] * n for k, n in GHOST_TRIANGLES.items())  # (the same in both)
    assert counts["prim_triangles"] - ghosts <= 0.7 * (full["prim_triangles"] - ghosts), (counts, full)
    assert (np.abs(img.astype(int) - ref).max(axis=2) > 0).sum() > 0  # not the same draw
    cmp = compare_images(img, ref)  # the goldens' criterion (8/255, 0.05 % of the pixels)
    assert cmp.ok, cmp


def test_a_sphere_is_coarse_only_while_its_silhouette_error_stays_under_the_bound(
    gl_ctx: moderngl.Context, target: SceneTarget
) -> None:
    d = 2.0
    cam = OrbitCamera(target=(0.0, 0.0, 0.0), distance=d, azimuth=-np.pi / 2, elevation=0.3)
    view, proj = cam.view_matrix(), cam.projection_matrix(W / H)
    s = float(proj[1, 1]) * H / 2.0
    limit = coarse_radius_px("sphere")
    assert 8.0 < limit < 9.5  # 0.3 px / (1 − cos 15°): 30° steps
    r = SceneRenderer(gl_ctx)
    try:
        for est_px, coarse in ((0.9 * limit, True), (1.1 * limit, False), (3 * limit, False)):
            radius = est_px * d / (s + est_px)  # est = radius · s / (d − radius)
            b = SceneBuilder()
            b.sphere((0.0, 0.0, 0.0), radius, (0.9, 0.9, 0.9))
            scene = b.build(show_grid=False, show_axes=False, background=(0.0, 0.0, 0.0))
            est = radius_px(SceneRenderer._instances(scene, "sphere"), view, proj, H, False)[0]
            assert est == pytest.approx(est_px, rel=1e-6)
            img = _picture(r, target, scene, cam)
            assert r.last_counts["sphere_coarse"] == int(coarse)
            # the estimate is never below the radius drawn
            lit = np.argwhere(img.max(axis=2) > 0)
            assert 0.5 * (lit[:, 1].max() - lit[:, 1].min() + 1) <= est + 1.0
    finally:
        r.release()


def test_lod_off_draws_every_opaque_primitive_fine(gl_ctx: moderngl.Context, target: SceneTarget) -> None:
    scene, cam = _humanoid(gl_ctx)
    r = SceneRenderer(gl_ctx)
    r.lod = False
    r.render(scene, cam, target)
    c = r.last_counts
    r.release()
    assert c["prim_triangles"] == sum(
        c[f"{k}_opaque"] * FINE_TRIANGLES[k] + c[f"{k}_ghost"] * GHOST_TRIANGLES[k] for k in FINE_TRIANGLES
    )
