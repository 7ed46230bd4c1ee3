"""Batched forward kinematics, geometric Jacobians and the centre of mass of any tree.

The general half of :mod:`ikcore.kinematics` (every joint kind, every site at once); one site on a
serial path of 1-DOF joints has its own compiled kernel, :mod:`ikcore.kinematics.chain`.

Everything here accepts a single configuration ``q`` of shape (nq,) or a batch (B, nq) and
returns arrays with the same leading batch axis (or none), vectorised in numpy — the only Python
loop is over the bodies of the tree, never over the batch.

Forward kinematics composes transforms up the hierarchy, ``T_world_i = T_world_parent(i) ·
T_parent_joint(i) · M_i(q) · T_child_joint(i)⁻¹`` (see :mod:`ikcore.model`).

Internally the chain is composed on *joint frames after motion* ``F_i = T_world_parent(i) ·
T_parent_joint(i) · C_i · M_i(q)`` (``C_i`` turns a revolute/prismatic axis onto +z), so that
``F_{i} = F_{parent} · K_i · M_i(q)`` with a constant ``K_i`` and the joint axis and centre are
just the z column and origin of ``F_i`` — no separate pass for the Jacobian. For revolute and
prismatic joints ``K_i · M_i(q)`` is linear in (1, cos q, sin q) or (1, q), so every local
transform of the tree comes from one matrix product with a precomputed basis.

Jacobians are *geometric* and expressed in the world frame, rows ``[v; ω]``. For a point p on
body b, column k (one q entry) is ``[u_k + w_k × (p − c_k) ; w_k]`` when entry k moves body b and
zero otherwise, with (w = angular axis, u = linear direction, c = centre):

* revolute, axis a through o:   w = a,                     u = 0,         c = o
* prismatic, axis a:             w = 0,                     u = a
* ball, rotation vector r:       w = R_wj · J_l(r) e_k,     u = 0,         c = joint centre
* free, translation entries:     w = 0,                     u = R_wj e_k
* free, rotation entries:        w = R_wj · J_l(r) e_k,     u = 0,         c = moved origin

(``R_wj`` is the joint frame's world rotation before its motion and ``J_l`` the left Jacobian
of SO(3) — the exact derivative of the exponential map, so ball joints are exact away from
r = 0 too; the lecture's small-angle form dp = −[p]·dr is the r = 0 case.) The orientation rows
match the world-frame orientation error of :func:`ikcore.spatial.rotation_error`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cache import derived
from ..model import JointKind, Model
from ..spatial import exp_so3, invert_transform, left_jacobian_so3, log_so3, rotation_aligning_z

# the public names are listed once, in ikcore/kinematics/__init__.py

Array = NDArray[np.float64]


# ------------------------------------------------------------------------------------------------
# The precomputed plan of a model (in the model's derived cache, ikcore.cache)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    parent: tuple[int, ...]
    basis: Array  # (nb, 3, 16): local F_p → F_i = basis[0] + x1·basis[1] + x2·basis[2]
    rev_body: NDArray[np.int64]
    rev_q: NDArray[np.int64]
    pri_body: NDArray[np.int64]
    pri_q: NDArray[np.int64]
    rot_body: NDArray[np.int64]  # ball + free bodies (rotation-vector joints)
    rot_K: Array  # (m, 4, 4) constant K of those bodies
    rot_q: NDArray[np.int64]  # (m, 3) rotation-vector entries
    rot_is_free: NDArray[np.bool_]
    free_slot: NDArray[np.int64]  # positions within rot_* that are free joints
    free_body: NDArray[np.int64]
    free_tq: NDArray[np.int64]  # (f, 3) translation entries
    K: Array  # (nb, 4, 4) parent's F frame → body i's joint frame before its motion
    F_to_body: Array  # (nb, 4, 4) T_world_body = F · F_to_body  (= C⁻¹ · T_child_joint⁻¹)
    F_site: Array  # (ns, 4, 4) T_world_site = F[site_body] · F_site
    com_F: Array  # (nb, 3) body COM in the F frame
    has_rot: bool
    has_linear: bool  # some prismatic or free joint
    all_revolute: bool  # every q entry belongs to a revolute joint
    one_dof_per_body: bool  # q entry k belongs to body k
    site_masks: Array  # (ns, nq) 1.0 where entry k moves site s
    site_full: tuple[bool, ...]  # (ns,) every q entry moves site s


def _plan(model: Model) -> _Plan:
    return derived(model, "kinematics_plan", lambda: _build_plan(model))


def _build_plan(model: Model) -> _Plan:
    nb = model.nb
    kinds = model.joint_kind
    starts = model.q_start
    C = np.broadcast_to(np.eye(4), (nb, 4, 4)).copy()
    for j in range(nb):
        if kinds[j] in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            C[j, :3, :3] = rotation_aligning_z(model.joint_axis[j])
    A = model.T_parent_joint @ C  # joint frame (axis-aligned) in parent body coordinates
    F_to_body = invert_transform(C) @ invert_transform(model.T_child_joint)
    # K_i maps the parent's F frame to body i's joint frame before motion
    K = np.empty((nb, 4, 4))
    for i in range(nb):
        p = model.parent[i]
        K[i] = A[i] if p < 0 else F_to_body[p] @ A[i]
    basis = np.zeros((nb, 3, 4, 4))
    E_const = np.diag([0.0, 0.0, 1.0, 1.0])
    E_cos = np.diag([1.0, 1.0, 0.0, 0.0])
    E_sin = np.zeros((4, 4))
    E_sin[0, 1], E_sin[1, 0] = -1.0, 1.0
    E_slide = np.zeros((4, 4))
    E_slide[2, 3] = 1.0
    for i in range(nb):
        k = kinds[i]
        if k == JointKind.REVOLUTE:
            basis[i, 0], basis[i, 1], basis[i, 2] = K[i] @ E_const, K[i] @ E_cos, K[i] @ E_sin
        elif k == JointKind.PRISMATIC:
            basis[i, 0], basis[i, 1] = K[i], K[i] @ E_slide
        else:
            basis[i, 0] = K[i]  # fixed; ball/free are overwritten per call

    def idx(kind: JointKind) -> NDArray[np.int64]:
        return np.flatnonzero(kinds == kind).astype(np.int64)

    rev, pri, ball, free = (
        idx(k) for k in (JointKind.REVOLUTE, JointKind.PRISMATIC, JointKind.BALL, JointKind.FREE)
    )
    rot_body = np.concatenate([ball, free]).astype(np.int64)
    rot_q = np.concatenate([starts[ball, None] + np.arange(3), starts[free, None] + 3 + np.arange(3)])
    F_site = F_to_body[model.site_body] @ model.T_body_site if model.ns else np.zeros((0, 4, 4))
    com_F = (F_to_body[:, :3, :3] @ model.body_com[:, :, None])[:, :, 0] + F_to_body[:, :3, 3]
    plan = _Plan(
        parent=tuple(int(p) for p in model.parent),
        basis=basis.reshape(nb, 3, 16),
        rev_body=rev,
        rev_q=starts[rev].astype(np.int64),
        pri_body=pri,
        pri_q=starts[pri].astype(np.int64),
        rot_body=rot_body,
        rot_K=K[rot_body],
        rot_q=rot_q.reshape(-1, 3).astype(np.int64),
        rot_is_free=np.concatenate([np.zeros(ball.size, bool), np.ones(free.size, bool)]),
        free_slot=np.arange(ball.size, ball.size + free.size, dtype=np.int64),
        free_body=free,
        free_tq=(starts[free, None] + np.arange(3)).reshape(-1, 3).astype(np.int64),
        K=K,
        F_to_body=F_to_body,
        F_site=F_site,
        com_F=com_F,
        has_rot=bool(rot_body.size),
        has_linear=bool(pri.size or free.size),
        all_revolute=bool(np.all(model.dof_kind == JointKind.REVOLUTE)),
        one_dof_per_body=bool(np.array_equal(model.dof_joint, np.arange(nb))),
        site_masks=model.dof_mask[model.site_body].astype(float),
        site_full=tuple(bool(v) for v in model.dof_mask[model.site_body].all(axis=1)),
    )
    for a in plan.__dict__.values():
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return plan


# ------------------------------------------------------------------------------------------------
# Forward kinematics
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Kinematics:
    """Forward-kinematics state of one model at configuration(s) ``q``.

    ``...`` below is the batch shape: () for a single q of shape (nq,), (B,) for a batch.
    """

    model: Model
    q: Array
    """(..., nq) the configuration(s)."""
    T_world_frame: Array
    """(..., nb, 4, 4) world transform of every joint frame after its motion (axis-aligned:
    revolute / prismatic axes are this frame's +z, its origin is the joint centre)."""

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """() for a single configuration, (B,) for a batch."""
        return self.q.shape[:-1]

    @cached_property
    def T_world_body(self) -> Array:
        """(..., nb, 4, 4) world transform of every body frame."""
        return self.T_world_frame @ _plan(self.model).F_to_body

    @cached_property
    def dof_twists(self) -> tuple[Array, Array | None, Array]:
        """Per q entry: angular axis w, linear direction u (None when the model has no
        prismatic or free joint) and centre c, each (..., nq, 3)."""
        return _dof_twists(self)


def forward_kinematics(model: Model, q: ArrayLike) -> Kinematics:
    """World frames of every joint/body for q of shape (nq,) or (B, nq).

    Raises :class:`ikcore.errors.ShapeError` / :class:`~ikcore.errors.InputError` for a q of the
    wrong shape or with NaN/inf entries.
    """
    arr = model.check_q(q)
    single = arr.ndim == 1
    qT = arr[:, None] if single else arr.T  # (nq, B)
    B = qT.shape[1]
    plan = _plan(model)
    nb = model.nb
    coef = np.zeros((nb, B, 3))
    coef[:, :, 0] = 1.0
    if plan.rev_body.size:
        th = qT[plan.rev_q]
        coef[plan.rev_body, :, 1] = np.cos(th)
        coef[plan.rev_body, :, 2] = np.sin(th)
    if plan.pri_body.size:
        coef[plan.pri_body, :, 1] = qT[plan.pri_q]
    local = (coef @ plan.basis).reshape(nb, B, 4, 4)  # F_parent → F_i for every body
    if plan.has_rot:
        r = qT[plan.rot_q]  # (m, 3, B)
        M = np.broadcast_to(np.eye(4), (len(plan.rot_body), B, 4, 4)).copy()
        M[:, :, :3, :3] = exp_so3(np.moveaxis(r, 1, -1))
        if plan.free_body.size:
            M[plan.free_slot, :, :3, 3] = np.moveaxis(qT[plan.free_tq], 1, -1)
        local[plan.rot_body] = plan.rot_K[:, None] @ M
    F = np.empty((nb, B, 4, 4))
    for i, p in enumerate(plan.parent):
        if p < 0:
            F[i] = local[i]
        else:
            np.matmul(F[p], local[i], out=F[i])
    if single:
        return Kinematics(model, arr, F[:, 0])
    return Kinematics(model, arr, np.moveaxis(F, 0, 1))


def _cross(a: Array, b: Array) -> Array:
    """Cross product on the last axis (fewer numpy calls than np.cross for small arrays)."""
    i1, i2 = [1, 2, 0], [2, 0, 1]
    return a[..., i1] * b[..., i2] - a[..., i2] * b[..., i1]


def _dof_twists(kin: Kinematics) -> tuple[Array, Array | None, Array]:
    model = kin.model
    plan = _plan(model)
    F = kin.T_world_frame
    Z = F[..., :3, 2]  # (..., nb, 3) axes of revolute / prismatic joints
    O = F[..., :3, 3]  # (..., nb, 3) joint centres
    if plan.one_dof_per_body:  # q entry k belongs to body k: no gather needed
        Zd, c = Z, O
    else:
        Zd, c = Z[..., model.dof_joint, :], O[..., model.dof_joint, :]
    w = Zd if plan.all_revolute else Zd * _axial_mask(model, JointKind.REVOLUTE)
    u = Zd * _axial_mask(model, JointKind.PRISMATIC) if plan.has_linear else None
    if plan.has_rot:
        w = w.copy()
        r = kin.q[..., plan.rot_q]  # (..., m, 3)
        R = F[..., plan.rot_body, :3, :3]  # rotation after the motion: R_wj · exp(r)
        # R_wj · J_l(r) = R · exp(−r) · J_l(r) = R · J_l(−r)
        W = np.swapaxes(R @ left_jacobian_so3(-r), -1, -2)  # (..., m, 3 entries, 3 xyz)
        w[..., plan.rot_q, :] = W
        if plan.free_body.size:
            assert u is not None  # has_linear is set for models with a free joint
            Rf = R[..., plan.free_slot, :, :] @ exp_so3(-r[..., plan.free_slot, :])  # R_wj
            u[..., plan.free_tq, :] = np.swapaxes(Rf, -1, -2)
    return w, u, c


def _axial_mask(model: Model, kind: JointKind) -> Array:
    def build() -> Array:
        m = (model.dof_kind == kind).astype(float)[:, None]
        m.flags.writeable = False
        return m

    return derived(model, f"kinematics_mask_{int(kind)}", build)


def site_transforms(model: Model, kin: Kinematics, sites: ArrayLike | None = None) -> Array:
    """World transforms of sites (all, or the given indices): (..., ns, 4, 4)."""
    plan = _plan(model)
    idx = np.arange(model.ns) if sites is None else np.asarray(sites, dtype=np.int64)
    return kin.T_world_frame[..., model.site_body[idx], :, :] @ plan.F_site[idx]


def site_positions(model: Model, kin: Kinematics, sites: ArrayLike | None = None) -> Array:
    """World positions of sites: (..., ns, 3)."""
    plan = _plan(model)
    idx = np.arange(model.ns) if sites is None else np.asarray(sites, dtype=np.int64)
    F = kin.T_world_frame[..., model.site_body[idx], :, :]
    p = plan.F_site[idx, :, 3]  # (m, 4) homogeneous offsets
    return (F[..., :3, :] @ p[:, :, None])[..., 0]


_I1, _I2 = [1, 2, 0], [2, 0, 1]


def _jacobian_at(model: Model, kin: Kinematics, mask: Array | None, p: Array) -> Array:
    """Jacobian rows [v; ω] for points p (..., m, 3) moved by the q entries in ``mask`` (m, nq)
    (None = all entries) → (..., m, 6, nq). Column k: ``[u_k + w_k × (p − c_k); w_k]``."""
    w, u, c = kin.dof_twists
    W = w[..., None, :, :]  # (..., 1, nq, 3)
    d = p[..., :, None, :] - c[..., None, :, :]  # (..., m, nq, 3)
    lin = W[..., _I1] * d[..., _I2] - W[..., _I2] * d[..., _I1]
    if u is not None:
        lin += u[..., None, :, :]
    J = np.empty((*lin.shape[:-2], 6, model.nq))
    J[..., :3, :] = np.swapaxes(lin, -1, -2)
    J[..., 3:, :] = np.swapaxes(W, -1, -2)
    if mask is not None:
        J *= mask[..., None, :]
    return J


def point_jacobian(model: Model, kin: Kinematics, body: int | str, point_world: ArrayLike) -> Array:
    """Geometric Jacobian (..., 6, nq) of a point fixed on ``body``, at world position(s)
    ``point_world`` (..., 3). Rows: linear velocity (3) then angular velocity (3)."""
    b = model.body_index(body)
    p = np.asarray(point_world, dtype=float)
    mask = model.dof_mask[b]
    m = None if mask.all() else mask[None].astype(float)
    return _jacobian_at(model, kin, m, p[..., None, :])[..., 0, :, :]


def site_jacobian(model: Model, kin: Kinematics, site: int | str) -> Array:
    """Geometric Jacobian (..., 6, nq) of one site, rows ``[v; ω]`` in the world frame."""
    s = model.site_index(site)
    return site_jacobians(model, kin, [s])[..., 0, :, :]


def site_jacobians(model: Model, kin: Kinematics, sites: ArrayLike) -> Array:
    """Stacked geometric Jacobians (..., ns_sel, 6, nq) of several sites at once."""
    idx = np.asarray(sites, dtype=np.int64)
    p = site_positions(model, kin, idx)  # (..., m, 3)
    masks = _plan(model).site_masks[idx]
    return _jacobian_at(model, kin, None if masks.all() else masks, p)


def site_pose_jacobian(model: Model, q: ArrayLike, site: int | str) -> tuple[Array, Array]:
    """World pose (4, 4) and geometric Jacobian (6, nq) of one site at ONE configuration.

    The same numbers as ``site_transforms`` + ``site_jacobian`` after ``forward_kinematics``,
    through a lean path for trees whose every joint is revolute (robot arms, planar chains):
    a solver's inner loop calls this once per iteration, so it avoids the batch machinery.
    Other trees take the general path.
    """
    plan = _plan(model)
    s = model.site_index(site)
    arr = np.asarray(q, dtype=float)
    if arr.shape != (model.nq,) or not np.isfinite(arr).all():
        arr = model.check_q(arr)  # raises the typed error with the details
        if arr.ndim != 1:
            from ..errors import ShapeError

            raise ShapeError(f"site_pose_jacobian takes one configuration of shape ({model.nq},)")
    if not (plan.all_revolute and plan.one_dof_per_body):
        kin = forward_kinematics(model, arr)
        return site_transforms(model, kin, [s])[0], site_jacobians(model, kin, [s])[0]
    nb = model.nb
    coef = np.empty((nb, 1, 3))
    coef[:, 0, 0] = 1.0
    np.cos(arr, out=coef[:, 0, 1])
    np.sin(arr, out=coef[:, 0, 2])
    local = (coef @ plan.basis).reshape(nb, 4, 4)
    F = np.empty((nb, 4, 4))
    for i, p in enumerate(plan.parent):
        if p < 0:
            F[i] = local[i]
        else:
            np.matmul(F[p], local[i], out=F[i])
    T = F[model.site_body[s]] @ plan.F_site[s]
    Z = F[:, :3, 2].T  # (3, nq) joint axes
    d = T[:3, 3, None] - F[:, :3, 3].T  # (3, nq) lever arms p − o
    J = np.empty((6, nb))
    np.multiply(Z[1], d[2], out=J[0])
    J[0] -= Z[2] * d[1]
    np.multiply(Z[2], d[0], out=J[1])
    J[1] -= Z[0] * d[2]
    np.multiply(Z[0], d[1], out=J[2])
    J[2] -= Z[1] * d[0]
    J[3:] = Z
    if not plan.site_full[s]:
        J *= plan.site_masks[s]
    return T, J


# ------------------------------------------------------------------------------------------------
# Centre of mass
# ------------------------------------------------------------------------------------------------
def _subtree_bodies(model: Model, root: int | str | None) -> NDArray[np.bool_]:
    if root is None:
        return np.ones(model.nb, dtype=bool)
    r = model.body_index(root)
    return model.ancestors_mask[:, r].copy()


def _body_coms(kin: Kinematics) -> Array:
    plan = _plan(kin.model)
    F = kin.T_world_frame
    return (F[..., :3, :3] @ plan.com_F[:, :, None])[..., 0] + F[..., :3, 3]


def center_of_mass(model: Model, kin: Kinematics, subtree: int | str | None = None) -> Array:
    """Mass-weighted centre of the whole tree (or the subtree rooted at a body): (..., 3).

    A tree with zero total mass has no centre of mass; the mean of the body origins is returned
    instead (documented fallback, never NaN).
    """
    sel = _subtree_bodies(model, subtree)
    m = model.body_mass * sel
    c = _body_coms(kin)  # (..., nb, 3)
    M = m.sum()
    if M <= 0:
        return c[..., sel, :].mean(axis=-2)
    return np.einsum("b,...bi->...i", m, c) / M


def com_jacobian(model: Model, kin: Kinematics, subtree: int | str | None = None) -> Array:
    """Jacobian (..., 3, nq) of the centre of mass: ``J = Σ_b m_b J_v(c_b) / M``.

    Computed per q entry from the mass and first moment of the bodies it moves:
    ``J[:, k] = (M_k u_k + w_k × (S_k − M_k c_k)) / M`` with ``M_k = Σ m_b`` and ``S_k = Σ m_b c_b``
    over the bodies moved by entry k. Zero when the tree has no mass.
    """
    sel = _subtree_bodies(model, subtree)
    m = model.body_mass * sel
    M = m.sum()
    if M <= 0:
        return np.zeros((*kin.batch_shape, 3, model.nq))
    cb = _body_coms(kin)
    mask = model.dof_mask * m[:, None]  # (nb, nq) masses of the bodies each entry moves
    Mk = mask.sum(axis=0)  # (nq,)
    Sk = np.einsum("bk,...bi->...ki", mask, cb)  # (..., nq, 3)
    w, u, c = kin.dof_twists
    J = _cross(w, Sk - Mk[:, None] * c)
    if u is not None:
        J += Mk[:, None] * u
    J /= M
    return np.swapaxes(J, -1, -2)


# ------------------------------------------------------------------------------------------------
# Finite differences (the lecture's "quick and dirty" Jacobian, and the test oracle)
# ------------------------------------------------------------------------------------------------
def fd_site_jacobian(model: Model, q: ArrayLike, site: int | str, eps: float = 1e-6) -> Array:
    """Central finite-difference Jacobian (6, nq) of a site. Linear rows from
    ``(p(q+h) − p(q−h)) / 2h``, angular rows from the world-frame ``log(R(q+h) R(q−h)ᵀ) / 2h``.
    Uses one batched FK of 2·nq configurations."""
    q = model.check_q(q)
    if q.ndim != 1:
        from ..errors import ShapeError

        raise ShapeError(f"fd_site_jacobian takes one configuration of shape ({model.nq},), got {q.shape}")
    s = model.site_index(site)
    n = model.nq
    H = np.eye(n) * eps
    T = site_transforms(model, forward_kinematics(model, np.concatenate([q + H, q - H])), [s])[:, 0]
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


def reach_sphere(model: Model, site: int | str) -> tuple[Array, float]:
    """A ball (centre (3,), radius m) that contains every position the site can reach.

    The centre is the first moving joint on the path world → site (every joint above it is
    fixed, so it never moves); the radius adds up the rigid distances between consecutive joint
    centres along the path, the site's offset and the largest travel of each prismatic joint.
    A free root or an unlimited prismatic joint gives ``inf``. A target farther than the radius
    from the centre is out of reach, whatever the joint limits and the start pose — a cheap,
    certain test that solvers use before calling a stopped solve "unreachable".
    """
    s = model.site_index(site)
    plan = _plan(model)
    path = np.flatnonzero(model.ancestors_mask[int(model.site_body[s])])  # root → site, in order
    moving = [int(b) for b in path if model.q_width[b] > 0]
    if not moving or any(model.joint_kind[b] == JointKind.FREE for b in moving):
        kin = forward_kinematics(model, model.rest)
        p = site_positions(model, kin, [s])[0]
        return p, (0.0 if not moving else float("inf"))
    first = moving[0]
    centre = forward_kinematics(model, model.rest).T_world_frame[first, :3, 3].copy()
    radius = 0.0
    for b in path[path.tolist().index(first) + 1 :]:
        radius += float(np.linalg.norm(plan.K[b, :3, 3]))
    radius += float(np.linalg.norm(plan.F_site[s, :3, 3]))
    for b in moving:
        if model.joint_kind[b] == JointKind.PRISMATIC:
            k = int(model.q_start[b])
            radius += float(max(abs(model.lower[k]), abs(model.upper[k])))
    return centre, radius
