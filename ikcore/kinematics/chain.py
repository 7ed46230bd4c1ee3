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

Implementation — one kernel, compiled:

* the pose and Jacobian of any batch (B ≥ 1, any chain length) — the compiled kernel
  :func:`ikcore.compiled._lm.chain_eval` (numba) over the arrays ``C``, ``qidx``, ``revolute``,
  the very kinematics the compiled LM iterates on (:meth:`SerialChain.evaluate`,
  :meth:`~SerialChain.transforms`, :meth:`~SerialChain.position_jacobian_bl`);
* the position-only sweeps of the analysis — straight-line code with every constant folded
  (:mod:`ikcore.kinematics._codegen`, the backward pass ``position`` / ``position_approach``) on
  rows of any float dtype (float32 for the sampled reachability maps), one element-wise numpy
  call per line over a large batch;
* the same generator's forward code (``pose_jac``, Python floats) for the evaluator's one
  configuration in floats (:meth:`ikcore.solvers.evaluate.Evaluator.eval_flat`).

All are tested against :mod:`ikcore.kinematics.tree`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from ..compiled import kernels
from ..model import JointKind, Model
from ..spatial import invert_transform, rotation_aligning_z
from ._codegen import compile_chain, emit_chain

__all__ = ["SerialChain", "evaluate_batch", "evaluate_floats", "serial_chain"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SerialChain:
    """The chain of one site (see the module docstring). ``n`` = moving joints on the path (≤ nq).

    Immutable; the compiled code is built on first use and holds no reference to the model.
    """

    nq: int
    site: int
    label: str
    """model name and site, for the compiled code's file name (tracebacks)."""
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

    # -- the generated code -------------------------------------------------------------------------------
    def _compiled(self, part: str) -> dict[str, Any]:
        source, ops = emit_chain(self.C, self.qidx, self.revolute, self.nq, part)
        ns = compile_chain(source, f"{self.label} ({part})")
        ns["__source__"], ns["__operations__"] = source, ops
        return ns

    @cached_property
    def _forward(self) -> dict[str, Any]:
        return self._compiled("forward")

    @cached_property
    def _backward(self) -> dict[str, Any]:
        return self._compiled("backward")

    @property
    def source(self) -> str:
        """The generated Python source (see :func:`~ikcore.kinematics._codegen.emit_chain`)."""
        return self._forward["__source__"] + "\n\n" + self._backward["__source__"]

    @property
    def operations(self) -> int:
        """Arithmetic operations in :attr:`pose_jac` (for the docs / benchmark)."""
        return self._forward["__operations__"]

    @property
    def pose_jac(self) -> Any:
        """``pose_jac(q, cos, sin)`` → ``12 + 6·nq`` values: site rotation row by row, position,
        Jacobian row by row. ``q`` a list of floats (with :mod:`math`) or an (nq, B) array (numpy)."""
        return self._forward["pose_jac"]

    @property
    def pose(self) -> Any:
        """``pose(q, cos, sin)`` → the first 12 values of :attr:`pose_jac`."""
        return self._forward["pose"]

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

        The backward-pass code on rows of ``dtype``: ``np.float32`` (about 1e-6 relative
        accuracy) is 2–3× faster — trig dominates — and is what the sampled reachability maps
        use: their cells are far coarser than that.
        """
        Q = np.asarray(Q)
        B = Q.shape[0]
        QT = np.ascontiguousarray(Q.T, dtype=dtype)
        fn = self._backward["position_approach" if approach else "position"]
        v = fn(QT, np.cos, np.sin)
        out = np.empty((len(v), B), dtype=dtype)
        for i, x in enumerate(v):
            out[i] = x
        if approach:
            return out[:3].T, out[3:].T
        return out.T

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


def _unpack(v: tuple[Any, ...], B: int, nq: int) -> tuple[Array, Array]:
    """Values of ``pose`` / ``pose_jac`` (scalars or (B,) rows) → T (B, 4, 4) and J (B, 6, nq)
    (J empty (B, 6, 0) for ``pose``)."""
    out = np.empty((len(v), B))
    for i, x in enumerate(v):
        out[i] = x
    T = np.zeros((B, 4, 4))
    T[:, :3, :3] = out[:9].T.reshape(B, 3, 3)
    T[:, :3, 3] = out[9:12].T
    T[:, 3, 3] = 1.0
    return T, np.ascontiguousarray(out[12:].T).reshape(B, -1, nq) if len(v) > 12 else np.empty((B, 6, 0))


def evaluate_floats(chain: SerialChain, q: Any) -> tuple[Array, Array]:
    """Site transform (4, 4) and Jacobian (6, nq) of one configuration through the generated code
    in Python floats."""
    T, J = _unpack(chain.pose_jac([float(x) for x in q], math.cos, math.sin), 1, chain.nq)
    return T[0], J[0]


def evaluate_batch(chain: SerialChain, Q: Array) -> tuple[Array, Array]:
    """Site transforms (B, 4, 4) and Jacobians (B, 6, nq) of configurations Q (B, nq) through
    the generated code in struct-of-arrays form (whatever B)."""
    return _unpack(chain.pose_jac(np.ascontiguousarray(Q.T), np.cos, np.sin), Q.shape[0], chain.nq)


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
        label=f"{model.name or 'model'} site {site}",
        qidx=np.array(qidx, dtype=np.int64),
        revolute=np.array(rev, dtype=bool),
        C=np.array(consts),
    )
    for a in (chain.qidx, chain.revolute, chain.C):
        a.flags.writeable = False
    return chain
