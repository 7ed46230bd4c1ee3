"""The compiled kinematics of ONE site on a serial path of 1-DOF joints — the one chain kernel.

The general tree code (:mod:`ikcore.kinematics.tree`) handles every joint kind and every site at
once; an IK iteration or an analysis sweep only needs the pose (or just the position) of *one*
site and its 6×nq Jacobian. Whenever the path world → site has only revolute, prismatic and fixed
joints (the Panda, the UR5, planar chains, telescoping arms) the solvers, the multi-goal solver
and the analysis all use the :class:`SerialChain` of :func:`serial_chain` — one per
(model, site), kept in the model's derived cache (:mod:`ikcore.cache`).

Maths. With every joint frame turned so that its 1-DOF axis is the local +z (``rotation_aligning_z``)
and fixed joints folded into the constants, the site transform is

    T_world_site(q) = C_0 · M_1(q_1) · C_1 · M_2(q_2) ⋯ M_n(q_n) · C_n,

``M_k`` = ``Rz(q_k)`` (revolute) or ``Tz(q_k)`` (prismatic), ``C_k`` constant. Jacobian columns
(world frame, rows ``[v; ω]``, m/rad and rad/rad) are ``[z_k × (p − o_k); z_k]`` (revolute) and
``[z_k; 0]`` (prismatic), with ``z_k`` / ``o_k`` the axis and origin of joint k's frame
``C_0 M_1 ⋯ C_{k−1}`` and p the site position.

Implementation — one kinematics, compiled (:mod:`ikcore.compiled`, numba), over the arrays ``C``,
``qidx``, ``revolute``:

* the pose and Jacobian of any batch (B ≥ 1, any chain length) — :func:`ikcore.compiled._lm.chain_eval`,
  the very kinematics the compiled LM iterates on (:meth:`SerialChain.evaluate`,
  :meth:`~SerialChain.transforms`, :meth:`~SerialChain.position_jacobian_bl`, and
  :meth:`~SerialChain.positions` in float64);
* the float32 position sweeps of the analysis (:meth:`SerialChain.positions` with
  ``dtype=np.float32``, the sampled reachability maps) — :func:`ikcore.compiled._sweep.chain_points`:
  the same joint step (:func:`ikcore.compiled._lm._joint_row`) in float64 over blocks of
  configurations, rounded to float32 at the end.

All are tested against :mod:`ikcore.kinematics.tree`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from ..compiled import kernels, lazy_kernels
from ..errors import InputError
from ..model import JointKind, Model
from ..spatial import invert_transform, rotation_aligning_z

__all__ = ["SerialChain", "serial_chain"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SerialChain:
    """The chain of one site (see the module docstring). ``n`` = moving joints on the path (≤ nq).

    Immutable; holds no reference to the model.
    """

    nq: int
    site: int
    qidx: NDArray[np.int64]
    """(n,) q index of each moving joint, root first."""
    revolute: NDArray[np.bool_]
    """(n,) True for revolute, False for prismatic."""
    C: Array
    """(n + 1, 4, 4) the constant factors C_0 … C_n."""
    _last_TJ: list[Any] = field(default_factory=lambda: [None], repr=False)
    """one-entry cache of :meth:`evaluate` at B = 1: a drag solves from the previous answer."""

    # -- structure -------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of moving joints on the path."""
        return int(self.qidx.shape[0])

    @cached_property
    def all_revolute(self) -> bool:
        """Every moving joint is revolute."""
        return bool(self.revolute.all())

    # -- drivers ----------------------------------------------------------------------------------------
    @cached_property
    def arrays(self) -> tuple[Array, NDArray[np.int64], NDArray[np.bool_]]:
        """``(C, qidx, revolute)`` as writable contiguous copies — the compiled kernels' view of
        the chain (numba types read-only arrays apart, so these are private copies)."""
        return (
            np.array(self.C, dtype=np.float64, order="C"),
            np.array(self.qidx, dtype=np.int64, order="C"),
            np.array(self.revolute, dtype=np.bool_, order="C"),
        )

    def evaluate(self, Q: Array) -> tuple[Array, Array]:
        """Site transforms (B, 4, 4) and Jacobians (B, 6, nq) for configurations Q (B, nq), through
        the compiled kernel (whatever B)."""
        B = Q.shape[0]
        if B == 1:
            key = Q.tobytes()
            last = self._last_TJ[0]
            if last is not None and last[0] == key:
                return last[1], last[2]
        Qc = np.array(Q, dtype=np.float64, order="C")  # (a writable copy: see arrays)
        T = np.empty((B, 4, 4))
        J = np.empty((B, 6, self.nq))
        kernels().chain_eval(*self.arrays, Qc, T, J)
        if B == 1:
            T.flags.writeable = False
            J.flags.writeable = False
            self._last_TJ[0] = (key, T, J)
        return T, J

    def transforms(self, Q: Array) -> Array:
        """Site transforms only (B, 4, 4) — for line searches and finite differences."""
        return self.evaluate(Q)[0]

    def positions(
        self, Q: Array, *, approach: bool = False, dtype: type = np.float64
    ) -> Array | tuple[Array, Array]:
        """Site positions (B, 3) for Q (B, nq); with ``approach`` also the site's z axis (B, 3).

        ``dtype`` np.float64: the pose kernel's positions (:meth:`transforms`). ``np.float32``,
        for the sampled reachability maps (whose cells are far coarser): float32 rows in and out
        through the position sweep :func:`ikcore.compiled._sweep.chain_points` — Q rounded to
        float32, then the same kinematics in float64 (no Jacobian, vectorised over blocks of
        configurations), the result rounded to float32.
        """
        Q = np.asarray(Q)
        if Q.ndim not in (1, 2) or Q.shape[-1] != self.nq:
            raise InputError(
                f"SerialChain.positions: Q must have shape (B, {self.nq}) or ({self.nq},), got {Q.shape}"
            )
        if np.dtype(dtype) == np.float32:
            Q32 = np.ascontiguousarray(Q, dtype=np.float32).reshape(-1, self.nq)
            B = Q32.shape[0]
            # (3, B) written, (B, 3) returned: the transposed view, whose coordinates are each
            # contiguous (the maps reduce and bin per coordinate)
            P = np.empty((3, B), dtype=np.float32)
            A = np.empty((3, B if approach else 0), dtype=np.float32)
            C, jq, jr = self.arrays
            lazy_kernels("_sweep").chain_points(C, jq, jr, Q32, P, A)
            return (P.T, A.T) if approach else P.T
        if np.dtype(dtype) != np.float64:
            raise InputError(f"SerialChain.positions: dtype must be np.float32 or np.float64, got {dtype!r}")
        T = self.transforms(np.asarray(Q, dtype=np.float64).reshape(-1, self.nq))
        if approach:
            return T[:, :3, 3].copy(), T[:, :3, 2].copy()
        return T[:, :3, 3].copy()

    def jacobian(self, Q: Array) -> tuple[Array, Array, Array]:
        """Site rotation (B, 3, 3), position (B, 3) and geometric Jacobian (B, 6, nq)."""
        T, J = self.evaluate(Q)
        return T[:, :3, :3], T[:, :3, 3], J

    def position_jacobian(self, Q: Array) -> tuple[Array, Array]:
        """Site position (B, 3) and the linear rows of its Jacobian (B, 3, nq)."""
        T, J = self.evaluate(Q)
        return T[:, :3, 3], J[:, :3]

    def position_jacobian_bl(self, Q: Array) -> tuple[Array, Array]:
        """Batch-last layout, for the analysis' refinement loops: site positions (3, B) and the
        linear Jacobian columns of the path joints (3, n, B) (column k ↔ q index ``qidx[k]``)."""
        T, J = self.evaluate(Q)
        return T[:, :3, 3].T, J[:, :3, self.qidx].transpose(1, 2, 0)


def serial_chain(model: Model, site: int) -> SerialChain | None:
    """The chain of ``site`` of ``model``, or None when its path has a ball or free joint.

    One per (model, site), kept in the model's derived cache (:mod:`ikcore.cache`).
    """
    table = derived_table(model, "serial_chain")
    if site not in table:
        table[site] = _build(model, site)
    return table[site]


def _build(model: Model, site: int) -> SerialChain | None:
    path = []
    b = int(model.site_body[site])
    while b >= 0:
        path.append(b)
        b = int(model.parent[b])
    path.reverse()
    Bm_all = invert_transform(np.asarray(model.T_child_joint, dtype=float))
    consts: list[Array] = []
    qidx: list[int] = []
    rev: list[bool] = []
    cur = np.eye(4)
    for b in path:
        kind = int(model.joint_kind[b])
        A = np.asarray(model.T_parent_joint[b], dtype=float)
        if kind == int(JointKind.FIXED):
            cur = cur @ A @ Bm_all[b]
            continue
        if kind not in (int(JointKind.REVOLUTE), int(JointKind.PRISMATIC)):
            return None
        Cz = np.eye(4)
        Cz[:3, :3] = rotation_aligning_z(model.joint_axis[b])
        consts.append(cur @ A @ Cz)
        cur = Cz.T @ Bm_all[b]
        qidx.append(int(model.q_start[b]))
        rev.append(kind == int(JointKind.REVOLUTE))
    consts.append(cur @ np.asarray(model.T_body_site[site], dtype=float))
    chain = SerialChain(
        nq=model.nq,
        site=site,
        qidx=np.array(qidx, dtype=np.int64),
        revolute=np.array(rev, dtype=bool),
        C=np.array(consts),
    )
    for a in (chain.qidx, chain.revolute, chain.C):
        a.flags.writeable = False
    return chain
