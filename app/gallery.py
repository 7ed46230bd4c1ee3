"""File › Robots: thumbnails of the gallery robots (:mod:`ikcore.robots`), rendered on first use
and cached per user.

A thumbnail is the robot at home, framed (:meth:`app.camera.OrbitCamera.fit` on its drawn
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
THUMB_VERSION = 1
"""bumped when the thumbnails' look changes (older cached files are then ignored)."""
THUMB_MARGIN_PX = 8.0
"""free pixels between the robot and the thumbnail's edge."""


def figure_points(draw: Any, camera: Any) -> np.ndarray:
    """(N, 3) what a thumbnail frames: the drawn robot — capsules, spheres, cylinders and lines
    (frames) of a :class:`~app.render.scene.SceneDrawList` — each point pushed out by its radius along the
    camera's right and up axes, so the silhouette and not only the skeleton fits (the reach of
    the goals, which the window frames too, is left out: an arm would be a speck in it)."""
    right, up, _ = camera.basis()
    centres = [np.asarray(draw.capsule_ends, float).reshape(-1, 3), np.asarray(draw.sphere_centre, float)]
    radii = [np.repeat(np.asarray(draw.capsule_radius, float), 2), np.asarray(draw.sphere_radius, float)]
    centres.append(np.asarray(draw.cylinder_centre, float))
    radii.append(np.asarray(draw.cylinder_radius, float) + np.asarray(draw.cylinder_half_length, float))
    centres.append(np.asarray(draw.line_segments, float).reshape(-1, 3))  # target and site frames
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
    :class:`~app.frame_runner.FrameRunner`, the window's or a headless host's) into an
    offscreen target; returns (H, W, 3) uint8, top row first."""
    import moderngl

    from app.render.gpu import release_framebuffers
    from app.render.target import SceneTarget
    from app.scenes import load_gallery_robot
    from app.view import build_draw_list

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


class ThumbnailBook:
    """Thumbnails as ImGui textures, filled in while File › Robots is open.

    :meth:`step` (called by the host between frames) opens at most one robot per call and makes
    its texture — from the cache, or rendered — writing ``{name: (texture id, w, h)}`` into the
    panel's scratch (``scratch.robot_thumbs``) and its DOF and end effectors into
    ``scratch.robot_info``; a robot that fails gets ``None`` and the reason there, never a crash.
    (Opening all 67 robots at once took 25 s here: one per frame keeps the window live.)"""

    def __init__(self) -> None:
        self.textures: dict[str, Any] = {}
        self.errors: dict[str, str] = {}

    def step(self, runner: Any, scratch: Any) -> str | None:
        """Make the next missing thumbnail; returns its name (None when none is missing or the
        window is closed)."""
        if not getattr(scratch, "show_robots", False):
            return None
        from ikcore.errors import IkError
        from ikcore.robots import data_dir, list_robots, open_robot

        if data_dir() is None:
            return None
        for r in list_robots():
            if r.name in self.textures or r.name in self.errors:
                continue
            try:
                setup = open_robot(r.name)  # (cached) the list's DOF and end effectors
                dof = f"{setup.model.nq - 6}+6" if r.free_root else str(setup.model.nq)
                scratch.robot_info[r.name] = (dof, ", ".join([*setup.feet, *setup.end_effectors]))
                img = load_or_render(runner, r.name)
            except IkError as exc:
                self.errors[r.name] = str(exc)
                scratch.robot_thumbs[r.name] = None
                scratch.robot_info.setdefault(r.name, ("?", f"cannot be opened: {exc}"))
                return r.name
            h, w = img.shape[:2]
            tex = runner.ctx.texture((w, h), 3, np.ascontiguousarray(img).tobytes())
            self.textures[r.name] = tex
            scratch.robot_thumbs[r.name] = (runner.imgui_renderer.register_texture(tex), w, h)
            return r.name
        return None

    def release(self, runner: Any) -> None:
        """Free the textures."""
        for tex in self.textures.values():
            runner.imgui_renderer.unregister_texture(tex.glo)
            tex.release()
        self.textures.clear()
