"""FABRIK on a planar chain: the chain in its plane, complex in-plane targets, the two passes.

FABRIK works on joint *positions*, not angles. On a planar chain it runs in the chain's plane (see
:func:`ikcore.solvers.analytic.planar_geometry`: revolute joints with parallel axes, which covers
the 2-link arm, the 3-link arm and the n-link planar chains), on the points ``P_0`` (joint 1) …
``P_n`` (the site), with link lengths ``l_k``. One iteration:

1. if the target is farther than ``Σ l_k`` the chain is stretched straight at it (exactly the
   closest reachable point) and the solve ends as UNREACHABLE;
2. backward pass: ``P_n ← t``, then each ``P_k ← P_{k+1} + l_k (P_k − P_{k+1}) / |P_k − P_{k+1}|``;
3. forward pass: ``P_0 ←`` base, then each link is pointed at the moved ``P_{k+1}``. The forward
   pass reads the joint angle directly (``q_k = s_k (θ_k − θ_{k−1} − (ψ_k − ψ_{k−1}))``) and, when
   limits are on, clamps it to its range before placing the next point — so the result is a real
   configuration that respects the limits (FABRIK's "limits where possible").

Zero-length links keep their current direction. A target off the plane is reached as closely as
the plane allows (and reported unmet).

The passes are coded once, compiled: :func:`ikcore.compiled._fabrik.planar_pass` runs them for
every active problem of a batch (each with its own target when the batch has per-element
targets); a single solve, a drag and the step mode are a batch of one, so
:func:`~ikcore.solvers.drivers.batch_solve` gives what solving the elements one by one gives.
This module prepares the chain's arrays (once per solve) and the in-plane targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..compiled import lazy_kernels
from .loop import Context

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class _Chain:
    """The planar chain and the limits of one solve, as the compiled pass's arrays."""

    G: Array
    """(6, n): per chain joint l_k (m), ψ_k (rad), s_k = ±1, lower and upper limit (±inf where
    none), free (1) / locked (0) — :func:`ikcore.compiled._fabrik.planar_pass`'s ``G``."""
    qidx: NDArray[np.int64]
    """(n,): the q entry of each chain joint."""
    plane: Array
    """(3, 3): rows origin, ex, ey (a target's in-plane coordinates)."""


def _plane_targets(ctx: Context, ch: _Chain, rows: NDArray[np.int64] | None) -> Array:
    """(b, 2) in-plane targets ``(x, y)`` of the b active problems: the batch's own targets
    (``ctx.ev.targets``, followed through the shrinking batch by ``rows``), or (1, 2) the goal's."""
    own = rows is not None and ctx.ev.targets is not None
    key = "fabrik_targets_own" if own else "fabrik_target"
    hit = ctx.scratch.get(key)
    if hit is None:  # converted once per solve
        hit = ctx.scratch[key] = _to_plane(ch, ctx.ev.targets if own else ctx.problem.goals[0].target[None])
    return hit[rows] if own else hit


def _to_plane(ch: _Chain, target: Array) -> Array:
    """(k, 2) in-plane coordinates of targets (k, 3). The offset along the axis is dropped: a
    target off the plane is aimed at through its projection (and reported unmet)."""
    o, ex, ey = ch.plane
    d = np.asarray(target, dtype=float) - o
    # written out rather than ``d @ ex``: elementwise, so a row's value does not depend on k
    x = d[:, 0] * ex[0] + d[:, 1] * ex[1] + d[:, 2] * ex[2]
    y = d[:, 0] * ey[0] + d[:, 1] * ey[1] + d[:, 2] * ey[2]
    return np.stack([x, y], axis=1)


def _pass(ch: _Chain, Q: Array, T: Array) -> Array:
    """One FABRIK iteration of b problems: ``Q`` (b, nq) → the new configurations (b, nq), for
    targets ``T`` (b or 1, 2) in the plane — :func:`ikcore.compiled._fabrik.planar_pass`."""
    out = np.empty_like(Q, order="C")
    lazy_kernels("_fabrik").planar_pass(ch.G, ch.qidx, np.ascontiguousarray(Q), T, out)
    return out
