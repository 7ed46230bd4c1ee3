"""A lean kinematics of ONE site along a serial path of 1-DOF joints (analysis-private).

The analysis tools evaluate the same site at very many configurations (100,000 for a reachability
map) or at a few dozen seeds per iteration (multi-start refinement), so they use this compact form
instead of the general tree code of :mod:`ikcore.kinematics` whenever the path world → site has only
revolute, prismatic and fixed joints (the Panda, UR5, planar chains). It is tested against
:mod:`ikcore.kinematics`.

Maths. With the joint frames aligned so that every 1-DOF axis is its local +z, the site transform
is a product of constants and joint motions

    T_world_site(q) = C_0 · M_1(q_1) · C_1 · M_2(q_2) · … · M_n(q_n) · C_n,

``M_k`` a rotation ``Rz(q_k)`` (revolute) or a translation ``Tz(q_k)`` (prismatic); fixed joints
are folded into the constants. Positions only (:meth:`SerialChain.positions`) are evaluated *from
the tip backwards* on a (3, B) array: ``v ← C_k (M_k v)``, two trig rows and one 3×3 BLAS matmul per
joint, no 4×4 products: 100,000 Panda configurations cost ≈ 6–8 ms in float32 (trig dominates;
≈ 35 ms in float64) against ≈ 100 ms for the general tree code.
Frames and Jacobians (:meth:`SerialChain.frames`, :meth:`SerialChain.jacobian`) go forwards,
keeping the axis ``z_k`` and origin ``o_k`` of each joint frame; Jacobian columns in the world
frame are ``[z_k × (p − o_k); z_k]`` (revolute) and ``[z_k; 0]`` (prismatic).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..model import JointKind, Model
from ..spatial import invert_transform, rotation_aligning_z

Array = NDArray[np.float64]

__all__ = ["SerialChain", "serial_chain"]


@dataclass(frozen=True, eq=False)
class SerialChain:
    """Compiled kinematics of one site. ``n`` = moving joints on the path (≤ nq)."""

    nq: int
    site: int
    qidx: NDArray[np.int64]
    """(n,) q index of each moving joint, root first."""
    revolute: NDArray[np.bool_]
    """(n,) True for revolute, False for prismatic."""
    C: Array
    """(n + 1, 4, 4) the constant factors C_0 … C_n."""

    @property
    def n(self) -> int:
        """Number of moving joints on the path."""
        return int(self.qidx.shape[0])

    def positions(
        self, Q: Array, *, approach: bool = False, dtype: type = np.float64
    ) -> Array | tuple[Array, Array]:
        """Site positions (B, 3) for Q (B, nq); with ``approach`` also the site's z axis (B, 3).

        Backward evaluation on (3, B) arrays (see the module docstring). ``dtype=np.float32``
        (about 1e-6 relative accuracy) is 2–3× faster — trig dominates — and is what the sampled
        reachability maps use: their cells are far coarser than that.
        """
        Q = np.asarray(Q, dtype=dtype)
        B = Q.shape[0]
        C = self.C.astype(dtype)
        v = np.repeat(C[-1][:3, 3:4], B, axis=1)  # (3, B) site origin in the last joint's frame
        a = np.repeat(C[-1][:3, 2:3], B, axis=1) if approach else None
        if self.n:
            Qt = np.ascontiguousarray(Q[:, self.qidx].T)  # (n, B)
            rev = self.revolute
            if rev.all():
                cs, sn = np.cos(Qt), np.sin(Qt)
            else:
                cs = np.where(rev[:, None], np.cos(Qt), 1.0)
                sn = np.where(rev[:, None], np.sin(Qt), 0.0)
            for k in range(self.n - 1, -1, -1):
                c, s = cs[k], sn[k]
                if rev[k]:
                    x = c * v[0] - s * v[1]
                    y = s * v[0] + c * v[1]
                    v[0], v[1] = x, y
                    if a is not None:
                        x = c * a[0] - s * a[1]
                        y = s * a[0] + c * a[1]
                        a[0], a[1] = x, y
                else:
                    v[2] += Qt[k]
                Ck = C[k]
                v = Ck[:3, :3] @ v
                v += Ck[:3, 3:4]
                if a is not None:
                    a = Ck[:3, :3] @ a
        if a is not None:
            return v.T, a.T
        return v.T

    def frames(self, Q: Array) -> tuple[Array, Array, Array, Array]:
        """Forward pass: joint axes (B, n, 3), joint origins (B, n, 3), site rotation (B, 3, 3)
        and site position (B, 3) in the world frame.

        ``G_k = M_k(q_k) · C_k`` is linear in ``(cos q, sin q, q, 1)``, so all of them come from one
        matmul with precomputed bases; the joint frames are the prefix products
        ``F_1 = C_0``, ``F_{k+1} = F_k · G_k`` (n batched 4×4 matmuls).
        """
        Q = np.asarray(Q, dtype=float)
        B = Q.shape[0]
        n = self.n
        qs = Q[:, self.qidx]
        coef = np.empty((B, n, 1, 4))
        coef[:, :, 0, 0] = np.cos(qs)
        coef[:, :, 0, 1] = np.sin(qs)
        coef[:, :, 0, 2] = qs
        coef[:, :, 0, 3] = 1.0
        G = (coef @ self._basis).reshape(B, n, 4, 4)
        F = np.empty((B, n + 1, 3, 4))  # affine rows only
        F[:, 0] = self.C[0][:3]
        for k in range(n):
            np.matmul(F[:, k], G[:, k], out=F[:, k + 1])
        return F[:, :n, :, 2], F[:, :n, :, 3], F[:, n, :, :3], F[:, n, :, 3]

    @cached_property
    def _basis(self) -> Array:
        """(n, 4, 16): ``G_k = [cos, sin, q, 1] · basis[k]`` (flattened 4×4)."""
        n = self.n
        E = np.zeros((n, 4, 4, 4))
        for k in range(n):
            if self.revolute[k]:
                E[k, 0, 0, 0] = E[k, 0, 1, 1] = 1.0  # cos
                E[k, 1, 0, 1], E[k, 1, 1, 0] = -1.0, 1.0  # sin
                E[k, 3, 2, 2] = E[k, 3, 3, 3] = 1.0  # constant
            else:
                E[k, 2, 2, 3] = 1.0  # q along z
                E[k, 3] = np.eye(4)
        return (E @ self.C[1:, None]).reshape(n, 4, 16)

    def position_jacobian(self, Q: Array) -> tuple[Array, Array]:
        """Site position (B, 3) and the linear rows of its Jacobian (B, 3, nq)."""
        Z, O, _, p = self.frames(Q)
        d = p[:, None, :] - O
        z0, z1, z2 = Z[..., 0], Z[..., 1], Z[..., 2]
        d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
        J = np.zeros((Z.shape[0], 3, self.nq))
        if self.revolute.all():
            J[:, 0, self.qidx] = z1 * d2 - z2 * d1
            J[:, 1, self.qidx] = z2 * d0 - z0 * d2
            J[:, 2, self.qidx] = z0 * d1 - z1 * d0
        else:
            J[:, :, self.qidx] = self._lin(Z, d)
        return p, J

    @cached_property
    def _basis_t(self) -> Array:
        """(n, 16, 4): the bases transposed for the batch-last products."""
        return np.ascontiguousarray(self._basis.transpose(0, 2, 1))

    def position_jacobian_bl(self, Q: Array) -> tuple[Array, Array]:
        """Batch-last layout, for small batches (solver loops): site positions (3, B) and the
        linear Jacobian columns of the path joints (3, n, B) (column k ↔ q index ``qidx[k]``).

        The joint frames are products of (3, 4, B) by (4, 4, B) stacks done with ``einsum`` on a
        contiguous batch axis — about 30 % fewer microseconds than batched 4×4 matmuls at B ≤ 64.
        """
        B = Q.shape[0]
        n = self.n
        qs = Q[:, self.qidx].T
        coef = np.empty((n, 4, B))
        coef[:, 0] = np.cos(qs)
        coef[:, 1] = np.sin(qs)
        coef[:, 2] = qs
        coef[:, 3] = 1.0
        G = (self._basis_t @ coef).reshape(n, 4, 4, B)
        F = np.empty((n + 1, 3, 4, B))
        F[0] = self.C[0][:3, :, None]
        for k in range(n):
            np.einsum("ikb,kjb->ijb", F[k], G[k], out=F[k + 1])
        Z = F[:n, :, 2]
        d = F[n, None, :, 3] - F[:n, :, 3]
        J = np.empty((3, n, B))
        J[0] = Z[:, 1] * d[:, 2] - Z[:, 2] * d[:, 1]
        J[1] = Z[:, 2] * d[:, 0] - Z[:, 0] * d[:, 2]
        J[2] = Z[:, 0] * d[:, 1] - Z[:, 1] * d[:, 0]
        if not self.revolute.all():
            pr = ~self.revolute
            J[:, pr] = np.moveaxis(Z[pr], 0, 1)
        return F[n, :, 3], J

    def _lin(self, Z: Array, d: Array) -> Array:
        z0, z1, z2 = Z[..., 0], Z[..., 1], Z[..., 2]
        d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
        lin = np.stack([z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0], axis=1)
        if not self.revolute.all():
            pr = ~self.revolute
            lin[:, :, pr] = np.swapaxes(Z, 1, 2)[:, :, pr]
        return lin

    def jacobian(self, Q: Array) -> tuple[Array, Array, Array]:
        """Site rotation (B, 3, 3), position (B, 3) and geometric Jacobian (B, 6, nq)."""
        Z, O, R, p = self.frames(Q)
        B = Z.shape[0]
        J = np.zeros((B, 6, self.nq))
        d = p[:, None, :] - O
        z0, z1, z2 = Z[..., 0], Z[..., 1], Z[..., 2]
        d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
        lin = np.stack([z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0], axis=1)  # (B,3,n)
        ang = np.swapaxes(Z, 1, 2)
        if not self.revolute.all():
            pr = ~self.revolute
            lin[:, :, pr] = ang[:, :, pr]
            ang = ang.copy()
            ang[:, :, pr] = 0.0
        J[:, :3, self.qidx] = lin
        J[:, 3:, self.qidx] = ang
        return R, p, J


def serial_chain(model: Model, site: int) -> SerialChain | None:
    """The compiled chain for ``site``, or None when its path has ball / free joints (cached)."""
    cache = model.__dict__.setdefault("_analysis_chains", {})
    if site not in cache:
        cache[site] = _build(model, site)
    return cache[site]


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
        Bm = Bm_all[b]
        if kind == int(JointKind.FIXED):
            cur = cur @ A @ Bm
            continue
        if kind not in (int(JointKind.REVOLUTE), int(JointKind.PRISMATIC)):
            return None
        Cz = np.eye(4)
        Cz[:3, :3] = rotation_aligning_z(model.joint_axis[b])
        consts.append(cur @ A @ Cz)
        cur = Cz.T @ Bm
        qidx.append(int(model.q_start[b]))
        rev.append(kind == int(JointKind.REVOLUTE))
    consts.append(cur @ np.asarray(model.T_body_site[site], dtype=float))
    return SerialChain(
        nq=model.nq,
        site=site,
        qidx=np.array(qidx, dtype=np.int64),
        revolute=np.array(rev, dtype=bool),
        C=np.array(consts),
    )
