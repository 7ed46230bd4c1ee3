"""Unit meshes for instanced drawing (pure numpy, built once per renderer).

Every mesh uses the vertex layout of ``shaders/mesh.vert.glsl``: float32 rows
``(offset xyz, normal xyz, end)``, where a vertex lands at
``mix(p0, p1, end) + radius * R @ offset`` and ``R`` maps local +z onto the instance axis.
Triangles are wound counter-clockwise seen from outside (so back-face culling works); indices
are uint32 (T, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class UnitMesh:
    """``vertices`` (V, 7) float32 = offset(3), normal(3), end(1); ``indices`` (T, 3) uint32."""

    vertices: NDArray[np.float32]
    indices: NDArray[np.uint32]


def _rings_mesh(rows: list[tuple[float, float]], segments: int) -> tuple[list, list]:
    """Lat-long surface of revolution. ``rows``: (latitude rad, end) from south to north."""
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    for lat, end in rows:
        for j in range(segments + 1):
            lon = 2 * np.pi * j / segments
            d = [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]
            verts.append([*d, *d, end])
    stride = segments + 1
    for i in range(len(rows) - 1):
        for j in range(segments):
            a, b = i * stride + j, i * stride + j + 1
            c, d = a + stride, b + stride
            tris += [(a, b, d), (a, d, c)]
    return verts, tris


def _fix_winding(v: NDArray[np.float32], t: NDArray[np.uint32]) -> NDArray[np.uint32]:
    """Flip triangles whose geometric normal disagrees with the mean vertex normal.

    Geometry is evaluated for a unit-radius instance of length 2 so body and caps separate.
    """
    pos = v[:, :3] + np.outer(v[:, 6] * 2.0, [0.0, 0.0, 1.0])
    p0, p1, p2 = pos[t[:, 0]], pos[t[:, 1]], pos[t[:, 2]]
    geo = np.cross(p1 - p0, p2 - p0)
    nrm = v[t, 3:6].sum(axis=1)
    flip = (geo * nrm).sum(axis=1) < 0
    out = t.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    area = np.linalg.norm(geo, axis=1)
    return out[area > 1e-12]


def _finish(verts: list, tris: list) -> UnitMesh:
    v = np.asarray(verts, dtype=np.float32)
    t = np.asarray(tris, dtype=np.uint32)
    return UnitMesh(vertices=v, indices=_fix_winding(v, t).astype(np.uint32))


def sphere_mesh(segments: int = 32, rings: int = 16) -> UnitMesh:
    """Unit sphere (end = 0 everywhere)."""
    rows = [(-np.pi / 2 + np.pi * i / rings, 0.0) for i in range(rings + 1)]
    return _finish(*_rings_mesh(rows, segments))


def capsule_mesh(segments: int = 32, rings: int = 8) -> UnitMesh:
    """Capsule: south hemisphere at p0 (end 0), cylinder body, north hemisphere at p1 (end 1)."""
    south = [(-np.pi / 2 + (np.pi / 2) * i / rings, 0.0) for i in range(rings + 1)]
    north = [((np.pi / 2) * i / rings, 1.0) for i in range(rings + 1)]
    return _finish(*_rings_mesh(south + north, segments))


def cylinder_mesh(segments: int = 32) -> UnitMesh:
    """Closed cylinder from p0 to p1 with flat caps (separate vertices for sharp edges)."""
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    for j in range(segments + 1):
        lon = 2 * np.pi * j / segments
        c, s = float(np.cos(lon)), float(np.sin(lon))
        verts.append([c, s, 0.0, c, s, 0.0, 0.0])
        verts.append([c, s, 0.0, c, s, 0.0, 1.0])
    for j in range(segments):
        a, b, c, d = 2 * j, 2 * j + 1, 2 * j + 2, 2 * j + 3
        tris += [(a, c, d), (a, d, b)]
    for end, nz in ((0.0, -1.0), (1.0, 1.0)):
        centre = len(verts)
        verts.append([0.0, 0.0, 0.0, 0.0, 0.0, nz, end])
        for j in range(segments):
            lon = 2 * np.pi * j / segments
            verts.append([float(np.cos(lon)), float(np.sin(lon)), 0.0, 0.0, 0.0, nz, end])
        for j in range(segments):
            tris.append((centre, centre + 1 + j, centre + 1 + (j + 1) % segments))
    return _finish(verts, tris)


LINE_QUAD = np.array(
    [[0, -1], [1, -1], [1, 1], [0, -1], [1, 1], [0, 1]], dtype=np.float32
)
"""Corners of a line-segment quad for ``shaders/line.vert.glsl`` (2 triangles, 6 vertices)."""

GRID_QUAD = np.array(
    [[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float32
)
"""A [-1, 1]^2 quad for ``shaders/grid.vert.glsl``."""
