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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from app.base.words import dof_symbol, sub
from ikcore import (
    JointKind,
    center_of_mass,
    fd_com_jacobian,
    fd_site_jacobian,
    forward_kinematics,
    site_positions,
)
from ikcore.errors import IkError, unknown_name
from ikcore.problem import GoalKind, stack_goals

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

DIGITS = 3
"""decimals of the live numbers (m, rad)."""
MAX_COLUMNS = 8
"""a matrix shows at most this many columns (then "… k more")."""
MAX_LINES = 8
"""a per-joint list (limits, joint transforms) shows at most this many joints."""


# ------------------------------------------------------------------------------------------------
# What a formula is
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Matrix:
    """A matrix in a live formula: ``name`` (e.g. "J ="), its cells as text, column labels."""

    name: str
    cells: tuple[tuple[str, ...], ...]
    col_labels: tuple[str, ...] = ()
    more_columns: int = 0
    """columns left out (the matrix is wider than :data:`MAX_COLUMNS`)."""

    def text_lines(self) -> list[str]:
        """The matrix as text lines with bracket glyphs (⎡ ⎢ ⎣), for handouts and tests."""
        n = len(self.cells)
        more = f"  … {self.more_columns} more columns" if self.more_columns else ""
        if n == 1:
            return [f"{self.name} [ {'  '.join(self.cells[0])} ]{more}"]
        out = []
        for i, row in enumerate(self.cells):
            left, right = ("⎡", "⎤") if i == 0 else ("⎣", "⎦") if i == n - 1 else ("⎢", "⎥")
            lead = self.name if i == 0 else " " * len(self.name)
            out.append(f"{lead} {left} {'  '.join(row)} {right}{more if i == 0 else ''}")
        return out


Line = str | Matrix


@dataclass(frozen=True)
class Formula:
    """One formula as the panel shows it."""

    id: str
    title: str
    static: tuple[str, ...]
    """the formula in the lecture's symbols."""
    live: tuple[Line, ...] = ()
    """the same with today's numbers (empty when it does not apply)."""
    applies: bool = True
    note: str = ""
    """one line: why it does not apply to this model, or how θ is measured here."""
    values: dict[str, Any] = field(default_factory=dict)
    """the numbers behind the live text (tests, overlays)."""

    def text(self) -> str:
        """Everything as plain text (handouts, tests)."""
        lines = [self.title, *self.static]
        for ln in self.live:
            lines += ln.text_lines() if isinstance(ln, Matrix) else [ln]
        if self.note:
            lines.append(self.note)
        return "\n".join(lines)


class NotApplicableError(Exception):
    """Raised inside a formula's builder: the formula does not apply (the message says why)."""


# ------------------------------------------------------------------------------------------------
# Number formatting
# ------------------------------------------------------------------------------------------------
def num(x: float, digits: int = DIGITS) -> str:
    """``x`` with ``digits`` decimals and a real minus sign (−0.000 shows as 0.000)."""
    if not math.isfinite(x):
        return "∞" if x > 0 else "−∞" if x < 0 else "NaN"
    s = f"{x:.{digits}f}"
    if float(s) == 0.0:
        s = s.lstrip("-")
    return s.replace("-", "−")


def parse_num(text: str) -> float:
    """The inverse of :func:`num` (tests read the live text back)."""
    return float(text.replace("−", "-").replace("∞", "inf"))


def vec(v: Sequence[float] | np.ndarray, digits: int = DIGITS) -> str:
    """A vector as "(a, b, c)" (at most :data:`MAX_COLUMNS` entries, then "… k more")."""
    x = np.asarray(v, dtype=float).ravel()
    more = f", … {x.size - MAX_COLUMNS} more" if x.size > MAX_COLUMNS else ""
    return "(" + ", ".join(num(float(a), digits) for a in x[:MAX_COLUMNS]) + more + ")"


def plus(x: float, digits: int = DIGITS) -> str:
    """``x`` as a term after another: "+ 0.500" or "− 0.416" (never "+ −0.416")."""
    t = num(x, digits)
    return f"− {t[1:]}" if t.startswith("−") else f"+ {t}"


def deg(x: float) -> str:
    """An angle in degrees, one decimal."""
    return f"{num(math.degrees(x), 1)}°"


def _matrix(name: str, M: np.ndarray, cols: Sequence[str] = ()) -> Matrix:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    k = min(M.shape[1], MAX_COLUMNS)
    cells = tuple(tuple(num(float(x)) for x in row[:k]) for row in M)
    return Matrix(name, cells, tuple(cols[:k]), max(0, M.shape[1] - k))


# ------------------------------------------------------------------------------------------------
# The state's numbers, computed once per formula set
# ------------------------------------------------------------------------------------------------
class Context:
    """Lazily computed numbers of one state (FK, the selected goal's e and J, ...)."""

    def __init__(self, state: Any) -> None:
        self.state = state
        self.model = state.model
        self.q = np.asarray(state.q, dtype=float)

    @cached_property
    def kin(self) -> Any:
        return forward_kinematics(self.model, self.q)

    @cached_property
    def problem(self) -> Any:
        from app.base import solving

        return solving.make_problem(self.state)

    @cached_property
    def stacked(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        return stack_goals(self.problem, self.kin)

    @cached_property
    def goal_index(self) -> int | None:
        """The goal the formulas talk about: the selected one when it has a target the error
        and Jacobian can speak of, else the first such goal."""
        goals = self.state.goals
        ok = [i for i, g in enumerate(goals) if g.kind is not GoalKind.LOOP]
        if not ok:
            return None
        sel = self.state.selected_goal
        return sel if sel in ok else ok[0]

    @property
    def goal(self) -> Any:
        if self.goal_index is None:
            raise NotApplicableError("the scene has no goal: add one (Model › Goals)")
        return self.state.goals[self.goal_index]

    @cached_property
    def rows(self) -> tuple[int, ...]:
        """Rows of the goal's error the formulas use: a planar model's in-plane rows only."""
        g = self.goal
        planar = bool(self.model.planar)
        if g.kind is GoalKind.POSITION:
            return (0, 2) if planar else (0, 1, 2)
        if g.kind is GoalKind.POSE:
            return (0, 2, 4) if planar else tuple(range(6))
        if g.kind is GoalKind.ORIENTATION:
            return (1,) if planar else (0, 1, 2)
        return tuple(range(g.rows))

    @cached_property
    def row_names(self) -> tuple[str, ...]:
        g = self.goal
        if g.kind is GoalKind.POSE:
            names = ("x", "y", "z", "ωx", "ωy", "ωz")
        elif g.kind is GoalKind.ORIENTATION:
            names = ("ωx", "ωy", "ωz")
        elif g.kind is GoalKind.COM:
            names = tuple(g.axes)
        else:
            names = ("x", "y", "z")
        return tuple(names[r] for r in self.rows)

    @cached_property
    def e(self) -> np.ndarray:
        """The goal's error e = goal − current (its rows :attr:`rows`)."""
        return np.asarray(self.stacked[0][self.goal_index])[list(self.rows)]

    @cached_property
    def J(self) -> np.ndarray:
        """∂(current)/∂q of the goal (its rows :attr:`rows`), (m, nq)."""
        return np.asarray(self.stacked[1][self.goal_index])[list(self.rows)]

    @cached_property
    def site(self) -> int:
        g = self.goal
        if g.site is None:
            raise NotApplicableError(f"the goal {g.label} has no end-effector site")
        return self.model.site_index(g.site)

    @cached_property
    def p(self) -> np.ndarray:
        """(3,) the end effector's world position."""
        return site_positions(self.model, self.kin, [self.site])[0]

    @cached_property
    def target(self) -> np.ndarray:
        return self.state.target_position(self.goal_index)

    @cached_property
    def path(self) -> list[int]:
        """Bodies from the root to the site's body whose joint moves (root first)."""
        b = int(self.model.site_body[self.site])
        path = np.flatnonzero(self.model.ancestors_mask[b])
        return [int(j) for j in path if self.model.q_width[j] > 0]

    @cached_property
    def symbols(self) -> tuple[str, ...]:
        return tuple(dof_symbol(self.model, k) for k in range(self.model.nq))

    @cached_property
    def two_link(self) -> Any:
        """The analysis' x–z planar geometry when the goal's site is on a 2-link planar arm."""
        from ikcore.analysis._common import planar_geometry

        try:
            g = planar_geometry(self.model, self.site)
        except NotApplicableError:
            g = None
        if g is None or g.lengths.size != 2 or self.model.nq != 2:
            n = len(self.path) if self.goal.site is not None else self.model.nq
            raise NotApplicableError(
                f"a formula of the 2-link planar arm: this model moves its end effector with {n} "
                f"joints{'' if self.model.planar else ' in 3D'} (see fk_compose / jacobian)"
            )
        return g


# ------------------------------------------------------------------------------------------------
# The formulas
# ------------------------------------------------------------------------------------------------
Builder = Callable[[Context], tuple[list[Line], dict[str, Any], str]]


@dataclass(frozen=True)
class _Spec:
    title: str
    static: tuple[str, ...]
    build: Builder


_SPECS: dict[str, _Spec] = {}


def _formula(fid: str, title: str, *static: str) -> Callable[[Builder], Builder]:
    def deco(fn: Builder) -> Builder:
        _SPECS[fid] = _Spec(title, static, fn)
        return fn

    return deco


def _theta_note(g: Any) -> str:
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


def _thetas(c: Context) -> tuple[float, float]:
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
    t1, t2 = _thetas(c)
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
    note = _theta_note(g) or "θ₁ from the +z axis towards +x; θ₂ relative to link 1"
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
    return live, vals, _theta_note(g)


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
    t1, t2 = _thetas(c)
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
        _matrix("J =", J, ("θ₁", "θ₂")),
        f"det J = {num(float(np.linalg.det(J)))}  (l₁ l₂ sin θ₂ = {num(l1 * l2 * math.sin(t2))})",
    ]
    return live, {"J": J, "closed_form": closed}, _theta_note(g)


@_formula(
    "jacobian",
    "The Jacobian",
    "J = ∂p/∂θ:   Jᵣᵢ = ∂pᵣ/∂θᵢ",
    "column i: aᵢ × (p − oᵢ) for a pin, aᵢ for a prism",
)
def _jacobian(c: Context) -> tuple[list[Line], dict[str, Any], str]:
    J = c.J
    live: list[Line] = [_matrix("J =", J, c.symbols)]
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
        live += [_matrix("J⁻¹ =", Jinv, c.symbols), f"Δθ = J⁻¹ e = {vec(d)}"]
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
        _matrix("(J⁺)ᵀ =", Jp.T, c.symbols)
        if Jp.shape[0] > MAX_COLUMNS
        else _matrix("J⁺ =", Jp, c.row_names),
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
        _matrix("R =", R),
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
        _matrix("small =", bj.small),
        _matrix("exact =", bj.exact),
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
        _matrix("naive =", nj.naive[rows], c.symbols),
        _matrix("world =", nj.world[rows], c.symbols),
        f"column errors |naive − world|: {errs}",
        f"‖naive − world‖ = {num(nj.error, 4)}  ({num(100 * nj.relative_error, 1)} %)",
    ]
    return live, {"naive": nj.naive, "world": nj.world, "error": nj.error}, ""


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
        _matrix("J_fd =", Jfd, c.symbols),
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


# ------------------------------------------------------------------------------------------------
# Public entry points
# ------------------------------------------------------------------------------------------------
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
