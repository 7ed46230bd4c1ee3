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

Implementation: the chain is written out once as straight-line code with every constant folded
(:mod:`ikcore.kinematics._codegen`), compiled on first use, and that code is what runs

* for one configuration — Python floats, no numpy call (:meth:`SerialChain.pose_jac` with
  ``math.cos``), the solvers' single-solve loop;
* for a batch of ``_CODE_MIN_BATCH`` or more — the same code on (B,) rows of an (nq, B) array,
  one element-wise numpy call per line;
* for the position-only sweeps of the analysis — the backward-pass functions ``position`` /
  ``position_approach`` on rows of any float dtype (float32 for the sampled reachability maps).

For a small batch (2 ≤ B < ``_CODE_MIN_BATCH``), where a numpy call per line costs more than the
arithmetic, and for chains longer than ``_CODE_MAX_JOINTS`` moving joints at B = 1, the same
product is evaluated as a log-depth scan of batched 4×4 products (:meth:`SerialChain._scan`:
``G_0 = C_0``, ``G_k = M_k · C_k`` from one matmul with precomputed bases, since ``M_k`` is linear
in ``(cos q, sin q, q, 1)``; prefix products in ⌈log2(n+1)⌉ steps, Hillis–Steele).
Both are tested against :mod:`ikcore.kinematics.tree`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from ..model import JointKind, Model
from ..spatial import invert_transform, rotation_aligning_z
from ._codegen import compile_chain, emit_chain

__all__ = ["SerialChain", "evaluate_batch", "evaluate_floats", "serial_chain"]

Array = NDArray[np.float64]

#: Smallest batch evaluated through the generated code as struct-of-arrays numpy; smaller batches
#: (but 1) take the scan.
_CODE_MIN_BATCH = 32
#: Longest chain evaluated through the generated code for ONE configuration; longer ones (the
#: 100-link chain: ~1,800 lines of floats) take the scan, which is cheaper per joint there.
_CODE_MAX_JOINTS = 24

_COS_SIN = np.array([0.0, np.pi / 2])  # cos(q − π/2) = sin q
_I1, _I2 = [1, 2, 0], [2, 0, 1]

# M_k = cos·E[0] + sin·E[1] + q·E[2] + E[3]: Rz(q) for a revolute joint (q = 0), Tz(q) for a
# prismatic one (cos = 1, sin = 0)
_E = np.zeros((4, 4, 4))
_E[0, 0, 0] = _E[0, 1, 1] = 1.0
_E[1, 0, 1], _E[1, 1, 0] = -1.0, 1.0
_E[2, 2, 3] = 1.0
_E[3, 2, 2] = _E[3, 3, 3] = 1.0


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

    @cached_property
    def identity_cols(self) -> bool:
        """Moving joint k owns q entry k and there are nq of them (no scatter into J)."""
        return bool(self.n == self.nq and np.array_equal(self.qidx, np.arange(self.nq)))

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
    def evaluate(self, Q: Array) -> tuple[Array, Array]:
        """Site transforms (B, 4, 4) and Jacobians (B, 6, nq) for configurations Q (B, nq)."""
        B = Q.shape[0]
        if B == 1:
            key = Q.tobytes()
            last = self._last_TJ[0]
            if last is not None and last[0] == key:
                return last[1], last[2]
            if self.n <= _CODE_MAX_JOINTS:
                T, J = _unpack(self.pose_jac(Q[0].tolist(), math.cos, math.sin), 1, self.nq)
            else:
                T, J = self._scan(Q)
            T.flags.writeable = False
            J.flags.writeable = False
            self._last_TJ[0] = (key, T, J)
            return T, J
        if B >= _CODE_MIN_BATCH:
            return evaluate_batch(self, Q)
        return self._scan(Q)

    def transforms(self, Q: Array) -> Array:
        """Site transforms only (B, 4, 4) — for line searches and finite differences."""
        B = Q.shape[0]
        if (B == 1 and self.n <= _CODE_MAX_JOINTS) or B >= _CODE_MIN_BATCH:
            v = self.pose(Q[0].tolist(), math.cos, math.sin) if B == 1 else self.pose(Q.T, np.cos, np.sin)
            return _unpack(v, B, self.nq)[0]
        return self._scan(Q, jacobian=False)[0]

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
        B = Q.shape[0]
        if B >= _CODE_MIN_BATCH:  # the generated code's rows are already batch-last
            v = self.pose_jac(np.ascontiguousarray(Q.T), np.cos, np.sin)
            rows = [9, 10, 11] + [12 + r * self.nq + int(c) for r in range(3) for c in self.qidx]
            out = np.empty((len(rows), B))
            for i, k in enumerate(rows):
                out[i] = v[k]  # a row or a constant (broadcast)
            return out[:3], out[3:].reshape(3, self.n, B)
        T, J = self._scan(Q)
        assert J is not None
        return T[:, :3, 3].T, J[:, :3, self.qidx].transpose(1, 2, 0)

    # -- the scan (small batches, long chains) ------------------------------------------------------------
    @cached_property
    def _basis(self) -> Array:
        """(n + 1, 4, 16): ``G_k = [cos, sin, q, 1] · basis[k]`` (flattened 4×4); row 0 is ``C_0``."""
        basis = np.zeros((self.n + 1, 4, 4, 4))
        basis[0, 3] = self.C[0]
        basis[1:] = _E[None] @ self.C[1:, None]
        return basis.reshape(self.n + 1, 4, 16)

    def _scan(self, Q: Array, jacobian: bool = True) -> tuple[Array, Array | None]:
        """The product as a log-depth scan of batched 4×4 matmuls: ``(T (B, 4, 4), J (B, 6, nq))``."""
        B = Q.shape[0]
        n = self.n
        coef = np.empty((B, n + 1, 4))
        coef[:, 0] = (0.0, 0.0, 0.0, 1.0)
        coef[:, 1:, 3] = 1.0
        qp = Q[:, self.qidx]
        if self.all_revolute:
            coef[:, 1:, :2] = np.cos(qp[:, :, None] - _COS_SIN)  # (cos q, sin q)
            coef[:, 1:, 2] = 0.0
        else:
            qr = qp * self.revolute
            coef[:, 1:, 0] = np.cos(qr)
            coef[:, 1:, 1] = np.sin(qr)
            coef[:, 1:, 2] = qp * ~self.revolute
        X = (coef[:, :, None, :] @ self._basis).reshape(B, n + 1, 4, 4)
        k = 1
        while k <= n:
            X[:, k:] = X[:, :-k] @ X[:, k:]
            k *= 2
        T = X[:, n]
        if not jacobian:
            return T, None
        z = X[:, :n, :3, 2]  # (B, n, 3) joint axes (frame of joint k+1 = X[:, k])
        d = T[:, None, :3, 3] - X[:, :n, :3, 3]  # lever arms p − o
        lin = z[..., _I1] * d[..., _I2] - z[..., _I2] * d[..., _I1]
        ang = z
        if not self.all_revolute:
            pr = ~self.revolute
            lin[:, pr] = z[:, pr]
            ang = z * self.revolute[:, None]
        if self.identity_cols:
            return T, np.concatenate([lin, ang], axis=2).swapaxes(1, 2)
        J = np.zeros((B, 6, self.nq))
        J[:, :3, self.qidx] = lin.swapaxes(1, 2)
        J[:, 3:, self.qidx] = ang.swapaxes(1, 2)
        return T, J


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
