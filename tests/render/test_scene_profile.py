"""The scene renderer's pass profile (``profile_passes``) and the scene-only bench rows."""

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest

from app.base.camera import OrbitCamera
from app.render.draw_list import SceneBuilder
from app.render.scene import SceneRenderer
from app.render.target import SceneTarget

W, H = 320, 240
CAM = OrbitCamera(target=(0.0, 0.0, 0.0), distance=2.0, azimuth=-np.pi / 2, elevation=0.3)


@pytest.fixture
def renderer(gl_ctx: moderngl.Context) -> Iterator[SceneRenderer]:
    r = SceneRenderer(gl_ctx)
    yield r
    r.release()


def _scene():  # type: ignore[no-untyped-def]
    b = SceneBuilder()
    b.sphere((0.0, 0.0, 0.0), 0.2, (0.8, 0.5, 0.2))
    b.capsule((-0.4, 0.0, 0.0), (0.4, 0.1, 0.2), 0.08, (0.3, 0.6, 0.9, 0.35))  # a ghost
    b.line((-0.5, 0.0, -0.3), (0.5, 0.0, 0.3), (1.0, 1.0, 0.0), 2.0)
    b.line((-0.5, 0.0, 0.3), (0.5, 0.0, -0.3), (0.0, 1.0, 1.0), 2.0, on_top=True)
    b.triangles([(-0.6, 0.1, -0.2), (0.6, 0.1, -0.2), (0.0, 0.1, 0.5)], (0.2, 0.4, 0.9, 0.3))
    return b.build()


@pytest.mark.parametrize("msaa", [0, 2])
def test_the_pass_profile_times_every_pass_and_draws_the_same_pixels(
    renderer: SceneRenderer, gl_ctx: moderngl.Context, msaa: int
) -> None:
    target = SceneTarget(gl_ctx, msaa=msaa)
    target.ensure((W, H))
    scene = _scene()
    renderer.render(scene, CAM, target)
    plain = target.fbo.read(components=3)
    assert renderer.last_pass_ms == {}  # not profiling: no waits, nothing recorded
    renderer.profile_passes = True
    renderer.render(scene, CAM, target)
    profiled = target.fbo.read(components=3)
    target.release()
    assert plain == profiled
    want = {"python", "clear", "opaque_prims", "ghost_prims", "grid", "depth_lines", "translucent_tris"}
    want |= {"top_lines"} | ({"resolve"} if msaa else set())
    assert want <= set(renderer.last_pass_ms)
    assert all(v >= 0.0 for v in renderer.last_pass_ms.values())


def test_the_scene_bench_row_has_every_pass_and_the_ghosts_drawn() -> None:
    from app.cli.bench_render import bench_scene_passes

    row = bench_scene_passes("two_link", n=2)
    assert row["scene"] == "two_link" and row["median_ms"] > 0.0
    assert row["ghost_instances"] > 0  # the 2-link arm's other elbow, found at the headless budget
    assert row["mesh_triangles"] == 0
    assert {"clear_ms", "opaque_prims_ms", "ghost_prims_ms", "grid_ms"} <= set(row)
