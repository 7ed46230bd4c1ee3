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


def sphere_mesh(segments: int = 20, rings: int = 10) -> UnitMesh:
    """Unit sphere (end = 0 everywhere)."""
    rows = [(-np.pi / 2 + np.pi * i / rings, 0.0) for i in range(rings + 1)]
    return _finish(*_rings_mesh(rows, segments))


def capsule_mesh(segments: int = 20, rings: int = 5) -> UnitMesh:
    """Capsule: south hemisphere at p0 (end 0), cylinder body, north hemisphere at p1 (end 1)."""
    south = [(-np.pi / 2 + (np.pi / 2) * i / rings, 0.0) for i in range(rings + 1)]
    north = [((np.pi / 2) * i / rings, 1.0) for i in range(rings + 1)]
    return _finish(*_rings_mesh(south + north, segments))


def cylinder_mesh(segments: int = 24) -> UnitMesh:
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


LINE_QUAD = np.array([[0, -1], [1, -1], [1, 1], [0, -1], [1, 1], [0, 1]], dtype=np.float32)
"""Corners of a line-segment quad for ``shaders/line.vert.glsl`` (2 triangles, 6 vertices)."""


@dataclass(frozen=True)
class GridGeometry:
    """Grid line segments in a plane (float64, K segments).

    Attributes:
        p0, p1: (K, 3) segment end points, metres.
        perp: (K, 3) unit in-plane direction across the line (towards its neighbours).
        spacing: (K,) metres to the neighbouring line of the same family.
        major: (K,) bool, every 10th line.
    """

    p0: NDArray[np.float64]
    p1: NDArray[np.float64]
    perp: NDArray[np.float64]
    spacing: NDArray[np.float64]
    major: NDArray[np.bool_]


def grid_geometry(
    plane: str, spacing: float, centre: NDArray[np.float64], half_extent: float, segments: int = 12
) -> GridGeometry:
    """Lines every ``spacing`` metres (every 10th major) over the square of half side
    ``half_extent`` around ``centre`` in ``plane`` (``"xy"``: z = 0, ``"xz"``: y = 0), each split
    into ``segments`` pieces so a per-end-point fade can be applied and invisible parts culled."""
    ua, va = (0, 1) if plane == "xy" else (0, 2)
    n = int(np.floor(half_extent / spacing))
    t = np.linspace(-half_extent, half_extent, segments + 1)
    p0s, p1s, perps, majors = [], [], [], []
    for across, along in ((ua, va), (va, ua)):
        k = np.round(centre[across] / spacing) + np.arange(-n, n + 1)  # (L,)
        p = np.zeros((len(k), segments + 1, 3))
        p[:, :, across] = (k * spacing)[:, None]
        p[:, :, along] = centre[along] + t[None, :]
        p0s.append(p[:, :-1].reshape(-1, 3))
        p1s.append(p[:, 1:].reshape(-1, 3))
        perp = np.zeros(3)
        perp[across] = 1.0
        perps.append(np.tile(perp, (len(k) * segments, 1)))
        majors.append(np.repeat(np.round(k).astype(np.int64) % 10 == 0, segments))
    major = np.concatenate(majors)
    return GridGeometry(
        p0=np.concatenate(p0s),
        p1=np.concatenate(p1s),
        perp=np.concatenate(perps),
        spacing=np.where(major, spacing * 10.0, spacing),
        major=major,
    )
