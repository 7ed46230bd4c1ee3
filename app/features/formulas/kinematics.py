"""The lecture's kinematics formulas: DOF count, joint transforms, forward kinematics (the 2-link
arm's closed form and inverse), prismatic and ball joints, the naive concatenation, the centre of
mass, joint limits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.base.words import sub
from app.features.formulas.context import (
    MAX_COLUMNS,
    MAX_LINES,
    Context,
    Line,
    NotApplicableError,
    Spec,
    catalogue,
    deg,
    matrix,
    num,
    plus,
    vec,
)
from ikcore import (
    JointKind,
    center_of_mass,
)
from ikcore.problem import GoalKind

SPECS: dict[str, Spec] = {}
"""this module's formulas by id (joined in :mod:`app.features.formulas`)."""
_formula = catalogue(SPECS)


def theta_note(g: Any) -> str:
    """How θ is measured from q on this 2-link arm ("" when θᵢ = qᵢ)."""
    off = (float(g.psi[0]), float(g.psi[1] - g.psi[0]))
    parts = []
    for i in range(2):
        s = "" if g.sign[i] > 0 else "−"
        q = f"{s}q{sub(i + 1)}"
        parts.append(q if abs(off[i]) < 1e-12 else f"{num(off[i])} {'+' if s == '' else ''}{q}")
    if all(abs(o) < 1e-12 for o in off) and np.all(g.sign > 0):
        return ""
    return f"here θ₁ = {parts[0]}, θ₂ = {parts[1]} (this model's zero pose / axes)"


def thetas(c: Context) -> tuple[float, float]:
    g = c.two_link
    t1 = float(g.psi[0] + g.sign[0] * c.q[g.qidx[0]])
    t2 = float(g.psi[1] - g.psi[0] + g.sign[1] * c.q[g.qidx[1]])
    return t1, t2


@_formula(
    "dof_count",
    "Degrees of freedom",
    "DOF = 6·(free root) + Σ pins + 3·Σ balls + Σ prisms",
)
def _dof_count(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    kinds = [JointKind(int(k)) for k in c.model.joint_kind]
    n = {k: kinds.count(k) for k in JointKind}
    dof = 6 * n[JointKind.FREE] + n[JointKind.REVOLUTE] + 3 * n[JointKind.BALL] + n[JointKind.PRISMATIC]
    live: list[Line] = [
        f"DOF = 6·{n[JointKind.FREE]} + {n[JointKind.REVOLUTE]} + 3·{n[JointKind.BALL]} + "
        f"{n[JointKind.PRISMATIC]} = {dof}",
        f"({n[JointKind.FIXED]} fixed joints add nothing; q has {c.model.nq} entries)",
    ]
    return live, {"dof": dof, **{k.name.lower(): v for k, v in n.items()}}, ""


@_formula(
    "joint_transform",
    "A joint's transform",
    "T(θ) = T(o) · R(a, θ) · T(−o)",
    "translate to the joint, move, translate back (a prism: T(d·a))",
)
def _joint_transform(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    F = c.kin.T_world_frame
    live: list[Line] = []
    vals: dict[str, Any] = {}
    bodies = c.path if c.goal_index is not None and c.goal.site is not None else list(range(c.model.nb))
    bodies = [b for b in bodies if int(c.model.q_width[b]) == 1]
    if not bodies:
        raise NotApplicableError(
            "no pin or prism on the way to the end effector (a ball: see ball_rodrigues)"
        )
    for b in bodies[:MAX_LINES]:
        k = int(c.model.q_start[b])
        o, a = F[b, :3, 3], F[b, :3, 2]
        x = float(c.q[k])
        if JointKind(int(c.model.joint_kind[b])) is JointKind.REVOLUTE:
            live.append(f"{c.symbols[k]} (pin): o = {vec(o)}, a = {vec(a)}, θ = {num(x)} rad ({deg(x)})")
        else:
            live.append(f"{c.symbols[k]} (prism): a = {vec(a)}, d = {num(x)} m")
        vals[c.symbols[k]] = {"o": o.copy(), "a": a.copy(), "value": x}
    if len(bodies) > MAX_LINES:
        live.append(f"… {len(bodies) - MAX_LINES} more joints")
    return live, vals, "o, a: the joint's centre and axis in world coordinates"


@_formula(
    "fk_compose",
    "Forward kinematics: compose up the tree",
    "T_world_ee(θ) = T₁(θ₁) · T₂(θ₂) ⋯ Tₙ(θₙ) · T_ee",
    "p = T_world_ee's translation",
)
def _fk_compose(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    names = [c.model.joint_names[b] for b in c.path]
    chain = " → ".join(names[:6]) + (" → …" if len(names) > 6 else "")
    live: list[Line] = [
        f"{len(c.path)} moving joints from the root: {chain} → {c.model.site_names[c.site]}",
        f"p = {vec(c.p)} m",
    ]
    return live, {"p": c.p.copy(), "joints": len(c.path)}, ""


@_formula(
    "two_link_fk",
    "The 2-link arm's forward kinematics (Z-up)",
    "p_x = l₁ sin θ₁ + l₂ sin(θ₁+θ₂)",
    "p_z = l₁ cos θ₁ + l₂ cos(θ₁+θ₂)",
)
def _two_link_fk(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    g = c.two_link
    l1, l2 = (float(x) for x in g.lengths)
    t1, t2 = thetas(c)
    # the closed form, term by term (tests: its sum equals ikcore's FK)
    ax, bx = l1 * math.sin(t1), l2 * math.sin(t1 + t2)
    az, bz = l1 * math.cos(t1), l2 * math.cos(t1 + t2)
    x0, z0 = float(g.base[0]), float(g.base[1])
    px, pz = float(c.p[0]), float(c.p[2])  # ikcore's FK
    bx0 = f"{num(x0)} + " if abs(x0) > 1e-12 else ""
    bz0 = f"{num(z0)} + " if abs(z0) > 1e-12 else ""
    live: list[Line] = [
        f"θ₁ = {num(t1)} rad ({deg(t1)}),  θ₂ = {num(t2)} rad ({deg(t2)}),  l₁ = {num(l1)} m,  l₂ = {num(l2)} m",
        f"p_x = {bx0}{num(l1)}·sin({num(t1)}) + {num(l2)}·sin({num(t1 + t2)}) = {bx0}{num(ax)} {plus(bx)} = {num(px)} m",
        f"p_z = {bz0}{num(l1)}·cos({num(t1)}) + {num(l2)}·cos({num(t1 + t2)}) = {bz0}{num(az)} {plus(bz)} = {num(pz)} m",
    ]
    vals = {
        "theta1": t1,
        "theta2": t2,
        "l1": l1,
        "l2": l2,
        "p_x": px,
        "p_z": pz,
        "closed_form": (x0 + ax + bx, z0 + az + bz),
    }
    note = theta_note(g) or "θ₁ from the +z axis towards +x; θ₂ relative to link 1"
    return live, vals, note


@_formula(
    "two_link_ik",
    "The 2-link arm's inverse kinematics (direct)",
    "cos θ₂ = (d² − l₁² − l₂²) / (2 l₁ l₂),   θ₂ = ± acos(…)",
    "θ₁ = atan2(p_x, p_z) − atan2(l₂ sin θ₂, l₁ + l₂ cos θ₂)",
    "(a closed form for this arm only: longer chains have families of solutions, not two)",
)
def _two_link_ik(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.analysis import TwoLinkRegion
    from ikcore.solvers.analytic import ELBOW_DOWN, ELBOW_UP, elbow_up_sign

    g = c.two_link
    if c.goal.kind is not GoalKind.POSITION:
        raise NotApplicableError("the direct 2-link solution takes a position goal")
    l1, l2 = (float(x) for x in g.lengths)
    t = c.target
    dx, dz = float(t[0] - g.base[0]), float(t[2] - g.base[1])
    d2 = dx * dx + dz * dz
    cos2 = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2) if l1 * l2 > 0 else math.nan
    live: list[Line] = [
        f"target from the shoulder: ({num(dx)}, {num(dz)}),  d² = {num(d2)},  d = {num(math.sqrt(d2))} m",
        f"cos θ₂ = ({num(d2)} − {num(l1 * l1)} − {num(l2 * l2)}) / {num(2 * l1 * l2)} = {num(cos2)}",
    ]
    vals: dict[str, Any] = {"d": math.sqrt(d2), "cos_theta2": cos2, "branches": {}}
    if not math.isfinite(cos2) or abs(cos2) > 1 + 1e-9:
        where = "beyond l₁ + l₂" if d2 > (l1 + l2) ** 2 else "inside the hole |l₁ − l₂|"
        live.append(f"|cos θ₂| > 1: no θ₂, the target is out of reach ({where} = {num(abs(l1 - l2))} m)")
        return live, vals, ""
    region = TwoLinkRegion(l1, l2, g.base.copy())
    psi = region.angles(np.array([t[0], t[2]]))
    up = float(elbow_up_sign(np.array([dz, dx]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])))
    live.append(f"θ₂ = ± acos({num(cos2)}) = ±{num(math.acos(min(1.0, max(-1.0, cos2))))} rad")
    for t1, t2 in psi:
        name = ELBOW_UP if (t2 >= 0) == (up > 0) else ELBOW_DOWN
        if len(psi) == 1:
            name = "singular (one solution)"
        live.append(f"{name}:  θ₁ = {num(float(t1))},  θ₂ = {num(float(t2))} rad")
        vals["branches"][name] = (float(t1), float(t2))
    return live, vals, theta_note(g)


@_formula(
    "prism_column",
    "A prismatic joint's column",
    "∂p/∂dᵢ = aᵢ   (the prism's axis, in world coordinates)",
)
def _prism_column(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    F = c.kin.T_world_frame
    prisms = [b for b in c.path if JointKind(int(c.model.joint_kind[b])) is JointKind.PRISMATIC]
    if not prisms:
        raise NotApplicableError("no prism (prismatic joint) moves this end effector")
    from ikcore import site_jacobian

    J6 = site_jacobian(c.model, c.kin, c.site)
    live: list[Line] = []
    vals: dict[str, Any] = {}
    for b in prisms[:MAX_LINES]:
        k = int(c.model.q_start[b])
        a = F[b, :3, 2]
        live.append(f"{c.symbols[k]}: a = {vec(a)},  J's column = {vec(J6[:3, k])}")
        vals[c.symbols[k]] = (a.copy(), J6[:3, k].copy())
    return live, vals, ""


@_formula(
    "ball_rodrigues",
    "A ball joint: a rotation vector (Rodrigues)",
    "R(r) = I + sin|r| [r̂]× + (1 − cos|r|) [r̂]×²,    r̂ = r / |r|",
)
def _ball_rodrigues(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.spatial import exp_so3

    balls = [b for b in range(c.model.nb) if JointKind(int(c.model.joint_kind[b])) is JointKind.BALL]
    if not balls:
        raise NotApplicableError("this model has no ball joint")
    b = balls[0]
    s = int(c.model.q_start[b])
    r = c.q[s : s + 3]
    ang = float(np.linalg.norm(r))
    rhat = r / ang if ang > 1e-12 else np.zeros(3)
    R = exp_so3(r)
    live: list[Line] = [
        f"{c.model.joint_names[b]}: r = {vec(r)},  |r| = {num(ang)} rad ({deg(ang)})",
        f"r̂ = {vec(rhat)}" if ang > 1e-12 else "|r| = 0: R = I (no rotation)",
        matrix("R =", R),
    ]
    more = f"; {len(balls) - 1} more ball joints" if len(balls) > 1 else ""
    return live, {"r": r.copy(), "R": R}, f"the first ball joint{more}"


@_formula(
    "ball_jacobian",
    "A ball joint's Jacobian: small rotation against exact",
    "∂p/∂r ≈ −[p − o]× R_j              (the lecture's small rotation: exact at r = 0)",
    "∂p/∂r = −[p − o]× R_j J_l(r)       (exact; J_l the left Jacobian of SO(3))",
)
def _ball_jacobian(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.analysis.lecture import ball_jacobian

    if not any(JointKind(int(c.model.joint_kind[b])) is JointKind.BALL for b in c.path):
        raise NotApplicableError("no ball joint moves this end effector")
    bj = ball_jacobian(c.model, c.q, c.site)
    live: list[Line] = [
        f"{c.model.joint_names[bj.joint]}: |r| = {num(bj.angle)} rad ({deg(bj.angle)}),  p − o = {vec(bj.lever)} m",
        matrix("small =", bj.small),
        matrix("exact =", bj.exact),
        f"‖small − exact‖ = {num(bj.error, 4)}  ({num(100 * bj.relative_error, 1)} % of ‖exact‖)",
    ]
    return live, {"small": bj.small, "exact": bj.exact, "error": bj.error}, ""


@_formula(
    "naive_concat",
    "Why local Jacobians can't simply be concatenated",
    "J_local[:, k] = R_kᵀ ∂p/∂θ_k   (joint k's own frame)",
    "J[:, k] = R_k J_local[:, k]     (composed into the world frame);  [J_local …] ≠ J",
)
def _naive_concat(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    from ikcore.analysis.lecture import naive_jacobian

    if c.goal.site is None:
        raise NotApplicableError("a site's Jacobian (this goal has no site)")
    nj = naive_jacobian(c.model, c.q, c.site)
    rows = [0, 2] if c.model.planar else [0, 1, 2]
    errs = ",  ".join(f"{c.symbols[k]}: {num(float(x))}" for k, x in enumerate(nj.column_error[:MAX_COLUMNS]))
    live: list[Line] = [
        matrix("naive =", nj.naive[rows], c.symbols),
        matrix("world =", nj.world[rows], c.symbols),
        f"column errors |naive − world|: {errs}",
        f"‖naive − world‖ = {num(nj.error, 4)}  ({num(100 * nj.relative_error, 1)} %)",
    ]
    return live, {"naive": nj.naive, "world": nj.world, "error": nj.error}, ""


@_formula(
    "com",
    "The centre of mass",
    "c = Σ mᵢ cᵢ / Σ mᵢ",
)
def _com(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    M = c.model.total_mass
    if M <= 0:
        raise NotApplicableError("this model has no masses (every body weighs 0 kg)")
    cm = center_of_mass(c.model, c.kin)
    heavy = int(np.count_nonzero(c.model.body_mass))
    live: list[Line] = [
        f"Σ mᵢ = {num(M, 2)} kg over {heavy} bodies",
        f"c = {vec(cm)} m,  height {num(float(cm[2]))} m",
    ]
    for g in c.state.goals:
        if g.kind is GoalKind.COM:
            live.append(f"COM goal ({g.axes}): {vec(g.target)}")
    return live, {"c": cm, "mass": M}, ""


@_formula(
    "limits",
    "Joint limits",
    "θ_min ≤ θ ≤ θ_max   (for every joint)",
)
def _limits(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    m = c.model
    live: list[Line] = []
    vals: dict[str, Any] = {}
    for k in range(min(m.nq, MAX_LINES)):
        lo, hi, x = float(m.lower[k]), float(m.upper[k]), float(c.q[k])
        if not (math.isfinite(lo) or math.isfinite(hi)):
            live.append(f"{c.symbols[k]} = {num(x)}  (no limits)")
            state = "free"
        else:
            state = (
                "outside"
                if x < lo - 1e-9 or x > hi + 1e-9
                else "at a limit"
                if min(x - lo, hi - x) < 1e-6
                else "inside"
            )
            mark = {"outside": "  OUTSIDE", "at a limit": "  (at a limit)", "inside": ""}[state]
            live.append(f"{num(lo)} ≤ {c.symbols[k]} = {num(x)} ≤ {num(hi)}{mark}")
        vals[c.symbols[k]] = state
    if m.nq > MAX_LINES:
        live.append(f"… {m.nq - MAX_LINES} more joints")
    note = (
        "the solvers keep to them"
        if c.state.use_limits
        else "limits are OFF in the solver (Solver › joint limits)"
    )
    return live, vals, note
