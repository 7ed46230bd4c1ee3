"""The 3D view's draw list: plain data (numpy arrays, float32, world metres, sRGB colours with alpha
in [0, 1]) that the app fills each frame (:mod:`app.view`) and :class:`~app.render.scene.SceneRenderer`
draws; :class:`SceneBuilder` fills one primitive by primitive (demos, tests). No GL here."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.base.palette import DARK
from ikcore.io.meshes import MeshData

F32 = NDArray[np.float32]

DEFAULT_BACKGROUND = DARK.background
"""Dark neutral background, sRGB (the desk palette's, :mod:`app.base.palette`)."""
GRID_MINOR_RGBA = DARK.grid_minor
GRID_MAJOR_RGBA = DARK.grid_major


class SceneDataError(ValueError):
    """A :class:`SceneDrawList` field has the wrong shape; the message names the field."""


def _empty(*tail: int) -> F32:
    return np.zeros((0, *tail), dtype=np.float32)


@dataclass
class SceneDrawList:
    """Everything the 3D view draws in one frame (plain data, filled by the app).

    All arrays are float32 (other dtypes are converted), positions in world metres (Z up),
    colours ``rgba`` in sRGB with alpha in [0, 1]; alpha < 1 on capsules, spheres and cylinders
    selects the blended "ghost" pass.

    Attributes:
        capsule_ends: (N, 2, 3) segment end points (links).
        capsule_radius: (N,) metres.
        capsule_rgba: (N, 4).
        sphere_centre: (S, 3) (ball joints, targets, markers).
        sphere_radius: (S,) metres.
        sphere_rgba: (S, 4).
        cylinder_centre: (C, 3) (pin-joint discs, prismatic sleeves).
        cylinder_axis: (C, 3) unit axis.
        cylinder_radius: (C,) metres.
        cylinder_half_length: (C,) metres along the axis.
        cylinder_rgba: (C, 4).
        line_segments: (L, 2, 3) end points.
        line_rgba: (L, 4).
        line_width: (L,) pixels (any width; drawn as screen-space quads).
        line_on_top: (L,) bool; True draws the line over everything (axes, frames, overlays).
        tri_vertices: (3T, 3) translucent triangles (e.g. the reachable workspace).
        tri_rgba: (3T, 4) per-vertex colour.
        meshes: the triangle meshes the mesh instances use (a robot's visuals,
            :class:`ikcore.io.meshes.MeshData`; uploaded once each, then kept on the GPU).
        mesh_index: (M,) int, which of ``meshes`` each instance draws.
        mesh_transform: (M, 4, 4) mesh frame → world (may scale or mirror).
        mesh_rgba: (M, 4) instance colour; alpha < 1 selects the ghost pass.
        mesh_vertex_colors: (M,) 1 = multiply by the mesh's own vertex colours, 0 = ignore them.
        show_grid: draw the ground grid.
        grid_plane: ``"xy"`` (ground, z = 0) or ``"xz"`` (y = 0, for planar x-z models).
        grid_spacing: metres between minor grid lines (major lines every 10).
        show_axes: draw the world axes at the origin (x red, y green, z blue).
        axes_length: metres.
        background: sRGB clear colour.
        grid_minor_rgba, grid_major_rgba: the grid's minor and major line colours.
        background_alpha: the clear's alpha: 1 (opaque) or 0 for a figure on a transparent
            background (translucent primitives then leave premultiplied colour; see
            :func:`app.loop.export.straight_alpha`).
        view_rect: (x, y, w, h) framebuffer pixels, top-left origin: the part of the frame the
            3D view is visible in (e.g. between opaque panels). The whole frame is cleared, but
            geometry is only rasterised inside it — on a software renderer that is most of the
            cost. ``None`` = the whole frame.
    """

    capsule_ends: F32 = field(default_factory=lambda: _empty(2, 3))
    capsule_radius: F32 = field(default_factory=lambda: _empty())
    capsule_rgba: F32 = field(default_factory=lambda: _empty(4))
    sphere_centre: F32 = field(default_factory=lambda: _empty(3))
    sphere_radius: F32 = field(default_factory=lambda: _empty())
    sphere_rgba: F32 = field(default_factory=lambda: _empty(4))
    cylinder_centre: F32 = field(default_factory=lambda: _empty(3))
    cylinder_axis: F32 = field(default_factory=lambda: _empty(3))
    cylinder_radius: F32 = field(default_factory=lambda: _empty())
    cylinder_half_length: F32 = field(default_factory=lambda: _empty())
    cylinder_rgba: F32 = field(default_factory=lambda: _empty(4))
    line_segments: F32 = field(default_factory=lambda: _empty(2, 3))
    line_rgba: F32 = field(default_factory=lambda: _empty(4))
    line_width: F32 = field(default_factory=lambda: _empty())
    line_on_top: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    tri_vertices: F32 = field(default_factory=lambda: _empty(3))
    tri_rgba: F32 = field(default_factory=lambda: _empty(4))
    meshes: tuple[MeshData, ...] = ()
    mesh_index: NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    mesh_transform: F32 = field(default_factory=lambda: _empty(4, 4))
    mesh_rgba: F32 = field(default_factory=lambda: _empty(4))
    mesh_vertex_colors: F32 = field(default_factory=lambda: _empty())
    view_rect: tuple[int, int, int, int] | None = None
    show_grid: bool = True
    grid_plane: Literal["xy", "xz"] = "xy"
    grid_spacing: float = 0.1
    show_axes: bool = True
    axes_length: float = 0.25
    background: tuple[float, float, float] = DEFAULT_BACKGROUND
    background_alpha: float = 1.0
    grid_minor_rgba: tuple[float, float, float, float] = GRID_MINOR_RGBA
    grid_major_rgba: tuple[float, float, float, float] = GRID_MAJOR_RGBA

    def validate(self) -> None:
        """Check shapes; raise :class:`SceneDataError` naming the offending field."""
        groups = {
            "capsule": (("capsule_ends", (2, 3)), ("capsule_radius", ()), ("capsule_rgba", (4,))),
            "sphere": (("sphere_centre", (3,)), ("sphere_radius", ()), ("sphere_rgba", (4,))),
            "cylinder": (
                ("cylinder_centre", (3,)),
                ("cylinder_axis", (3,)),
                ("cylinder_radius", ()),
                ("cylinder_half_length", ()),
                ("cylinder_rgba", (4,)),
            ),
            "line": (
                ("line_segments", (2, 3)),
                ("line_rgba", (4,)),
                ("line_width", ()),
                ("line_on_top", ()),
            ),
            "tri": (("tri_vertices", (3,)), ("tri_rgba", (4,))),
            "mesh": (
                ("mesh_index", ()),
                ("mesh_transform", (4, 4)),
                ("mesh_rgba", (4,)),
                ("mesh_vertex_colors", ()),
            ),
        }
        for group, fields_ in groups.items():
            n = None
            for name, tail in fields_:
                a = np.asarray(getattr(self, name))
                if a.ndim != 1 + len(tail) or a.shape[1:] != tail:
                    raise SceneDataError(
                        f"SceneDrawList.{name} must have shape (N, {', '.join(map(str, tail))})".replace(
                            ", )", ")"
                        )
                        + f", got {a.shape}"
                    )
                if n is None:
                    n = a.shape[0]
                elif a.shape[0] != n:
                    raise SceneDataError(
                        f"SceneDrawList.{name} has {a.shape[0]} rows but "
                        f"{fields_[0][0]} has {n}; all {group}_* arrays need the same length"
                    )
        if len(self.tri_vertices) % 3:
            raise SceneDataError(
                f"SceneDrawList.tri_vertices needs a multiple of 3 rows, got {len(self.tri_vertices)}"
            )
        idx = np.asarray(self.mesh_index)
        if len(idx) and (idx.min() < 0 or idx.max() >= len(self.meshes)):
            raise SceneDataError(
                f"SceneDrawList.mesh_index must index SceneDrawList.meshes (0..{len(self.meshes) - 1}), "
                f"got {int(idx.min())}..{int(idx.max())}"
            )
        if self.grid_plane not in ("xy", "xz"):
            raise SceneDataError(f"SceneDrawList.grid_plane must be 'xy' or 'xz', got {self.grid_plane!r}")


class SceneBuilder:
    """Convenience accumulator for a :class:`SceneDrawList` (append items, then :meth:`build`).

    Colours are sRGB ``(r, g, b)`` or ``(r, g, b, a)`` in [0, 1].
    """

    def __init__(self) -> None:
        self._cap: list[list[float]] = []
        self._sph: list[list[float]] = []
        self._cyl: list[list[float]] = []
        self._lin: list[list[float]] = []
        self._tri_v: list[F32] = []
        self._tri_c: list[F32] = []

    @staticmethod
    def _rgba(c: ArrayLike) -> list[float]:
        c = [float(x) for x in np.asarray(c, dtype=np.float64).reshape(-1)]
        return [*c, 1.0] if len(c) == 3 else c

    def capsule(self, p0: ArrayLike, p1: ArrayLike, radius: float, rgba: ArrayLike) -> SceneBuilder:
        """A link from ``p0`` to ``p1`` (metres)."""
        self._cap.append([*np.ravel(p0), *np.ravel(p1), radius, *self._rgba(rgba)])
        return self

    def sphere(self, centre: ArrayLike, radius: float, rgba: ArrayLike) -> SceneBuilder:
        """A ball (joint, target, marker)."""
        self._sph.append([*np.ravel(centre), radius, *self._rgba(rgba)])
        return self

    def cylinder(
        self, centre: ArrayLike, axis: ArrayLike, radius: float, half_length: float, rgba: ArrayLike
    ) -> SceneBuilder:
        """A closed cylinder along the unit ``axis`` (normalised here)."""
        a = np.asarray(axis, dtype=np.float64)
        a = a / max(float(np.linalg.norm(a)), 1e-12)
        self._cyl.append([*np.ravel(centre), *a, radius, half_length, *self._rgba(rgba)])
        return self

    def line(
        self, p0: ArrayLike, p1: ArrayLike, rgba: ArrayLike, width: float = 1.0, on_top: bool = False
    ) -> SceneBuilder:
        """A line segment ``width`` pixels wide."""
        self._lin.append([*np.ravel(p0), *np.ravel(p1), *self._rgba(rgba), width, float(on_top)])
        return self

    def polyline(
        self, points: ArrayLike, rgba: ArrayLike, width: float = 1.0, on_top: bool = False
    ) -> SceneBuilder:
        """Consecutive segments through ``points`` (K, 3)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        for a, b in itertools.pairwise(p):
            self.line(a, b, rgba, width, on_top)
        return self

    def frame(
        self, T: ArrayLike, length: float = 0.1, width: float = 2.0, on_top: bool = True
    ) -> SceneBuilder:
        """RGB axes of the homogeneous transform ``T`` (4, 4)."""
        m = np.asarray(T, dtype=np.float64)
        o = m[:3, 3]
        for k, c in enumerate(((0.95, 0.3, 0.3), (0.4, 0.85, 0.35), (0.35, 0.55, 1.0))):
            self.line(o, o + m[:3, k] * length, c, width, on_top)
        return self

    def triangles(self, vertices: ArrayLike, rgba: ArrayLike) -> SceneBuilder:
        """Translucent triangles: ``vertices`` (3T, 3), ``rgba`` (4,) or (3T, 4)."""
        v = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
        c = np.asarray(rgba, dtype=np.float32)
        if c.ndim == 1:
            c = np.tile(np.asarray(self._rgba(c), dtype=np.float32), (len(v), 1))
        self._tri_v.append(v)
        self._tri_c.append(c.reshape(-1, 4))
        return self

    def build(self, **settings: object) -> SceneDrawList:
        """The draw list; ``settings`` are passed to :class:`SceneDrawList` (e.g. ``show_grid``)."""

        def arr(rows: list[list[float]], width: int) -> F32:
            return np.asarray(rows, dtype=np.float32).reshape(-1, width)

        cap, sph, cyl, lin = arr(self._cap, 11), arr(self._sph, 8), arr(self._cyl, 12), arr(self._lin, 12)
        return SceneDrawList(
            capsule_ends=cap[:, :6].reshape(-1, 2, 3),
            capsule_radius=cap[:, 6].copy(),
            capsule_rgba=cap[:, 7:11].copy(),
            sphere_centre=sph[:, :3].copy(),
            sphere_radius=sph[:, 3].copy(),
            sphere_rgba=sph[:, 4:8].copy(),
            cylinder_centre=cyl[:, :3].copy(),
            cylinder_axis=cyl[:, 3:6].copy(),
            cylinder_radius=cyl[:, 6].copy(),
            cylinder_half_length=cyl[:, 7].copy(),
            cylinder_rgba=cyl[:, 8:12].copy(),
            line_segments=lin[:, :6].reshape(-1, 2, 3),
            line_rgba=lin[:, 6:10].copy(),
            line_width=lin[:, 10].copy(),
            line_on_top=lin[:, 11] > 0.5,
            tri_vertices=np.concatenate(self._tri_v) if self._tri_v else _empty(3),
            tri_rgba=np.concatenate(self._tri_c) if self._tri_c else _empty(4),
            **settings,  # type: ignore[arg-type]
        )
