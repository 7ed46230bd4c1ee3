"""A lean, batched forward kinematics + Jacobian for one site on a serial path of 1-DOF joints.

The generic tree code in :mod:`ikcore.kinematics` handles every joint kind; an IK iteration on a
7-DOF arm only needs the world pose of *one* site and its 6×nq Jacobian, and every numpy call costs
about a microsecond, so this module does the same maths in a few dozen calls whatever the chain
length. It is used by the solvers whenever the problem is one site goal whose path from the world
consists of revolute, prismatic and fixed joints only (the Panda, UR5, planar chains); it is tested
against :mod:`ikcore.kinematics`.

Maths. Along the path world → site, with ``A_i`` / ``Bm_i`` the model's axis-aligned joint factors
(``T_parent_child = A_i · M_i(q_i) · Bm_i``) and ``T_bs`` the site placement, the world transform of
joint frame k (before its own motion, axis = its +z) and of the site are the prefix products

    X_0 = A_0,   X_{k+1} = X_k · G_k,   G_k = M_k(q_k) · F_k,
    F_k = Bm_k · A_{k+1} (k < n−1),     F_{n−1} = Bm_{n−1} · T_bs,

and ``X_n`` is the site. Each ``M_k`` is linear in ``(cos q, sin q, q, 1)``: a z-rotation is
``c E1 + s E2 + E3`` and a z-translation ``E3' + d E23``, so all ``G_k`` come from one matmul with
precomputed bases, and the prefix products from ⌈log2(n+1)⌉ batched matmuls (a Hillis–Steele scan).
Jacobian columns (world frame, rows ``[v; ω]``): revolute ``[z_k × (p − o_k); z_k]``, prismatic
``[z_k; 0]``, with ``z_k, o_k`` the axis and origin of joint frame k and p the site position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model import JointKind, Model
from ..spatial import invert_transform, rotation_aligning_z

__all__ = ["ChainKernel", "chain_kernel"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ChainKernel:
    """Precomputed factors for one site of a model (see the module docstring). Immutable."""

    nq: int
    n: int
    """number of bodies on the path world → site (fixed joints included)."""
    basis: Array
    """(n + 1, 4, 16): coefficient bases for ``G`` (row 0 is the constant ``A_0``)."""
    qidx: NDArray[np.int64]
    """(n,) q index of each path joint (0 for fixed joints, masked out)."""
    rev: Array
    """(n,) 1.0 for revolute joints, else 0."""
    pri: Array
    """(n,) 1.0 for prismatic joints, else 0."""
    cols: NDArray[np.int64]
    """(k,) path positions of the moving joints, in path order."""
    qcols: NDArray[np.int64]
    """(k,) their q indices."""
    all_rev: bool
    identity_cols: bool
    """True when ``qcols == arange(nq)`` (the Jacobian needs no scatter)."""

    FT: Array | None = None
    """(n, 4, 4) transposed constant factors ``F_kᵀ`` — the sequential form for large batches."""
    X0: Array | None = None
    """(3, 4) top rows of ``A_0``."""
    kinds: tuple[int, ...] = ()
    """(n,) 1 revolute, 2 prismatic, 0 fixed, per path joint."""
    simple: bool = False
    """every path joint revolute and q entry k belongs to path joint k (the lean path)."""
    coef0: Array | None = None
    """(n + 1, 4) coefficient template: row 0 = (0, 0, 0, 1), others (·, ·, 0, 1)."""

    def evaluate(self, Q: Array) -> tuple[Array, Array]:
        """Site transforms (B, 4, 4) and Jacobians (B, 6, nq) for configurations Q (B, nq).

        Small batches use the log-depth scan of 4×4 products; large ones (B ≥ 32) the
        sequential form, where each joint is one (3B × 4) · (4 × 4k) matrix product (BLAS) and a
        few element-wise operations — numpy's batched 4×4 matmul costs ~90 ns per product, which
        dominates at B = 10,000.
        """
        if Q.shape[0] >= _SEQ_MIN_BATCH and self.FT is not None:
            return self._evaluate_seq(Q)
        if Q.shape[0] == 1:
            # a drag solves from the previous answer, whose FK + Jacobian were the last thing
            # computed: one cached entry (read-only arrays) saves a quarter of a tracking solve
            last = self.__dict__.get("_last")
            key = Q.tobytes()
            if last is not None and last[0] == key:
                return last[1], last[2]
            T, J = self._evaluate_simple(Q) if self.simple else self._evaluate_scan(Q)
            T.flags.writeable = False
            J.flags.writeable = False
            self.__dict__["_last"] = (key, T, J)
            return T, J
        if self.simple:
            return self._evaluate_simple(Q)
        return self._evaluate_scan(Q)

    def _evaluate_scan(self, Q: Array) -> tuple[Array, Array]:
        """The log-depth scan for any path (fixed / prismatic joints, scattered q entries)."""
        B = Q.shape[0]
        n = self.n
        N = n + 1
        coef = np.empty((B, N, 4))
        coef[:, 0, :3] = 0.0
        coef[..., 3] = 1.0
        qp = Q[:, self.qidx]
        if self.all_rev:
            coef[:, 1:, 0] = np.cos(qp)
            coef[:, 1:, 1] = np.sin(qp)
            coef[:, 1:, 2] = 0.0
        else:
            qr = qp * self.rev
            coef[:, 1:, 0] = np.cos(qr)
            coef[:, 1:, 1] = np.sin(qr)
            coef[:, 1:, 2] = qp * self.pri
        X = (coef[:, :, None, :] @ self.basis).reshape(B, N, 4, 4)
        k = 1
        while k < N:
            X[:, k:] = X[:, :-k] @ X[:, k:]
            k *= 2
        T = X[:, n]
        p = T[:, :3, 3]
        Xj = X[:, self.cols]  # (B, k, 4, 4) joint frames of the moving joints
        z = Xj[:, :, :3, 2]
        J = np.zeros((B, 6, self.nq)) if not self.identity_cols else np.empty((B, 6, self.nq))
        if self.all_rev:
            d = p[:, None, :] - Xj[:, :, :3, 3]
            lin = np.empty_like(z)
            z0, z1, z2 = z[..., 0], z[..., 1], z[..., 2]
            d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
            lin[..., 0] = z1 * d2 - z2 * d1
            lin[..., 1] = z2 * d0 - z0 * d2
            lin[..., 2] = z0 * d1 - z1 * d0
            ang = z
        else:
            rv = self.rev[self.cols][None, :, None]
            d = p[:, None, :] - Xj[:, :, :3, 3]
            z0, z1, z2 = z[..., 0], z[..., 1], z[..., 2]
            d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
            cr = np.stack([z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0], axis=-1)
            lin = cr * rv + z * (1.0 - rv)
            ang = z * rv
        if self.identity_cols:
            J[:, :3, :] = np.swapaxes(lin, 1, 2)
            J[:, 3:, :] = np.swapaxes(ang, 1, 2)
        else:
            J[:, :3, self.qcols] = np.swapaxes(lin, 1, 2)
            J[:, 3:, self.qcols] = np.swapaxes(ang, 1, 2)
        return T, J

    def _evaluate_simple(self, Q: Array) -> tuple[Array, Array]:
        """The scan for the common case — every path joint revolute, q entry k = path joint k —
        in about 25 numpy calls."""
        B = Q.shape[0]
        n = self.n
        coef = np.empty((B, n + 1, 4))
        coef[:] = self.coef0
        coef[:, 1:, :2] = np.cos(Q[:, :, None] - _COS_SIN)  # (cos q, sin q)
        X = (coef[:, :, None, :] @ self.basis).reshape(B, n + 1, 4, 4)
        k = 1
        while k <= n:
            X[:, k:] = X[:, :-k] @ X[:, k:]
            k *= 2
        T = X[:, n]
        z = X[:, :n, :3, 2]
        d = T[:, None, :3, 3] - X[:, :n, :3, 3]
        lin = z[..., _I1] * d[..., _I2] - z[..., _I2] * d[..., _I1]
        return T, np.concatenate([lin, z], axis=2).swapaxes(1, 2)

    def _chain_seq(self, Q: Array, keep: bool) -> tuple[Array, Array | None, Array | None]:
        """Sequential chain in a transposed layout: ``XT[j, b, i] = X_b[i, j]`` (4, B, 3), so the
        joint motion mixes contiguous columns and each constant factor is one BLAS product
        ``F_kᵀ (4×4) · XT (4 × 3B)``. Returns the site XT and, if ``keep``, the axes Z and
        origins O of the moving joints, each (3, k, B)."""
        B = Q.shape[0]
        qp = Q[:, self.qidx]
        qr = qp if self.all_rev else qp * self.rev
        cT = np.cos(qr).T.copy()  # (n, B)
        sT = np.sin(qr).T.copy()
        dT = None if self.all_rev else (qp * self.pri).T.copy()
        XT = np.empty((4, B, 3))
        XT[:] = self.X0.T[:, None, :]
        buf = np.empty((4, B, 3))
        Z = O = None
        if keep:
            Z = np.empty((3, self.cols.size, B))
            O = np.empty((3, self.cols.size, B))
        col = 0
        FT = self.FT
        kinds = self.kinds
        for k in range(self.n):
            kind = kinds[k]
            if keep and kind:
                Z[:, col] = XT[2].T  # type: ignore[index]
                O[:, col] = XT[3].T  # type: ignore[index]
                col += 1
            if kind == 1:  # revolute: X · Rz(q) mixes columns 0 and 1
                c = cT[k][:, None]
                s = sT[k][:, None]
                np.multiply(XT[0], c, out=buf[0])
                buf[0] += XT[1] * s
                np.multiply(XT[1], c, out=buf[1])
                buf[1] -= XT[0] * s
                buf[2:] = XT[2:]
                src = buf
            elif kind == 2:  # prismatic: X · Tz(d) moves the origin along column 2
                buf[:] = XT
                buf[3] += XT[2] * dT[k][:, None]  # type: ignore[index]
                src = buf
            else:
                src = XT
            out = np.matmul(FT[k], src.reshape(4, B * 3)).reshape(4, B, 3)
            if src is buf:
                buf = XT
            XT = out
        return XT, Z, O

    def _site_T(self, XT: Array) -> Array:
        B = XT.shape[1]
        T = np.empty((B, 4, 4))
        T[:, :3, :] = XT.transpose(1, 2, 0)
        T[:, 3] = (0.0, 0.0, 0.0, 1.0)
        return T

    def _evaluate_seq(self, Q: Array) -> tuple[Array, Array]:
        B = Q.shape[0]
        XT, Z, O = self._chain_seq(Q, True)
        assert Z is not None and O is not None
        T = self._site_T(XT)
        p = XT[3].T  # (3, B)
        d = p[:, None, :] - O  # (3, k, B)
        z0, z1, z2 = Z[0], Z[1], Z[2]
        d0, d1, d2 = d[0], d[1], d[2]
        Jt = np.zeros((6, self.nq, B)) if not self.identity_cols else np.empty((6, self.nq, B))
        cols = slice(None) if self.identity_cols else self.qcols
        if self.all_rev:
            Jt[0, cols] = z1 * d2 - z2 * d1
            Jt[1, cols] = z2 * d0 - z0 * d2
            Jt[2, cols] = z0 * d1 - z1 * d0
            Jt[3:, cols] = Z
        else:
            rv = self.rev[self.cols][:, None]
            pv = 1.0 - rv
            Jt[0, cols] = (z1 * d2 - z2 * d1) * rv + z0 * pv
            Jt[1, cols] = (z2 * d0 - z0 * d2) * rv + z1 * pv
            Jt[2, cols] = (z0 * d1 - z1 * d0) * rv + z2 * pv
            Jt[3:, cols] = Z * rv
        return T, np.ascontiguousarray(Jt.transpose(2, 0, 1))

    def transforms(self, Q: Array) -> Array:
        """Site transforms only (B, 4, 4) — for line searches and finite differences."""
        B = Q.shape[0]
        if B >= _SEQ_MIN_BATCH and self.FT is not None:
            return self._site_T(self._chain_seq(Q, False)[0])
        N = self.n + 1
        coef = np.empty((B, N, 4))
        coef[:, 0, :3] = 0.0
        coef[..., 3] = 1.0
        qp = Q[:, self.qidx]
        qr = qp * self.rev
        coef[:, 1:, 0] = np.cos(qr)
        coef[:, 1:, 1] = np.sin(qr)
        coef[:, 1:, 2] = qp * self.pri
        X = (coef[:, :, None, :] @ self.basis).reshape(B, N, 4, 4)
        # only the last product is needed: a sequential reduction in log steps
        while X.shape[1] > 1:
            m = X.shape[1]
            if m % 2:
                last = X[:, -1:]
                X = np.concatenate([X[:, :-1:2] @ X[:, 1:-1:2], last], axis=1)
            else:
                X = X[:, 0::2] @ X[:, 1::2]
        return X[:, 0]


_SEQ_MIN_BATCH = 32
_COS_SIN = np.array([0.0, np.pi / 2])  # cos(q − π/2) = sin q
_I1, _I2 = [1, 2, 0], [2, 0, 1]

_E = np.zeros((4, 4, 4))
_E[0, 0, 0] = _E[0, 1, 1] = 1.0  # cos part of Rz
_E[1, 0, 1], _E[1, 1, 0] = -1.0, 1.0  # sin part of Rz
_E[2, 2, 3] = 1.0  # translation along z
_E[3, 2, 2] = _E[3, 3, 3] = 1.0  # constant part


def chain_kernel(model: Model, site: int) -> ChainKernel | None:
    """The kernel for ``site`` of ``model``, or None when its path has ball / free joints.

    Cached on the model (which is immutable).
    """
    cache = model.__dict__.setdefault("_solver_chain_kernels", {})
    if site in cache:
        return cache[site]
    kernel = _build(model, site)
    cache[site] = kernel
    return kernel


def _factors(model: Model) -> tuple[Array, Array]:
    """``A, Bm`` with ``T_parent_child = A · M(q) · Bm`` and every 1-DOF joint axis along +z."""
    A = np.array(model.T_parent_joint, dtype=float)
    Bm = invert_transform(np.asarray(model.T_child_joint, dtype=float))
    for j in range(model.nb):
        if int(model.joint_kind[j]) in (int(JointKind.REVOLUTE), int(JointKind.PRISMATIC)):
            C = np.eye(4)
            C[:3, :3] = rotation_aligning_z(model.joint_axis[j])
            A[j] = A[j] @ C
            Bm[j] = C.T @ Bm[j]
    return A, Bm


def _build(model: Model, site: int) -> ChainKernel | None:
    body = int(model.site_body[site])
    path = []
    b = body
    while b >= 0:
        path.append(b)
        b = int(model.parent[b])
    path.reverse()
    kinds = [int(model.joint_kind[b]) for b in path]
    ok = {int(JointKind.REVOLUTE), int(JointKind.PRISMATIC), int(JointKind.FIXED)}
    if any(k not in ok for k in kinds) or model.nq == 0:
        return None
    A, Bm = _factors(model)
    n = len(path)
    basis = np.zeros((n + 1, 4, 4, 4))
    basis[0, 3] = A[path[0]]
    for k, b in enumerate(path):
        F = Bm[b] @ (A[path[k + 1]] if k + 1 < n else model.T_body_site[site])
        for c in range(4):
            basis[k + 1, c] = _E[c] @ F
    rev = np.array([1.0 if k == int(JointKind.REVOLUTE) else 0.0 for k in kinds])
    pri = np.array([1.0 if k == int(JointKind.PRISMATIC) else 0.0 for k in kinds])
    qidx = np.array(
        [int(model.q_start[b]) if kinds[i] != int(JointKind.FIXED) else 0 for i, b in enumerate(path)],
        dtype=np.int64,
    )
    cols = np.array([i for i, k in enumerate(kinds) if k != int(JointKind.FIXED)], dtype=np.int64)
    qcols = qidx[cols]
    FT = np.array(
        [(Bm[b] @ (A[path[k + 1]] if k + 1 < n else model.T_body_site[site])).T for k, b in enumerate(path)]
    )
    code = {int(JointKind.REVOLUTE): 1, int(JointKind.PRISMATIC): 2}
    all_rev = bool(np.all(rev == 1.0))
    coef0 = np.zeros((n + 1, 4))
    coef0[:, 3] = 1.0
    return ChainKernel(
        simple=all_rev and n == model.nq and bool(np.array_equal(qidx, np.arange(n))),
        coef0=coef0,
        FT=FT,
        X0=np.ascontiguousarray(A[path[0]][:3]),
        kinds=tuple(code.get(k, 0) for k in kinds),
        nq=model.nq,
        n=n,
        basis=basis.reshape(n + 1, 4, 16),
        qidx=qidx,
        rev=rev,
        pri=pri,
        cols=cols,
        qcols=qcols,
        all_rev=bool(np.all(rev == 1.0)),
        identity_cols=bool(qcols.size == model.nq and np.array_equal(qcols, np.arange(model.nq))),
    )
