"""Discrete or connected: do the solutions of a target lie on one self-motion manifold?

The *self-motion dimension* is the generic nullity
``nq_free − rank J_task`` at the solutions (planar models use their x–z rows). When it is 0 the
solutions are isolated points. When it is > 0 each solution lies on a self-motion manifold, and
:func:`is_connected` decides which solutions share one: batched walks from a solution towards
another move along the null space, ``Δq = N Nᵀ δ`` (δ = wrapped difference to the destination,
clipped to a step of 0.15 rad) plus the damped Newton correction ``J⁺ e`` back onto the solution
set; a walk that arrives within ``reach_tol`` joins the two in a union–find; one that stops making
progress (limits, a fold of the manifold) proves nothing. Components left apart after a second
round of walks between their closest members are reported as separate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem
from ._common import (
    config_delta,
)
from ._refine import Task, dls_step
from .solutions import SolutionSet

__all__ = ["Connectivity", "is_connected", "null_space_walk"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Connectivity:
    """Which solutions lie on a common connected piece of the solution set."""

    connected: bool
    """True when there is self-motion and every solution was joined into one component."""
    self_motion_dim: int
    n_components: int
    component: NDArray[np.int64]
    """(count,) component label of each solution (in the SolutionSet's order)."""
    walks: int
    """null-space walks attempted."""
    joined: int
    """walks that arrived."""


def null_space_walk(
    problem: Problem,
    Q_from: Array,
    Q_to: Array,
    *,
    step: float = 0.15,
    reach_tol: float = 0.05,
    max_steps: int = 120,
    task: Task | None = None,
    return_final: bool = False,
) -> NDArray[np.bool_] | tuple[NDArray[np.bool_], Array]:
    """Batched walks along the solution set from each row of Q_from towards Q_to (P, nq).

    Returns (P,) True where the walk arrived within ``reach_tol`` (wrapped ∞-norm) of its
    destination while staying on the solution set (residuals ≤ 10 × tolerance).
    """
    task = task or Task(problem)
    model = problem.model
    X = np.array(Q_from, dtype=float)
    Y = np.asarray(Q_to, dtype=float)
    P = X.shape[0]
    arrived = np.zeros(P, dtype=bool)
    best = np.full(P, np.inf)
    stall = np.zeros(P, dtype=np.int64)
    active = np.arange(P)
    h = np.full(P, float(step))
    free = (~task.locked).astype(float)
    eps = 1e-9
    for _ in range(int(max_steps)):
        if active.size == 0:
            break
        Xa = X[active]
        e, J, pos, rot = task(Xa)
        d = config_delta(model, Xa, Y[active], problem.use_limits) * free
        dist = np.abs(d).max(axis=1)
        on = task.ok(pos, rot, 10.0)
        hit = on & (dist <= reach_tol)
        arrived[active[hit]] = True
        # step control: shrink while off the solution set, grow back while on it
        h[active] = np.where(on, np.minimum(h[active] * 1.5, step), np.maximum(h[active] * 0.5, 1e-3 * step))
        improved = dist < best[active] - 1e-3 * h[active]
        stall[active] = np.where(improved, 0, stall[active] + 1)
        best[active] = np.minimum(best[active], dist)
        keep = ~hit & (stall[active] < 12)
        active, Xa, e, J, d = active[keep], Xa[keep], e[keep], J[keep], d[keep]
        ha = h[active]
        if active.size == 0:
            break
        lam_e = 0.5 * np.einsum("bi,bi->b", e, e) + 1e-9
        lo, hi = task.lower, task.upper
        free_k = np.ones(d.shape, dtype=bool)
        for _pass in range(3):
            # joints sitting on a limit and pushed outwards are frozen (zero Jacobian column)
            Jm = J * free_k[:, None, :]
            dm = d * free_k
            t = dm - dls_step(np.einsum("bmn,bn->bm", Jm, dm), Jm, np.full(active.size, eps))
            big = np.abs(t).max(axis=1)
            t *= np.minimum(1.0, ha / np.maximum(big, 1e-300))[:, None]
            dx = t + dls_step(e, Jm, lam_e)
            blocked = free_k & (((Xa <= lo + 1e-9) & (dx < 0)) | ((Xa >= hi - 1e-9) & (dx > 0)))
            if not blocked.any():
                break
            free_k &= ~blocked
        X[active] = np.clip(Xa + dx, lo, hi)
    if return_final:
        return arrived, X
    return arrived


def is_connected(
    solutions: SolutionSet,
    *,
    neighbours: int = 3,
    step: float = 0.15,
    reach_tol: float | None = None,
    max_steps: int = 120,
    rounds: int = 4,
) -> Connectivity:
    """Connected (self-motion manifold) or discrete? Which solutions share a component?

    See the module docstring. Round 1: each solution walks to its ``neighbours`` nearest others.
    Later rounds (up to ``rounds``): the closest pair of nodes between every two components walks
    both ways; where a walk stalls on the solution set, its end point becomes a new node joined to
    its start (a way-point for the next round). Cost: tens of ms for 64 Panda solutions (not meant
    for every frame).
    """
    k = solutions.count
    dim = solutions.self_motion_dim
    if k == 0:
        return Connectivity(False, dim, 0, np.zeros(0, np.int64), 0, 0)
    if dim == 0:
        return Connectivity(False, 0, k, np.arange(k, dtype=np.int64), 0, 0)
    problem = solutions.problem
    model = problem.model
    task = Task(problem)
    rt = max(3 * solutions.cluster_tol, 0.05) if reach_tol is None else float(reach_tol)
    nodes = [q for q in solutions.Q]
    parent = list(range(k))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)

    def dist_matrix(N: Array) -> Array:
        D = np.linalg.norm(config_delta(model, N[:, None, :], N[None, :, :], problem.use_limits), axis=-1)
        np.fill_diagonal(D, np.inf)
        return D

    N = np.array(nodes)
    D = dist_matrix(N)
    pairs: set[tuple[int, int]] = set()
    for i in range(k):
        for j in np.argsort(D[i])[: min(neighbours, k - 1)]:
            pairs.add((i, int(j)))
    tried: set[tuple[int, int]] = set()
    walks = joined = 0
    for _round in range(max(int(rounds), 1)):
        pl = sorted(pairs - tried)
        if not pl:
            break
        tried |= set(pl)
        A = np.array([a for a, _ in pl])
        Bi = np.array([b for _, b in pl])
        ok, X = null_space_walk(
            problem, N[A], N[Bi], step=step, reach_tol=rt, max_steps=max_steps, task=task, return_final=True
        )
        walks += len(pl)
        joined += int(ok.sum())
        _, _, pos, rot = task(X)
        on = task.ok(pos, rot, 10.0)
        for w, (a, b) in enumerate(pl):
            if ok[w]:
                union(a, b)
            elif on[w]:
                nodes.append(X[w])
                parent.append(len(parent))
                union(a, len(parent) - 1)
        N = np.array(nodes)
        labels = np.array([find(i) for i in range(len(nodes))])
        roots = np.unique(labels)
        if np.unique(labels[:k]).size == 1:
            break
        D = dist_matrix(N)
        pairs = set()
        for ia, r1 in enumerate(roots):
            for r2 in roots[ia + 1 :]:
                m1 = np.flatnonzero(labels == r1)
                m2 = np.flatnonzero(labels == r2)
                sub = D[np.ix_(m1, m2)]
                a, b = np.unravel_index(int(np.argmin(sub)), sub.shape)
                pairs.add((int(m1[a]), int(m2[b])))
                pairs.add((int(m2[b]), int(m1[a])))
    roots = [find(i) for i in range(k)]
    uniq = {r: c for c, r in enumerate(dict.fromkeys(roots))}
    lab = np.array([uniq[r] for r in roots], dtype=np.int64)
    ncomp = len(uniq)
    return Connectivity(ncomp == 1, dim, ncomp, lab, walks, joined)
