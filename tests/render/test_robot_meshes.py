"""A robot drawn with its URDF meshes (issue 17): the mesh pass, the meshed Panda headless, the
capsule fallback for a missing mesh, the skeleton toggle (K). EGL, never skipped."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from app.base.camera import OrbitCamera
from app.base.events import Key
from app.features.scenes import load_preset, open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.render.draw_list import DEFAULT_BACKGROUND, SceneDrawList
from app.render.scene import SceneRenderer
from app.render.target import SceneTarget
from app.view.scene_view import build_draw_list, mesh_note
from ikcore.io.meshes import MeshData
from ikcore.resources import shipped_dir

W, H = 320, 240
BG = np.round(np.asarray(DEFAULT_BACKGROUND) * 255).astype(int)
CAM = OrbitCamera(target=(0.0, 0.0, 0.0), distance=2.0, azimuth=-np.pi / 2, elevation=0.0)
"""Looks along +y at the origin: x right, z up."""


def _cube() -> MeshData:
    """A unit cube (edges 1 m) with flat face normals, counter-clockwise from outside."""
    v, n, idx = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = [(axis + 1) % 3, (axis + 2) % 3]
            base = len(v)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[w] = 0.5 * sign, 0.5 * a, 0.5 * b
                v.append(p)
                n.append(np.eye(3)[axis] * sign)
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            idx += [(base + i, base + j, base + k) for i, j, k in quad]
    return MeshData(
        np.asarray(v, np.float32), np.asarray(n, np.float32), None, np.asarray(idx, np.uint32), "<cube>", 12
    )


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


def _render(renderer: SceneRenderer, target: SceneTarget, scene: SceneDrawList) -> np.ndarray:
    renderer.render(scene, CAM, target)
    data = target.fbo.read(components=3, alignment=1)
    return np.frombuffer(data, np.uint8).reshape(H, W, 3)[::-1].astype(int)


def _at(img: np.ndarray, p) -> np.ndarray:
    x, y = CAM.project(np.asarray(p, dtype=float), W, H)[0][0]
    return img[int(y), int(x)]


def _meshes(transforms: list[np.ndarray], rgba: list[tuple], cube: MeshData) -> SceneDrawList:
    return SceneDrawList(
        show_grid=False,
        show_axes=False,
        meshes=(cube,),
        mesh_index=np.zeros(len(transforms), np.int32),
        mesh_transform=np.asarray(transforms, np.float32),
        mesh_rgba=np.asarray(rgba, np.float32),
        mesh_vertex_colors=np.zeros(len(transforms), np.float32),
    )


def _T(x: float, scale=(0.3, 0.3, 0.3)) -> np.ndarray:
    T = np.diag([*scale, 1.0])
    T[0, 3] = x
    return T


def test_mesh_instances_draw_where_their_transform_puts_them(
    renderer: SceneRenderer, target: SceneTarget
) -> None:
    cube = _cube()
    red, blue = (0.9, 0.2, 0.2, 1.0), (0.2, 0.3, 0.9, 1.0)
    # one vertex buffer, two instances: plain, and mirrored in x (a URDF scale "-1 1 1")
    img = _render(renderer, target, _meshes([_T(-0.5), _T(0.5, (-0.3, 0.3, 0.3))], [red, blue], cube))
    left, right = _at(img, (-0.5, 0, 0)), _at(img, (0.5, 0, 0))
    assert left[0] > left[2] + 60 and right[2] > right[0] + 60  # each where its transform put it
    assert np.abs(_at(img, (0, 0, 0)) - BG).max() <= 2  # nothing between them
    assert np.abs(_at(img, (0, 0, 0.6)) - BG).max() <= 2
    c = renderer.last_counts
    assert c["mesh_opaque"] == 2 and c["mesh_ghost"] == 0 and c["mesh_triangles"] == 24
    # the mirrored cube's front faces are drawn (not culled as back faces, nor lit from behind):
    # it looks like the plain one at the same place
    plain = _at(_render(renderer, target, _meshes([_T(0.5)], [blue], cube)), (0.5, 0, 0))
    assert np.abs(plain - right).max() <= 3, (plain, right)


def test_translucent_mesh_instances_blend_over_the_background(
    renderer: SceneRenderer, target: SceneTarget
) -> None:
    cube = _cube()
    solid = _at(_render(renderer, target, _meshes([_T(0.0)], [(0.9, 0.2, 0.2, 1.0)], cube)), (0, 0, 0))
    ghost = _at(_render(renderer, target, _meshes([_T(0.0)], [(0.9, 0.2, 0.2, 0.35)], cube)), (0, 0, 0))
    assert renderer.last_counts["mesh_ghost"] == 1
    assert np.all(np.abs(ghost - (0.35 * solid + 0.65 * BG)) <= 12), (ghost, solid)


def test_a_bad_mesh_index_is_refused_naming_the_field() -> None:
    from app.render.draw_list import SceneDataError

    scene = _meshes([_T(0.0)], [(1, 1, 1, 1)], _cube())
    scene.mesh_index = np.array([1], np.int32)
    with pytest.raises(SceneDataError, match="mesh_index"):
        scene.validate()


def _frame(host: HeadlessHost, app: Playground, n: int = 3, events=()) -> np.ndarray:
    host.frame(list(events), 1 / 60, app.build)
    for _ in range(n - 1):
        host.frame([], 1 / 60, app.build)
    return host.read_pixels(3).astype(int)


def _mesh_points(state) -> np.ndarray:  # type: ignore[no-untyped-def]
    """World positions of every vertex of the arm's meshes (ghosts left out)."""
    dl = build_draw_list(state)
    pts = []
    for k, T in zip(dl.mesh_index, dl.mesh_transform, strict=True):
        v = dl.meshes[k].vertices.astype(float)
        pts.append(v @ T[:3, :3].T.astype(float) + T[:3, 3])
    return np.concatenate(pts)


def test_the_meshed_panda_renders_headless_not_blank_and_framed(gl_ctx: moderngl.Context) -> None:
    state = load_preset("panda")
    state.ui.panels = False
    state.ui.show_workspace = False
    with HeadlessHost(640, 400, ctx=gl_ctx) as host:
        app = Playground(state)
        img = _frame(host, app)
        assert app.state.result is not None and app.state.result.status.value == "converged"
        pts = _mesh_points(app.state)
        assert len(pts) > 1000
        px, depth = app.state.camera.project(pts, 640, 400)
        # framed: the robot's whole bounding box is inside the view, and fills a fair part of it
        assert np.all(depth > 0)
        lo, hi = px.min(axis=0), px.max(axis=0)
        assert lo[0] >= 0 and lo[1] >= 0 and hi[0] < 640 and hi[1] < 400, (lo, hi)
        assert (hi[1] - lo[1]) > 0.25 * 400, (lo, hi)  # framed for its reach: a third of the height
        # not blank: inside that box most pixels along the arm differ from the background
        box = img[int(lo[1]) : int(hi[1]) + 1, int(lo[0]) : int(hi[0]) + 1]
        robot = np.abs(box - BG).max(axis=2) > 30
        assert robot.mean() > 0.12, robot.mean()
        assert host.runner.scene_renderer.last_counts["mesh_opaque"] == 11
        # the skeleton (K) draws something else there: capsules, no mesh
        sk = _frame(host, app, events=[Key("k", True), Key("k", False)])
        assert app.state.ui.skeleton
        assert host.runner.scene_renderer.last_counts["mesh_opaque"] == 0
        assert build_draw_list(app.state).mesh_index.size == 0
        assert np.mean(np.abs(sk - img).max(axis=2) > 30) > 0.01


def test_a_missing_mesh_falls_back_to_capsules_with_a_note(gl_ctx: moderngl.Context, tmp_path: Path) -> None:
    src = shipped_dir("assets") / "robots" / "panda"
    dst = tmp_path / "panda"
    shutil.copytree(src, dst)
    (dst / "meshes" / "collision" / "link3.stl").unlink()
    (dst / "meshes" / "collision" / "link5.stl").write_bytes(b"solid broken\nnot an stl\n")
    state = open_scene(dst / "urdf" / "panda.urdf")
    note = mesh_note(state)
    assert "2 links drawn as capsules" in note and "panda_link3" in note and "panda_link5" in note
    assert "link3.stl not found" in note and "\n" not in note
    with HeadlessHost(960, 540, ctx=gl_ctx) as host:  # with the panels: the model panel shows the note
        app = Playground(state)
        img = _frame(host, app)
        assert img.std() > 5
        counts = host.runner.scene_renderer.last_counts
        assert counts["mesh_opaque"] == 9  # the other nine meshes
        # links 3 and 5 as the skeleton: their pin discs, and link 3's capsule to joint 4 (link 5's
        # would have no length: joints 5 and 6 share an origin)
        assert counts["capsule_opaque"] == 1 and counts["cylinder_opaque"] == 2
    dl = build_draw_list(state)
    ends = dl.capsule_ends[dl.capsule_rgba[:, 3] >= 1.0]
    from ikcore import forward_kinematics

    kin = forward_kinematics(state.model, state.q)
    o3 = kin.T_world_body[state.model.body_names.index("panda_link3")][:3, 3]
    assert np.any(np.all(np.isclose(ends[:, 0], o3, atol=1e-5), axis=1))  # a capsule from link 3's joint


def test_the_shipped_panda_opens_without_a_status_line_and_keeps_its_notes(tmp_path: Path) -> None:
    # the lead's note: the status bar began with an absolute ".../scenes/../robots/..." mimic warning
    state = load_preset("panda")
    assert state.message == ""
    notes = state.scene.warnings
    assert notes and all("/../" not in w for w in notes)  # the model panel lists them
    assert any("mimics" in w for w in notes)
    # a user's own copy still says so in the status bar
    shutil.copytree(shipped_dir("assets") / "robots" / "panda", tmp_path / "panda")
    user = open_scene(tmp_path / "panda" / "urdf" / "panda.urdf")
    assert "mimics" in user.message


def test_ghosts_are_translucent_meshes_for_a_light_robot_and_skeletons_for_a_heavy_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import app.view.scene_view as view

    state = load_preset("panda")
    ghost = state.model.clip_to_limits(state.q + 0.3)
    dl = build_draw_list(state, ghosts=[ghost])
    assert len(dl.mesh_index) == 22  # the arm's 11 meshes and the ghost's 11
    assert np.sum(dl.mesh_rgba[:, 3] < 1.0) == 11 and len(dl.capsule_ends) == 0
    monkeypatch.setattr(view, "GHOST_MESH_TRIANGLES", 1000)  # the Panda's 2,364 are now "heavy"
    dl = build_draw_list(state, ghosts=[ghost])
    assert len(dl.mesh_index) == 11 and np.all(dl.mesh_rgba[:, 3] == 1.0)
    assert len(dl.capsule_ends) > 0 and np.all(dl.capsule_rgba[:, 3] < 1.0)  # the ghost's skeleton
