"""The lecture's solver formulas: the error, the Jacobian (the 2-link arm's partials, any model's,
by finite differences), Newton, the section, SVD and the pseudo-inverse, the transpose method,
DLS, CCD."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.base.words import sub
from app.features.formulas.context import (
    MAX_COLUMNS,
    Context,
    Line,
    NotApplicableError,
    Spec,
    catalogue,
    deg,
    matrix,
    num,
    vec,
)
from app.features.formulas.kinematics import theta_note, thetas
from ikcore import (
    JointKind,
    center_of_mass,
    fd_com_jacobian,
    fd_site_jacobian,
)
from ikcore.problem import GoalKind

SPECS: dict[str, Spec] = {}
"""this module's formulas by id (joined in :mod:`app.features.formulas`)."""
_formula = catalogue(SPECS)


@_formula(
    "error",
    "The error",
    "e = g − p(θ)       (goal minus current)",
    "|e| = √(e_x² + e_y² + e_z²)",
)
def _error(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    g = c.goal
    e_all = np.asarray(c.stacked[0][c.goal_index])
    live: list[Line] = []
    vals: dict[str, Any] = {}
    if g.kind in (GoalKind.POSITION, GoalKind.POSE):
        live += [f"g = {vec(c.target)} m", f"p(θ) = {vec(c.p)} m"]
        e = e_all[:3]
        live.append(f"e = {vec(e)} m,  |e| = {num(float(np.linalg.norm(e)), 4)} m")
        vals.update(g=c.target.copy(), p=c.p.copy(), e=e.copy())
        if g.kind is GoalKind.POSE:
            er = e_all[3:]
            live.append(f"e_R = log(R_g R(θ)ᵀ) = {vec(er)} rad,  |e_R| = {num(float(np.linalg.norm(er)), 4)}")
            vals["e_R"] = er.copy()
    elif g.kind is GoalKind.COM:
        cm = center_of_mass(c.model, c.kin)
        live += [f"goal c* = {vec(g.target)} ({g.axes})", f"c(θ) = {vec(cm)} m", f"e = {vec(e_all)} m"]
        vals.update(e=e_all.copy(), c=cm)
    else:
        live.append(
            f"e_R = log(R_g R(θ)ᵀ) = {vec(e_all)} rad,  |e_R| = {num(float(np.linalg.norm(e_all)), 4)}"
        )
        vals["e_R"] = e_all.copy()
    return live, vals, f"goal: {g.label}"


@_formula(
    "jacobian_2link",
    "The 2-link Jacobian: the partial derivatives",
    "∂p_x/∂θ₁ = l₁ cos θ₁ + l₂ cos(θ₁+θ₂)      ∂p_x/∂θ₂ = l₂ cos(θ₁+θ₂)",
    "∂p_z/∂θ₁ = −l₁ sin θ₁ − l₂ sin(θ₁+θ₂)     ∂p_z/∂θ₂ = −l₂ sin(θ₁+θ₂)",
    "det J = l₁ l₂ sin θ₂   (0: stretched or folded, a singular J)",
)
def _jacobian_2link(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    g = c.two_link
    l1, l2 = (float(x) for x in g.lengths)
    t1, t2 = thetas(c)
    from ikcore import site_jacobian

    # ikcore's geometric Jacobian, x and z rows; ∂/∂θᵢ = sᵢ ∂/∂qᵢ
    J6 = site_jacobian(c.model, c.kin, c.site)
    J = J6[[0, 2]][:, list(g.qidx)] * g.sign[None, :]
    closed = np.array(
        [
            [l1 * math.cos(t1) + l2 * math.cos(t1 + t2), l2 * math.cos(t1 + t2)],
            [-l1 * math.sin(t1) - l2 * math.sin(t1 + t2), -l2 * math.sin(t1 + t2)],
        ]
    )
    live: list[Line] = [
        f"θ₁ = {num(t1)},  θ₂ = {num(t2)} rad,  l₁ = {num(l1)},  l₂ = {num(l2)} m",
        f"∂p_x/∂θ₁ = {num(l1)}·cos({num(t1)}) + {num(l2)}·cos({num(t1 + t2)}) = {num(float(J[0, 0]))}",
        f"∂p_x/∂θ₂ = {num(l2)}·cos({num(t1 + t2)}) = {num(float(J[0, 1]))}",
        f"∂p_z/∂θ₁ = −{num(l1)}·sin({num(t1)}) − {num(l2)}·sin({num(t1 + t2)}) = {num(float(J[1, 0]))}",
        f"∂p_z/∂θ₂ = −{num(l2)}·sin({num(t1 + t2)}) = {num(float(J[1, 1]))}",
        matrix("J =", J, ("θ₁", "θ₂")),
        f"det J = {num(float(np.linalg.det(J)))}  (l₁ l₂ sin θ₂ = {num(l1 * l2 * math.sin(t2))})",
    ]
    return live, {"J": J, "closed_form": closed}, theta_note(g)


@_formula(
    "jacobian",
    "The Jacobian",
    "J = ∂p/∂θ:   Jᵣᵢ = ∂pᵣ/∂θᵢ",
    "column i: aᵢ × (p − oᵢ) for a pin, aᵢ for a prism",
)
def _jacobian(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    J = c.J
    live: list[Line] = [matrix("J =", J, c.symbols)]
    live.append(f"{J.shape[0]}×{J.shape[1]}: rows {', '.join(c.row_names)}; columns {c.symbols[0]} …")
    return live, {"J": J.copy()}, f"goal: {c.goal.label}" + ("  (x–z plane rows)" if c.model.planar else "")


def _pinv(J: np.ndarray) -> np.ndarray:
    """J⁺ = V Σ⁺ Uᵀ with the pinv solver's cut-off (σ below rcond·σ_max count as 0)."""
    from ikcore.solvers.jacobian import PseudoInverseParams

    return np.linalg.pinv(J, rcond=PseudoInverseParams().rcond)


@_formula(
    "newton",
    "Newton's step",
    "Δθ = J⁻¹ e        then θ ← θ + Δθ, and again:",
    "the linearisation changes as θ moves (iterate)",
)
def _newton(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    J, e = c.J, c.e
    live: list[Line] = [f"e = {vec(e)}"]
    m, n = J.shape
    vals: dict[str, Any] = {"e": e.copy()}
    if m == n and abs(float(np.linalg.det(J))) > 1e-9:
        Jinv = np.linalg.inv(J)
        d = Jinv @ e
        live += [matrix("J⁻¹ =", Jinv, c.symbols), f"Δθ = J⁻¹ e = {vec(d)}"]
        note = ""
    elif m == n:
        d = _pinv(J) @ e
        live.append(f"det J = {num(float(np.linalg.det(J)))}: J is singular, J⁻¹ does not exist")
        live.append(f"the pseudo-inverse's step instead: Δθ = J⁺ e = {vec(d)}")
        note = "singular: see svd_pinv and dls"
    else:
        d = _pinv(J) @ e
        live.append(f"J is {m}×{n}, not square: no J⁻¹; Newton's step with J⁺: Δθ = J⁺ e = {vec(d)}")
        note = "J⁺: see svd_pinv"
    live.append(f"θ + Δθ = {vec(c.q + d)}")
    vals["dtheta"] = d
    return live, vals, note


@_formula(
    "section",
    "The configuration-space section",
    "θ(c) = θ₀ + c·θ*,    θ* = J⁺ Δp (Newton's direction; or Jᵀ e)",
    "∂p/∂c = J θ*:  the linear prediction |e − c·J θ*| beside the true error",
)
def _section(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.analysis.lecture import section

    sec = section(c.problem, c.q, "newton", c_range=(0.0, 1.0), n=3)
    live: list[Line] = [f"θ* = {vec(sec.theta_star)}", f"∂p/∂c = J θ* = {vec(sec.dp_dc)}"]
    for k in (1, 2):
        live.append(
            f"c = {num(float(sec.c[k]), 1)}:  |e| true {num(float(sec.error[k]), 4)},  "
            f"linear {num(float(sec.linear_error[k]), 4)}"
        )
    vals = {"theta_star": sec.theta_star, "c": sec.c, "error": sec.error, "linear_error": sec.linear_error}
    return live, vals, "all the goals' rows; the analysis window's Section tab plots the whole line"


@_formula(
    "svd_pinv",
    "Singular values and the pseudo-inverse",
    "J = U Σ Vᵀ,   J⁺ = V Σ⁺ Uᵀ   (Σ⁺: 1/σᵢ, and 0 where σᵢ ≈ 0)",
    "Δθ = J⁺ e",
)
def _svd_pinv(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.analysis.manipulability import svd_measures

    J, e = c.J, c.e
    m = svd_measures(J)
    sig = np.asarray(m["sigma"])
    Jp = _pinv(J)
    d = Jp @ e
    sig_text = ",  ".join(f"σ{sub(i + 1)} = {num(float(s))}" for i, s in enumerate(sig))
    live: list[Line] = [
        sig_text,
        f"rank {int(m['rank'])} of {min(J.shape)}" + ("  (singular)" if bool(m["singular"]) else ""),
        # J⁺ is nq × m: a long arm's is shown transposed, one row per goal row, a column per joint
        matrix("(J⁺)ᵀ =", Jp.T, c.symbols) if Jp.shape[0] > MAX_COLUMNS else matrix("J⁺ =", Jp, c.row_names),
        f"Δθ = J⁺ e = {vec(d)}",
    ]
    note = "J⁺ shown transposed (one row per goal row)" if Jp.shape[0] > MAX_COLUMNS else ""
    return live, {"sigma": sig, "pinv": Jp, "dtheta": d}, note


@_formula(
    "transpose",
    "The Jacobian transpose",
    "Δθ = α Jᵀ e,    α = ⟨e, J Jᵀ e⟩ / ⟨J Jᵀ e, J Jᵀ e⟩",
    "(α: the step that minimises the linearised error along Jᵀ e)",
)
def _transpose(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    J, e = c.J, c.e
    g = J.T @ e
    Jg = J @ g
    den = float(Jg @ Jg)
    alpha = float(e @ Jg) / den if den > 1e-300 else 0.0
    d = alpha * g
    live: list[Line] = [f"Jᵀ e = {vec(g)}", f"α = {num(alpha, 4)}", f"Δθ = α Jᵀ e = {vec(d)}"]
    return live, {"JTe": g, "alpha": alpha, "dtheta": d}, ""


@_formula(
    "dls",
    "Damped least squares",
    "Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e",
    "(λ = 0: the pseudo-inverse; larger λ: shorter, safer steps near singularities)",
)
def _dls(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.solvers.jacobian import DLSParams, damped_step

    st = c.state
    lam = (
        float(st.solver_params.get("damping", DLSParams().damping))
        if st.solver == "dls"
        else DLSParams().damping
    )
    J, e = c.J, c.e
    d = damped_step(J[None], e[None], np.array([lam * lam]))[0]
    live: list[Line] = [
        f"λ = {num(lam, 3)}"
        + ("  (the DLS solver's damping)" if st.solver == "dls" else "  (DLS's default)"),
        f"Δθ = {vec(d)}",
        f"(λ = 0 would give J⁺ e = {vec(_pinv(J) @ e)})",
    ]
    return live, {"lambda": lam, "dtheta": d}, ""


@_formula(
    "finite_differences",
    "The finite-difference Jacobian (quick and dirty)",
    "∂p/∂θᵢ ≈ (p(θ + h eᵢ) − p(θ − h eᵢ)) / 2h,   h = 10⁻⁶",
    "(2n forward kinematics per Jacobian; the analytic columns are exact)",
)
def _finite_differences(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    g = c.goal
    if g.kind is GoalKind.COM:
        Jfd = fd_com_jacobian(c.model, c.q)
        rows = list(range(len(c.rows)))
    elif g.site is not None and g.kind is not GoalKind.LOOP:
        Jfd = fd_site_jacobian(c.model, c.q, c.site)
        rows = list(c.rows) if g.kind is not GoalKind.ORIENTATION else [3 + r for r in c.rows]
    else:
        raise NotApplicableError("finite differences of a site or the centre of mass")
    Jfd = Jfd[rows] if g.kind is not GoalKind.COM else Jfd[[("xyz".index(a)) for a in g.axes]]
    diff = float(np.max(np.abs(Jfd - c.J))) if c.J.size else 0.0
    live: list[Line] = [
        matrix("J_fd =", Jfd, c.symbols),
        f"max |J_fd − J| = {diff:.1e}",
    ]
    return live, {"J_fd": Jfd, "difference": diff}, ""


@_formula(
    "ccd",
    "Cyclic coordinate descent",
    "joint i turns by φᵢ = ∠(p − oᵢ, g − oᵢ) about aᵢ",
    "(both projected on the plane ⟂ aᵢ; from the last joint back to the root, until good enough or out of time)",
)
def _ccd(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    if c.goal.kind not in (GoalKind.POSITION, GoalKind.POSE):
        raise NotApplicableError("CCD's angle is for a position goal of an end effector")
    pins = [b for b in c.path if JointKind(int(c.model.joint_kind[b])) is JointKind.REVOLUTE]
    if not pins:
        raise NotApplicableError("CCD turns pins; no pin moves this end effector")
    b = pins[-1]
    F = c.kin.T_world_frame
    o, a = F[b, :3, 3], F[b, :3, 2]
    u, v = c.p - o, c.target - o
    u, v = u - (u @ a) * a, v - (v @ a) * a  # on the plane ⟂ a
    phi = float(math.atan2(float(a @ np.cross(u, v)), float(u @ v)))
    k = int(c.model.q_start[b])
    live: list[Line] = [
        f"the last pin {c.symbols[k]}: o = {vec(o)}, a = {vec(a)}",
        f"p − o = {vec(u)},  g − o = {vec(v)} (projected)",
        f"φ = atan2(a·((p − o) × (g − o)), (p − o)·(g − o)) = {num(phi)} rad ({deg(phi)})",
    ]
    return live, {"phi": phi, "joint": k}, "then the next joint inwards, from the new pose"
