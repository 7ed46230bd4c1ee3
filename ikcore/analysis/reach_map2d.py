"""Sampled 2D reachability maps: :class:`ReachMap2D`, its cell states and the IK check of empty cells.

:func:`reachability_map_2d` bins samples (:mod:`~ikcore.analysis.reach_sampling`) into a grid in
the x–z plane of a planar model or a slice of a spatial one. A cell is *reachable* when a sample
fell in it; sampling misses thin or rarely-hit regions, so the map is an inner approximation at
the given resolution. :func:`verify_empty_cells` runs batched IK at the empty cells inside the reach
ball and marks each ``CELL_*`` (sampled, reached by IK, unreachable, not checked).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..model import Model
from ._common import (
    TWO_PI,
    as_point,
    mask_outline,
    planar_geometry,
    resolve_site,
    sampling_bounds,
)
from .reach_sampling import (
    CUBE_BINS_PER_FACE,
    PLANAR_ORIENTATION_BINS,
    _bin2d,
    _cube_bin,
    _plane_axes,
    _rng,
    sample_site_points,
)

__all__ = [
    "CELL_IK_REACHED",
    "CELL_NOT_SAMPLED",
    "CELL_SAMPLED",
    "CELL_UNREACHABLE",
    "ReachMap2D",
    "enclosed_cells",
    "reach_extent",
    "reachability_map_2d",
    "verify_empty_cells",
]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ReachMap2D:
    """A sampled 2D reachability map in a plane (the x–z plane for planar models).

    Grid shape (H, W): row i ↔ coordinate v (upwards), column j ↔ coordinate u. Cell (i, j) covers
    ``[u0 + j·h, u0 + (j+1)·h] × [v0 + i·h, v0 + (i+1)·h]`` with ``extent = (u0, u1, v0, v1)`` and
    square cells of side ``h = cell_size``. World point of plane coordinates (u, v):
    ``origin + u·axis_u + v·axis_v``.
    """

    counts: NDArray[np.int64]
    """(H, W) number of samples per cell."""
    extent: tuple[float, float, float, float]
    """(u_min, u_max, v_min, v_max) of the grid's outer edges (m)."""
    cell_size: float
    dexterity: Array | None
    """(H, W) fraction of orientation bins reached per cell, in [0, 1] (None if not computed)."""
    points: NDArray[np.float32]
    """(N, 2) the sampled site points in plane coordinates (for distance queries)."""
    origin: Array = field(default_factory=lambda: np.zeros(3))
    axis_u: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    axis_v: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    n_samples: int = 0

    fill: int = 1
    """closing radius (cells) applied to the sampled cells to fill sampling holes (0 = none)."""
    thickness: float = 0.0
    """slab thickness (m) of a slice: samples within thickness/2 of the plane count (0: planar)."""
    cell_state: NDArray[np.int8] | None = None
    """(H, W) what is known about each cell (:data:`CELL_SAMPLED`, :data:`CELL_IK_REACHED`,
    :data:`CELL_UNREACHABLE`, :data:`CELL_NOT_SAMPLED`), set by :func:`verify_empty_cells`;
    None before (an empty cell is then only *not sampled*, never proven unreachable)."""

    @cached_property
    def reachable(self) -> NDArray[np.bool_]:
        """(H, W) cells holding a sample, closed morphologically by :attr:`fill` cells (dilate
        then erode with a 3 × 3 neighbourhood): sparse sampling near the boundary leaves speckle
        holes; a closing of 1 cell removes them but may also bridge real gaps narrower than
        2 cells. After :func:`verify_empty_cells`: plus the cells IK reached, minus the cells
        proven unreachable."""
        closed = _closing(self.counts > 0, int(self.fill))
        if self.cell_state is None:
            return closed
        return (closed & (self.cell_state != CELL_UNREACHABLE)) | (self.cell_state == CELL_IK_REACHED)

    @property
    def not_sampled(self) -> NDArray[np.bool_]:
        """(H, W) empty cells whose reachability is unknown (not proven either way)."""
        if self.cell_state is None:
            return self.counts == 0
        return self.cell_state == CELL_NOT_SAMPLED

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return self.counts.shape  # type: ignore[return-value]

    @property
    def u_centres(self) -> Array:
        """(W,) cell-centre u coordinates."""
        return self.extent[0] + (np.arange(self.shape[1]) + 0.5) * self.cell_size

    @property
    def v_centres(self) -> Array:
        """(H,) cell-centre v coordinates."""
        return self.extent[2] + (np.arange(self.shape[0]) + 0.5) * self.cell_size

    @cached_property
    def outline(self) -> list[Array]:
        """Boundary of the reachable cells as polylines (k, 2) of plane coordinates (u, v)."""
        return mask_outline(self.reachable, self.u_centres, self.v_centres)

    @cached_property
    def boundary_cells(self) -> NDArray[np.int64]:
        """(k, 2) (i, j) of reachable cells with an unreachable 4-neighbour (or on the border)."""
        R = np.pad(self.reachable, 1)
        inner = R[1:-1, 1:-1]
        nb_all = R[:-2, 1:-1] & R[2:, 1:-1] & R[1:-1, :-2] & R[1:-1, 2:]
        return np.argwhere(inner & ~nb_all)

    def to_plane(self, point: ArrayLike) -> tuple[Array, float]:
        """Plane coordinates (u, v) of a world point (3,) — or (u, v) given — and its offset from
        the plane (m)."""
        p = as_point(point)
        if p.shape == (2,):
            return p, 0.0
        d = p - self.origin
        n = np.cross(self.axis_u, self.axis_v)
        return np.array([d @ self.axis_u, d @ self.axis_v]), float(d @ n)

    def to_world(self, uv: ArrayLike) -> Array:
        """World points (..., 3) of plane coordinates (..., 2)."""
        uv = np.asarray(uv, dtype=float)
        return self.origin + uv[..., :1] * self.axis_u + uv[..., 1:2] * self.axis_v

    def cell_of(self, uv: ArrayLike) -> tuple[int, int] | None:
        """(i, j) of the cell containing plane point uv, None outside the grid."""
        uv = np.asarray(uv, dtype=float)
        j = math.floor((uv[0] - self.extent[0]) / self.cell_size)
        i = math.floor((uv[1] - self.extent[2]) / self.cell_size)
        H, W = self.shape
        if 0 <= i < H and 0 <= j < W:
            return i, j
        return None


CELL_NOT_SAMPLED = 0
"""an empty cell not checked (time budget spent, or no batched IK for this site): unknown."""
CELL_SAMPLED = 1
"""a sample fell in the cell: reachable."""
CELL_IK_REACHED = 2
"""no sample, but IK put the site within half a cell of the cell's centre: reachable."""
CELL_UNREACHABLE = 3
"""outside the site's reach ball, or IK from every seed ended farther than half a cell from the
cell's centre: drawn unreachable."""


def verify_empty_cells(
    model: Model,
    site: str | int | None,
    m: ReachMap2D,
    *,
    n_seeds: int = 8,
    use_limits: bool = True,
    rng: np.random.Generator | int | None = None,
    time_budget: float | None = None,
    max_iterations: int = 40,
    holes_only: bool = False,
) -> ReachMap2D:
    """``m`` with :attr:`ReachMap2D.cell_state` set: what sampling could not tell, proven.

    Sampling leaves empty cells inside a reachable region (200,000 configurations of a 7-DOF arm
    miss some); an empty cell is not evidence of unreachability. Each empty cell is settled:

    * outside the reach ball (:func:`ikcore.kinematics.reach_sphere`: centre c, radius R) — the
      cell's nearest point to c, within ½ diagonal + ½ slab of its centre, is farther than R:
      **unreachable** (certain);
    * else batched damped least squares (:func:`._refine.refine_to_points`) from ``n_seeds``
      seeds per cell — first the configurations of the 3 sampled points nearest the cell's
      centre (from a fresh batch of 4,000 samples), then, for cells not reached yet, random ones
      within the limits — towards the centre, tolerance ½ cell: a seed that gets there puts the
      site inside the cell (**reached**); none of them: **unreachable** (IK from every seed
      failed). Holes (empty cells enclosed by sampled ones) are checked first;
    * a site whose path is not a chain of 1-DOF joints (no batched path) or cells left when
      ``time_budget`` (s) runs out: **not sampled** (unknown, drawn differently). With
      ``holes_only`` only the holes are checked (cheap: a viewer's moving slice), the cells
      around the region stay "not sampled".

    Cost: tens of ms to a few hundred for a Panda slice (most empty cells lie outside the ball).
    """
    from ..kinematics import reach_sphere
    from ..problem import Problem as _Problem
    from ..problem import position_goal
    from ._refine import refine_to_points

    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    s = resolve_site(model, site)
    state = np.where(m.counts > 0, CELL_SAMPLED, CELL_NOT_SAMPLED).astype(np.int8)
    empty = np.argwhere(m.counts == 0)
    if empty.size == 0:
        return _with_state(m, state)
    U, V = np.meshgrid(m.u_centres, m.v_centres)  # (H, W)
    centres = m.to_world(np.stack([U, V], axis=-1))  # (H, W, 3)
    c, R = reach_sphere(model, s)
    slack = 0.5 * math.sqrt(2.0) * m.cell_size + 0.5 * float(m.thickness)
    P = centres[empty[:, 0], empty[:, 1]]
    outside = np.linalg.norm(P - c, axis=1) - slack > R
    state[empty[outside, 0], empty[outside, 1]] = CELL_UNREACHABLE
    todo = empty[~outside]
    if todo.size == 0:
        return _with_state(m, state)
    # holes first (empty cells enclosed by sampled ones: the specks a person sees), then the rest
    enclosed = _enclosed(m.counts == 0)[todo[:, 0], todo[:, 1]]
    todo = todo[enclosed] if holes_only else np.concatenate([todo[enclosed], todo[~enclosed]])
    if todo.size == 0:
        return _with_state(m, state)
    name = model.site_names[s]
    problem = _Problem(
        model, (position_goal(name, np.zeros(3)),), use_limits=use_limits, tol_position=0.5 * m.cell_size
    )
    g = _rng(rng)
    lo, hi = sampling_bounds(model, use_limits=use_limits)
    Qs = g.uniform(lo, hi, size=(4000, model.nq))
    pts, _ = sample_site_points(model, s, Q=Qs)
    pts = pts.astype(float)
    p2 = (pts * pts).sum(axis=1)
    n_near = min(3, max(int(n_seeds) - 1, 1))
    n_rand = max(int(n_seeds) - n_near, 0)
    chunk = 512
    for a in range(0, todo.shape[0], chunk):
        cells = todo[a : a + chunk]
        T = centres[cells[:, 0], cells[:, 1]]
        d2 = (T * T).sum(axis=1)[:, None] - 2.0 * (T @ pts.T) + p2[None, :]  # |t − p|²
        near = np.argpartition(d2, n_near - 1, axis=1)[:, :n_near]
        # phase 1: the configurations of the nearest samples; phase 2: random seeds, only for
        # the cells phase 1 did not reach
        hit = np.zeros(cells.shape[0], dtype=bool)
        for phase in (0, 1):
            if t_end is not None and time.perf_counter() > t_end:
                return _with_state(m, state)  # the rest stay "not sampled"
            rows = np.flatnonzero(~hit)
            if phase == 0:
                seeds = [Qs[near[:, k]] for k in range(n_near)]
            else:
                seeds = [g.uniform(lo, hi, size=(rows.size, model.nq)) for _ in range(n_rand)]
            if not seeds or rows.size == 0:
                continue
            Q0 = np.concatenate(seeds, axis=0)  # seed k of cell i at row k * n_cells + i
            targets = np.tile(T[rows], (len(seeds), 1))
            left = None if t_end is None else max(t_end - time.perf_counter(), 1e-4)
            res = refine_to_points(problem, Q0, targets, max_iterations=max_iterations, time_budget=left)
            if res is None:
                return _with_state(m, state)  # no batched path for this site: "not sampled"
            hit[rows] |= res.converged.reshape(len(seeds), rows.size).any(axis=0)
            state[cells[hit, 0], cells[hit, 1]] = CELL_IK_REACHED
            if res.timed_out:  # seeds cut short prove nothing: those cells stay "not sampled"
                return _with_state(m, state)
        state[cells[~hit, 0], cells[~hit, 1]] = CELL_UNREACHABLE
    return _with_state(m, state)


def enclosed_cells(empty: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(H, W) cells of the boolean grid ``empty`` not 4-connected through ``empty`` cells to the
    grid's border: the holes of the region around them."""
    return _enclosed(np.asarray(empty, dtype=bool))


def reach_extent(model: Model, site: str | int | None = None) -> tuple[float, float, float, float] | None:
    """(u_min, u_max, v_min, v_max) of a planar model's x–z map that holds the site's whole reach
    ball (:func:`ikcore.kinematics.reach_sphere`, 2 % margin), or None when the ball is infinite.
    A grid fitted to the samples instead cuts off what sampling rarely reaches (a stretched
    10-link chain): cells beyond it would read as unreachable."""
    from ..kinematics import reach_sphere

    s = resolve_site(model, site)
    c, R = reach_sphere(model, s)
    if not math.isfinite(R) or R <= 0:
        return None
    r = 1.02 * R
    return (float(c[0] - r), float(c[0] + r), float(c[2] - r), float(c[2] + r))


def _enclosed(empty: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(H, W) empty cells not 4-connected through empty cells to the grid's border (holes)."""
    outside = np.zeros_like(empty)
    outside[0, :], outside[-1, :], outside[:, 0], outside[:, -1] = (
        empty[0, :],
        empty[-1, :],
        empty[:, 0],
        empty[:, -1],
    )
    while True:
        P = np.pad(outside, 1)
        grown = empty & (outside | P[:-2, 1:-1] | P[2:, 1:-1] | P[1:-1, :-2] | P[1:-1, 2:])
        if np.array_equal(grown, outside):
            return empty & ~outside
        outside = grown


def _with_state(m: ReachMap2D, state: NDArray[np.int8]) -> ReachMap2D:
    return dataclasses.replace(m, cell_state=state)


def _closing(mask: NDArray[np.bool_], r: int) -> NDArray[np.bool_]:
    """Morphological closing (r dilations, then r erosions, 3 × 3 neighbourhoods) of a 2-D mask,
    united with the mask."""
    if r <= 0:
        return mask.copy()
    out = mask
    for _ in range(r):
        out = _neighbourhood(out, grow=True)
    for _ in range(r):
        out = _neighbourhood(out, grow=False)
    return out | mask


def _neighbourhood(m: NDArray[np.bool_], *, grow: bool) -> NDArray[np.bool_]:
    """One dilation (``grow``: any cell of the 3 × 3 neighbourhood set) or erosion (every cell
    set; cells beyond the edge count as set)."""
    P = np.pad(m, 1, constant_values=not grow)
    H, W = m.shape
    out = np.zeros_like(m) if grow else np.ones_like(m)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            if grow:
                out |= P[di : di + H, dj : dj + W]
            else:
                out &= P[di : di + H, dj : dj + W]
    return out


def reachability_map_2d(
    model: Model,
    site: str | int | None = None,
    *,
    n_samples: int = 100_000,
    resolution: int | None = None,
    extent: tuple[float, float, float, float] | None = None,
    plane_origin: ArrayLike | None = None,
    plane_normal: ArrayLike = (0.0, 1.0, 0.0),
    thickness: float | None = None,
    dexterity: bool = True,
    rng: np.random.Generator | int | None = None,
    use_limits: bool = True,
    Q: ArrayLike | None = None,
    fill: int = 1,
    time_budget: float | None = None,
) -> ReachMap2D:
    """A sampled 2D reachability map: the x–z plane of a planar model, or a slice of any model.

    ``n_samples`` random configurations (seeded by ``rng``, default 0, so a map is reproducible)
    are evaluated with batched FK; site points are projected onto the plane through
    ``plane_origin`` (default: the first joint's plane for planar models, else the world origin)
    with normal ``plane_normal`` (default +y: the x–z plane, u = x, v = z). For a non-planar
    model only points within ``thickness`` / 2 of the plane count (default: 2 cells).
    ``resolution``: cells along the longer side — default 128 for a planar model and
    ≈ (4N/3)^⅓ for a slice (≈ 51 for 100,000 samples), so cells keep a few samples each.
    ``extent`` fixes the grid (else fitted to the samples). ``fill`` closes sampling holes (see
    :attr:`ReachMap2D.reachable`). Cost: ≈ 10 ms for 100,000 samples of a planar arm on 2 cores.
    """
    s = resolve_site(model, site)
    pts, ap = sample_site_points(
        model, s, n_samples, rng=rng, use_limits=use_limits, approach=dexterity, Q=Q, time_budget=time_budget
    )
    n = as_point(plane_normal, "plane_normal")
    if n.shape != (3,) or np.linalg.norm(n) < 1e-12:
        raise InputError("plane_normal must be a non-zero 3-vector")
    n = n / np.linalg.norm(n)
    geo = planar_geometry(model, s)
    if plane_origin is None:
        o = np.array([0.0, geo.y, 0.0]) if geo is not None else np.zeros(3)
    else:
        o = as_point(plane_origin, "plane_origin")
    u_ax, v_ax = _plane_axes(n)
    rel = pts - o.astype(np.float32)
    uv = np.stack([rel @ u_ax.astype(np.float32), rel @ v_ax.astype(np.float32)], axis=1)
    planar_here = (geo is not None or model.planar) and abs(abs(n[1]) - 1.0) < 1e-12
    if resolution is None:
        # planar: 128 cells; a slice keeps ~2/R of the samples, so R ≈ (4N/3)^(1/3) leaves a
        # few samples per cell
        resolution = (
            128 if planar_here else int(np.clip(round((4.0 * pts.shape[0] / 3.0) ** (1 / 3)), 8, 128))
        )
    obin = None
    nbins = PLANAR_ORIENTATION_BINS
    if not planar_here:
        off = rel @ n.astype(np.float32)
        if thickness is None:
            lo, hi = uv.min(axis=0), uv.max(axis=0)
            thickness = (
                2.0 * float(max(hi - lo)) / resolution
                if extent is None
                else 2.0 * float(max(extent[1] - extent[0], extent[3] - extent[2])) / resolution
            )
        keep = np.abs(off) <= 0.5 * float(thickness)
        uv = uv[keep]
        if ap is not None:
            ap = ap[keep]
            nbins = 6 * CUBE_BINS_PER_FACE**2
            obin = _cube_bin(ap)
    elif ap is not None:
        ang = np.arctan2(ap[:, 0] * u_ax[0] + ap[:, 2] * u_ax[2], ap[:, 0] * v_ax[0] + ap[:, 2] * v_ax[2])
        obin = np.clip(((ang + math.pi) / TWO_PI * nbins).astype(np.int64), 0, nbins - 1)
    counts, ext, h, dex = _bin2d(uv, obin, nbins, resolution, extent)
    return ReachMap2D(
        counts=counts,
        extent=ext,
        cell_size=h,
        dexterity=dex,
        points=uv,
        origin=o,
        axis_u=u_ax,
        axis_v=v_ax,
        n_samples=int(pts.shape[0]),
        fill=int(fill),
        thickness=0.0 if planar_here else float(thickness),  # type: ignore[arg-type]
    )
