"""The reachable set of a site, best description available, and the reach query on any of them.

:func:`workspace` picks the exact :class:`~ikcore.analysis.two_link_region.TwoLinkRegion` for a
2-link planar arm, a sampled :class:`~ikcore.analysis.reach_map2d.ReachMap2D` for other planar
models and :class:`~ikcore.analysis.reach_voxels.ReachVoxels` otherwise;
:func:`reachability_query` answers "reachable? how far? closest point?" on each of the three.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..model import Model
from ._common import (
    as_point,
    planar_geometry,
    resolve_site,
)
from .reach_map2d import ReachMap2D, reach_extent, reachability_map_2d
from .reach_voxels import ReachVoxels, reachability_voxels
from .two_link_region import TwoLinkRegion, two_link_region

__all__ = ["ReachQuery", "reachability_query", "workspace"]

Array = NDArray[np.float64]


def workspace(
    model: Model, site: str | int | None = None, **kwargs: object
) -> TwoLinkRegion | ReachMap2D | ReachVoxels:
    """The best description available: exact for a 2-link planar arm, a 2D map for other planar
    models, voxels otherwise. ``kwargs`` go to the sampled builders."""
    s = resolve_site(model, site)
    g = planar_geometry(model, s)
    if g is not None and g.lengths.size == 2:
        return two_link_region(model, s, use_limits=bool(kwargs.get("use_limits", True)))
    if g is not None or model.planar:
        if "extent" not in kwargs and "plane_origin" not in kwargs:
            ext = reach_extent(model, s)
            if ext is not None:
                kwargs = {**kwargs, "extent": ext}
        return reachability_map_2d(model, s, **kwargs)  # type: ignore[arg-type]
    return reachability_voxels(model, s, **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------
# Queries
# ------------------------------------------------------------------------------------------------
class ReachQuery(NamedTuple):
    """Answer of :func:`reachability_query`: unpack as ``reachable, distance, closest = ...``."""

    reachable: bool
    distance: float
    """distance (m) from the point to the reachable set (0 when reachable)."""
    closest_point: Array
    """(3,) the nearest reachable point in world coordinates (the point itself when reachable)."""


def reachability_query(
    ws: TwoLinkRegion | ReachMap2D | ReachVoxels, point: ArrayLike, tol: float = 1e-9
) -> ReachQuery:
    """Is ``point`` (3,) reachable, how far is it from the reachable set, and the closest point?

    * :class:`TwoLinkRegion` — exact (the distance includes the offset from the arm's plane).
    * :class:`ReachMap2D` — reachable when the point's cell holds samples; otherwise the nearest
      sample point gives the distance (an upper bound, accurate to the sampling density).
    * :class:`ReachVoxels` — the same with voxels and the 3D point cloud.
    """
    p = as_point(point)
    p3 = np.array([p[0], 0.0, p[1]]) if p.shape == (2,) else p
    if isinstance(ws, TwoLinkRegion):
        xz = p3[[0, 2]]
        c = ws.closest_point(xz)
        dy = p3[1] - ws.y if p.shape == (3,) else 0.0
        d_in = float(np.linalg.norm(c - xz))
        inside = d_in <= tol * max(ws.r_max, 1.0)
        cp = np.array([c[0], ws.y if p.shape == (3,) else 0.0, c[1]])
        return ReachQuery(bool(inside and abs(dy) <= tol), float(math.hypot(d_in, dy)), cp)
    if isinstance(ws, ReachMap2D):
        uv, off = ws.to_plane(p3)
        cell = ws.cell_of(uv)
        if cell is not None and ws.reachable[cell]:
            cp = ws.to_world(uv)
            return ReachQuery(abs(off) <= tol, abs(off), cp)
        if ws.points.shape[0] == 0:
            return ReachQuery(False, math.inf, np.full(3, np.nan))
        d2 = ((ws.points - uv.astype(np.float32)) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        c = ws.points[k].astype(float)
        return ReachQuery(False, float(math.hypot(math.sqrt(float(d2[k])), off)), ws.to_world(c))
    if isinstance(ws, ReachVoxels):
        v = ws.voxel_of(p3)
        if v is not None and ws.counts[v] > 0:
            return ReachQuery(True, 0.0, p3.copy())
        if ws.points.shape[0] == 0:
            return ReachQuery(False, math.inf, np.full(3, np.nan))
        d2 = ((ws.points - p3.astype(np.float32)) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        return ReachQuery(False, float(math.sqrt(float(d2[k]))), ws.points[k].astype(float))
    raise InputError(
        f"reachability_query needs a TwoLinkRegion, ReachMap2D or ReachVoxels, got {type(ws).__name__}"
    )
