"""What a formula is (:class:`Formula`, :class:`Matrix`), how its numbers are written (:func:`num`,
:func:`vec`, ...), where they come from (:class:`Context`: the state's numbers, computed once per
frame and shared by the formulas shown), and the catalogue's table entry (:class:`Spec`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from app.base.words import dof_symbol
from ikcore import (
    forward_kinematics,
    site_positions,
)
from ikcore.problem import GoalKind, stack_goals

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


def matrix(name: str, M: np.ndarray, cols: Sequence[str] = ()) -> Matrix:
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
        from ikcore.analysis import planar_geometry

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
class Spec:
    """One formula of the catalogue: its title, its static form, the builder of its live form."""

    title: str
    static: tuple[str, ...]
    build: Builder


def catalogue(table: dict[str, Spec]) -> Callable[..., Callable[[Builder], Builder]]:
    """The decorator ``@formula(id, title, *static)`` that enters a builder into ``table`` (each
    catalogue module has its table; :mod:`app.features.formulas` joins them)."""

    def formula(fid: str, title: str, *static: str) -> Callable[[Builder], Builder]:
        def deco(fn: Builder) -> Builder:
            table[fid] = Spec(title, static, fn)
            return fn

        return deco

    return formula
