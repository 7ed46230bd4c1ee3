"""Goal errors and Jacobians of a problem for a batch of configurations — what every solver reads.

An :class:`Evaluator` turns configurations ``Q`` (B, nq) into the stacked, *unweighted* goal
error ``e`` (B, m) and Jacobian ``J`` (B, m, nq) of the goals (the row order and conventions of
:mod:`ikcore.goals`: ``e = desired − current``, a step ``dq`` changes the current value by
``J dq`` and the error by ``−J dq``). Solvers weight rows with :attr:`Evaluator.sqrt_w`
(``√goal.weight`` per row, so the objective is ``½ Σ w |e|²``).

Two paths give the same numbers:

* the *chain path*: one position / orientation / pose goal on a site whose path from the world
  has only revolute, prismatic or fixed joints — the compiled LM kernel's own evaluation
  (:func:`ikcore.goals.evaluate_in_kernel`: :class:`ikcore.kinematics.chain.SerialChain`'s
  kinematics and the goal's error rows, the very numbers the LM iterates on), for one
  configuration and a batch alike;
* the *generic path*: any goals (several sites, centre of mass, loops), any joints — through
  :class:`ikcore.goals.GoalStack`, the compiled tree evaluator (:mod:`ikcore.compiled._tree`:
  kinematics and every goal's rows in one pass; the prioritized solver builds its levels from
  the same stack), which reads the same kernel entry.

A batch may carry its own targets for the single goal (``targets`` of shape (B, 3), (B, 3, 3) or
(B, 4, 4)); row ``i`` of ``Q`` is then paired with target ``rows[i]``.

``jacobian="finite_difference"`` replaces ``J`` by central differences of the error,
``J[:, k] = −(e(q + h e_k) − e(q − h e_k)) / 2h`` (h = ``fd_eps``) — the lecture's
quick-and-dirty path, for comparison. They are computed in one place, the compiled LM kernel
(:mod:`ikcore.compiled._lm`, its ``fd`` / ``fd_eps`` parameters): :meth:`Evaluator.__call__`
asks the kernel for the evaluation of the batch as a start (no iteration) with the ``fd`` flag
set, which is ``e`` and the central-difference ``J`` of each configuration — the very Jacobian the LM iterates on, and
the one DLS, pseudo-inverse, SDLS and transpose read. (For orientation rows this is the
derivative of the log error itself, which equals the geometric ``J_ω`` up to O(|e|); near a
rotation error of π the log is discontinuous and so is this.)

The kernel's view of the goals — their evaluation arrays (:attr:`Evaluator.kernel_model`), the
rows' weights and residual columns (:attr:`Evaluator.kernel_rows`) and the packed targets
(:meth:`Evaluator.kernel_targets`) — is made here, once per goal structure, for that call and
for the LM's drivers (:mod:`ikcore.solvers._lmkernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from ..errors import InputError, ShapeError
from ..goals import GoalStack, angle_rows, evaluate_in_kernel, no_tree
from ..kinematics.chain import SerialChain, serial_chain
from ..problem import GoalKind, Problem

__all__ = ["JACOBIAN_MODES", "Evaluator", "GoalStack"]

Array = NDArray[np.float64]

#: Valid values of every Jacobian method's ``jacobian`` parameter.
JACOBIAN_MODES = ("analytic", "finite_difference")


@dataclass(frozen=True, eq=False)
class _Structure:
    m: int
    sqrt_w: Array
    row_angle: NDArray[np.bool_]
    residual_matrix: Array
    tol: Array
    single: tuple[int, GoalKind] | None
    kernel: SerialChain | None
    unit_weights: bool
    stack: GoalStack | None
    """several goals (or one on a site the chain code does not cover): the stacked evaluation."""
    kernel_model: tuple
    """the compiled kernel's goal-evaluation arguments: the chain's and an empty tree, or the
    stack's (no chain)."""
    kernel_rows: Array
    """RW (2, m): each row's √w and its residual column (the kernel's ``RW``)."""
    chain_code: int
    """the kernel's ``P[chain]``: 0 (the tree evaluator), else 1 + the chain goal's kind
    (1 position, 2 orientation, 3 pose)."""


def _structure(problem: Problem) -> _Structure:
    """Row layout, weights and tolerances of a problem's goals — everything but the targets.

    Kept in the model's derived table (:mod:`ikcore.cache`), keyed by the goals' structure, so a drag that builds a new
    problem per frame with a moved target does not rebuild it.
    """
    key = (
        tuple([g.structure for g in problem.goals]),
        problem.tol_position,
        problem.tol_orientation,
    )
    cache = derived_table(problem.model, "solver_structures")
    hit = cache.get(key)
    if hit is not None:
        return hit
    goals = problem.goals
    m = problem.rows
    w, ang, R, tol = [], [], np.zeros((m, 2 * len(goals))), []
    r0 = 0
    for gi, g in enumerate(goals):
        rows = g.rows
        a = angle_rows(g)
        for k in range(rows):
            R[r0 + k, 2 * gi + (1 if a[k] else 0)] = 1.0
        w += [np.sqrt(g.weight)] * rows
        ang += list(a)
        tol += [problem.tol_position, problem.tol_orientation]
        r0 += rows
    single = problem.single_site()
    chain = serial_chain(problem.model, single[0]) if single else None
    stack = None if chain is not None else GoalStack.of(problem.model, goals)
    kmodel = stack.kernel_model if stack is not None else (*chain.arrays, *no_tree(problem.model.nq))  # type: ignore[union-attr]
    sqrt_w = np.array(w)
    # RW: the kernel's residual column of a row is 2g (length) or 2g + 1 (angle): R's columns
    RW = np.stack([sqrt_w, np.argmax(R, axis=1).astype(float)]).reshape(2, m)
    st = _Structure(
        m=m,
        sqrt_w=sqrt_w,
        row_angle=np.array(ang, dtype=bool),
        residual_matrix=R,
        tol=np.array(tol),
        single=single,
        kernel=chain,
        unit_weights=all(x == 1.0 for x in w),
        stack=stack,
        kernel_model=kmodel,
        kernel_rows=RW,
        chain_code=0 if chain is None or single is None else _CHAIN_CODE[single[1]],
    )
    for a_ in (st.sqrt_w, st.row_angle, st.residual_matrix, st.tol):
        a_.flags.writeable = False
    if len(cache) > 256:
        cache.clear()
    cache[key] = st
    return st


_POSE = GoalKind.POSE  # (read per solve: an enum member through its class costs ~0.3 µs in 3.11)
_CHAIN_CODE = {GoalKind.POSITION: 1, GoalKind.ORIENTATION: 2, GoalKind.POSE: 3}

#: :meth:`Evaluator._in_kernel`'s modes (rows of its kernel parameters).
_ANALYTIC, _ERRORS_ONLY, _FD = 0, 1, 2


class Evaluator:
    """Stacked goal errors / Jacobians of ``problem`` for batches of configurations.

    Attributes: ``m`` rows, ``nq`` columns; ``sqrt_w`` (m,) row weights; ``row_angle`` (m,) True for
    orientation rows (rad), False for length rows (m); ``residual_matrix`` (m, 2G) sums squared rows
    into each goal's position / orientation residual; ``tol`` (2G,) the matching tolerances.
    """

    def __init__(
        self,
        problem: Problem,
        targets: Array | None = None,
        *,
        jacobian: str = "analytic",
        fd_eps: float = 1e-6,
    ) -> None:
        if jacobian not in JACOBIAN_MODES:
            raise InputError(f"jacobian={jacobian!r} invalid; valid: {', '.join(JACOBIAN_MODES)}")
        self.problem = problem
        self.model = problem.model
        self.nq = self.model.nq
        self.fd = jacobian == "finite_difference"
        self.fd_eps = float(fd_eps)
        goals = problem.goals
        st = _structure(problem)
        self.m = st.m
        self.sqrt_w = st.sqrt_w
        self.row_angle = st.row_angle
        self.residual_matrix = st.residual_matrix
        self.tol = st.tol
        self.single = st.single
        self.kind = self.single[1] if self.single else None
        self.kernel: SerialChain | None = st.kernel
        self.unit_weights = st.unit_weights
        """every row weight is 1."""
        self.stack: GoalStack | None = st.stack
        self.kernel_model = st.kernel_model
        """the compiled kernel's goal-evaluation arguments (the chain's, or the tree's)."""
        self.kernel_rows = st.kernel_rows
        """RW (2, m): the kernel's row weights √w and residual columns."""
        self.chain_code = st.chain_code
        """the kernel's ``P[chain]``: 0 the tree evaluator, else 1 + the chain goal's kind."""
        self._kernel_args: tuple[Array, Array] | None = None  # (L, P rows) of _in_kernel
        # the stack is cached by the goals' structure and holds the goals it was built from, so
        # this problem's targets are passed to it on every evaluation (never the stack's own)
        self._stack_targets = None if st.stack is None else st.stack.prepare([g.target for g in goals])
        self.targets: Array | None = None
        if targets is not None:
            if self.single is None:
                raise InputError(
                    "per-element targets need a problem with exactly one position / orientation / "
                    f"pose goal; this one has {len(goals)} goal(s): " + ", ".join(g.label for g in goals)
                )
            t = np.array(targets, dtype=float)  # a copy: never alias the caller's array
            shape = {GoalKind.POSITION: (3,), GoalKind.ORIENTATION: (3, 3), GoalKind.POSE: (4, 4)}[
                self.kind  # type: ignore[index]
            ]
            if t.ndim != 1 + len(shape) or t.shape[1:] != shape:
                raise ShapeError(f"targets must have shape (B, {', '.join(map(str, shape))}), got {t.shape}")
            if not np.all(np.isfinite(t)):
                bad = int(np.argwhere(~np.isfinite(t.reshape(t.shape[0], -1)))[0, 0])
                raise InputError(f"targets[{bad}] is not finite; give finite numbers")
            if self.kind is not GoalKind.POSITION:
                Rt = t[..., :3, :3]
                orth = np.abs(Rt @ np.swapaxes(Rt, -1, -2) - np.eye(3)).max(axis=(-1, -2)) < 1e-6
                det = np.linalg.det(Rt) > 0
                if not np.all(orth & det):
                    bad = int(np.flatnonzero(~(orth & det))[0])
                    raise InputError(f"targets[{bad}]: rotation is not orthonormal with det +1")
            self.targets = t

    def for_problem(self, problem: Problem) -> Evaluator:
        """This evaluator for ``problem``, a problem of the same goal structure (kinds, sites,
        weights, tolerances) with other targets — a drag's next frame: a copy that reads the new
        problem's targets, without rebuilding the layout. Only for an evaluator without a
        batch's own ``targets``."""
        assert self.targets is None
        ev = object.__new__(Evaluator)
        d = ev.__dict__
        d.update(self.__dict__)
        d["problem"] = problem
        if self.stack is not None:
            d["_stack_targets"] = self.stack.prepare([g.target for g in problem.goals])
        return ev

    # -- the single-goal target for a batch -----------------------------------------------------------
    def _target(self, rows: NDArray[np.int64] | None, B: int) -> Array:
        if self.targets is None:
            return self.problem.goals[0].target[None]
        return self.targets if rows is None else self.targets[rows]

    # -- public -------------------------------------------------------------------------------------------
    def error(self, Q: Array, rows: NDArray[np.int64] | None = None) -> Array:
        """Stacked unweighted error (B, m) at configurations Q (B, nq)."""
        return self._goal_error(Q, rows)

    def _goal_error(self, Q: Array, rows: NDArray[np.int64] | None) -> Array:
        if self.kernel is not None:
            return self._in_kernel(Q, rows, _ERRORS_ONLY)[0]
        B = Q.shape[0]
        assert self.stack is not None
        return self.stack.errors(Q, self._stack_targets_of(rows, B))[0]

    def _stack_targets_of(self, rows: NDArray[np.int64] | None, B: int) -> tuple:
        """The stack's prepared targets: the problem's, or each row's own (a batch's targets)."""
        if self.targets is None:
            return self._stack_targets  # type: ignore[return-value]
        assert self.stack is not None
        return self.stack.prepare([self._target(rows, B)])

    def __call__(self, Q: Array, rows: NDArray[np.int64] | None = None) -> tuple[Array, Array]:
        """``(e (B, m), J (B, m, nq))`` at configurations Q (B, nq), unweighted; with
        ``jacobian="finite_difference"`` J by the compiled kernel's central differences."""
        if self.fd:
            return self._in_kernel(Q, rows, _FD)
        return self._goal_eval(Q, rows)

    def _goal_eval(self, Q: Array, rows: NDArray[np.int64] | None) -> tuple[Array, Array]:
        if self.kernel is not None:
            return self._in_kernel(Q, rows, _ANALYTIC)
        B = Q.shape[0]
        assert self.stack is not None
        return self.stack.evaluate(Q, self._stack_targets_of(rows, B))

    # -- the compiled kernel's view -------------------------------------------------------------------
    def kernel_targets(self, rows: NDArray[np.int64] | None, B: int) -> Array:
        """TG (B or 1, G, 3, 4): ``[R_target | p_target]`` of each problem's goals, the kernel's
        targets (the problem's, or each row's own: a batch's ``targets``)."""
        if self.kernel is None:
            return self._stack_targets_of(rows, B)[1]
        kind = self.kind
        if kind is _POSE:
            if self.targets is None:  # (the problem's own: one writable copy, (1, 1, 3, 4))
                return np.array(self.problem.goals[0].target[:3], ndmin=4)
            tgt = self._target(rows, B)
            return np.array(tgt[:, None, :3, :], order="C")  # (a writable copy: the kernel's signature)
        tgt = self._target(rows, B)
        TG = np.zeros((tgt.shape[0], 1, 3, 4))
        if kind is GoalKind.POSITION:
            TG[:, 0, :, 3] = tgt
        else:
            TG[:, 0, :, :3] = tgt
        return TG

    def _in_kernel(self, Q: Array, rows: NDArray[np.int64] | None, mode: int) -> tuple[Array, Array]:
        """``(e (B, m), J (B, m, nq))`` at Q (B, nq) from the compiled LM kernel's evaluation
        (:func:`~ikcore.goals.evaluate_in_kernel`): ``mode`` :data:`_ANALYTIC` (the geometric
        J), :data:`_ERRORS_ONLY` (J with no columns) or :data:`_FD` (J by central differences,
        step ``fd_eps``); no limits: q is not clipped."""
        B, nq = Q.shape
        if self._kernel_args is None:
            from ..compiled._lm import P_FIELDS  # (imports numba: only once evaluating)

            P = np.zeros((3, len(P_FIELDS)))
            P[:, P_FIELDS.index("chain")] = float(self.chain_code)
            P[_ERRORS_ONLY, P_FIELDS.index("errors_only")] = 1.0
            P[_FD, P_FIELDS.index("fd")] = 1.0
            P[_FD, P_FIELDS.index("fd_eps")] = self.fd_eps
            self._kernel_args = (np.zeros((4, nq)), P)
        L, P = self._kernel_args
        Qc = np.array(Q, dtype=np.float64, order="C")  # (a copy: the caller's Q stays its own)
        return evaluate_in_kernel(
            self.kernel_model, self.kernel_targets(rows, B), L, P[mode], self.kernel_rows, Qc, self.m,
            self.tol.shape[0], mode != _ERRORS_ONLY,
        )  # fmt: skip

    def residuals(self, e: Array) -> Array:
        """Per-goal residual norms (B, 2G): columns (position of goal 0, orientation of goal 0, ...)."""
        return np.sqrt((e * e) @ self.residual_matrix)

    def converged(self, res: Array) -> NDArray[np.bool_]:
        """(B,) True where every goal is within its tolerances."""
        return np.all(res <= self.tol, axis=-1)
