"""A self-contained demo ``build`` callback: a planar 2-link arm in the x-z plane.

Draws link capsules, pin-joint discs, a target sphere, a ghost (alternative elbow) solution,
the translucent reachable annulus, grid and axes, plus an ImGui window with a button, a slider
and an ImPlot line plot with a log-scale y axis (optionally an ImGuizmo gizmo on the target).
Unhandled mouse input orbits (left drag), pans (right/middle drag) and zooms (wheel) the camera.

Used by the render tests, the benchmark and as a smoke test for hosts::

    python -m app.cli.demo /tmp/demo.png          # headless EGL
    python -m app.cli.demo --planar /tmp/demo2d.png
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui, implot
from imgui_bundle.imguizmo import im_guizmo

from app.base.camera import OrbitCamera
from app.base.events import MouseButton, MouseMove, MouseWheel
from app.loop.frame_runner import FrameInput, FrameOutput
from app.render.draw_list import SceneBuilder

LINK_RGB = (0.96, 0.62, 0.22)
"""Link colour (warm orange, sRGB)."""
JOINT_RGB = (0.30, 0.33, 0.39)
TARGET_RGB = (0.22, 0.86, 0.68)
GHOST_RGBA = (0.55, 0.70, 1.00, 0.30)
WORKSPACE_RGBA = (0.35, 0.60, 0.98, 0.10)

WINDOW_POS = (12.0, 12.0)
WINDOW_SIZE = (340.0, 306.0)


def _annulus(r_in: float, r_out: float, n: int = 96) -> np.ndarray:
    """Triangles (6n, 3) of an annulus in the x-z plane centred at the origin."""
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    c, s = np.cos(a), np.sin(a)
    inner = np.stack([r_in * c, np.zeros_like(c), r_in * s], axis=1)
    outer = np.stack([r_out * c, np.zeros_like(c), r_out * s], axis=1)
    quads = np.stack([inner[:-1], outer[:-1], outer[1:], inner[:-1], outer[1:], inner[1:]], axis=1)
    return quads.reshape(-1, 3)


@dataclass
class DemoApp:
    """State of the demo plus its ``build`` callback (``host.run(demo.build, ...)``).

    Attributes record what the callback saw, for tests: ``clicks`` (button presses),
    ``view_events`` (all forwarded events), ``window_rect`` / ``button_rect`` (x, y, w, h in
    pixels of the ImGui window and of its "Solve" button).
    """

    l1: float = 0.45
    l2: float = 0.35
    q1: float = math.radians(35.0)
    q2_deg: float = -70.0
    target: tuple[float, float, float] = (0.62, 0.0, 0.18)
    planar: bool = False
    show_gizmo: bool = False
    camera: OrbitCamera = field(
        default_factory=lambda: OrbitCamera(
            target=(0.22, 0.0, 0.12), distance=1.75, azimuth=math.radians(-64), elevation=math.radians(20)
        )
    )
    clicks: int = 0
    view_events: list = field(default_factory=list)
    window_rect: tuple[float, float, float, float] | None = None
    button_rect: tuple[float, float, float, float] | None = None
    gizmo_drawn: bool = False
    _drag: int | None = None
    _last: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.planar:
            self.camera = OrbitCamera.planar_xz(target=(0.15, 0.0, 0.2), half_height=0.75)

    # ------------------------------------------------------------------ kinematics
    def joints(self, elbow_flip: bool = False) -> np.ndarray:
        """Base, elbow and tip positions (3, 3) in metres; ``elbow_flip`` gives the other
        elbow solution reaching the same tip (the ghost arm)."""
        q1, q2 = self.q1, math.radians(self.q2_deg)
        if elbow_flip:
            tip = self.joints()[2]
            q2 = -q2
            q1 = math.atan2(tip[2], tip[0]) - math.atan2(
                self.l2 * math.sin(q2), self.l1 + self.l2 * math.cos(q2)
            )
        p0 = np.zeros(3)
        p1 = p0 + self.l1 * np.array([math.cos(q1), 0.0, math.sin(q1)])
        p2 = p1 + self.l2 * np.array([math.cos(q1 + q2), 0.0, math.sin(q1 + q2)])
        return np.stack([p0, p1, p2])

    def link_midpoints(self) -> np.ndarray:
        """Midpoints (2, 3) of the two links (metres)."""
        j = self.joints()
        return (j[:-1] + j[1:]) / 2

    # ------------------------------------------------------------------ scene
    def scene(self):  # -> SceneDrawList
        """The 3D draw list for the current state."""
        b = SceneBuilder()
        j = self.joints()
        b.cylinder([0, 0, 0.012], [0, 0, 1], 0.10, 0.012, (0.22, 0.24, 0.28))
        b.capsule(j[0], j[1], 0.032, LINK_RGB).capsule(j[1], j[2], 0.028, LINK_RGB)
        for p, r in ((j[0], 0.052), (j[1], 0.046)):
            b.cylinder(p, [0, 1, 0], r, 0.042, JOINT_RGB)
        b.sphere(j[2], 0.03, (0.85, 0.87, 0.9))
        g = self.joints(elbow_flip=True)
        b.capsule(g[0], g[1], 0.03, GHOST_RGBA).capsule(g[1], g[2], 0.026, GHOST_RGBA)
        b.sphere(self.target, 0.034, TARGET_RGB)
        b.line(j[2], self.target, (0.22, 0.86, 0.68, 0.8), 1.5)
        T = np.eye(4)
        T[:3, 3] = j[2]
        b.frame(T, length=0.09, width=2.0, on_top=True)
        b.triangles(_annulus(abs(self.l1 - self.l2), self.l1 + self.l2), WORKSPACE_RGBA)
        return b.build(grid_plane="xz" if self.planar else "xy")

    # ------------------------------------------------------------------ input
    def _handle_view_events(self, fi: FrameInput) -> None:
        cam = self.camera
        for e in fi.view_events:
            self.view_events.append(e)
            if isinstance(e, MouseButton):
                if e.pressed and self._drag is None:
                    self._drag = e.button
                elif not e.pressed and e.button == self._drag:
                    self._drag = None
            elif isinstance(e, MouseMove):
                if self._last is not None and self._drag is not None:
                    dx, dy = e.x - self._last[0], e.y - self._last[1]
                    if self._drag == 0 and not cam.orthographic:
                        cam = cam.orbit(dx, dy)
                    else:
                        cam = cam.pan(dx, dy, fi.height)
                self._last = (e.x, e.y)
            elif isinstance(e, MouseWheel):
                cam = cam.zoom(e.dy)
        self.camera = cam

    # ------------------------------------------------------------------ ui
    def _ui(self, fi: FrameInput) -> None:
        imgui.set_next_window_pos(imgui.ImVec2(*WINDOW_POS), imgui.Cond_.always)
        imgui.set_next_window_size(imgui.ImVec2(*WINDOW_SIZE), imgui.Cond_.always)
        imgui.begin("ikplay demo", None, imgui.WindowFlags_.no_collapse)
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        self.window_rect = (pos.x, pos.y, size.x, size.y)
        imgui.text(f"2-link planar arm   frame {fi.frame_index}")
        if imgui.button("Solve"):
            self.clicks += 1
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        self.button_rect = (lo.x, lo.y, hi.x - lo.x, hi.y - lo.y)
        imgui.same_line()
        imgui.text(f"clicks: {self.clicks}")
        _, self.q2_deg = imgui.slider_float("elbow (deg)", self.q2_deg, -150.0, 150.0)
        if implot.begin_plot("residual", imgui.ImVec2(-1, 190)):
            implot.setup_axes("iteration", "|e|")
            implot.setup_legend(implot.Location_.north_east)
            implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
            k = np.arange(40, dtype=np.float64)
            res = np.ascontiguousarray(10.0 ** (-k / 5.0) * (1.0 + 0.4 * np.sin(k)))
            implot.plot_line("DLS", k, res)
            implot.plot_line("LM", k, np.ascontiguousarray(res * 10.0 ** (-k / 12.0)))
            implot.end_plot()
        imgui.end()
        if self.show_gizmo:
            io = imgui.get_io()
            im_guizmo.set_orthographic(self.camera.orthographic)
            im_guizmo.set_drawlist(imgui.get_background_draw_list())
            im_guizmo.set_rect(0, 0, io.display_size.x, io.display_size.y)
            view = im_guizmo.Matrix16(self.camera.view_matrix().T.flatten().tolist())
            proj = im_guizmo.Matrix16(self.camera.projection_matrix(fi.aspect).T.flatten().tolist())
            m = np.eye(4, dtype=np.float32)
            m[:3, 3] = self.target
            obj = im_guizmo.Matrix16(m.T.flatten().tolist())
            if im_guizmo.manipulate(view, proj, im_guizmo.OPERATION.translate, im_guizmo.MODE.world, obj):
                t = np.asarray(obj.values, dtype=np.float64).reshape(4, 4).T[:3, 3]
                self.target = (float(t[0]), float(t[1]), float(t[2]))
            self.gizmo_drawn = True

    def build(self, fi: FrameInput) -> FrameOutput:
        """The frame callback: handle forwarded input, build the UI, return scene + camera."""
        self._handle_view_events(fi)
        self._ui(fi)
        return FrameOutput(scene=self.scene(), camera=self.camera)


def main(argv: list[str] | None = None) -> int:
    """Render the demo headless to a PNG: ``python -m app.cli.demo [--planar] OUT.png``."""
    from app.hosts.headless import HeadlessHost

    args = list(sys.argv[1:] if argv is None else argv)
    planar = "--planar" in args
    args = [a for a in args if a != "--planar"]
    out = args[0] if args else "/tmp/demo.png"
    demo = DemoApp(planar=planar)
    with HeadlessHost(1280, 720) as host:
        host.run(demo.build, 3)
        host.save_png(out)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
