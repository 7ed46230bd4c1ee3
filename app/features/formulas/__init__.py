"""The lecture's formulas, shown with the current numbers substituted (the formula panel).

Interface for lesson mode: a lesson step names the formulas it shows by these ids (validated by
``ikplay check``); :attr:`app.base.state.AppState.formulas` holds the ids shown now.

Every id has a *static* form (the lecture's symbols, Unicode maths) and a *live* form: the same
formula with today's numbers from the state (model, q, goals, solver parameters), recomputed each
frame, so it follows a drag. :func:`formula` builds one, :func:`shown_formulas` the ids the panel
shows (the step's, or :func:`usual_formulas` for the model). A formula that does not apply to the
model says why in one line (``applies=False``, ``note``); none raises for a model it does not fit.

Where the numbers come from (one implementation each): positions from
:func:`ikcore.forward_kinematics` / :func:`~ikcore.site_positions`, the goal error e and its
Jacobian J from :func:`ikcore.problem.stack_goals` (the solvers' own), singular values from
:func:`ikcore.analysis.manipulability.svd_measures`, the DLS and null-space products from the
solvers' :mod:`ikcore.solvers.jacobian`, finite differences from
:func:`ikcore.fd_site_jacobian`, the 2-link branches from
:meth:`ikcore.analysis.TwoLinkRegion.angles`, Rodrigues from :func:`ikcore.spatial.exp_so3`.
The 2-link closed forms (``two_link_fk``, ``jacobian_2link``) are the formula itself: their
terms are evaluated as written, and the tests prove they equal ikcore's FK and Jacobian.

Conventions (the lecture's, Z-up): the 2-link arm lies in the x–z plane; θ₁ is link 1's angle
from the +z axis towards +x, θ₂ link 2's angle relative to link 1. For the ``two_link`` preset
θᵢ = qᵢ (its zero pose points straight up, its pins turn about +y); a model whose zero pose or
axes differ gets a line saying how θ is measured from its q (θ₁ = φ₁ ± q₁ ...).

The package: :mod:`~app.features.formulas.context` (what a formula is, number formatting, the
state's numbers), the catalogue by lecture chapter — :mod:`~app.features.formulas.kinematics`,
:mod:`~app.features.formulas.methods`, :mod:`~app.features.formulas.goals` — and here the ids
and the entry points. May import :mod:`app.base` and :mod:`ikcore` (a feature: no GL, no UI).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from app.features.formulas import goals, kinematics, methods
from app.features.formulas.context import Context, Formula, NotApplicableError
from ikcore import JointKind
from ikcore.errors import IkError, unknown_name
from ikcore.problem import GoalKind

FORMULA_IDS: tuple[str, ...] = (
    "dof_count",  # DOF = 6 (free root) + Σ pins + 3·Σ balls + Σ prisms
    "joint_transform",  # T = T(o) · R(θ) · T(−o): translate to the joint, move, translate back
    "fk_compose",  # T_world_ee = T₀ T₁ … Tₙ up the tree
    "two_link_fk",  # p_x = l₁ sin θ₁ + l₂ sin(θ₁+θ₂), p_z = l₁ cos θ₁ + l₂ cos(θ₁+θ₂)
    "two_link_ik",  # law of cosines for θ₂, then θ₁ with atan2
    "error",  # e = goal − current
    "jacobian_2link",  # the 2×2 partials of the 2-link arm
    "jacobian",  # J = ∂p/∂θ (any model, its numbers)
    "newton",  # Δθ = J⁻¹ e
    "section",  # θ(c) = θ₀ + c·θ*, ∂p/∂c = J θ*
    "svd_pinv",  # J = U Σ Vᵀ, J⁺ = V Σ⁺ Uᵀ, singular values
    "transpose",  # Δθ = α Jᵀ e
    "dls",  # Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e
    "prism_column",  # ∂p/∂d = a (the prism's axis)
    "ball_rodrigues",  # R(r) = I + sin|r| [r̂]× + (1 − cos|r|) [r̂]×²
    "ball_jacobian",  # ∂p/∂r ≈ −[p]× (small rotation) beside the exact derivative
    "naive_concat",  # local Jacobians concatenated vs the world-frame composition
    "finite_differences",  # ∂p/∂θᵢ ≈ (p(θ + h eᵢ) − p(θ − h eᵢ)) / 2h (ikcore's central differences)
    "ccd",  # rotate joint i by the angle between (p_e − p_i) and (g − p_i)
    "com",  # c = Σ mᵢ cᵢ / Σ mᵢ
    "limits",  # θ_min ≤ θ ≤ θ_max
    "weighted",  # min Σ wᵢ |eᵢ|²
    "rest_prior",  # Δθ = J⁺ e + (I − J⁺ J) k (θ_rest − θ)
    "priorities",  # Δθ = J₁⁺ e₁ + (I − J₁⁺ J₁)(J₂ N₁)⁺ (e₂ − J₂ J₁⁺ e₁)
    "smoothness",  # min Σₖ |p(θ(tₖ)) − gₖ|² over control points of θ(t)
)
"""every formula id a lesson step may name (the formula panel has an entry for each)."""


# ------------------------------------------------------------------------------------------------
# Public entry points
# ------------------------------------------------------------------------------------------------
_SPECS = {**kinematics.SPECS, **methods.SPECS, **goals.SPECS}
"""every formula by id: the catalogue modules' tables."""


def formula(fid: str, state: Any, context: Context | None = None) -> Formula:
    """Formula ``fid`` for ``state``: its static form and today's numbers.

    Never raises for a model the formula does not fit (``applies=False`` and a one-line
    ``note``); an unknown id raises :class:`~ikcore.errors.UnknownNameError` listing the ids.
    """
    if fid not in _SPECS:
        raise unknown_name("formula", fid, FORMULA_IDS)
    spec = _SPECS[fid]
    ctx = context if context is not None else Context(state)
    try:
        live, vals, note = spec.build(ctx)
    except NotApplicableError as exc:
        return Formula(fid, spec.title, spec.static, (), False, f"does not apply here: {exc}")
    except (IkError, ValueError, np.linalg.LinAlgError) as exc:  # e.g. a degenerate model
        return Formula(fid, spec.title, spec.static, (), False, f"could not be evaluated here: {exc}")
    return Formula(fid, spec.title, spec.static, tuple(live), True, note, vals)


def formulas(ids: Sequence[str], state: Any) -> list[Formula]:
    """Several formulas of one state (the numbers they share computed once)."""
    ctx = Context(state)
    return [formula(f, state, ctx) for f in ids]


def usual_formulas(state: Any) -> tuple[str, ...]:
    """The formulas the panel shows for a model when no lesson step chose any."""
    m = state.model
    ctx = Context(state)
    try:
        ctx.two_link  # noqa: B018 (raises when the model is not the 2-link arm)
        two = True
    except (NotApplicableError, IkError):
        two = False
    if two:
        return ("two_link_fk", "jacobian_2link", "error", "newton")
    kinds = {JointKind(int(k)) for k in m.joint_kind}
    out = ["error", "jacobian"]
    if JointKind.BALL in kinds:
        out.append("ball_rodrigues")
    if JointKind.PRISMATIC in kinds:
        out.append("prism_column")
    out.append("newton" if m.nq <= 3 else "dls")
    if any(g.kind is GoalKind.COM for g in state.goals):
        out.append("com")
    if len({int(g.priority) for g in state.goals}) > 1:
        out.append("priorities")
    return tuple(out)


def shown_formulas(state: Any) -> tuple[str, ...]:
    """What the formula panel shows: the step's formulas, or the model's usual ones."""
    return tuple(state.formulas) if state.formulas else usual_formulas(state)
