"""File › Robots: thumbnails of the gallery robots (:mod:`ikcore.robots`), rendered on first use
and cached per user.

A thumbnail is the robot at home, framed (:meth:`app.base.camera.OrbitCamera.fit` on its drawn
solids, :func:`figure_points`), drawn by the window's own scene renderer into an offscreen
target of :data:`THUMB_SIZE` — the same draw list the 3D view shows, without the grid and axes so
the robot stands out. It is saved as a PNG in :func:`cache_dir` (``$XDG_CACHE_HOME/ikplay/
thumbnails``, else ``~/.cache/ikplay/thumbnails``) under a name that carries the
example-robot-data version and :data:`THUMB_VERSION`, so a new robot package or a new look
renders afresh and nothing stale is shown. :class:`ThumbnailBook` turns cached or new PNGs into
ImGui textures, at most one new render per window frame (the window stays responsive while the
list fills in). No GL context of its own is created: a window cannot share its process with an
EGL context here (an EGL context next to a GLX window died with X BadAccess), so the window's context draws.
"""

from __future__ import annotations

import dataclasses
import os
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

THUMB_SIZE = (192, 144)
"""thumbnail (width, height) pixels."""
THUMB_VERSION = 2
"""bumped when the thumbnails' look changes (older cached files are then ignored)."""
THUMB_MARGIN_PX = 8.0
"""free pixels between the robot and the thumbnail's edge."""


def figure_points(draw: Any, camera: Any) -> np.ndarray:
    """(N, 3) what a thumbnail frames: the drawn robot — meshes (their boxes' corners), capsules,
    spheres, cylinders and lines (frames) of a :class:`~app.render.draw_list.SceneDrawList` — each
    point pushed out by its radius along the
    camera's right and up axes, so the silhouette and not only the skeleton fits (the reach of
    the goals, which the window frames too, is left out: an arm would be a speck in it)."""
    from app.view.framing import mesh_box_corners

    right, up, _ = camera.basis()
    centres = [np.asarray(draw.capsule_ends, float).reshape(-1, 3), np.asarray(draw.sphere_centre, float)]
    radii = [np.repeat(np.asarray(draw.capsule_radius, float), 2), np.asarray(draw.sphere_radius, float)]
    centres.append(np.asarray(draw.cylinder_centre, float))
    radii.append(np.asarray(draw.cylinder_radius, float) + np.asarray(draw.cylinder_half_length, float))
    centres.append(np.asarray(draw.line_segments, float).reshape(-1, 3))  # target and site frames
    radii.append(np.zeros(len(centres[-1])))
    centres.append(mesh_box_corners(draw.meshes, draw.mesh_index, draw.mesh_transform))
    radii.append(np.zeros(len(centres[-1])))
    c, r = np.concatenate(centres), np.concatenate(radii)[:, None]
    pts = np.concatenate([c + r * right, c - r * right, c + r * up, c - r * up])
    return pts[np.all(np.isfinite(pts), axis=1)]


def cache_dir() -> Path:
    """The per-user folder of rendered thumbnails (not created here)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ikplay" / "thumbnails"


def thumbnail_path(name: str) -> Path:
    """Where the thumbnail of gallery robot ``name`` is cached."""
    try:
        version = metadata.version("example-robot-data")
    except metadata.PackageNotFoundError:
        version = "none"
    w, h = THUMB_SIZE
    return cache_dir() / f"{name}-erd{version}-v{THUMB_VERSION}-{w}x{h}.png"


def render_thumbnail(runner: Any, name: str, size: tuple[int, int] = THUMB_SIZE) -> np.ndarray:
    """Draw gallery robot ``name`` at home with ``runner``'s scene renderer (a
    :class:`~app.loop.frame_runner.FrameRunner`, the window's or a headless host's) into an
    offscreen target; returns (H, W, 3) uint8, top row first."""
    import moderngl

    from app.features.scenes import load_gallery_robot
    from app.render.gpu import release_framebuffers
    from app.render.target import SceneTarget
    from app.view.scene_view import build_draw_list

    state = load_gallery_robot(name)
    state.ui.panels = False
    draw = dataclasses.replace(build_draw_list(state), show_grid=False, show_axes=False)
    state.camera = state.camera.fit(figure_points(draw, state.camera), size, None, margin_px=THUMB_MARGIN_PX)
    ctx: moderngl.Context = runner.ctx
    target = SceneTarget(ctx, msaa=runner.target.msaa)
    rb = ctx.renderbuffer(size, 3)
    fbo = ctx.framebuffer(color_attachments=[rb])
    try:
        target.ensure(size)
        runner.scene_renderer.render(draw, state.camera, target)
        target.present(fbo)
        ctx.finish()
        data = fbo.read(components=3, alignment=1)
    finally:
        release_framebuffers(ctx, [fbo, rb])
        target.release()
    w, h = size
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1].copy()


def load_or_render(runner: Any, name: str) -> np.ndarray:
    """The cached thumbnail of ``name``, rendering (and caching) it when there is none or the
    cached file cannot be read. A cache that cannot be written is only skipped."""
    from PIL import Image

    path = thumbnail_path(name)
    if path.is_file():
        try:
            with Image.open(path) as im:
                img = np.asarray(im.convert("RGB"))
            if img.shape[:2] == (THUMB_SIZE[1], THUMB_SIZE[0]):
                return img
        except OSError:
            pass  # a broken cache file is rendered again
    img = render_thumbnail(runner, name)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        Image.fromarray(img).save(tmp, format="PNG")
        os.replace(tmp, path)
    except OSError:
        pass
    return img


def prepare(name: str) -> tuple[str, str]:
    """The CPU part of a thumbnail, safe off the GL thread: open the robot and load its meshes
    (both cached, so the render that follows only draws). Returns its (DOF, end effectors) text
    for the list."""
    from app.view.scene_view import VIEW_TRIANGLE_BUDGET
    from ikcore.io.meshes import load_visuals
    from ikcore.robots import open_robot

    setup = open_robot(name)
    if setup.visuals is not None and setup.visuals.shapes and not thumbnail_path(name).is_file():
        load_visuals(setup.visuals, budget=VIEW_TRIANGLE_BUDGET)  # what the view draws
    free = setup.robot.free_root
    dof = f"{setup.model.nq - 6}+6" if free else str(setup.model.nq)
    return dof, ", ".join([*setup.feet, *setup.end_effectors])


class ThumbnailBook:
    """Thumbnails as ImGui textures, filled in while File › Robots is open.

    Opening a robot and loading its meshes takes from 0.1 s to tens of seconds (the B1's
    COLLADA meshes: 30 s on this loaded 2-core machine), so :func:`prepare` runs on one worker
    thread while the window goes on; :meth:`step` (called by the host between frames, on the GL
    thread) starts the next robot's preparation, and when one is ready draws (or reads from the
    cache) its thumbnail, makes its texture and writes ``{name: (texture id, w, h)}`` into the
    panel's scratch (``scratch.robot_thumbs``) and its DOF and end effectors into
    ``scratch.robot_info``. A robot that fails gets ``None`` and the reason there, never a crash.
    (Opening all 67 robots in the first frame froze the window for 25 s before, without meshes.)
    """

    def __init__(self) -> None:
        self.textures: dict[str, Any] = {}
        self.errors: dict[str, str] = {}
        self._pool: Any = None
        self._job: tuple[str, Any] | None = None

    def step(self, runner: Any, scratch: Any, *, wait: bool = False) -> str | None:
        """Advance the filling-in: returns the name of the robot whose thumbnail was made by
        this call, or None (still preparing, nothing missing, the window closed, or no extra).
        ``wait`` blocks until the next thumbnail is made (scripts and tests)."""
        if not getattr(scratch, "show_robots", False):
            return None
        from ikcore.robots import data_dir, list_robots

        if data_dir() is None:
            return None
        if self._job is None:
            todo = [
                r.name for r in list_robots() if r.name not in self.textures and r.name not in self.errors
            ]
            if not todo:
                return None
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ikplay-thumbnails")
            self._job = (todo[0], self._pool.submit(prepare, todo[0]))
        name, future = self._job
        if not (wait or future.done()):
            return None
        self._job = None
        try:
            scratch.robot_info[name] = future.result()
            img = load_or_render(runner, name)
        except Exception as exc:  # a robot that cannot be shown is listed with why, never a crash
            self.errors[name] = f"{type(exc).__name__}: {exc}"
            scratch.robot_thumbs[name] = None
            scratch.robot_info.setdefault(name, ("?", f"cannot be opened: {exc}"))
            return name
        h, w = img.shape[:2]
        tex = runner.ctx.texture((w, h), 3, np.ascontiguousarray(img).tobytes())
        self.textures[name] = tex
        scratch.robot_thumbs[name] = (runner.imgui_renderer.register_texture(tex), w, h)
        return name

    def release(self, runner: Any) -> None:
        """Free the textures and the worker thread."""
        for tex in self.textures.values():
            runner.imgui_renderer.unregister_texture(tex.glo)
            tex.release()
        self.textures.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
