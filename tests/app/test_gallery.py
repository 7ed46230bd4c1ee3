"""File › Robots (app.view.thumbnails, app.ui.gallery): every gallery robot renders headless (EGL), not
blank and framed; thumbnails are cached per user; the window lists the robots and opens one;
goldens of ur5, talos, solo12 and so101. Needs the robots extra (the test setup installs it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.base.events import MouseButton, MouseMove
from app.cli.render import render_state
from app.features.scenes import load_gallery_robot, load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.testing.pytest_plugin import GoldenChecker
from app.view import thumbnails as gallery
from ikcore import robots
from ikcore.robots import GALLERY

if robots.data_dir() is None:  # installed by the test setup: its absence fails, never skips
    raise RuntimeError(f"the gallery tests need the robots extra: {robots.INSTALL_HINT}")

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _robot_box(img: np.ndarray) -> tuple[float, int, int, int, int]:
    """(fraction of pixels that are not the background, x0, x1, y0, y1 of those pixels)."""
    bg = img[0, 0].astype(int)
    mask = np.any(np.abs(img.astype(int) - bg) > 8, axis=2)
    ys, xs = np.nonzero(mask)
    return float(mask.mean()), int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())


def test_every_gallery_robot_renders_headless_not_blank_and_framed(host: HeadlessHost) -> None:
    w, h = gallery.THUMB_SIZE
    bad = []
    for name in sorted(GALLERY):
        img = gallery.render_thumbnail(host.runner, name)
        assert img.shape == (h, w, 3)
        fill, x0, x1, y0, y1 = _robot_box(img)
        # not blank, and the whole robot inside the picture (a pixel of margin on every side)
        if not (fill > 0.01 and x0 >= 1 and y0 >= 1 and x1 <= w - 2 and y1 <= h - 2):
            bad.append((name, round(fill, 4), x0, x1, y0, y1))
    assert not bad, bad


def test_the_window_frames_every_gallery_robot_with_its_meshes_inside_the_view() -> None:
    """The 3D view's framing (app.view.framing) keeps each drawn mesh's box inside the view of a
    1280x720 window with the panels docked (the Talos head and the Solo's body were cut by the
    view's edge before the meshes were framed)."""
    from app.playground import Playground
    from app.view.framing import frame_camera, robot_mesh_points
    from app.view.scene_view import mesh_note

    size = (1280, 720)
    bad, skeletons = [], set()
    for name in sorted(GALLERY):
        state = load_gallery_robot(name)
        rect = Playground(state).view_rect(*size)
        pts = robot_mesh_points(state)
        if not len(pts):  # no mesh ships with it, or none is found: the skeleton, and a UI note
            skeletons.add(name)
            assert not state.scene.visuals.meshes or "drawn as capsules" in mesh_note(state), name
            continue
        cam = frame_camera(state, size, rect)
        px, depth = cam.project(pts, *size)
        x, y, w, h = rect
        inside = (px[:, 0] >= x) & (px[:, 0] <= x + w) & (px[:, 1] >= y) & (px[:, 1] <= y + h)
        if not (np.all(inside) and np.all(depth > 0)):
            bad.append((name, int((~inside).sum())))
    assert not bad, bad
    # these two ship without visuals, Romeo LAAS's URDF names meshes of an SDK outside the package
    assert skeletons == {"simple_humanoid", "simple_humanoid_classical", "romeo_laas_small"}


def test_a_thumbnail_is_rendered_once_and_then_read_from_the_per_user_cache(
    host: HeadlessHost, _own_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = gallery.load_or_render(host.runner, "ur5")
    path = gallery.thumbnail_path("ur5")
    assert path.is_file() and path.parent == _own_cache / "ikplay" / "thumbnails"
    assert "erd6." in path.name  # a new robot package renders afresh

    def no_render(*_a: object, **_k: object) -> np.ndarray:
        raise AssertionError("rendered again although cached")

    monkeypatch.setattr(gallery, "render_thumbnail", no_render)
    np.testing.assert_array_equal(gallery.load_or_render(host.runner, "ur5"), first)
    path.write_bytes(b"not a png")  # a broken cache file is rendered again, not shown
    monkeypatch.undo()
    monkeypatch.setenv("XDG_CACHE_HOME", str(_own_cache))
    np.testing.assert_array_equal(gallery.load_or_render(host.runner, "ur5"), first)


def _click(host: HeadlessHost, app: Playground, box: tuple[float, float, float, float]) -> None:
    x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    for ev in ([MouseMove(x, y)], [MouseButton(0, True)], [MouseButton(0, False)], [], []):
        host.frame(ev, 1 / 60, app.build)


def test_file_robots_lists_the_robots_with_thumbnails_and_opens_one_set_up_for_ik(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    app.scratch.show_robots = True
    book = gallery.ThumbnailBook()
    host.run(app.build, frames=2)
    made = [book.step(host.runner, app.scratch, wait=True) for _ in range(3)]
    assert made == sorted(GALLERY)[:3]  # one new thumbnail per call, in list order
    assert all(isinstance(app.scratch.robot_thumbs[n][0], int) for n in made)
    assert app.scratch.robot_info["a1"] == ("12+6", "FL_foot, FR_foot, RL_foot, RR_foot")
    assert len(app.scratch.robot_info) == 3  # one robot at a time, prepared off the GL thread
    host.run(app.build, frames=2)
    assert "a1" in app.scratch.robot_hit_boxes
    _click(host, app, app.scratch.robot_hit_boxes["a1"])
    state = app.state
    assert not app.scratch.show_robots  # the window closes when a robot opens
    assert state.scene_name == "a1" and state.scene.model_ref == {"robot": "example-robot-data:a1"}
    assert sum(1 for g in state.goals if g.hard) == 4  # four feet planted
    assert state.result is not None and state.result.status.value == "converged"
    book.release(host.runner)
    app.scratch.show_robots = False
    assert book.step(host.runner, app.scratch) is None  # nothing is rendered while it is closed


def test_without_the_extra_the_window_names_the_install_line(
    host: HeadlessHost, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(robots, "data_dir", lambda: None)
    app = Playground(load_preset("two_link"))
    app.scratch.show_robots = True
    host.run(app.build, frames=2)
    assert app.state.error is None or "internal error" not in app.state.error
    assert gallery.ThumbnailBook().step(host.runner, app.scratch) is None
    assert not app.scratch.robot_hit_boxes


def test_a_gallery_robot_opens_with_its_loader_notes_in_the_model_panel_not_the_status_line() -> None:
    state = load_gallery_robot("talos")
    assert state.message == "" and any("mimics" in w for w in state.scene.warnings)


@pytest.mark.parametrize("name", ["ur5", "talos", "solo12", "so101"])
def test_golden_gallery_robot(name: str, golden: GoldenChecker) -> None:
    state = load_gallery_robot(name)
    state.ui.panels = False
    # the robot and its goals only: the ghosts and the workspace are found within time budgets,
    # so on a loaded machine they differ between runs (the ur5 golden did, by 0.16 % of pixels)
    state.ui.show_solutions = state.ui.show_workspace = False
    golden.check(render_state(state, (640, 400)), f"gallery_{name}")
