"""Goal errors and Jacobians: one small class per goal kind, stacked by :class:`GoalStack`.

Every goal kind of :class:`ikcore.problem.GoalKind` has one class here that evaluates *all* the
goals of that kind in a stack at once (one gather per kind, not one Python step per goal — a
loop over 201 goals took seconds): :class:`PositionGoals`, :class:`OrientationGoals`,
:class:`PoseGoals`, :class:`ComGoals`, :class:`LoopGoals`. Each writes its goals' rows of the
stacked error ``e`` (..., m) and Jacobian ``J`` (..., m, nq) with the one convention of ikcore:

* ``e = desired − current`` (unweighted): a position ``t − p`` (m), an orientation the rotation
  still to go, ``log(R_t R_cᵀ)`` in world coordinates (rad, :func:`ikcore.spatial.log_so3`), a
  pose both (position rows first), a centre of mass ``(t − c)`` on the goal's axes, a loop site b
  minus site a (and with ``loop_pose`` the rotation from a to b);
* ``J`` the Jacobian of the *current* value, so ``J dq`` is the first-order change of the site
  and ``e − J dq`` the error after a step dq.

:class:`GoalStack` is the one stacked evaluation: the solvers' :class:`~ikcore.solvers.evaluate.Evaluator`
(several goals), the prioritized solver's levels, the trajectory optimiser and
:func:`ikcore.problem.stack_goals` (the per-goal split the viewer's panels read) all use it.
:func:`angle_rows` says which rows of a goal are angles (rad) — the row layout every residual
and tolerance test reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .cache import derived_table
from .kinematics import (
    Kinematics,
    center_of_mass,
    com_jacobian,
    forward_kinematics,
    site_jacobians,
    site_transforms,
)
from .model import Model
from .problem import _AXES, Goal, GoalKind
from .spatial import log_so3

__all__ = [
    "ComGoals",
    "GoalStack",
    "LoopGoals",
    "OrientationGoals",
    "PoseGoals",
    "PositionGoals",
    "angle_rows",
]

Array = NDArray[np.float64]


def angle_rows(goal: Goal) -> tuple[bool, ...]:
    """Per error row of ``goal``: True for an angle row (rad), False for a length row (m)."""
    if goal.kind is GoalKind.ORIENTATION:
        return (True,) * 3
    if goal.kind is GoalKind.POSE or (goal.kind is GoalKind.LOOP and goal.loop_pose):
        return (False,) * 3 + (True,) * 3
    return (False,) * goal.rows


@dataclass(frozen=True, eq=False)
class _GoalSlot:
    goal: Goal
    rows: slice
    site: int  # slot in the evaluated-site list (−1 for COM)
    other: int  # loop: slot of site b (−1 otherwise)


@dataclass(frozen=True, eq=False)
class _Frame:
    """What the goal classes read at one (batch of) configuration(s): the kinematics, the
    evaluated sites' transforms ``T`` (..., S, 4, 4) and, for the Jacobian, their Jacobians
    ``Js`` (..., S, 6, nq)."""

    kin: Kinematics
    T: Array | None
    Js: Array | None = None


def _ints(xs: list) -> NDArray[np.int64]:
    return np.array(xs, dtype=np.int64).reshape(-1)


def _rows3(slots: Sequence[_GoalSlot], first: bool) -> NDArray[np.int64]:
    """The first (``first``) or last three rows of each slot, flattened."""
    starts = [s.rows.start if first else s.rows.stop - 3 for s in slots]
    return _ints([np.arange(a, a + 3) for a in starts])


class _Goals:
    """The goals of one kind in a stack (``index``: their positions in the stack's goal list)."""

    kind: GoalKind

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        self.slots = tuple(slots)
        self.index = tuple(index)

    def prepare(self, targets: Sequence[Array]) -> Any:
        """This kind's targets stacked (``targets``: one per goal of the stack), or None."""
        return None

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        """Write this kind's rows of ``e`` (..., m)."""
        raise NotImplementedError

    def jacobian(self, J: Array, f: _Frame) -> None:
        """Write this kind's rows of ``J`` (..., m, nq)."""
        raise NotImplementedError


class PositionGoals(_Goals):
    """Site origins at points: ``e = t − p`` (3 rows each), ``J`` = the sites' linear rows."""

    kind = GoalKind.POSITION

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        super().__init__(slots, index)
        self.site = _ints([s.site for s in self.slots])
        self.rows = _rows3(self.slots, True)

    def prepare(self, targets: Sequence[Array]) -> Any:
        pts = [targets[i][..., :3, 3] if targets[i].shape[-2:] == (4, 4) else targets[i] for i in self.index]
        return np.stack(pts, -2)

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        batch = e.shape[:-1]
        pos = f.T[..., :3, 3]  # type: ignore[index]  # (two steps: ``site`` and 3 in one index would move the axes)
        e[..., self.rows] = (tg - pos[..., self.site, :]).reshape(*batch, self.rows.size)

    def jacobian(self, J: Array, f: _Frame) -> None:
        batch, nq = J.shape[:-2], J.shape[-1]
        J[..., self.rows, :] = f.Js[..., self.site, :3, :].reshape(*batch, self.rows.size, nq)  # type: ignore[index]


class OrientationGoals(_Goals):
    """Site frames at world orientations: ``e = log(R_t R_cᵀ)`` (3 rows each), ``J`` = the
    sites' angular rows."""

    kind = GoalKind.ORIENTATION

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        super().__init__(slots, index)
        self.site = _ints([s.site for s in self.slots])
        self.rows = _rows3(self.slots, False)

    def prepare(self, targets: Sequence[Array]) -> Any:
        return np.stack([targets[i][..., :3, :3] for i in self.index], -3)

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        batch = e.shape[:-1]
        Rc = f.T[..., self.site, :3, :3]  # type: ignore[index]
        Rt = np.broadcast_to(tg, (*batch, *tg.shape[-3:]))
        M = Rt @ np.swapaxes(Rc, -1, -2)
        e[..., self.rows] = log_so3(M.reshape(-1, 3, 3)).reshape(*batch, self.rows.size)

    def jacobian(self, J: Array, f: _Frame) -> None:
        batch, nq = J.shape[:-2], J.shape[-1]
        J[..., self.rows, :] = f.Js[..., self.site, 3:, :].reshape(*batch, self.rows.size, nq)  # type: ignore[index]


class PoseGoals(_Goals):
    """Site frames at world poses: the position rows, then the orientation rows (6 each)."""

    kind = GoalKind.POSE

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        super().__init__(slots, index)
        self.position = PositionGoals(slots, index)
        self.orientation = OrientationGoals(slots, index)

    def prepare(self, targets: Sequence[Array]) -> Any:
        return self.position.prepare(targets), self.orientation.prepare(targets)

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        self.position.errors(e, f, tg[0])
        self.orientation.errors(e, f, tg[1])

    def jacobian(self, J: Array, f: _Frame) -> None:
        self.position.jacobian(J, f)
        self.orientation.jacobian(J, f)


class ComGoals(_Goals):
    """The centre of mass on some world axes: ``e = (t − c)[axes]``, ``J`` = the COM Jacobian's
    rows of those axes."""

    kind = GoalKind.COM

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        super().__init__(slots, index)
        self.axes = [list(_AXES[s.goal.axes]) for s in self.slots]

    def prepare(self, targets: Sequence[Array]) -> Any:
        return [targets[i] for i in self.index]

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        c = center_of_mass(f.kin.model, f.kin)
        for s, ax, t in zip(self.slots, self.axes, tg, strict=True):
            e[..., s.rows] = (t - c)[..., ax]

    def jacobian(self, J: Array, f: _Frame) -> None:
        Jc = com_jacobian(f.kin.model, f.kin)
        for s, ax in zip(self.slots, self.axes, strict=True):
            J[..., s.rows, :] = Jc[..., ax, :]


class LoopGoals(_Goals):
    """Site a meets site b: ``e = p_b − p_a`` (and with ``loop_pose`` the rotation from a's frame
    to b's, ``log(R_b R_aᵀ)``), ``J = J_a − J_b`` (the derivative of the current value a − b)."""

    kind = GoalKind.LOOP

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        super().__init__(slots, index)
        self.a = _ints([s.site for s in self.slots])
        self.b = _ints([s.other for s in self.slots])
        self.rows = _rows3(self.slots, True)
        rot = [s for s in self.slots if s.goal.loop_pose]
        self.ra = _ints([s.site for s in rot])
        self.rb = _ints([s.other for s in rot])
        self.rrows = _rows3(rot, False)

    def errors(self, e: Array, f: _Frame, tg: Any) -> None:
        batch = e.shape[:-1]
        T = f.T
        pos = T[..., :3, 3]  # type: ignore[index]
        e[..., self.rows] = (pos[..., self.b, :] - pos[..., self.a, :]).reshape(*batch, self.rows.size)
        if self.ra.size:
            M = T[..., self.rb, :3, :3] @ np.swapaxes(T[..., self.ra, :3, :3], -1, -2)  # type: ignore[index]
            e[..., self.rrows] = log_so3(M.reshape(-1, 3, 3)).reshape(*batch, self.rrows.size)

    def jacobian(self, J: Array, f: _Frame) -> None:
        batch, nq = J.shape[:-2], J.shape[-1]
        Js = f.Js
        d = Js[..., self.a, :3, :] - Js[..., self.b, :3, :]  # type: ignore[index]
        J[..., self.rows, :] = d.reshape(*batch, self.rows.size, nq)
        if self.ra.size:
            d = Js[..., self.ra, 3:, :] - Js[..., self.rb, 3:, :]  # type: ignore[index]
            J[..., self.rrows, :] = d.reshape(*batch, self.rrows.size, nq)


_KINDS: dict[GoalKind, type[_Goals]] = {
    GoalKind.POSITION: PositionGoals,
    GoalKind.ORIENTATION: OrientationGoals,
    GoalKind.POSE: PoseGoals,
    GoalKind.COM: ComGoals,
    GoalKind.LOOP: LoopGoals,
}


class GoalStack:
    """Errors and Jacobians of a list of goals, evaluated in one pass (a few numpy calls per kind).

    Goal g occupies rows ``slots[g].rows`` of ``e`` (..., m) and ``J`` (..., m, nq), in the order
    of ``goals``. The stack depends only on the goals' *structure* (kind, sites, axes); targets come
    from the ``targets`` argument — one array per goal, optionally with the batch shape of q (the
    spline optimiser gives every sample its own target), or what :meth:`prepare` made of them —
    defaulting to the goals' own targets. ``kinds``: one object per goal kind present
    (:class:`PositionGoals`, ...), each evaluating all the goals of its kind at once.
    """

    @staticmethod
    def key(goals: Sequence[Goal]) -> tuple:
        """What a stack depends on: the goals' structure (not their targets or weights)."""
        return tuple((g.kind, g.site, g.other_site, g.axes, g.loop_pose) for g in goals)

    @staticmethod
    def of(model: Model, goals: Sequence[Goal]) -> GoalStack:
        """The stack of goals of this structure on ``model``, kept in the model's derived table
        (:mod:`ikcore.cache`; it holds the goals it was first built from: pass the targets)."""
        cache = derived_table(model, "goal_stacks")
        key = GoalStack.key(goals)
        hit = cache.get(key)
        if hit is None:
            if len(cache) > 256:
                cache.clear()
            hit = cache[key] = GoalStack(model, goals)
        return hit

    def __init__(self, model: Model, goals: Sequence[Goal]) -> None:
        self.model = model
        self.goals = tuple(goals)
        names: list[str] = []
        for g in self.goals:
            for s in (g.site, g.other_site):
                if s is not None and s not in names:
                    model.site_index(s)
                    names.append(s)
        self.site_ids = np.array([model.site_index(n) for n in names], dtype=np.int64)
        slot = {n: i for i, n in enumerate(names)}
        slots, r = [], 0
        for g in self.goals:
            a = slot[g.site] if g.site is not None else -1
            b = slot[g.other_site] if g.other_site is not None else -1
            slots.append(_GoalSlot(g, slice(r, r + g.rows), a, b))
            r += g.rows
        self.slots = tuple(slots)
        self.m = r
        kinds = []
        for kind, cls in _KINDS.items():
            idx = [i for i, s in enumerate(slots) if s.goal.kind is kind]
            if idx:
                kinds.append(cls([slots[i] for i in idx], idx))
        self.kinds: tuple[_Goals, ...] = tuple(kinds)
        G = len(self.goals)
        # residual_matrix: (e*e) @ R gives squared [position residuals | orientation residuals]
        R = np.zeros((r, 2 * G))
        for i, s in enumerate(self.slots):
            for k, ang in enumerate(angle_rows(s.goal)):
                R[s.rows.start + k, G * ang + i] = 1.0
        self.residual_matrix = R

    def targets_of(self, goals: Sequence[Goal]) -> list[Array]:
        """The targets of ``goals`` (same structure as this stack's goals)."""
        return [g.target for g in goals]

    def prepare(self, targets: Sequence[Array] | None = None) -> tuple:
        """Targets stacked per kind (do it once per solve; :meth:`errors` accepts the result)."""
        tg = self.targets_of(self.goals) if targets is None else list(targets)
        return ("prepared", *(k.prepare(tg) for k in self.kinds))

    def errors(
        self, q: ArrayLike, targets: Sequence[Array] | tuple | None = None
    ) -> tuple[Array, Kinematics]:
        """``(e, kin)``: stacked errors (..., m) at q (nq,) or (B, nq), and the kinematics (for
        :meth:`jacobian`)."""
        kin = forward_kinematics(self.model, q)
        return self.errors_at(kin, targets), kin

    def errors_at(self, kin: Kinematics, targets: Sequence[Array] | tuple | None = None) -> Array:
        """Stacked errors (..., m) at the kinematics ``kin`` (a state or a batch)."""
        prep = targets if isinstance(targets, tuple) and targets and targets[0] == "prepared" else None
        if prep is None:
            prep = self.prepare(targets)  # type: ignore[arg-type]
        e = np.empty((*kin.batch_shape, self.m))
        f = _Frame(kin, site_transforms(self.model, kin, self.site_ids) if self.site_ids.size else None)
        for k, tg in zip(self.kinds, prep[1:], strict=True):
            k.errors(e, f, tg)
        return e

    def jacobian(self, kin: Kinematics) -> Array:
        """Stacked Jacobian (..., m, nq) at the kinematics returned by :meth:`errors`."""
        batch = kin.batch_shape
        nq = self.model.nq
        if nq == 0:  # nothing moves (e.g. one fixed body): no columns to gather
            return np.zeros((*batch, self.m, 0))
        J = np.empty((*batch, self.m, nq))
        Js = site_jacobians(self.model, kin, self.site_ids) if self.site_ids.size else None
        f = _Frame(kin, None, Js)
        for k in self.kinds:
            k.jacobian(J, f)
        return J

    def evaluate(self, q: ArrayLike, targets: Sequence[Array] | None = None) -> tuple[Array, Array]:
        """``(e, J)``: stacked errors (..., m) and Jacobians (..., m, nq) at q (nq,) or (B, nq)."""
        e, kin = self.errors(q, targets)
        return e, self.jacobian(kin)

    def split(
        self, kin: Kinematics, targets: Sequence[Array] | None = None
    ) -> tuple[list[Array], list[Array]]:
        """Per goal, at ``kin``: the errors (..., rows_g) and Jacobians (..., rows_g, nq), as
        lists (:func:`ikcore.problem.stack_goals`)."""
        e = self.errors_at(kin, targets)
        J = self.jacobian(kin)
        return [e[..., s.rows] for s in self.slots], [J[..., s.rows, :] for s in self.slots]

    def residuals(self, e: Array) -> tuple[Array, Array]:
        """Per-goal (position residual norms (m), orientation residual norms (rad)), each (..., G)."""
        r = np.sqrt((e * e) @ self.residual_matrix)
        G = len(self.slots)
        return r[..., :G], r[..., G:]
