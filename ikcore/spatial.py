"""Rotations, rigid transforms, exponential / log maps and pose errors — one convention.

Conventions (used everywhere in ikcore):

* World frame is right-handed and **Z-up**. Lengths in metres (or any consistent unit), angles in
  radians.
* A rigid transform is a 4×4 homogeneous matrix ``T_a_b`` that maps coordinates in frame *b* to
  frame *a*: ``x_a = T_a_b @ x_b``. Transforms compose left to right along the hierarchy:
  ``T_world_c = T_world_b @ T_b_c``.
* A rotation vector ``r`` (shape (3,)) encodes the rotation by angle ``|r|`` about ``r/|r|``;
  ``exp_so3(r) = I + sinθ/θ [r] + (1 − cosθ)/θ² [r]²`` (Rodrigues).
* Orientation error between a target and a current rotation is the *world-frame* rotation vector
  ``log(R_target @ R_current.T)``: rotating the current frame by it about the world axes gives
  the target. It is what a world-frame angular velocity integrates to, so it pairs with the
  angular rows of the geometric Jacobian.
* Pose error is the 6-vector ``[p_target − p_current, log(R_target R_currentᵀ)]`` — linear first,
  angular second, matching the Jacobian's row order ``[v; ω]``.

All functions accept leading batch dimensions (``...``) and never modify their inputs.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "exp_so3",
    "invert_transform",
    "left_jacobian_so3",
    "log_so3",
    "log_so3_floats",
    "make_transform",
    "matrix_to_rpy",
    "pose_error",
    "rodrigues_floats",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_aligning_z",
    "rotation_error",
    "rpy_to_matrix",
    "skew",
    "wrap_rotation_vector",
]

Array = NDArray[np.float64]

_SMALL = 1e-6


def skew(v: ArrayLike) -> Array:
    """Cross-product matrix ``[v]`` with ``[v] @ x == cross(v, x)``. ``(..., 3) -> (..., 3, 3)``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def _rodrigues_coefficients(theta: Array) -> tuple[Array, Array, Array]:
    """``a = sinθ/θ``, ``b = (1−cosθ)/θ²``, ``c = (θ − sinθ)/θ³`` with series near θ = 0."""
    small = theta < _SMALL
    t = np.where(small, 1.0, theta)
    t2 = t * t
    th2 = theta * theta
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(t)) / t2)
    c = np.where(small, 1.0 / 6.0 - th2 / 120.0, (t - np.sin(t)) / (t2 * t))
    return a, b, c


def exp_so3(r: ArrayLike) -> Array:
    """Rotation matrix of rotation vector(s) ``r``: ``(..., 3) -> (..., 3, 3)`` (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    theta = np.sqrt(np.sum(r * r, axis=-1))
    a, b, _ = _rodrigues_coefficients(theta)
    K = skew(r)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def left_jacobian_so3(r: ArrayLike) -> Array:
    """Left Jacobian ``J_l(r)`` of SO(3): ``d/dt exp([r]) = [J_l(r) ṙ]× exp([r])``.

    ``J_l(r) = I + (1 − cosθ)/θ² [r] + (θ − sinθ)/θ³ [r]²``; shape ``(..., 3) -> (..., 3, 3)``.
    It maps the rate of a rotation vector to the angular velocity it produces, expressed in the
    frame the rotation is applied in. At r = 0 it is the identity (the small-angle form).
    """
    r = np.asarray(r, dtype=float)
    theta = np.sqrt(np.sum(r * r, axis=-1))
    _, b, c = _rodrigues_coefficients(theta)
    K = skew(r)
    return np.eye(3) + b[..., None, None] * K + c[..., None, None] * (K @ K)


#: Within this angle of π the log reads its axis from the symmetric part (``sin θ`` ≈ 0 there).
_NEAR_PI = math.pi - 1e-3
#: Up to this many rotations the log runs in Python floats (cheaper than a dozen numpy calls).
_FEW = 6


def log_so3(R: ArrayLike) -> Array:
    """Rotation vector of rotation matrix(es): ``(..., 3, 3) -> (..., 3)``, angle in [0, π].

    ``θ = acos((tr R − 1)/2)``, ``r = θ / (2 sin θ) · vee(R − Rᵀ)`` with ``sin θ = √(1 − cos²θ)``;
    near θ = 0 the series ``½ + θ²/12`` for the factor, and within 1e-3 rad of π the axis from the
    symmetric part ``(R + Rᵀ)/2 = cos θ I + (1 − cos θ) n nᵀ`` (largest diagonal entry), its sign
    following the antisymmetric part. The one SO(3) log of ikcore: up to ``_FEW`` rotations run
    through :func:`log_so3_floats` (the same formulas in Python floats), more as numpy arrays.
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    if Rf.shape[0] <= _FEW:
        return np.array([log_so3_floats(*r) for r in Rf.reshape(-1, 9).tolist()]).reshape(*shape, 3)
    tr = Rf[:, 0, 0] + Rf[:, 1, 1] + Rf[:, 2, 2]
    c = np.clip((tr - 1.0) * 0.5, -1.0, 1.0)
    th = np.arccos(c)
    v = np.empty((Rf.shape[0], 3))
    v[:, 0] = Rf[:, 2, 1] - Rf[:, 1, 2]
    v[:, 1] = Rf[:, 0, 2] - Rf[:, 2, 0]
    v[:, 2] = Rf[:, 1, 0] - Rf[:, 0, 1]
    sn = np.sqrt(np.maximum(1.0 - c * c, 1e-300))
    out = v * np.where(th < 1e-4, 0.5 + th * th / 12.0, th / (2.0 * sn))[:, None]
    near = th > _NEAR_PI
    if near.any():
        out[near] = _log_near_pi(Rf[near], c[near], th[near], v[near])
    return out.reshape(*shape, 3)


def log_so3_floats(
    a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float, i: float
) -> tuple[float, float, float]:
    """:func:`log_so3` of ONE rotation given row by row as floats → its rotation vector as three
    floats: the same formulas in scalars, for the solvers' per-iteration loops — and the very
    function the compiled kernels call (:mod:`ikcore.compiled._tree` compiles it), so the log
    is written once. Near π the axis comes from the symmetric part as in :func:`_log_near_pi`:
    ``n nᵀ = (S − cos θ I) / (1 − cos θ)``, its largest diagonal entry's column, the sign of n
    following the antisymmetric part."""
    cs = (a + e + i - 1.0) * 0.5
    cs = 1.0 if cs > 1.0 else (-1.0 if cs < -1.0 else cs)
    th = math.acos(cs)
    if th > _NEAR_PI:
        den = max(1.0 - cs, 1e-12)
        n00 = (a - cs) / den
        n11 = (e - cs) / den
        n22 = (i - cs) / den
        s01 = 0.5 * (b + d) / den
        s02 = 0.5 * (c + g) / den
        s12 = 0.5 * (f + h) / den
        if n00 >= n11 and n00 >= n22:  # (the first of equal entries, as argmax)
            k0, k1, k2, dk = n00, s01, s02, n00
        elif n11 >= n22:
            k0, k1, k2, dk = s01, n11, s12, n11
        else:
            k0, k1, k2, dk = s02, s12, n22, n22
        nrm = math.sqrt(max(dk, 1e-300))
        k0, k1, k2 = k0 / nrm, k1 / nrm, k2 / nrm
        sign = -1.0 if k0 * (h - f) + k1 * (c - g) + k2 * (d - b) < 0.0 else 1.0
        return sign * th * k0, sign * th * k1, sign * th * k2
    if th < 1e-4:
        sc = 0.5 + th * th / 12.0
    else:
        sc = th / (2.0 * math.sqrt(max(1.0 - cs * cs, 1e-300)))
    return (h - f) * sc, (c - g) * sc, (d - b) * sc


def rodrigues_floats(x: float, y: float, z: float) -> tuple[float, float, float]:
    """:func:`_rodrigues_coefficients` of ONE rotation vector (x, y, z) as floats: ``(sin θ / θ,
    (1 − cos θ) / θ², (θ − sin θ) / θ³)`` with the same series below ``_SMALL`` — the function
    the compiled kernels call for their exp and J_l (:mod:`ikcore.compiled._tree`)."""
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < _SMALL:
        return 1.0 - th2 / 6.0, 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    s = math.sin(th)
    return s / th, (1.0 - math.cos(th)) / (th * th), (th - s) / (th * th * th)


def _log_near_pi(R: Array, cos_t: Array, theta: Array, vee: Array) -> Array:
    """The log of rotations (k, 3, 3) within 1e-3 rad of π: the axis n from
    ``n nᵀ = (S − cos θ I) / (1 − cos θ)``, S the symmetric part; the sign of n is undetermined at
    exactly π, near it n follows the antisymmetric part ``vee``."""
    S = 0.5 * (R + np.swapaxes(R, -1, -2))
    nnT = (S - cos_t[:, None, None] * np.eye(3)) / np.maximum(1.0 - cos_t, 1e-12)[:, None, None]
    diag = np.stack([nnT[:, 0, 0], nnT[:, 1, 1], nnT[:, 2, 2]], axis=-1)
    k = np.argmax(diag, axis=-1)
    col = np.take_along_axis(nnT, k[:, None, None], axis=-1)[:, :, 0]
    n = col / np.sqrt(np.maximum(np.take_along_axis(diag, k[:, None], axis=-1), 1e-300))
    sign = np.where(np.sum(n * vee, axis=-1) < 0.0, -1.0, 1.0)
    return (sign * theta)[:, None] * n


def wrap_rotation_vector(r: ArrayLike) -> Array:
    """Equivalent rotation vector with angle in [0, π] (same rotation, shortest form)."""
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    needs = theta > np.pi
    if not np.any(needs):
        return r.copy()
    return np.where(needs, log_so3(exp_so3(r)), r)


def rot_x(angle: ArrayLike) -> Array:
    """Rotation about +x by ``angle`` (radians): ``(...) -> (..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape((*a.shape, 3, 3))


def rot_y(angle: ArrayLike) -> Array:
    """Rotation about +y by ``angle``: maps +z towards +x (the lecture's arm plane)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape((*a.shape, 3, 3))


def rot_z(angle: ArrayLike) -> Array:
    """Rotation about +z by ``angle``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape((*a.shape, 3, 3))


def rpy_to_matrix(rpy: ArrayLike) -> Array:
    """URDF roll-pitch-yaw (fixed axes x, y, z): ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    rpy = np.asarray(rpy, dtype=float)
    return rot_z(rpy[..., 2]) @ rot_y(rpy[..., 1]) @ rot_x(rpy[..., 0])


def matrix_to_rpy(R: ArrayLike) -> Array:
    """Inverse of :func:`rpy_to_matrix` (pitch in [−π/2, π/2]); ``(..., 3, 3) -> (..., 3)``."""
    R = np.asarray(R, dtype=float)
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    gimbal = np.abs(R[..., 2, 0]) > 1.0 - 1e-12
    roll = np.where(gimbal, 0.0, roll)
    yaw = np.where(gimbal, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), yaw)
    return np.stack([roll, pitch, yaw], axis=-1)


def make_transform(
    xyz: ArrayLike = (0.0, 0.0, 0.0),
    rpy: ArrayLike | None = None,
    R: ArrayLike | None = None,
) -> Array:
    """4×4 transform from a translation and either URDF ``rpy`` angles or a rotation matrix."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=float)
    elif rpy is not None:
        T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def invert_transform(T: ArrayLike) -> Array:
    """Inverse of rigid transform(s) ``(..., 4, 4)``: ``[Rᵀ, −Rᵀ p]``."""
    T = np.asarray(T, dtype=float)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def rotation_aligning_z(axis: ArrayLike) -> Array:
    """A rotation ``C`` with ``C @ [0, 0, 1] = axis/|axis|`` (any such rotation; deterministic)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    y = np.cross(a, x)
    return np.stack([x, y, a], axis=1)


def rotation_error(R_target: ArrayLike, R_current: ArrayLike) -> Array:
    """World-frame orientation error ``log(R_target @ R_currentᵀ)``: ``(..., 3, 3) x2 -> (..., 3)``."""
    Rt = np.asarray(R_target, dtype=float)
    Rc = np.asarray(R_current, dtype=float)
    return log_so3(Rt @ np.swapaxes(Rc, -1, -2))


def pose_error(T_target: ArrayLike, T_current: ArrayLike) -> Array:
    """6-vector ``[p_t − p_c, log(R_t R_cᵀ)]`` of two transforms ``(..., 4, 4)`` → ``(..., 6)``."""
    Tt = np.asarray(T_target, dtype=float)
    Tc = np.asarray(T_current, dtype=float)
    dp = Tt[..., :3, 3] - Tc[..., :3, 3]
    return np.concatenate([dp, rotation_error(Tt[..., :3, :3], Tc[..., :3, :3])], axis=-1)
