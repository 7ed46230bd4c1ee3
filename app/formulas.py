"""The lecture's formulas, shown with the current numbers substituted (the formula panel).

Interface for lesson mode: a lesson step names the formulas it shows by these ids (validated by
``ikplay check``); :attr:`app.state.AppState.formulas` holds the ids shown now.
"""

from __future__ import annotations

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
    "finite_differences",  # ∂p/∂θᵢ ≈ (p(θ + h eᵢ) − p(θ)) / h
    "ccd",  # rotate joint i by the angle between (p_e − p_i) and (g − p_i)
    "com",  # c = Σ mᵢ cᵢ / Σ mᵢ
    "limits",  # θ_min ≤ θ ≤ θ_max
    "weighted",  # min Σ wᵢ |eᵢ|²
    "rest_prior",  # Δθ = J⁺ e + (I − J⁺ J) k (θ_rest − θ)
    "priorities",  # Δθ = J₁⁺ e₁ + (I − J₁⁺ J₁)(J₂ N₁)⁺ (e₂ − J₂ J₁⁺ e₁)
    "smoothness",  # min Σₖ |p(θ(tₖ)) − gₖ|² over control points of θ(t)
)
"""every formula id a lesson step may name (the formula panel has an entry for each)."""
