"""Ghosts (other solutions, raced solvers) cost less than the arm and look the same.

The ghost pass draws coarser unit capsules, spheres and cylinders, and a meshed robot's ghosts use
its meshes simplified to ``GHOST_TRIANGLE_BUDGET`` triangles; the pictures are compared with the
full-resolution ones.
"""

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest

import app.render.scene as scene_mod
from app.base.camera import OrbitCamera
from app.features.scenes import load_preset
from app.render.draw_list import SceneBuilder
from app.render.scene import SceneRenderer
from app.render.target import SceneTarget
from app.testing.golden import compare_images
from app.view.scene_view import GHOST_TRIANGLE_BUDGET, build_draw_list

W, H = 480, 360
CAM = OrbitCamera(target=(0.0, 0.0, 0.0), distance=1.6, azimuth=-np.pi / 2, elevation=0.35)


@pytest.fixture
def target(gl_ctx: moderngl.Context) -> Iterator[SceneTarget]:
    t = SceneTarget(gl_ctx, msaa=0)
    t.ensure((W, H))
    yield t
    t.release()


def _picture(renderer: SceneRenderer, target: SceneTarget, scene, cam: OrbitCamera = CAM) -> np.ndarray:  # type: ignore[no-untyped-def]
    renderer.render(scene, cam, target)
    return np.frombuffer(target.fbo.read(components=3), np.uint8).reshape(H, W, 3)[::-1]


def _skeleton_ghosts():  # type: ignore[no-untyped-def]
    b = SceneBuilder()
    b.capsule((-0.4, 0.0, -0.2), (0.3, 0.0, 0.25), 0.07, (0.8, 0.5, 0.2))  # the arm, opaque
    for k, dz in enumerate((0.0, 0.12, -0.15)):
        rgba = (0.35, 0.6, 0.95, 0.35)
        b.capsule((-0.45, 0.1, -0.1 + dz), (0.35, 0.1, 0.1 + dz), 0.06, rgba)
        b.sphere((0.1 * k, -0.05, 0.3 + dz), 0.08, rgba)
        b.cylinder((-0.2, 0.0, dz), (0.0, 0.0, 1.0), 0.1, 0.04, rgba)
    return b.build(show_grid=False, show_axes=False)


def test_ghost_capsules_spheres_and_cylinders_are_coarser_and_look_the_same(
    gl_ctx: moderngl.Context, target: SceneTarget, monkeypatch: pytest.MonkeyPatch
) -> None:
    scene = _skeleton_ghosts()
    cheap = SceneRenderer(gl_ctx)
    img = _picture(cheap, target, scene)
    counts = cheap.last_counts
    cheap.release()
    # three ghost capsules, spheres and cylinders at 144, 120 and 64 triangles, the arm at 400
    assert counts["prim_triangles"] == 400 + 3 * (144 + 120 + 64)
    for name, opaque in (("GHOST_CAPSULE", (20, 5)), ("GHOST_SPHERE", (20, 10)), ("GHOST_CYLINDER", (24,))):
        monkeypatch.setattr(scene_mod, name, opaque)  # the opaque pass's tessellation
    fine = SceneRenderer(gl_ctx)
    ref = _picture(fine, target, scene)
    assert fine.last_counts["prim_triangles"] == 4 * 400 + 3 * (360 + 96)
    fine.release()
    assert (np.abs(img.astype(int) - ref).max(axis=2) > 0).sum() > 0  # not the same draw
    cmp = compare_images(img, ref, tolerance=24, max_fraction=0.004)
    assert cmp.ok, cmp


def test_a_meshed_robots_ghosts_use_its_meshes_simplified_to_the_ghost_budget(
    gl_ctx: moderngl.Context, target: SceneTarget, monkeypatch: pytest.MonkeyPatch
) -> None:
    import app.view.scene_view as view

    state = load_preset("panda")
    ghosts = [state.model.clip_to_limits(state.q + d) for d in (0.15, -0.2, 0.3)]
    dl = build_draw_list(state, ghosts=ghosts)
    ghost = dl.mesh_rgba[:, 3] < 1.0
    assert ghost.sum() == 3 * 11 and (~ghost).sum() == 11
    tris = np.array([m.triangles for m in dl.meshes])
    assert tris[dl.mesh_index[~ghost]].sum() == 2364  # the arm: the collision meshes as shipped
    per_ghost = tris[dl.mesh_index[ghost]].sum() / 3
    assert 0.8 * GHOST_TRIANGLE_BUDGET <= per_ghost <= GHOST_TRIANGLE_BUDGET
    cam = OrbitCamera(target=(0.3, 0.0, 0.45), distance=1.5, azimuth=-1.2, elevation=0.3)
    r = SceneRenderer(gl_ctx)
    img = _picture(r, target, dl, cam)
    drawn = r.last_counts["mesh_triangles"]
    monkeypatch.setattr(view, "GHOST_TRIANGLE_BUDGET", 10**6)  # ghosts at full resolution
    ref = _picture(r, target, build_draw_list(state, ghosts=ghosts), cam)
    assert r.last_counts["mesh_triangles"] == 4 * 2364 and drawn <= 2364 + 3 * GHOST_TRIANGLE_BUDGET
    r.release()
    cmp = compare_images(img, ref, tolerance=24, max_fraction=0.02)  # 0.96 %: the ghosts' edges
    assert cmp.ok, cmp


def test_a_heavy_robot_is_drawn_within_the_views_triangle_budget_and_looks_the_same(
    gl_ctx: moderngl.Context, monkeypatch: pytest.MonkeyPatch
) -> None:
    # issue 17: the gallery's Talos (159,380 triangles in its files) is simplified at load to the
    # view's budget; its picture stays that of the full-resolution meshes
    import app.view.scene_view as view
    from app.features.scenes import open_scene
    from app.view.framing import frame_camera

    state = open_scene("example-robot-data:talos")
    cam = frame_camera(state, (W, H), None)
    target = SceneTarget(gl_ctx, msaa=0)
    target.ensure((W, H))
    r = SceneRenderer(gl_ctx)
    img = _picture(r, target, build_draw_list(state), cam)
    # the budget is the mesh files' (its primitives, a few hundred triangles, come on top)
    assert (
        0.9 * view.VIEW_TRIANGLE_BUDGET <= r.last_counts["mesh_triangles"] <= 1.02 * view.VIEW_TRIANGLE_BUDGET
    )
    monkeypatch.setattr(view, "VIEW_TRIANGLE_BUDGET", 10**6)
    ref = _picture(r, target, build_draw_list(state), cam)
    assert r.last_counts["mesh_triangles"] > 150_000  # every file within the per-file budget
    r.release()
    target.release()
    cmp = compare_images(
        img, ref, tolerance=24, max_fraction=0.02
    )  # 1.1 %: the head's and chest's small parts
    assert cmp.ok, cmp


def test_a_mesh_simplified_to_nothing_draws_nothing_instead_of_failing(
    gl_ctx: moderngl.Context, target: SceneTarget
) -> None:
    # a tiny file under a small share of the budget can cluster away to no triangle at all (a
    # gallery robot did at the view's budget): GL refuses empty buffers, so the frame failed
    from app.render.draw_list import SceneDrawList
    from ikcore.io.meshes import MeshData

    z = np.zeros((0, 3), np.float32)
    empty = MeshData(z, z, None, np.zeros((0, 3), np.uint32), "<simplified away>", 40)
    dl = SceneDrawList(
        meshes=(empty,),
        mesh_index=np.zeros(1, np.int32),
        mesh_transform=np.eye(4, dtype=np.float32)[None],
        mesh_rgba=np.ones((1, 4), np.float32),
        mesh_vertex_colors=np.zeros(1, np.float32),
        show_grid=False,
        show_axes=False,
    )
    r = SceneRenderer(gl_ctx)
    img = _picture(r, target, dl)
    assert r.last_counts["mesh_triangles"] == 0 and r.last_counts["mesh_opaque"] == 1
    r.release()
    assert np.ptp(img.reshape(-1, 3), axis=0).max() == 0  # the background alone
