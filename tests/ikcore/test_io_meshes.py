"""URDF visuals as data (origins, scales, colours, mesh paths) and mesh loading (issue 17)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from ikcore import forward_kinematics, site_transforms
from ikcore.io import load_scene, preset_path
from ikcore.io.meshes import (
    MESH_TRIANGLE_BUDGET,
    ROBOT_TRIANGLE_BUDGET,
    MeshLoadError,
    cluster_vertices,
    crease_normals,
    load_mesh,
    load_visuals,
)
from ikcore.io.urdf import import_urdf
from ikcore.io.visuals import resolve_mesh
from ikcore.problem import GoalKind, pose_goal
from ikcore.resources import shipped_dir
from ikcore.solvers import solve
from ikcore.solvers.jacobian import LMParams

PANDA_URDF = shipped_dir("assets") / "robots" / "panda" / "urdf" / "panda.urdf"


def write_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """A binary STL of a triangle mesh (what URDF packages ship)."""
    v = np.asarray(vertices, dtype=np.float32)
    out = bytearray(b"ikplay test".ljust(80, b" ") + struct.pack("<I", len(faces)))
    for f in faces:
        a, b, c = v[f]
        n = np.cross(b - a, c - a)
        n = n / max(float(np.linalg.norm(n)), 1e-12)
        out += struct.pack("<12fH", *n, *a, *b, *c, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes(out))
    return path


def cube() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube centred at the origin, 12 outward (counter-clockwise) triangles."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    f = np.array(
        [
            [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # x = -, +
            [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # y = -, +
            [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # z = -, +
        ]
    )  # fmt: skip
    return v, f


def uv_sphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere of 2 n (n - 1) triangles (n rings of n segments)."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n + 1)
    lon = np.linspace(0, 2 * np.pi, n, endpoint=False)
    la, lo = np.meshgrid(lat[1:-1], lon, indexing="ij")
    body = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, -1]], body, [[0, 0, 1]]])
    faces = []
    rings = n - 1
    for j in range(n):
        k = (j + 1) % n
        faces.append([0, 1 + k, 1 + j])
        top = len(v) - 1
        faces.append([top, 1 + (rings - 1) * n + j, 1 + (rings - 1) * n + k])
    for i in range(rings - 1):
        for j in range(n):
            k = (j + 1) % n
            a, b = 1 + i * n + j, 1 + i * n + k
            c, d = a + n, b + n
            faces += [[a, b, d], [a, d, c]]
    return v, np.array(faces)


ROBOT = """<robot name="r">
  <material name="blue"><color rgba="0 0 0.8 1"/></material>
  <link name="base">
    <visual><origin xyz="0 0 0.05" rpy="0 0 1.5707963267948966"/>
      <geometry><box size="0.2 0.3 0.1"/></geometry><material name="blue"/></visual>
  </link>
  <link name="arm">
    <visual><origin xyz="0.1 0 0"/>
      <geometry><mesh filename="package://my_robot/meshes/cube.stl" scale="0.5 0.5 2"/></geometry>
      <material name="red"><color rgba="1 0 0 0.5"/></material></visual>
    <visual><geometry><cylinder radius="0.02" length="0.4"/></geometry></visual>
  </link>
  <link name="tip">
    <visual><geometry><mesh filename="meshes/cube.stl"/></geometry></visual>
    <visual><geometry><mesh filename="package://other/meshes/nowhere.stl"/></geometry></visual>
    <visual><geometry><mesh filename="https://example.com/cube.stl"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><limit lower="-1" upper="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/>
    <limit lower="-1" upper="1"/></joint>
</robot>"""


@pytest.fixture
def robot_dir(tmp_path: Path) -> Path:
    """A robot package copied out of ROS: my_robot/urdf/r.urdf beside my_robot/meshes/cube.stl."""
    root = tmp_path / "my_robot"
    write_stl(root / "meshes" / "cube.stl", *cube())
    (root / "urdf").mkdir()
    (root / "urdf" / "r.urdf").write_text(ROBOT)
    return root


def test_visuals_keep_origins_scales_colours_and_resolve_package_paths(robot_dir: Path) -> None:
    imp = import_urdf(robot_dir / "urdf" / "r.urdf")
    vis = imp.visuals
    assert vis is not None
    (base,) = vis.for_link("base")
    assert base.kind == "box" and base.size == (0.2, 0.3, 0.1)
    np.testing.assert_allclose(base.T_link_geom[:3, 3], [0, 0, 0.05])
    np.testing.assert_allclose(base.T_link_geom[:3, 0], [0, 1, 0], atol=1e-12)  # yaw 90°
    assert base.rgba == (0.0, 0.0, 0.8, 1.0)  # a robot-level material, referenced by name
    mesh, cyl = vis.for_link("arm")
    assert mesh.kind == "mesh" and mesh.size == (0.5, 0.5, 2.0) and mesh.rgba == (1.0, 0.0, 0.0, 0.5)
    # package://my_robot/meshes/cube.stl: found above the URDF's folder, without ROS
    assert mesh.path == str(robot_dir / "meshes" / "cube.stl")
    assert cyl.kind == "cylinder" and cyl.size == (0.02, 0.4) and cyl.rgba is None
    rel, gone, remote = vis.for_link("tip")
    assert rel.path == str(robot_dir / "urdf" / "meshes" / "cube.stl") or rel.path is None
    assert gone.path is None and remote.path is None
    assert len(vis.missing) == 3 - (rel.path is not None)
    assert any("nowhere.stl" in m and "not found" in m and "r.urdf:" in m for m in vis.missing)
    assert any("https://example.com/cube.stl" in m and "not fetched" in m for m in vis.missing)


def test_a_search_path_finds_meshes_the_urdf_folder_does_not(robot_dir: Path, tmp_path: Path) -> None:
    other = tmp_path / "elsewhere"
    write_stl(other / "other" / "meshes" / "nowhere.stl", *cube())
    write_stl(other / "meshes" / "cube.stl", *cube())
    imp = import_urdf(robot_dir / "urdf" / "r.urdf", mesh_path=[other])
    _, gone, remote = imp.visuals.for_link("tip")
    assert gone.path == str(other / "other" / "meshes" / "nowhere.stl")
    assert remote.path is None  # never fetched, whatever the search path
    assert resolve_mesh("file://" + str(other / "meshes" / "cube.stl"), []) == other / "meshes" / "cube.stl"
    assert resolve_mesh("package://x/../../etc/passwd", [robot_dir]) is None


def test_stl_loads_with_sharp_cube_edges_and_is_cached(tmp_path: Path) -> None:
    path = write_stl(tmp_path / "cube.stl", *cube())
    m = load_mesh(path)
    assert m.triangles == 12 and m.file_triangles == 12 and m.colors is None
    assert len(m.vertices) == 24  # 8 corners x 3 faces each: the edges stay sharp (90° > 30°)
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)
    # every normal is a face normal pointing out of the cube
    tri = m.vertices[m.indices.astype(int)]
    geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = tri.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", geo, centre) > 0)  # counter-clockwise seen from outside
    assert load_mesh(path) is m  # cached per file


def test_a_curved_surface_gets_smooth_normals() -> None:
    v, f = uv_sphere(24)
    vv, nn, _, _ = crease_normals(v, f)
    # a fine sphere's shading normal is about its position (smooth, no creases: within 2°, where
    # the flat face normals are up to 7° off), and every vertex is shared by its triangles
    err = np.degrees(
        np.arccos(np.clip(np.einsum("ij,ij->i", nn, vv / np.linalg.norm(vv, axis=1)[:, None]), -1, 1))
    )
    assert err.max() < 2.0, err.max()
    assert len(vv) == len(v)


def test_a_heavy_mesh_is_simplified_to_its_budget(tmp_path: Path) -> None:
    v, f = uv_sphere(160)  # 50,880 triangles
    path = write_stl(tmp_path / "sphere.stl", v, f)
    m = load_mesh(path, max_triangles=4000)
    assert m.file_triangles == len(f) > 50_000
    assert 1000 < m.triangles <= 4000  # vertex clustering meets the budget without overshooting much
    # the shape is kept: every vertex still about on the unit sphere
    r = np.linalg.norm(m.vertices, axis=1)
    assert np.all(np.abs(r - 1.0) < 0.05), (r.min(), r.max())
    full = load_mesh(path)  # the default budget
    assert full.triangles <= MESH_TRIANGLE_BUDGET and full.triangles > m.triangles


def test_vertex_clustering_drops_collapsed_and_repeated_triangles() -> None:
    v, f = cube()
    vv, ff, face_of = cluster_vertices(v, f, 10.0)  # one cell: everything collapses
    assert len(vv) == 0 and len(ff) == 0 and len(face_of) == 0
    # cells smaller than the cube: nothing merges, and a triangle given twice in the same winding
    # (any rotation) is kept once
    vv, ff, face_of = cluster_vertices(v, np.concatenate([f, np.roll(f, 1, axis=1)]), 0.1)
    assert len(vv) == 8 and len(ff) == 12 and np.array_equal(face_of, np.arange(12))


def test_vertex_clustering_keeps_both_sides_of_a_collapsed_thin_wall() -> None:
    # a closed slab 1 x 1 x 0.01 m: clustered with 0.05 m cells its top and bottom faces fall into
    # the same cells; they are one sheet then, and both windings stay, so the sheet is seen from
    # above and below with back faces culled (one winding only left a hole on one side)
    v, f = cube()
    slab = (v - 0.5 * (v.min(axis=0) + v.max(axis=0))) / np.ptp(v, axis=0) * np.array([1.0, 1.0, 0.01])
    vv, ff, _ = cluster_vertices(slab, f, 0.05)
    n = np.cross(vv[ff[:, 1]] - vv[ff[:, 0]], vv[ff[:, 2]] - vv[ff[:, 0]])
    up, down = (n[:, 2] > 1e-9).sum(), (n[:, 2] < -1e-9).sum()
    assert up >= 2 and down >= 2, (up, down)  # the sheet faces both ways


def test_collada_and_obj_load_with_their_colours(tmp_path: Path) -> None:
    trimesh = pytest.importorskip("trimesh")  # a dependency: never skipped where ikplay installs
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    box.visual.face_colors = [200, 30, 40, 255]
    (tmp_path / "box.dae").write_bytes(trimesh.exchange.dae.export_collada(box))
    m = load_mesh(tmp_path / "box.dae")
    assert m.triangles == 12
    np.testing.assert_allclose(m.vertices.max(axis=0) - m.vertices.min(axis=0), [1, 2, 3], atol=1e-6)
    assert m.colors is not None
    np.testing.assert_allclose(m.colors[0], [200 / 255, 30 / 255, 40 / 255, 1.0], atol=1e-3)
    v, f = cube()
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    (tmp_path / "cube.obj").write_text("\n".join(lines) + "\n")
    assert load_mesh(tmp_path / "cube.obj").triangles == 12


@pytest.mark.parametrize("content", [b"", b"solid x\nthis is not an stl\n", b"\x00" * 84 + b"\xff" * 13])
def test_unreadable_or_missing_meshes_fall_back_without_raising(tmp_path: Path, content: bytes) -> None:
    root = tmp_path / "my_robot"
    write_stl(root / "meshes" / "cube.stl", *cube())
    (root / "urdf").mkdir()
    (root / "urdf" / "r.urdf").write_text(
        ROBOT.replace("package://other/meshes/nowhere.stl", "meshes/broken.stl").replace(
            '<visual><geometry><mesh filename="https://example.com/cube.stl"/></geometry></visual>', ""
        )
    )
    (root / "urdf" / "meshes").mkdir()
    (root / "urdf" / "meshes" / "broken.stl").write_bytes(content)
    with pytest.raises(MeshLoadError, match=r"broken\.stl"):
        load_mesh(root / "urdf" / "meshes" / "broken.stl")
    imp = import_urdf(root / "urdf" / "r.urdf")
    lv = load_visuals(imp.visuals)
    assert set(lv.failed) == {"tip"}  # "meshes/cube.stl" is not beside the URDF either
    assert "tip" in lv.note and "capsules" in lv.note and "\n" not in lv.note
    assert {p.link for p in lv.parts} == {"base", "arm"}
    with pytest.raises(MeshLoadError, match="cannot open"):
        load_mesh(tmp_path / "nope.stl")


def test_the_shipped_panda_has_all_its_meshes_in_every_clone() -> None:
    imp = import_urdf(PANDA_URDF)
    assert imp.end_effector == "panda_hand_tcp"  # the hand's grasp frame, between the finger tips
    vis = imp.visuals
    assert vis.missing == ()
    assert {g.link for g in vis.meshes} == {*(f"panda_link{i}" for i in range(8)), "panda_hand"} | {
        "panda_leftfinger",
        "panda_rightfinger",
    }
    lv = load_visuals(vis)
    assert lv.failed == {} and lv.note == "" and len(lv.parts) == 11
    assert lv.triangles == 2364 <= ROBOT_TRIANGLE_BUDGET
    # both fingers share one file (loaded once); the right one is turned half a turn about z
    left, right = (p for p in lv.parts if "finger" in p.link)
    assert left.mesh is right.mesh
    np.testing.assert_allclose(right.T_link_mesh[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)


def test_the_panda_preset_is_the_urdf_with_real_limits_and_a_full_pose_goal() -> None:
    scene = load_scene(preset_path("panda"))
    m = scene.model
    assert scene.visuals is not None and scene.model_ref == {"urdf": "../robots/panda/urdf/panda.urdf"}
    (goal,) = scene.goals
    assert goal.kind is GoalKind.POSE and goal.site == "panda_hand_tcp"
    k = m.dof_names.index("panda_joint4")
    assert (m.lower[k], m.upper[k]) == (-3.0718, -0.0698)  # Franka's published limits
    assert scene.settings["locked"] == ["panda_finger_joint1", "panda_finger_joint2"]
    dh = load_scene(preset_path("panda_dh"))  # the DH table stays, for the lessons that need DH
    assert dh.model.site_names == ("flange",) and dh.visuals is None


def test_the_panda_preset_solves_full_poses_from_home() -> None:
    scene = load_scene(preset_path("panda"))
    m = scene.model
    s = m.site_index("panda_hand_tcp")
    rng = np.random.default_rng(17)
    lo, hi = m.lower.copy(), m.upper.copy()
    home = scene.start_q
    solved = 0
    for _ in range(20):
        q_true = rng.uniform(lo, hi)
        q_true[7:] = home[7:]
        T = site_transforms(m, forward_kinematics(m, q_true), [s])[0]
        # restarts get a generous wall-clock budget: 17 of 20 converged at load average 9 with the
        # default 0.1 s (the budget, not the solver, ran out)
        res = solve(scene.problem((pose_goal("panda_hand_tcp", T),)), home, LMParams(restart_budget=5.0))
        T_got = site_transforms(m, forward_kinematics(m, res.q), [s])[0]  # judged by our own FK
        c = (np.trace(T_got[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        angle = float(np.arccos(np.clip(c, -1.0, 1.0)))
        ok = bool(np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < 1e-4 and angle < 1e-3)
        assert ok == (res.status.value == "converged"), res.status
        assert np.all(res.q >= lo - 1e-9) and np.all(res.q <= hi + 1e-9)
        np.testing.assert_allclose(res.q[7:], home[7:])  # the locked fingers never moved
        solved += ok
    assert solved >= 19, solved  # LM with restarts: 20 of 20 here


def test_ikplay_check_names_the_missing_meshes(robot_dir: Path) -> None:
    from ikcore.io.check import check_file

    ok, lines = check_file(robot_dir / "urdf" / "r.urdf")
    assert ok  # a missing mesh never refuses the robot
    missing = [ln for ln in lines if "drawn as capsules" in ln]
    assert any("nowhere.stl" in ln and ln.startswith("warning: ") for ln in missing), lines
    ok, lines = check_file(PANDA_URDF)
    assert ok and not any("drawn as capsules" in ln for ln in lines)
