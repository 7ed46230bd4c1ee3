"""Sampling a site's reach for the sampled maps: random configurations, binning, orientation bins.

Batched forward kinematics of many random configurations within the limits (uniform; unlimited
revolute entries in [−π, π], unlimited prismatic ones in [−1, 1] m)
(:func:`sample_site_points`), binned into a 2D grid (``_bin2d``, used by
:mod:`~ikcore.analysis.reach_map2d` and :mod:`~ikcore.analysis.reach_voxels`). A cell's
*dexterity* is the fraction of orientation bins hit there: in-plane angle bins for planar models
(:data:`PLANAR_ORIENTATION_BINS`), approach-direction bins — a cube map of the site's z axis
(``_cube_bin``, :data:`CUBE_BINS_PER_FACE`² bins per face) — in 3D.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics.chain import serial_chain
from ..model import Model
from ._common import (
    resolve_site,
    sampling_bounds,
)

__all__ = ["CUBE_BINS_PER_FACE", "PLANAR_ORIENTATION_BINS", "sample_site_points"]

Array = NDArray[np.float64]

#: Orientation bins: planar in-plane angles, and 6 faces × 3 × 3 approach directions in 3D.
PLANAR_ORIENTATION_BINS = 36
CUBE_BINS_PER_FACE = 3


def _rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(0 if rng is None else rng)


def sample_site_points(
    model: Model,
    site: str | int | None = None,
    n_samples: int = 100_000,
    *,
    rng: np.random.Generator | int | None = None,
    use_limits: bool = True,
    approach: bool = False,
    Q: ArrayLike | None = None,
    time_budget: float | None = None,
) -> tuple[Array, Array | None]:
    """World positions (N, 3) (float32) of a site at N random configurations, and its z axis
    (N, 3) when ``approach``. ``Q`` (N, nq) overrides the random sampling.

    Uses the lean serial-chain evaluation when the site's path has only 1-DOF joints, else the
    general batched forward kinematics, 5,000 configurations at a time. ``time_budget`` (s):
    stop after the chunk that spends it — fewer than N points come back (at least one chunk;
    the maps report the count they used in ``n_samples``).
    """
    s = resolve_site(model, site)
    n = int(n_samples)
    if Q is None:
        if n < 1:
            raise InputError(f"n_samples must be >= 1, got {n_samples}")
        g = _rng(rng)
        lo, hi = sampling_bounds(model, use_limits=use_limits)
        Qs = g.random((n, model.nq), dtype=np.float32)
        Qs *= (hi - lo).astype(np.float32)
        Qs += lo.astype(np.float32)
    else:
        Qs = model.check_q(Q).reshape(-1, model.nq)
    ch = serial_chain(model, s)
    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    step = 5_000 if ch is None else 100_000
    out_p, out_a = [], []
    for k in range(0, Qs.shape[0], step):
        if out_p and t_end is not None and time.perf_counter() > t_end:
            break
        Qk = Qs[k : k + step]
        if ch is not None:
            if approach:
                p, a = ch.positions(Qk, approach=True, dtype=np.float32)
            else:
                p, a = ch.positions(Qk, dtype=np.float32), None
        else:
            from ..kinematics import forward_kinematics, site_transforms

            T = site_transforms(model, forward_kinematics(model, Qk.astype(float)), [s])[:, 0]
            p, a = T[:, :3, 3].astype(np.float32), T[:, :3, 2].astype(np.float32)
        out_p.append(p)
        out_a.append(a)
    return np.concatenate(out_p), (np.concatenate(out_a) if approach else None)


def _cube_bin(a: Array, k: int = CUBE_BINS_PER_FACE) -> NDArray[np.int64]:
    """Cube-map bin (0 … 6k²−1) of directions a (N, 3)."""
    ab = np.abs(a)
    axis = np.argmax(ab, axis=1)
    m = np.take_along_axis(ab, axis[:, None], axis=1)[:, 0]
    m = np.where(m > 0, m, 1.0)
    sgn = np.take_along_axis(a, axis[:, None], axis=1)[:, 0] >= 0
    face = axis * 2 + sgn
    u_ax = (axis + 1) % 3
    v_ax = (axis + 2) % 3
    u = np.take_along_axis(a, u_ax[:, None], axis=1)[:, 0] / m
    v = np.take_along_axis(a, v_ax[:, None], axis=1)[:, 0] / m
    iu = np.clip(((u + 1) * 0.5 * k).astype(np.int64), 0, k - 1)
    iv = np.clip(((v + 1) * 0.5 * k).astype(np.int64), 0, k - 1)
    return (face * k + iu) * k + iv


def _distinct_per_cell(cell: NDArray[np.int64], obin: NDArray[np.int64], n_cells: int, nbins: int) -> Array:
    keys = cell * nbins + obin
    if n_cells * nbins <= 30_000_000:
        hit = np.zeros(n_cells * nbins, dtype=bool)
        hit[keys] = True
        return hit.reshape(n_cells, nbins).sum(axis=1) / nbins
    k = np.sort(keys)
    k = k[np.concatenate([[True], k[1:] != k[:-1]])]
    return np.bincount(k // nbins, minlength=n_cells).astype(float) / nbins


def _plane_axes(n: Array) -> tuple[Array, Array]:
    """In-plane axes ``(u, v)`` of the plane with unit normal n (3,): v = world z projected into
    the plane (world x when n is along z), u = n × v."""
    zc = np.array([0.0, 0.0, 1.0]) - n[2] * n
    if np.linalg.norm(zc) < 1e-9:
        zc = np.array([1.0, 0.0, 0.0]) - n[0] * n
    v_ax = zc / np.linalg.norm(zc)
    return np.cross(n, v_ax), v_ax


def _bin2d(
    uv: NDArray[np.float32],
    obin: NDArray[np.int64] | None,
    nbins: int,
    resolution: int,
    extent: tuple[float, float, float, float] | None,
) -> tuple[NDArray[np.int64], tuple[float, float, float, float], float, Array | None]:
    u_col = np.ascontiguousarray(uv[:, 0])
    v_col = np.ascontiguousarray(uv[:, 1])
    if extent is None:
        if uv.shape[0]:
            lo = np.array([u_col.min(), v_col.min()], dtype=float)
            hi = np.array([u_col.max(), v_col.max()], dtype=float)
        else:
            lo, hi = np.zeros(2), np.zeros(2)
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-6))
        h = span / max(int(resolution) - 2, 1)
        mid = 0.5 * (lo + hi)
        W = H = int(resolution)
        u0 = float(mid[0] - 0.5 * W * h)
        v0 = float(mid[1] - 0.5 * H * h)
        ext = (u0, u0 + W * h, v0, v0 + H * h)
    else:
        u0, u1, v0, v1 = (float(e) for e in extent)
        if not (u1 > u0 and v1 > v0):
            raise InputError(f"extent {extent} must be (u_min, u_max, v_min, v_max) with max > min")
        h = max(u1 - u0, v1 - v0) / int(resolution)
        W = max(math.ceil((u1 - u0) / h - 1e-9), 1)
        H = max(math.ceil((v1 - v0) / h - 1e-9), 1)
        ext = (u0, u0 + W * h, v0, v0 + H * h)
    j = np.floor((u_col - np.float32(ext[0])) * np.float32(1.0 / h)).astype(np.int64)
    i = np.floor((v_col - np.float32(ext[2])) * np.float32(1.0 / h)).astype(np.int64)
    inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
    cell = (i * W + j)[inside]
    counts = np.bincount(cell, minlength=H * W).reshape(H, W)
    dex = None
    if obin is not None:
        dex = _distinct_per_cell(cell, obin[inside], H * W, nbins).reshape(H, W)
    return counts, ext, h, dex
