"""Goal errors and Jacobians of a problem for a batch of configurations — what every solver reads.

An :class:`Evaluator` turns configurations ``Q`` (B, nq) into the stacked, *unweighted* goal
error ``e`` (B, m) and Jacobian ``J`` (B, m, nq) of :func:`ikcore.problem.stack_goals` (same row
order and conventions: ``e = desired − current``, so ``J dq ≈ −Δe``... i.e. a step ``dq`` changes
the current value by ``J dq`` and the error by ``−J dq``). Solvers weight rows with
:attr:`Evaluator.sqrt_w` (``√goal.weight`` per row).

Two paths give the same numbers:

* the *fast path*: one position / orientation / pose goal on a site whose path from the world has
  only revolute, prismatic or fixed joints — :class:`ikcore.kinematics.chain.SerialChain`'s
  compiled pose + Jacobian (for one configuration with the error in Python floats,
  :meth:`Evaluator.eval_flat`, on chains of up to ``_CODE_MAX_NQ`` joints);
* the *generic path*: any goals (several sites, centre of mass, loops), any joints — through
  :mod:`ikcore.kinematics` and :class:`GoalStack` (every goal of a kind in one gather; the
  prioritized solver builds its levels from the same stack).

A batch may carry its own targets for the single goal (``targets`` of shape (B, 3), (B, 3, 3) or
(B, 4, 4)); row ``i`` of ``Q`` is then paired with target ``rows[i]``.

``jacobian="finite_difference"`` replaces ``J`` by central differences of the error,
``J[:, k] = −(e(q + h e_k) − e(q − h e_k)) / 2h`` (h = ``fd_eps``), one batched evaluation of
2·nq configurations per Jacobian — the lecture's quick-and-dirty path, for comparison. (For
orientation rows this is the derivative of the log error itself, which equals the geometric
``J_ω`` up to O(|e|); near a rotation error of π the log is discontinuous and so is this.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cache import derived_table
from ..errors import InputError, ShapeError
from ..kinematics import (
    Kinematics,
    center_of_mass,
    com_jacobian,
    forward_kinematics,
    site_jacobians,
    site_transforms,
)
from ..kinematics.chain import SerialChain, serial_chain
from ..model import Model
from ..problem import Goal, GoalKind, Problem
from ..spatial import log_so3, log_so3_floats

__all__ = ["JACOBIAN_MODES", "Evaluator", "GoalStack"]

Array = NDArray[np.float64]

#: Valid values of every Jacobian method's ``jacobian`` parameter.
JACOBIAN_MODES = ("analytic", "finite_difference")


_AXES = {"xyz": (0, 1, 2), "xy": (0, 1), "z": (2,), "x": (0,), "y": (1,), "xz": (0, 2)}


@dataclass(frozen=True, eq=False)
class _GoalSlot:
    goal: Goal
    rows: slice
    site: int  # slot in the evaluated-site list (−1 for COM)
    other: int  # loop: slot of site b (−1 otherwise)
    rot: int  # index into the batched orientation errors (−1 if none)


class GoalStack:
    """Errors and Jacobians of a list of goals, evaluated in one pass (few numpy calls).

    The multi-goal engine of :class:`Evaluator` (and the prioritized solver's levels): the
    conventions of :func:`ikcore.problem.stack_goals` (tested to agree), but stacked: goal g occupies rows ``slots[g].rows`` of ``e`` (..., m) and ``J`` (..., m, nq).
    The stack depends only on the goals' *structure* (kind, sites, axes); targets come from the
    ``targets`` argument — one array per goal, optionally with the batch shape of q (the spline
    optimiser gives every sample its own target), or what :meth:`prepare` made of them —
    defaulting to the goals' own targets. Goals of a kind are handled together: one gather per
    kind, not one Python step per goal.
    """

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
        slots, r, nrot = [], 0, 0
        for g in self.goals:
            has_rot = g.has_orientation
            slots.append(
                _GoalSlot(
                    g,
                    slice(r, r + g.rows),
                    slot[g.site] if g.site is not None else -1,
                    slot[g.other_site] if g.other_site is not None else -1,
                    nrot if has_rot else -1,
                )
            )
            r += g.rows
            nrot += int(has_rot)
        self.slots = tuple(slots)
        self.m = r
        self.nrot = nrot
        self.has_com = any(g.kind is GoalKind.COM for g in self.goals)

        def rows3(s: _GoalSlot, first: bool) -> NDArray[np.int64]:
            a = s.rows.start if first else s.rows.stop - 3
            return np.arange(a, a + 3)

        def ints(xs: list) -> NDArray[np.int64]:
            return np.array(xs, dtype=np.int64).reshape(-1)

        P = [i for i, s in enumerate(slots) if s.goal.kind in (GoalKind.POSITION, GoalKind.POSE)]
        Rg = [i for i, s in enumerate(slots) if s.goal.kind in (GoalKind.ORIENTATION, GoalKind.POSE)]
        Lp = [i for i, s in enumerate(slots) if s.goal.kind is GoalKind.LOOP]
        Lr = [i for i in Lp if slots[i].goal.loop_pose]
        self._p_goals, self._rg_goals = P, Rg
        self._p_site = ints([slots[i].site for i in P])
        self._p_rows = ints([rows3(slots[i], True) for i in P])
        self._rg_site = ints([slots[i].site for i in Rg])
        self._rg_rows = ints([rows3(slots[i], False) for i in Rg])
        self._l_a = ints([slots[i].site for i in Lp])
        self._l_b = ints([slots[i].other for i in Lp])
        self._l_rows = ints([rows3(slots[i], True) for i in Lp])
        self._lr_a = ints([slots[i].site for i in Lr])
        self._lr_b = ints([slots[i].other for i in Lr])
        self._lr_rows = ints([rows3(slots[i], False) for i in Lr])
        self._com = [
            (i, s.rows, list(_AXES[s.goal.axes])) for i, s in enumerate(slots) if s.goal.kind is GoalKind.COM
        ]
        G = len(self.goals)
        # residual_matrix: (e*e) @ R gives squared [position residuals | orientation residuals]
        R = np.zeros((r, 2 * G))
        for i, s in enumerate(self.slots):
            g = s.goal
            a, b = s.rows.start, s.rows.stop
            if g.kind is GoalKind.ORIENTATION:
                R[a:b, G + i] = 1.0
            elif g.rows == 6:
                R[a : a + 3, i] = 1.0
                R[a + 3 : b, G + i] = 1.0
            else:
                R[a:b, i] = 1.0
        self.residual_matrix = R

    def targets_of(self, goals: Sequence[Goal]) -> list[Array]:
        """The targets of ``goals`` (same structure as this stack's goals)."""
        return [g.target for g in goals]

    def prepare(self, targets: Sequence[Array] | None = None) -> tuple:
        """Targets stacked per kind (do it once per solve; :meth:`errors` accepts the result)."""
        tg = self.targets_of(self.goals) if targets is None else list(targets)
        tp = (
            np.stack([tg[i][..., :3, 3] if tg[i].shape[-2:] == (4, 4) else tg[i] for i in self._p_goals], -2)
            if self._p_goals
            else None
        )
        tr = np.stack([tg[i][..., :3, :3] for i in self._rg_goals], -3) if self._rg_goals else None
        tc = [tg[i] for i, _, _ in self._com]
        return ("prepared", tp, tr, tc)

    def errors(
        self, q: ArrayLike, targets: Sequence[Array] | tuple | None = None
    ) -> tuple[Array, Kinematics]:
        """``(e, kin)``: stacked errors (..., m) at q (nq,) or (B, nq), and the kinematics (for
        :meth:`jacobian`)."""
        model = self.model
        prep = targets if isinstance(targets, tuple) and targets and targets[0] == "prepared" else None
        if prep is None:
            prep = self.prepare(targets)  # type: ignore[arg-type]
        _, tp, tr, tc = prep
        kin = forward_kinematics(model, q)
        batch = kin.batch_shape
        e = np.empty((*batch, self.m))
        if self.site_ids.size:
            T = site_transforms(model, kin, self.site_ids)
            pos = T[..., :3, 3]
            if tp is not None:
                e[..., self._p_rows] = (tp - pos[..., self._p_site, :]).reshape(*batch, -1)
            if self._l_a.size:
                d = pos[..., self._l_b, :] - pos[..., self._l_a, :]
                e[..., self._l_rows] = d.reshape(*batch, -1)
            if self.nrot:
                Rt, Rc = [], []
                if tr is not None:
                    Rt.append(np.broadcast_to(tr, (*batch, *tr.shape[-3:])))
                    Rc.append(T[..., self._rg_site, :3, :3])
                if self._lr_a.size:
                    Rt.append(T[..., self._lr_b, :3, :3])
                    Rc.append(T[..., self._lr_a, :3, :3])
                A = np.concatenate(Rt, axis=-3) if len(Rt) > 1 else Rt[0]
                Bc = np.concatenate(Rc, axis=-3) if len(Rc) > 1 else Rc[0]
                M = A @ np.swapaxes(Bc, -1, -2)
                er = log_so3(M.reshape(-1, 3, 3)).reshape(*batch, -1)
                n_g = 3 * len(self._rg_goals)
                if n_g:
                    e[..., self._rg_rows] = er[..., :n_g]
                if self._lr_a.size:
                    e[..., self._lr_rows] = er[..., n_g:]
        if self._com:
            c = center_of_mass(model, kin)
            for (_, rows, ax), t in zip(self._com, tc, strict=True):
                e[..., rows] = (t - c)[..., ax]
        return e, kin

    def jacobian(self, kin: Kinematics) -> Array:
        """Stacked Jacobian (..., m, nq) at the kinematics returned by :meth:`errors`."""
        model = self.model
        batch = kin.batch_shape
        nq = model.nq
        if nq == 0:  # nothing moves (e.g. one fixed body): no columns to gather
            return np.zeros((*batch, self.m, 0))
        J = np.empty((*batch, self.m, nq))
        if self.site_ids.size:
            Js = site_jacobians(model, kin, self.site_ids)  # (..., S, 6, nq)
            if self._p_site.size:
                J[..., self._p_rows, :] = Js[..., self._p_site, :3, :].reshape(*batch, -1, nq)
            if self._rg_site.size:
                J[..., self._rg_rows, :] = Js[..., self._rg_site, 3:, :].reshape(*batch, -1, nq)
            if self._l_a.size:
                d = Js[..., self._l_a, :3, :] - Js[..., self._l_b, :3, :]
                J[..., self._l_rows, :] = d.reshape(*batch, -1, nq)
            if self._lr_a.size:
                d = Js[..., self._lr_a, 3:, :] - Js[..., self._lr_b, 3:, :]
                J[..., self._lr_rows, :] = d.reshape(*batch, -1, nq)
        if self._com:
            Jc = com_jacobian(model, kin)
            for _, rows, ax in self._com:
                J[..., rows, :] = Jc[..., ax, :]
        return J

    def evaluate(self, q: ArrayLike, targets: Sequence[Array] | None = None) -> tuple[Array, Array]:
        """``(e, J)``: stacked errors (..., m) and Jacobians (..., m, nq) at q (nq,) or (B, nq)."""
        e, kin = self.errors(q, targets)
        return e, self.jacobian(kin)

    def residuals(self, e: Array) -> tuple[Array, Array]:
        """Per-goal (position residual norms (m), orientation residual norms (rad)), each (..., G)."""
        r = np.sqrt((e * e) @ self.residual_matrix)
        G = len(self.slots)
        return r[..., :G], r[..., G:]


@dataclass(frozen=True, eq=False)
class _Structure:
    m: int
    sqrt_w: Array
    row_angle: NDArray[np.bool_]
    residual_matrix: Array
    tol: Array
    single: tuple[int, GoalKind] | None
    kernel: SerialChain | None
    code: SerialChain | None
    unit_weights: bool
    stack: GoalStack | None
    """several goals (or one on a site the chain code does not cover): the stacked evaluation."""


def _structure(problem: Problem) -> _Structure:
    """Row layout, weights and tolerances of a problem's goals — everything but the targets.

    Kept in the model's derived table (:mod:`ikcore.cache`), keyed by the goals' structure, so a drag that builds a new
    problem per frame with a moved target does not rebuild it.
    """
    key = (
        tuple((g.kind, g.site, g.other_site, g.axes, g.loop_pose, g.weight) for g in problem.goals),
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
        if g.kind is GoalKind.ORIENTATION:
            a = [True] * rows
        elif g.kind is GoalKind.POSE or (g.kind is GoalKind.LOOP and g.loop_pose):
            a = [False, False, False, True, True, True]
        else:
            a = [False] * rows
        for k in range(rows):
            R[r0 + k, 2 * gi + (1 if a[k] else 0)] = 1.0
        w += [np.sqrt(g.weight)] * rows
        ang += a
        tol += [problem.tol_position, problem.tol_orientation]
        r0 += rows
    single = problem.single_site()
    st = _Structure(
        m=m,
        sqrt_w=np.array(w),
        row_angle=np.array(ang, dtype=bool),
        residual_matrix=R,
        tol=np.array(tol),
        single=single,
        kernel=serial_chain(problem.model, single[0]) if single else None,
        code=serial_chain(problem.model, single[0]) if single and problem.model.nq <= _CODE_MAX_NQ else None,
        unit_weights=all(x == 1.0 for x in w),
        stack=None if single else GoalStack(problem.model, goals),
    )
    for a_ in (st.sqrt_w, st.row_angle, st.residual_matrix, st.tol):
        a_.flags.writeable = False
    if len(cache) > 256:
        cache.clear()
    cache[key] = st
    return st


#: Longest chain evaluated through generated code (:mod:`ikcore.kinematics.chain`); longer ones (the 100-link
#: chain: ~1,800 lines) use the batched 4×4 scan, which is cheaper per joint there.
_CODE_MAX_NQ = 24
#: Smallest batch evaluated through the generated code as struct-of-arrays numpy (one
#: element-wise call per line); smaller batches (but 1) use the scan.
_CODE_MIN_BATCH = 32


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
        self.code: SerialChain | None = st.code
        self.unit_weights = st.unit_weights
        """every row weight is 1."""
        self.stack: GoalStack | None = st.stack
        # the stack is cached by the goals' structure and holds the goals it was built from, so
        # this problem's targets are passed to it on every evaluation (never the stack's own)
        self._stack_targets = None if st.stack is None else st.stack.prepare([g.target for g in goals])
        self._flat_target: tuple[Array, Any, Any] | None = None  # (target, its lists) for eval_flat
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

    # -- the single-goal target for a batch -----------------------------------------------------------
    def _target(self, rows: NDArray[np.int64] | None, B: int) -> Array:
        if self.targets is None:
            return self.problem.goals[0].target[None]
        return self.targets if rows is None else self.targets[rows]

    def _single_error(self, T: Array, tgt: Array) -> Array:
        kind = self.kind
        if kind is GoalKind.POSITION:
            return tgt - T[:, :3, 3]
        Rt = tgt if kind is GoalKind.ORIENTATION else tgt[:, :3, :3]
        M = Rt @ np.swapaxes(T[:, :3, :3], 1, 2)
        er = log_so3(M)
        if kind is GoalKind.ORIENTATION:
            return er
        return np.concatenate([tgt[:, :3, 3] - T[:, :3, 3], er], axis=1)

    def _single_jac(self, J6: Array) -> Array:
        if self.kind is GoalKind.POSITION:
            return J6[:, :3]
        if self.kind is GoalKind.ORIENTATION:
            return J6[:, 3:]
        return J6

    # -- public -------------------------------------------------------------------------------------------
    def error(self, Q: Array, rows: NDArray[np.int64] | None = None) -> Array:
        """Stacked unweighted error (B, m) at configurations Q (B, nq)."""
        return self._goal_error(Q, rows)

    def _goal_error(self, Q: Array, rows: NDArray[np.int64] | None) -> Array:
        B = Q.shape[0]
        if self.single is not None:
            if self.code is not None and (B == 1 or B >= _CODE_MIN_BATCH):
                if B == 1:
                    return self._eval_one(Q[0], rows, jacobian=False)[0]
                T = self.code.transforms(Q)
            elif self.kernel is not None:
                T = self.kernel.transforms(Q)
            else:
                kin = forward_kinematics(self.model, Q)
                T = site_transforms(self.model, kin, [self.single[0]])[:, 0]
            return self._single_error(T, self._target(rows, B))
        assert self.stack is not None
        return self.stack.errors(Q, self._stack_targets)[0]

    def __call__(self, Q: Array, rows: NDArray[np.int64] | None = None) -> tuple[Array, Array]:
        """``(e (B, m), J (B, m, nq))`` at configurations Q (B, nq), unweighted."""
        if self.fd:
            return self.error(Q, rows), self._fd_jacobian(Q, rows)
        return self._goal_eval(Q, rows)

    def _goal_eval(self, Q: Array, rows: NDArray[np.int64] | None) -> tuple[Array, Array]:
        B = Q.shape[0]
        if self.single is not None:
            if self.code is not None and (B == 1 or B >= _CODE_MIN_BATCH):
                if B == 1:
                    return self._eval_one(Q[0], rows, jacobian=True)  # type: ignore[return-value]
                T, J6 = self.code.evaluate(Q)
            elif self.kernel is not None:
                T, J6 = self.kernel.evaluate(Q)
            else:
                kin = forward_kinematics(self.model, Q)
                s = [self.single[0]]
                T = site_transforms(self.model, kin, s)[:, 0]
                J6 = site_jacobians(self.model, kin, s)[:, 0]
            return self._single_error(T, self._target(rows, B)), self._single_jac(J6)
        assert self.stack is not None
        e, kin = self.stack.errors(Q, self._stack_targets)
        return e, self.stack.jacobian(kin)

    # -- the generated-code paths ------------------------------------------------------------------------
    def _eval_one(
        self, q: Array, rows: NDArray[np.int64] | None, *, jacobian: bool
    ) -> tuple[Array, Array | None]:
        """One configuration through the generated code: ``(e (1, m), J (1, m, nq) or None)``."""
        e, J, _, _ = self.eval_flat(q, jacobian=jacobian, target=self._target(rows, 1)[0])
        return e[None], (None if J is None else J[None])

    def eval_flat(
        self, q: Array | list[float], *, jacobian: bool = True, target: Array | None = None
    ) -> tuple[Array, Array | None, float, float]:
        """One configuration q (nq,) through the generated code, in Python floats:
        ``(e (m,), J (m, nq) or None, position residual, orientation residual)`` — the same
        formulas as :meth:`_single_error`, :func:`~ikcore.spatial.log_so3_floats` and :meth:`residuals`. Needs
        :attr:`code` (a single goal on a serial chain); ``target`` defaults to the goal's.
        ``q`` may be a list of floats."""
        code = self.code
        assert code is not None
        ql = q if type(q) is list else q.tolist()  # type: ignore[union-attr]
        # the compiled chain kernel, the very kinematics the compiled LM iterates on (so an
        # accept / reject never flips between the two on rounding); its one-entry cache serves a
        # drag, which solves from the previous answer
        T1, J1 = code.evaluate(np.array([ql], dtype=np.float64))
        T0 = T1[0]
        v = [*T0[:3, :3].ravel().tolist(), *T0[:3, 3].tolist()]
        J6 = J1[0] if jacobian else None
        tgt = self.problem.goals[0].target if target is None else target
        hit = self._flat_target
        if hit is None or hit[0] is not tgt:
            t_ = tgt.tolist()
            if self.kind is GoalKind.POSE:
                hit = (tgt, [r[:3] for r in t_[:3]], [t_[0][3], t_[1][3], t_[2][3]])
            elif self.kind is GoalKind.ORIENTATION:
                hit = (tgt, t_, [0.0, 0.0, 0.0])
            else:
                hit = (tgt, None, t_)
            self._flat_target = hit
        _, Rt, (t0, t1, t2) = hit
        kind = self.kind
        if kind is GoalKind.POSITION:
            e0, e1, e2 = t0 - v[9], t1 - v[10], t2 - v[11]
            J = None if J6 is None else J6[:3]
            return np.array([e0, e1, e2]), J, math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), 0.0
        r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2 = v[:12]
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = Rt
        # M = Rt · Rᵀ (the rotation still to go, world frame), then its log
        m00 = a0 * r00 + a1 * r01 + a2 * r02
        m11 = b0 * r10 + b1 * r11 + b2 * r12
        m22 = c0 * r20 + c1 * r21 + c2 * r22
        m01 = a0 * r10 + a1 * r11 + a2 * r12
        m02 = a0 * r20 + a1 * r21 + a2 * r22
        m10 = b0 * r00 + b1 * r01 + b2 * r02
        m12 = b0 * r20 + b1 * r21 + b2 * r22
        m20 = c0 * r00 + c1 * r01 + c2 * r02
        m21 = c0 * r10 + c1 * r11 + c2 * r12
        w0, w1, w2 = log_so3_floats(m00, m01, m02, m10, m11, m12, m20, m21, m22)
        ro = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if kind is GoalKind.ORIENTATION:
            return np.array([w0, w1, w2]), (None if J6 is None else J6[3:]), 0.0, ro
        e0, e1, e2 = t0 - p0, t1 - p1, t2 - p2
        rp = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        return np.array([e0, e1, e2, w0, w1, w2]), J6, rp, ro

    def _fd_jacobian(self, Q: Array, rows: NDArray[np.int64] | None) -> Array:
        B, n = Q.shape
        h = self.fd_eps
        H = np.eye(n) * h
        Qs = np.concatenate([Q[:, None, :] + H, Q[:, None, :] - H], axis=1).reshape(B * 2 * n, n)
        r = None
        if self.targets is not None:
            r = np.repeat(np.arange(B) if rows is None else rows, 2 * n)
        E = self.error(Qs, r).reshape(B, 2, n, self.m)
        return -np.swapaxes(E[:, 0] - E[:, 1], 1, 2) / (2 * h)

    def residuals(self, e: Array) -> Array:
        """Per-goal residual norms (B, 2G): columns (position of goal 0, orientation of goal 0, ...)."""
        return np.sqrt((e * e) @ self.residual_matrix)

    def converged(self, res: Array) -> NDArray[np.bool_]:
        """(B,) True where every goal is within its tolerances."""
        return np.all(res <= self.tol, axis=-1)
