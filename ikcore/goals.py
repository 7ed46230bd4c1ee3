"""Goal errors and Jacobians: one small class per goal kind, stacked by :class:`GoalStack`, and
evaluated by the compiled tree kernel (:mod:`ikcore.compiled._tree`).

Every goal kind of :class:`ikcore.problem.GoalKind` has one class here — :class:`PositionGoals`,
:class:`OrientationGoals`, :class:`PoseGoals`, :class:`ComGoals`, :class:`LoopGoals` — that says
what the kernel needs of the goals of that kind in a stack: their kernel code and their targets
packed as ``[R_t | t]`` (:meth:`~_Goals.pack`). The kernel writes every goal's rows of the stacked
error ``e`` (..., m) and Jacobian ``J`` (..., m, nq) with the one convention of ikcore:

* ``e = desired − current`` (unweighted): a position ``t − p`` (m), an orientation the rotation
  still to go, ``log(R_t R_cᵀ)`` in world coordinates (rad, the log of :func:`ikcore.spatial.log_so3`),
  a pose both (position rows first), a centre of mass ``(t − c)`` on the goal's axes, a loop
  site b minus site a (and with ``loop_pose`` the rotation from a to b);
* ``J`` the Jacobian of the *current* value, so ``J dq`` is the first-order change of the site
  and ``e − J dq`` the error after a step dq.

:class:`GoalStack` is the one stacked evaluation: the solvers' :class:`~ikcore.solvers.evaluate.Evaluator`
(several goals, or one on a tree the serial-chain kernel does not cover), the prioritized
solver's levels, the trajectory optimiser and :func:`ikcore.problem.stack_goals` (the per-goal
split the viewer's panels read) all use it. One compiled pass computes the kinematics and every
goal's rows for a configuration or a batch — the numbers of :mod:`ikcore.kinematics.tree`'s
numpy functions to rounding (``tests/ikcore/test_goal_kinds.py``). :func:`angle_rows` says which
rows of a goal are angles (rad) — the row layout every residual and tolerance test reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .cache import derived, derived_table
from .compiled import kernels
from .errors import ShapeError
from .kinematics import Kinematics, forward_kinematics
from .kinematics.tree import _plan
from .model import Model
from .problem import _AXES, Goal, GoalKind

__all__ = [
    "NO_CHAIN",
    "ComGoals",
    "GoalStack",
    "LoopGoals",
    "OrientationGoals",
    "PoseGoals",
    "PositionGoals",
    "angle_rows",
    "goal_table",
    "no_tree",
    "tree_arrays",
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


class _Goals:
    """The goals of one kind in a stack (``index``: their positions in the stack's goal list):
    what the compiled evaluator needs of them."""

    kind: GoalKind

    def __init__(self, slots: Sequence[_GoalSlot], index: Sequence[int]) -> None:
        self.slots = tuple(slots)
        self.index = tuple(index)

    def pack(self, TG: Array, targets: Sequence[Array]) -> None:
        """Write this kind's targets (``targets``: one per goal of the stack, each optionally with
        a leading batch axis) into ``TG`` (T or 1, G, 3, 4) as ``[R_t | t]``."""


class PositionGoals(_Goals):
    """Site origins at points: ``e = t − p`` (3 rows each), ``J`` = the sites' linear rows.
    A target is a point (3,) or a pose (4, 4) whose origin is taken."""

    kind = GoalKind.POSITION

    def pack(self, TG: Array, targets: Sequence[Array]) -> None:
        for i in self.index:
            t = targets[i]
            TG[:, i, :, 3] = t[..., :3, 3] if t.shape[-2:] == (4, 4) else t


class OrientationGoals(_Goals):
    """Site frames at world orientations: ``e = log(R_t R_cᵀ)`` (3 rows each), ``J`` = the
    sites' angular rows."""

    kind = GoalKind.ORIENTATION

    def pack(self, TG: Array, targets: Sequence[Array]) -> None:
        for i in self.index:
            TG[:, i, :, :3] = targets[i][..., :3, :3]


class PoseGoals(_Goals):
    """Site frames at world poses: the position rows, then the orientation rows (6 each)."""

    kind = GoalKind.POSE

    def pack(self, TG: Array, targets: Sequence[Array]) -> None:
        for i in self.index:
            TG[:, i] = targets[i][..., :3, :]


class ComGoals(_Goals):
    """The centre of mass on some world axes: ``e = (t − c)[axes]``, ``J`` = the COM Jacobian's
    rows of those axes (``J = Σ_b m_b J_v(c_b) / M``)."""

    kind = GoalKind.COM

    def pack(self, TG: Array, targets: Sequence[Array]) -> None:
        for i in self.index:
            TG[:, i, :, 3] = targets[i]


class LoopGoals(_Goals):
    """Site a meets site b: ``e = p_b − p_a`` (and with ``loop_pose`` the rotation from a's frame
    to b's, ``log(R_b R_aᵀ)``), ``J = J_a − J_b`` (the derivative of the current value a − b).
    No target."""

    kind = GoalKind.LOOP


_KINDS: dict[GoalKind, type[_Goals]] = {
    GoalKind.POSITION: PositionGoals,
    GoalKind.ORIENTATION: OrientationGoals,
    GoalKind.POSE: PoseGoals,
    GoalKind.COM: ComGoals,
    GoalKind.LOOP: LoopGoals,
}

#: The compiled kernel's code of each goal kind (:mod:`ikcore.compiled._tree`; 5: a loop with
#: orientation).
_CODES = {GoalKind.POSITION: 0, GoalKind.ORIENTATION: 1, GoalKind.POSE: 2, GoalKind.COM: 3, GoalKind.LOOP: 4}
_AXIS_BITS = {axes: sum(1 << a for a in ax) for axes, ax in _AXES.items()}


def tree_arrays(model: Model) -> tuple[Array, ...]:
    """The model as the compiled tree evaluator's arrays (:func:`ikcore.compiled._tree.tree_eval`):
    ``MI`` (nb, 3) parent / joint kind / q start, ``MK`` (nb, 4, 4) the constant ``K_i`` (rows 0–2)
    and ``[centre of mass in the joint frame, mass]`` (row 3), ``SK`` (ns, 3, 4) each site in its
    body's joint frame, ``SB`` (ns,) its body, ``mask`` (nb, nq) which q entries move which body.
    Made once per model (:mod:`ikcore.cache`), from the tree kinematics' plan."""

    def build() -> tuple[Array, ...]:
        plan = _plan(model)
        nb = model.nb
        MI = np.stack([model.parent, model.joint_kind, model.q_start], axis=1).astype(np.int64)
        MK = np.zeros((nb, 4, 4))
        MK[:, :3, :] = plan.K[:, :3, :]
        MK[:, 3, :3] = plan.com_F
        MK[:, 3, 3] = model.body_mass
        SK = np.array(plan.F_site[:, :3, :], order="C") if model.ns else np.zeros((0, 3, 4))
        SB = np.array(model.site_body, dtype=np.int64)
        mask = np.array(model.dof_mask, dtype=np.bool_).reshape(nb, model.nq)
        return MI, MK, SK, SB, mask

    return derived(model, "tree_kernel_arrays", build)


def goal_table(model: Model, goals: Sequence[Goal]) -> NDArray[np.int64]:
    """GI (G, 6): per goal ``[kernel code, site a, site b, first row, axes bits, rows]`` (model
    site indices, −1 where none) — the compiled tree evaluator's description of a stack."""
    rows, r = [], 0
    for g in goals:
        code = _CODES[g.kind] + (1 if g.kind is GoalKind.LOOP and g.loop_pose else 0)
        a = model.site_index(g.site) if g.site is not None else -1
        b = model.site_index(g.other_site) if g.other_site is not None else -1
        ax = _AXIS_BITS[g.axes] if g.kind is GoalKind.COM else 0
        rows.append((code, a, b, r, ax, g.rows))
        r += g.rows
    return np.array(rows, dtype=np.int64).reshape(len(rows), 6)


#: The serial-chain arguments of the compiled kernel when the goals go through the tree
#: evaluator, and :func:`no_tree` the tree arguments when they go through the chain.
NO_CHAIN = (np.zeros((1, 4, 4)), np.zeros(0, np.int64), np.zeros(0, np.bool_))
_NO_TRACE = np.empty((0, 1))


def evaluate_in_kernel(
    model_args: tuple, TG: Array, L: Array, P: Array, RW: Array, Q: Array, m: int, n_res: int, want_J: bool
) -> tuple[Array, Array]:
    """The goals' rows at configurations Q (B, nq): ``(e (B, m), J (B, m, nq))`` (J with no
    columns when ``want_J`` is False) — one call of the compiled LM's entry point with no
    iteration (max_it = it_stop = 0, ``start``), whose start state is the evaluation. The one
    place every evaluation through the kernel is made (the goal stack, the finite-difference
    Jacobians of the solvers). ``model_args``: the chain's and the tree's kernel arguments; TG
    (B or 1, G, 3, 4) the packed targets; L (4, nq), P, RW (2, m) the kernel's limits,
    parameters (their ``errors_only`` / ``fd`` fields decide what J is) and rows; ``n_res``
    the residual columns (2 per goal). Raises :class:`~ikcore.errors.ShapeError` when the
    targets' samples match neither one nor every configuration (the kernel reads ``TG[b]``
    unchecked)."""
    if not (Q.flags.c_contiguous and Q.flags.writeable) or Q.dtype != np.float64:
        Q = np.array(Q, dtype=np.float64, order="C")  # (the kernel's one signature)
    B, nq = Q.shape
    if TG.shape[0] not in (1, B):
        raise ShapeError(
            f"the goals' targets carry {TG.shape[0]} samples but q has {B} configurations: "
            "give one target per configuration, or one for all"
        )
    e = np.empty((B, m))
    J = np.empty((B, m, nq if want_J else 0))  # (no columns: the kernel writes none)
    kernels().lm_batch(
        *model_args, TG, L, P, RW, Q, np.zeros((B, _S_SIZE)), e, J, np.empty((B, n_res)), 0, 0, 0, 1, _NO_TRACE,
    )  # fmt: skip
    return e, J


#: The kernel's state width (:data:`ikcore.compiled._lm.S_SIZE`; checked by the tests).
_S_SIZE = 9


def no_tree(nq: int) -> tuple:
    """The empty tree-evaluator arguments (a model of no bodies, no goals) for nq columns."""
    t = _NO_TREE.get(nq)
    if t is None:
        t = _NO_TREE[nq] = (
            np.zeros((0, 3), np.int64), np.zeros((0, 4, 4)), np.zeros((0, 3, 4)), np.zeros(0, np.int64),
            np.zeros((0, nq), np.bool_), np.zeros((0, 6), np.int64),
        )  # fmt: skip
    return t


_NO_TREE: dict[int, tuple] = {}


class StackKinematics(Kinematics):
    """What :meth:`GoalStack.errors` returns in place of a numpy forward kinematics: a
    :class:`~ikcore.kinematics.Kinematics` at ``q`` whose frames (``T_world_frame``, and what
    derives from them) are computed by the numpy tree code only if something reads them; the
    stack itself reads only ``q`` (its kernel computes the kinematics), and keeps the Jacobian
    once computed (it does not depend on the targets)."""

    stack: GoalStack
    J: Array | None

    @staticmethod
    def at(stack: GoalStack, q: Array, J: Array | None = None) -> StackKinematics:
        out = object.__new__(StackKinematics)
        out.__dict__.update(model=stack.model, q=q, stack=stack, J=J)
        return out

    @property
    def T_world_frame(self) -> Array:  # type: ignore[override]
        F = self.__dict__.get("_frames")
        if F is None:
            F = self.__dict__["_frames"] = forward_kinematics(self.model, self.q).T_world_frame
        return F


class GoalStack:
    """Errors and Jacobians of a list of goals, evaluated in one compiled pass.

    Goal g occupies rows ``slots[g].rows`` of ``e`` (..., m) and ``J`` (..., m, nq), in the order
    of ``goals``. The stack depends only on the goals' *structure* (kind, sites, axes); targets come
    from the ``targets`` argument — one array per goal, optionally with the batch shape of q (the
    spline optimiser gives every sample its own target), or what :meth:`prepare` made of them —
    defaulting to the goals' own targets. ``kinds``: one object per goal kind present
    (:class:`PositionGoals`, ...), each packing the targets of its kind for the kernel.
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
        for g in self.goals:
            for s in (g.site, g.other_site):
                if s is not None:
                    model.site_index(s)  # (raises the typed error naming the sites)
        slots, r = [], 0
        for g in self.goals:
            slots.append(_GoalSlot(g, slice(r, r + g.rows)))
            r += g.rows
        self.slots = tuple(slots)
        self.m = r
        kinds = []
        for kind, cls in _KINDS.items():
            idx = [i for i, s in enumerate(slots) if s.goal.kind is kind]
            if idx:
                kinds.append(cls([slots[i] for i in idx], idx))
        self.kinds: tuple[_Goals, ...] = tuple(kinds)
        self.table = goal_table(model, self.goals)
        """GI (G, 6), the kernel's description of the goals (:func:`goal_table`)."""
        self.arrays = tree_arrays(model)
        G = len(self.goals)
        # residual_matrix: (e*e) @ R gives squared [position residuals | orientation residuals]
        R = np.zeros((r, 2 * G))
        for i, s in enumerate(self.slots):
            for k, ang in enumerate(angle_rows(s.goal)):
                R[s.rows.start + k, G * ang + i] = 1.0
        self.residual_matrix = R
        self.kernel_model = (*NO_CHAIN, *self.arrays, self.table)
        """The compiled LM's goal-evaluation arguments for this stack (no serial chain)."""
        self._own: tuple | None = None

    def targets_of(self, goals: Sequence[Goal]) -> list[Array]:
        """The targets of ``goals`` (same structure as this stack's goals)."""
        return [g.target for g in goals]

    def prepare(self, targets: Sequence[Array] | None = None) -> tuple:
        """The targets packed for the kernel, ``("prepared", TG)`` with TG (T or 1, G, 3, 4) —
        do it once per solve; :meth:`errors` accepts the result. None: the goals' own targets."""
        if targets is None:
            if self._own is None:
                self._own = self.prepare(self.targets_of(self.goals))
            return self._own
        tg = [None if t is None else np.asarray(t, dtype=float) for t in targets]
        T = 1
        for g, t in zip(self.goals, tg, strict=True):
            if t is not None and g.kind is not GoalKind.LOOP:
                extra = t.ndim - (2 if g.kind in (GoalKind.ORIENTATION, GoalKind.POSE) else 1)
                if g.kind is GoalKind.POSITION and t.shape[-2:] == (4, 4):
                    extra = t.ndim - 2
                if extra > 0:
                    T = max(T, t.shape[0])
        TG = np.zeros((T, len(self.goals), 3, 4))
        for k in self.kinds:
            k.pack(TG, tg)  # type: ignore[arg-type]
        return ("prepared", TG)

    def _targets(self, targets: Sequence[Array] | tuple | None) -> Array:
        if isinstance(targets, tuple) and targets and isinstance(targets[0], str):
            return targets[1]
        return self.prepare(targets)[1]  # type: ignore[arg-type]

    def _run(self, q: Array, TG: Array, want_J: bool) -> tuple[Array, Array | None]:
        """One kernel call at q (nq,) or (B, nq): e (..., m) and J (..., m, nq) or None
        (:func:`evaluate_in_kernel`)."""
        single = q.ndim == 1
        Q = q.reshape(1, -1) if single else q
        L, P, RW = self._eval_args()
        e, J = evaluate_in_kernel(
            self.kernel_model,
            TG,
            L,
            P[0 if want_J else 1],
            RW,
            Q,
            self.m,
            self.residual_matrix.shape[1],
            want_J,
        )
        if single:
            return e[0], (J[0] if want_J else None)
        return e, (J if want_J else None)

    def _eval_args(self) -> tuple[Array, Array, Array]:
        """``(L, P, RW)`` of an evaluation: no limits, P with and without the Jacobian
        (``errors_only``), the rows' unit weights and residual columns."""
        hit = self.__dict__.get("_eval")
        if hit is None:
            from .compiled._lm import P_FIELDS  # (imports numba: only once evaluating)

            P = np.zeros((2, len(P_FIELDS)))
            P[1, P_FIELDS.index("errors_only")] = 1.0
            cols = np.argmax(self.residual_matrix, axis=1) if self.m else np.zeros(0)
            G = len(self.goals)
            # the kernel's residual columns are (length, angle) per goal: 2g, 2g + 1
            cols = np.where(cols >= G, 2 * (cols - G) + 1, 2 * cols).astype(float)
            RW = np.stack([np.ones(self.m), cols]).reshape(2, self.m)
            hit = self.__dict__["_eval"] = (np.zeros((4, self.model.nq)), P, RW)
        return hit

    def errors(
        self, q: ArrayLike, targets: Sequence[Array] | tuple | None = None
    ) -> tuple[Array, Kinematics]:
        """``(e, kin)``: stacked errors (..., m) at q (nq,) or (B, nq), and the kinematics (for
        :meth:`jacobian`; a :class:`StackKinematics`)."""
        qa = self.model.check_q(q)
        e, _ = self._run(qa, self._targets(targets), False)
        return e, StackKinematics.at(self, qa)

    def errors_at(self, kin: Kinematics, targets: Sequence[Array] | tuple | None = None) -> Array:
        """Stacked errors (..., m) at the kinematics ``kin`` (a state or a batch; only its q is read)."""
        return self._run(kin.q, self._targets(targets), False)[0]

    def jacobian(self, kin: Kinematics) -> Array:
        """Stacked Jacobian (..., m, nq) at the kinematics returned by :meth:`errors` (or any
        kinematics of the model: only its q is read)."""
        if isinstance(kin, StackKinematics) and kin.stack is self and kin.J is not None:
            return kin.J
        _, J = self._run(kin.q, self.prepare()[1], True)
        if isinstance(kin, StackKinematics) and kin.stack is self:
            kin.__dict__["J"] = J
        return J  # type: ignore[return-value]

    def evaluate(self, q: ArrayLike, targets: Sequence[Array] | tuple | None = None) -> tuple[Array, Array]:
        """``(e, J)``: stacked errors (..., m) and Jacobians (..., m, nq) at q (nq,) or (B, nq),
        in one kernel call."""
        e, J = self._run(self.model.check_q(q), self._targets(targets), True)
        return e, J  # type: ignore[return-value]

    def split(
        self, kin: Kinematics, targets: Sequence[Array] | None = None
    ) -> tuple[list[Array], list[Array]]:
        """Per goal, at ``kin``: the errors (..., rows_g) and Jacobians (..., rows_g, nq), as
        lists (:func:`ikcore.problem.stack_goals`)."""
        e, J = self._run(kin.q, self._targets(targets), True)
        assert J is not None
        return [e[..., s.rows] for s in self.slots], [J[..., s.rows, :] for s in self.slots]

    def residuals(self, e: Array) -> tuple[Array, Array]:
        """Per-goal (position residual norms (m), orientation residual norms (rad)), each (..., G)."""
        r = np.sqrt((e * e) @ self.residual_matrix)
        G = len(self.slots)
        return r[..., :G], r[..., G:]
