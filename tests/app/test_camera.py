"""Tests for the orbit camera (pure numpy, no GL)."""

import math

import numpy as np
import pytest

from app.base.camera import OrbitCamera, ray_plane_intersection

W, H = 1280, 720


def _cameras() -> list[OrbitCamera]:
    return [
        OrbitCamera(target=(0.1, -0.2, 0.3), distance=2.5),
        OrbitCamera(azimuth=2.0, elevation=-0.4, fov_y=60.0),
        OrbitCamera(target=(0.0, 0.0, 0.4), orthographic=True, ortho_half_height=0.8),
        OrbitCamera.planar_xz(target=(0.2, 0.0, 0.3), half_height=0.7),
    ]


def _dist_point_ray(p, o, d):
    v = p - o
    return float(np.linalg.norm(v - (v @ d) * d))


@pytest.mark.parametrize("cam", _cameras(), ids=["persp", "persp2", "ortho", "planar"])
def test_project_then_ray_passes_through_point(cam: OrbitCamera) -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, size=(20, 3)) + np.asarray(cam.target)
    px, depth = cam.project(pts, W, H)
    assert px.shape == (20, 2) and depth.shape == (20,)
    assert np.all(depth > 0)
    for p, (x, y) in zip(pts, px, strict=True):
        o, d = cam.screen_ray(x, y, W, H)
        assert abs(np.linalg.norm(d) - 1) < 1e-9
        assert _dist_point_ray(p, o, d) < 1e-5
        # the point is in front of the ray origin
        assert (p - o) @ d > 0


@pytest.mark.parametrize("cam", _cameras(), ids=["persp", "persp2", "ortho", "planar"])
def test_target_projects_to_centre(cam: OrbitCamera) -> None:
    px, depth = cam.project(np.asarray(cam.target), W, H)
    np.testing.assert_allclose(px[0], [W / 2, H / 2], atol=1e-3)
    assert depth[0] == pytest.approx(cam.distance, rel=1e-5)


def test_matrices_are_float32_opengl() -> None:
    cam = OrbitCamera()
    v, p = cam.view_matrix(), cam.projection_matrix(16 / 9)
    assert v.dtype == np.float32 and p.dtype == np.float32 and v.shape == p.shape == (4, 4)
    # the eye maps to the origin of eye space, the target to -distance on the z axis
    e = v @ np.append(cam.eye, 1.0)
    np.testing.assert_allclose(e[:3], 0, atol=1e-5)
    t = v @ np.append(cam.target, 1.0)
    np.testing.assert_allclose(t[:3], [0, 0, -cam.distance], atol=1e-5)
    # near plane -> ndc z = -1, far plane -> +1
    near, far = cam.clip_planes()
    for z, expect in ((near, -1.0), (far, 1.0)):
        c = p @ np.array([0, 0, -z, 1.0])
        assert c[2] / c[3] == pytest.approx(expect, abs=1e-4)


def test_z_up_and_planar_axes() -> None:
    cam = OrbitCamera(elevation=0.3)
    right, up, fwd = cam.basis()
    assert up[2] > 0 and abs(right[2]) < 1e-12
    np.testing.assert_allclose(np.cross(right, up), -fwd, atol=1e-12)
    planar = OrbitCamera.planar_xz()
    px, _ = planar.project(np.array([[1.0, 0, 0], [0, 0, 1.0]]), W, H)
    # +x goes right, +z goes up on screen
    assert px[0, 0] > W / 2 and abs(px[0, 1] - H / 2) < 1e-3
    assert px[1, 1] < H / 2 and abs(px[1, 0] - W / 2) < 1e-3


def test_orbit_keeps_distance_and_target() -> None:
    cam = OrbitCamera(target=(0.3, 0.1, 0.2), distance=2.0)
    c2 = cam.orbit(120, -45)
    assert c2 is not cam and cam.azimuth != c2.azimuth
    assert np.linalg.norm(c2.eye - np.asarray(c2.target)) == pytest.approx(2.0)
    assert c2.target == cam.target
    # elevation stays clamped below the pole
    c3 = cam.orbit(0, 1e6)
    assert c3.elevation < math.pi / 2
    assert np.isfinite(c3.view_matrix()).all()


def test_pan_moves_point_with_cursor() -> None:
    for cam in (OrbitCamera(), OrbitCamera(orthographic=True, ortho_half_height=0.6)):
        p = np.asarray(cam.target)
        c2 = cam.pan(40, -25, H)
        px0, _ = cam.project(p, W, H)
        px1, _ = c2.project(p, W, H)
        np.testing.assert_allclose(px1[0] - px0[0], [40, -25], atol=1e-3)
        assert c2.distance == cam.distance


def test_zoom_and_reset() -> None:
    cam = OrbitCamera(distance=2.0)
    zin = cam.zoom(2)
    assert zin.distance < cam.distance
    assert cam.zoom(-1).distance > cam.distance
    back = zin.orbit(30, 10).pan(5, 5, H).reset()
    assert back == cam
    o = OrbitCamera(orthographic=True, ortho_half_height=1.0).zoom(1)
    assert o.ortho_half_height < 1.0


def test_fit_contains_box() -> None:
    lo, hi = np.array([-0.2, -0.1, 0.0]), np.array([0.8, 0.3, 0.9])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    for cam in (OrbitCamera(), OrbitCamera.planar_xz()):
        f = cam.fit(corners, (W, H))
        px, depth = f.project(corners, W, H)
        assert np.all(depth > 0)
        assert np.all((px >= -1e-3) & (px <= np.array([W, H]) + 1e-3))
        # centred: the projected box's middle is the frame's middle
        np.testing.assert_allclose((px.min(axis=0) + px.max(axis=0)) / 2, [W / 2, H / 2], atol=0.5)
        assert f.orbit(50, 0).reset() == f  # fit sets the home view


def test_with_projection_keeps_scale() -> None:
    cam = OrbitCamera()
    o = cam.with_projection(True)
    assert o.orthographic
    assert o.world_per_pixel(H) == pytest.approx(cam.world_per_pixel(H))
    assert o.with_projection(False).distance == pytest.approx(cam.distance)


def test_ray_plane_intersection() -> None:
    p = ray_plane_intersection([0, 0, 1], [0, 0, -1], [0, 0, 0], [0, 0, 1])
    np.testing.assert_allclose(p, [0, 0, 0])
    assert ray_plane_intersection([0, 0, 1], [1, 0, 0], [0, 0, 0], [0, 0, 1]) is None
    assert ray_plane_intersection([0, 0, 1], [0, 0, 1], [0, 0, 0], [0, 0, 1]) is None
    cam = OrbitCamera()
    o, d = cam.screen_ray(W / 2, H / 2, W, H)
    hit = ray_plane_intersection(o, d, cam.target, [0, 0, 1])
    np.testing.assert_allclose(hit, cam.target, atol=1e-9)


def test_bad_input_raises() -> None:
    with pytest.raises(ValueError, match="aspect"):
        OrbitCamera().projection_matrix(0)
    with pytest.raises(ValueError, match="target"):
        OrbitCamera(target=(0, 0))  # type: ignore[arg-type]
