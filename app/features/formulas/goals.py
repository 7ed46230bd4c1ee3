"""The lecture's formulas for several goals: weights, the rest prior in the null space, priorities,
a trajectory's smoothness."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.features.formulas.context import (
    MAX_LINES,
    Context,
    Line,
    NotApplicableError,
    Spec,
    catalogue,
    num,
    vec,
)

SPECS: dict[str, Spec] = {}
"""this module's formulas by id (joined in :mod:`app.features.formulas`)."""
_formula = catalogue(SPECS)


def _goal_errors(c: Context) -> list[tuple[Any, float]]:
    from ikcore.problem import goal_residuals

    out = []
    for g, e in zip(c.problem.goals, c.stacked[0], strict=True):
        pos, rot = goal_residuals(g, np.asarray(e))
        out.append((g, float(pos) + float(rot)))
    return out


@_formula(
    "weighted",
    "Several goals: the weighted compromise",
    "min over θ of  Σᵢ wᵢ |eᵢ(θ)|²",
    "(contradictory goals: the solver settles where the weighted errors balance)",
)
def _weighted(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    errs = _goal_errors(c)
    if not errs:
        raise NotApplicableError("the scene has no goal")
    live: list[Line] = []
    total = 0.0
    for g, err in errs[:MAX_LINES]:
        term = float(g.weight) * err * err
        total += term
        live.append(f"{g.label}: w = {num(float(g.weight), 2)}, |e| = {num(err, 4)} → w|e|² = {num(term, 5)}")
    live.append(f"Σ = {num(total, 5)}")
    note = "one goal: its weight changes nothing" if len(errs) == 1 else ""
    return live, {"total": total}, note


@_formula(
    "rest_prior",
    "A prior on good configurations (the rest pose)",
    "Δθ = J⁺ e + (I − J⁺ J) k (θ_rest − θ)",
    "(the pull acts only in J's null space: it never works against the goals)",
)
def _rest_prior(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.solvers.jacobian import null_space_pull

    k = float(c.state.rest_weight)
    J = c.J
    rank = int(np.linalg.matrix_rank(J)) if J.size else 0
    null = c.model.nq - rank
    z = k * (c.model.rest - c.q)
    pull = null_space_pull(J[None], z[None])[0]
    live: list[Line] = [
        f"k = {num(k)},  null space of J: {null} dimension{'s' if null != 1 else ''} ({c.model.nq} DOF − rank {rank})",
        f"k (θ_rest − θ) = {vec(z)}",
        f"(I − J⁺ J) k (θ_rest − θ) = {vec(pull)}",
    ]
    note = "k = 0: the prior is off (Model › Goals › rest prior)" if k == 0 else ""
    if null == 0:
        note = "no null space here: the prior cannot move anything without moving the goal"
    return live, {"k": k, "pull": pull, "null_dim": null}, note


@_formula(
    "priorities",
    "Strict priorities",
    "Δθ = J₁⁺ e₁ + N₁ (J₂ N₁)⁺ (e₂ − J₂ J₁⁺ e₁),    N₁ = I − J₁⁺ J₁",
    "(level 2 only uses what level 1 leaves free)",
)
def _priorities(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    errs = _goal_errors(c)
    levels = sorted({int(g.priority) for g, _ in errs})
    if len(levels) < 2:
        raise NotApplicableError("every goal has the same priority: a weighted compromise (see weighted)")
    live: list[Line] = []
    for lv in levels:
        items = [f"{g.label} |e| = {num(e, 4)}" for g, e in errs if int(g.priority) == lv]
        live.append(f"level {lv}: " + ";  ".join(items))
    return live, {"levels": levels}, "priority 0 is the highest"


@_formula(
    "smoothness",
    "Smoothness over time: control points as DOF",
    "min over the control points of  Σₖ |p(θ(tₖ)) − gₖ|²",
    "(θ(t) a spline through the control points: smooth by construction)",
)
def _smoothness(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    tl = c.state.timeline
    if tl is None:
        raise NotApplicableError("no timeline: a target trajectory over time (View › Timeline)")
    errors = np.asarray(tl.errors, dtype=float)
    poses = np.asarray(tl.poses, dtype=float)
    n, nq = poses.shape
    total = float(np.sum(errors**2))
    step = float(np.max(np.abs(np.diff(poses, axis=0)))) if n > 1 else 0.0
    met = int(np.count_nonzero(tl.met))
    live: list[Line] = []
    if tl.fit == "spline" and tl.control is not None:
        K = int(np.asarray(tl.control).shape[0])
        live.append(
            f"{K} control points × {nq} DOF = {K * nq} unknowns (frame by frame: {n} × {nq} = {n * nq})"
        )
        note = "the spline is smooth by construction; fewer control points, smoother motion"
    else:
        live.append(f"{tl.fit}: each of the {n} frames solved on its own, warm-started (no smoothness term)")
        note = "the spline fit makes the motion itself the unknown (Timeline › fit)"
    live += [
        f"Σₖ |p(θ(tₖ)) − gₖ|² = {num(total, 6)} over {n} frames,  max |eₖ| = {num(float(errors.max()), 4)} m",
        f"{met} of {n} frames meet the goals;  largest joint change between frames {num(step)}",
    ]
    return live, {"sum_sq": total, "max_step": step, "met": met}, note
