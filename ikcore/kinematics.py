"""Batched forward kinematics, geometric Jacobians and the centre of mass.

Everything here accepts a single configuration ``q`` of shape (nq,) or a batch (B, nq) and
returns arrays with the same leading batch axis (or none), vectorised in numpy — the only Python
loop is over the bodies of the tree, never over the batch.

Forward kinematics composes transforms up the hierarchy, ``T_world_i = T_world_parent(i) ·
T_parent_joint(i) · M_i(q) · T_child_joint(i)⁻¹`` (see :mod:`ikcore.model`).

Jacobians are *geometric* and expressed in the world frame, rows ``[v; ω]``: for a point p on
body b, column k (one q entry) is ``[v0_k + w_k × p ; w_k]`` when entry k moves body b and zero
otherwise, where ``(w_k, v0_k)`` is the entry's world twist (angular part, and the velocity of the
point at the world origin):

* revolute, axis a through o:   w = a,                       v0 = o × a
* prismatic, axis a:             w = 0,                       v0 = a
* ball, rotation vector r:       w = R_wj · J_l(r) e_k,       v0 = o × w
* free, translation entries:     w = 0,                       v0 = R_wj e_k
* free, rotation entries:        w = R_wj · J_l(r) e_k,       v0 = c × w  (c = moved origin)

(``R_wj`` is the joint frame's world rotation, ``J_l`` the left Jacobian of SO(3) — the exact
derivative of the exponential map, so ball joints are exact away from r = 0 too. The lecture's
small-angle form dp = −[p]·dr is the r = 0 case.) The orientation rows match the world-frame
orientation error of :func:`ikcore.spatial.rotation_error`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import JointKind, Model
from .spatial import exp_so3, left_jacobian_so3, log_so3

__all__ = [
    "Kinematics",
    "center_of_mass",
    "com_jacobian",
    "fd_com_jacobian",
    "fd_site_jacobian",
    "forward_kinematics",
    "point_jacobian",
    "site_jacobian",
    "site_jacobians",
    "site_positions",
    "site_transforms",
]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Kinematics:
    """Forward-kinematics state of one model at configuration(s) ``q``.

    ``...`` below is the batch shape: () for a single q of shape (nq,), (B,) for a batch.
    """

    model: Model
    q: Array
    """(..., nq) the configuration(s)."""
    T_world_body: Array
    """(..., nb, 4, 4) world transform of every body frame."""
    T_world_joint: Array
    """(..., nb, 4, 4) world transform of every joint frame before its own motion (axis-aligned:
    revolute / prismatic axes are this frame's +z)."""

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """() for a single configuration, (B,) for a batch."""
        return self.q.shape[:-1]

    @cached_property
    def dof_twists(self) -> tuple[Array, Array]:
        """World twists ``(w, v0)`` of every q entry, each of shape (..., nq, 3)."""
        return _dof_twists(self)


def _as_batch(model: Model, q: ArrayLike) -> tuple[Array, bool]:
    arr = model.check_q(q)
    if arr.ndim == 1:
        return arr[None, :], True
    return arr, False


def forward_kinematics(model: Model, q: ArrayLike) -> Kinematics:
    """World transforms of every body for q of shape (nq,) or (B, nq).

    Raises :class:`ikcore.errors.ShapeError` / :class:`~ikcore.errors.InputError` for a q of the
    wrong shape or with NaN/inf entries.
    """
    qb, single = _as_batch(model, q)
    B = qb.shape[0]
    nb = model.nb
    A, Bm = model._fk_factors
    groups = _groups(model)
    M = np.broadcast_to(np.eye(4), (B, nb, 4, 4)).copy()
    if groups.rev_body.size:
        th = qb[:, groups.rev_q]
        c, s = np.cos(th), np.sin(th)
        rb = groups.rev_body
        M[:, rb, 0, 0] = c
        M[:, rb, 0, 1] = -s
        M[:, rb, 1, 0] = s
        M[:, rb, 1, 1] = c
    if groups.pri_body.size:
        M[:, groups.pri_body, 2, 3] = qb[:, groups.pri_q]
    if groups.ball_body.size:
        r = qb[:, groups.ball_q].reshape(B, -1, 3)
        M[:, groups.ball_body, :3, :3] = exp_so3(r)
    if groups.free_body.size:
        t = qb[:, groups.free_q].reshape(B, -1, 6)
        M[:, groups.free_body, :3, 3:4] = t[..., :3, None]
        M[:, groups.free_body, :3, :3] = exp_so3(t[..., 3:])
    local = A @ M @ Bm  # (B, nb, 4, 4) parent → child
    T = np.empty((B, nb, 4, 4))
    parent = groups.parent_list
    for i in range(nb):
        p = parent[i]
        T[:, i] = local[:, i] if p < 0 else T[:, p] @ local[:, i]
    # joint frames: parent body (or world) composed with the (axis-aligned) inboard placement
    if groups.all_roots:
        Tj = np.broadcast_to(A, (B, nb, 4, 4))
    else:
        Tp = T[:, groups.parent_clamped]
        Tp[:, groups.root_bodies] = np.eye(4)
        Tj = Tp @ A
    if single:
        return Kinematics(model, qb[0], T[0], Tj[0])
    return Kinematics(model, qb, T, Tj)


@dataclass(frozen=True)
class _Groups:
    rev_body: NDArray[np.int64]
    rev_q: NDArray[np.int64]
    pri_body: NDArray[np.int64]
    pri_q: NDArray[np.int64]
    ball_body: NDArray[np.int64]
    ball_q: NDArray[np.int64]
    free_body: NDArray[np.int64]
    free_q: NDArray[np.int64]
    parent_list: tuple[int, ...]
    parent_clamped: NDArray[np.int64]
    root_bodies: NDArray[np.int64]
    all_roots: bool
    # per-dof twist recipe
    axial_dofs: NDArray[np.int64]  # revolute entries
    axial_body: NDArray[np.int64]
    slide_dofs: NDArray[np.int64]  # prismatic entries
    slide_body: NDArray[np.int64]
    rot3_dofs: NDArray[np.int64]  # ball + free rotation entries, (m, 3)
    rot3_body: NDArray[np.int64]  # (m,)
    rot3_is_free: NDArray[np.bool_]
    trans3_dofs: NDArray[np.int64]  # free translation entries, (f, 3)
    trans3_body: NDArray[np.int64]


def _groups(model: Model) -> _Groups:
    """Index arrays that let FK treat every joint of a kind with one numpy call (cached)."""
    hit = model.__dict__.get("_kin_groups")
    if hit is not None:
        return hit
    kinds = model.joint_kind
    starts = model.q_start

    def idx(kind: JointKind) -> NDArray[np.int64]:
        return np.flatnonzero(kinds == kind).astype(np.int64)

    rev, pri, ball, free = (
        idx(k) for k in (JointKind.REVOLUTE, JointKind.PRISMATIC, JointKind.BALL, JointKind.FREE)
    )
    ball_q = (starts[ball, None] + np.arange(3)).reshape(-1)
    free_q = (starts[free, None] + np.arange(6)).reshape(-1)
    rot3_body = np.concatenate([ball, free]).astype(np.int64)
    rot3_dofs = (
        np.concatenate([starts[ball, None] + np.arange(3), starts[free, None] + 3 + np.arange(3)])
        .reshape(-1, 3)
        .astype(np.int64)
    )
    parent = model.parent
    g = _Groups(
        rev_body=rev,
        rev_q=starts[rev].astype(np.int64),
        pri_body=pri,
        pri_q=starts[pri].astype(np.int64),
        ball_body=ball,
        ball_q=ball_q.astype(np.int64),
        free_body=free,
        free_q=free_q.astype(np.int64),
        parent_list=tuple(int(p) for p in parent),
        parent_clamped=np.maximum(parent, 0).astype(np.int64),
        root_bodies=np.flatnonzero(parent < 0).astype(np.int64),
        all_roots=bool(np.all(parent < 0)),
        axial_dofs=starts[rev].astype(np.int64),
        axial_body=rev,
        slide_dofs=starts[pri].astype(np.int64),
        slide_body=pri,
        rot3_dofs=rot3_dofs,
        rot3_body=rot3_body,
        rot3_is_free=np.concatenate([np.zeros(ball.size, bool), np.ones(free.size, bool)]),
        trans3_dofs=(starts[free, None] + np.arange(3)).reshape(-1, 3).astype(np.int64),
        trans3_body=free,
    )
    model.__dict__["_kin_groups"] = g  # cached beside the model's own cached properties
    return g


def _cross(a: Array, b: Array) -> Array:
    """Cross product on the last axis (faster than np.cross for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _dof_twists(kin: Kinematics) -> tuple[Array, Array]:
    model = kin.model
    g = _groups(model)
    Tj = kin.T_world_joint
    batch = kin.batch_shape
    w = np.zeros((*batch, model.nq, 3))
    v0 = np.zeros((*batch, model.nq, 3))
    # (take columns with basic indexing first: mixing an index array and a slice would move axes)
    Z = Tj[..., :3, 2]  # (..., nb, 3) joint axes (+z of the aligned joint frames)
    O = Tj[..., :3, 3]  # (..., nb, 3) joint origins
    if g.axial_dofs.size:
        a = Z[..., g.axial_body, :]
        o = O[..., g.axial_body, :]
        w[..., g.axial_dofs, :] = a
        v0[..., g.axial_dofs, :] = _cross(o, a)
    if g.slide_dofs.size:
        v0[..., g.slide_dofs, :] = Z[..., g.slide_body, :]
    if g.rot3_body.size:
        r = kin.q[..., g.rot3_dofs]  # (..., m, 3)
        Rwj = Tj[..., g.rot3_body, :3, :3]
        W = Rwj @ left_jacobian_so3(r)  # (..., m, 3, 3) columns are the entries' axes
        centre = O[..., g.rot3_body, :]
        if g.rot3_is_free.any():
            # a free joint rotates about its translated origin c = o + R_wj t
            fidx = np.flatnonzero(g.rot3_is_free)
            t = kin.q[..., g.trans3_dofs]
            centre = centre.copy()
            centre[..., fidx, :] += (Rwj[..., fidx, :, :] @ t[..., None])[..., 0]
        Wc = np.swapaxes(W, -1, -2)  # (..., m, 3 entries, 3 xyz)
        w[..., g.rot3_dofs, :] = Wc
        v0[..., g.rot3_dofs, :] = _cross(centre[..., None, :], Wc)
    if g.trans3_dofs.size:
        Rf = Tj[..., g.trans3_body, :3, :3]
        v0[..., g.trans3_dofs, :] = np.swapaxes(Rf, -1, -2)
    return w, v0


def site_transforms(model: Model, kin: Kinematics, sites: ArrayLike | None = None) -> Array:
    """World transforms of sites (all, or the given indices): (..., ns, 4, 4)."""
    idx = np.arange(model.ns) if sites is None else np.asarray(sites, dtype=np.int64)
    return kin.T_world_body[..., model.site_body[idx], :, :] @ model.T_body_site[idx]


def site_positions(model: Model, kin: Kinematics, sites: ArrayLike | None = None) -> Array:
    """World positions of sites: (..., ns, 3)."""
    idx = np.arange(model.ns) if sites is None else np.asarray(sites, dtype=np.int64)
    T = kin.T_world_body[..., model.site_body[idx], :, :]
    p = model.T_body_site[idx, :3, 3]
    return (T[..., :3, :3] @ p[..., None])[..., 0] + T[..., :3, 3]


def point_jacobian(model: Model, kin: Kinematics, body: int | str, point_world: ArrayLike) -> Array:
    """Geometric Jacobian (..., 6, nq) of a point fixed on ``body``, at world position(s)
    ``point_world`` (..., 3). Rows: linear velocity (3) then angular velocity (3)."""
    b = model.body_index(body)
    w, v0 = kin.dof_twists
    p = np.asarray(point_world, dtype=float)
    mask = model.dof_mask[b]
    lin = (v0 + _cross(w, p[..., None, :])) * mask[:, None]
    ang = w * mask[:, None]
    return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], axis=-2)


def site_jacobian(model: Model, kin: Kinematics, site: int | str) -> Array:
    """Geometric Jacobian (..., 6, nq) of one site, rows ``[v; ω]`` in the world frame."""
    s = model.site_index(site)
    p = site_positions(model, kin, [s])[..., 0, :]
    return point_jacobian(model, kin, int(model.site_body[s]), p)


def site_jacobians(model: Model, kin: Kinematics, sites: ArrayLike) -> Array:
    """Stacked geometric Jacobians (..., ns_sel, 6, nq) of several sites at once."""
    idx = np.asarray(sites, dtype=np.int64)
    w, v0 = kin.dof_twists
    p = site_positions(model, kin, idx)  # (..., m, 3)
    mask = model.dof_mask[model.site_body[idx]]  # (m, nq)
    lin = (v0[..., None, :, :] + _cross(w[..., None, :, :], p[..., :, None, :])) * mask[..., None]
    ang = w[..., None, :, :] * mask[..., None]
    return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], axis=-2)


def _subtree_bodies(model: Model, root: int | str | None) -> NDArray[np.bool_]:
    if root is None:
        return np.ones(model.nb, dtype=bool)
    r = model.body_index(root)
    return model.ancestors_mask[:, r].copy()


def center_of_mass(model: Model, kin: Kinematics, subtree: int | str | None = None) -> Array:
    """Mass-weighted centre of the whole tree (or the subtree rooted at a body): (..., 3).

    A tree with zero total mass has no centre of mass; the mean of the body origins is returned
    instead (documented fallback, never NaN).
    """
    sel = _subtree_bodies(model, subtree)
    m = model.body_mass * sel
    T = kin.T_world_body
    c = (T[..., :3, :3] @ model.body_com[..., None])[..., 0] + T[..., :3, 3]  # (..., nb, 3)
    M = m.sum()
    if M <= 0:
        return c[..., sel, :].mean(axis=-2)
    return np.einsum("b,...bi->...i", m, c) / M


def com_jacobian(model: Model, kin: Kinematics, subtree: int | str | None = None) -> Array:
    """Jacobian (..., 3, nq) of the centre of mass: ``J = Σ_b m_b J_v(c_b) / M``.

    Computed per q entry from the mass and first moment of the bodies it moves:
    ``J[:, k] = (M_k v0_k + w_k × S_k) / M`` with ``M_k = Σ m_b`` and ``S_k = Σ m_b c_b`` over the
    bodies moved by entry k. Zero when the tree has no mass.
    """
    sel = _subtree_bodies(model, subtree)
    m = model.body_mass * sel
    M = m.sum()
    batch = kin.batch_shape
    if M <= 0:
        return np.zeros((*batch, 3, model.nq))
    T = kin.T_world_body
    c = (T[..., :3, :3] @ model.body_com[..., None])[..., 0] + T[..., :3, 3]
    mask = model.dof_mask * m[:, None]  # (nb, nq) masses of bodies each entry moves
    Mk = mask.sum(axis=0)  # (nq,)
    Sk = np.einsum("bk,...bi->...ki", mask, c)  # (..., nq, 3)
    w, v0 = kin.dof_twists
    J = (Mk[:, None] * v0 + _cross(w, Sk)) / M
    return np.swapaxes(J, -1, -2)


def fd_site_jacobian(model: Model, q: ArrayLike, site: int | str, eps: float = 1e-6) -> Array:
    """Central finite-difference Jacobian (6, nq) of a site — the lecture's "quick and dirty"
    alternative and the test oracle. Linear rows from ``(p(q+h) − p(q−h)) / 2h``, angular rows
    from the world-frame ``log(R(q+h) R(q−h)ᵀ) / 2h``. Uses one batched FK of 2·nq configs."""
    q = model.check_q(q)
    if q.ndim != 1:
        raise ValueError("fd_site_jacobian takes a single configuration of shape (nq,)")
    s = model.site_index(site)
    n = model.nq
    H = np.eye(n) * eps
    Q = np.concatenate([q + H, q - H])
    T = site_transforms(model, forward_kinematics(model, Q), [s])[:, 0]
    Tp, Tm = T[:n], T[n:]
    lin = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * eps)
    ang = log_so3(Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], -1, -2)) / (2 * eps)
    return np.concatenate([lin.T, ang.T], axis=0)


def fd_com_jacobian(model: Model, q: ArrayLike, eps: float = 1e-6, subtree: int | str | None = None) -> Array:
    """Central finite-difference Jacobian (3, nq) of the centre of mass."""
    q = model.check_q(q)
    n = model.nq
    H = np.eye(n) * eps
    c = center_of_mass(model, forward_kinematics(model, np.concatenate([q + H, q - H])), subtree)
    return ((c[:n] - c[n:]) / (2 * eps)).T
