"""The compiled goal evaluation on any tree (numba): errors and Jacobians of a stack of goals —
one implementation, for one configuration, a batch and the LM loop of :mod:`ikcore.compiled._lm`.

:func:`_goals_at` evaluates one configuration; the one entry point of the kernels,
:func:`ikcore.compiled._lm.lm_batch`, runs it for a batch — with no iteration (``errors_only``)
for :class:`ikcore.goals.GoalStack`, in the LM loop for a solve.

Kinematics (the formulas of :mod:`ikcore.kinematics.tree`, its plan's arrays): bodies in tree
order (a parent before its children), joint frames after their motion ``F_i = F_parent(i) · K_i ·
M_i(q)`` with ``K_i`` constant and ``M_i`` = ``Rz(q)`` (revolute), ``Tz(q)`` (prismatic), ``I``
(fixed), ``exp([r])`` (ball, r = q[s:s+3]) or ``[exp([r]) | t]`` (free, t = q[s:s+3], r =
q[s+3:s+6]). Per q entry k the world twist: angular axis ``w_k``, linear direction ``u_k`` and
centre ``c_k`` — revolute ``(z_i, 0, o_i)``, prismatic ``(0, z_i, ·)``, ball / free rotation entries
``(R_i J_l(−r) e_k, 0, o_i)``, free translation entries ``(0, R_i exp(−r) e_k, ·)`` (``z_i``,
``o_i``, ``R_i``: the z axis, origin and rotation of ``F_i``; ``J_l`` the left Jacobian of SO(3)).
A point p on body b has the Jacobian column ``[w_k × (p − c_k) + u_k; w_k]`` where entry k moves
body b (``mask[b, k]``), else 0 — rows ``[v; ω]``, m/rad and rad/rad (or m/m for prismatic).

Goals (:mod:`ikcore.goals`' conventions, ``e = desired − current``, ``J`` the Jacobian of the
current value), one row of ``GI`` each — ``[kind, site a, site b, first row, axes, rows]``:

* 0 position ``e = t − p_a``, ``J = J_a[:3]``; 1 orientation ``e = log(R_t R_aᵀ)``,
  ``J = J_a[3:]``; 2 pose: both (position rows first);
* 3 centre of mass on some world axes (bits 1, 2, 4 of ``axes`` = x, y, z):
  ``e = (t − c)[axes]``, ``J[:, k] = (M_k u_k + w_k × (S_k − M_k c_k)) / M`` with ``M_k``,
  ``S_k`` the mass and first moment of the bodies entry k moves (a massless tree: the mean of
  the body centres, J = 0);
* 4 loop ``e = p_b − p_a``, ``J = J_a[:3] − J_b[:3]``; 5 loop with orientation: also
  ``log(R_b R_aᵀ)``, ``J_a[3:] − J_b[3:]``.

Targets ``TG`` (B or 1, G, 3, 4): ``[R_t | t]`` per goal (the unused entries ignored).

Written over scalars (no slice assignment, no array expressions: numba compiles those slowly).
"""

from __future__ import annotations

import math

from . import njit

__all__ = ["SIGNATURES", "tree_work_size"]

_SMALL = 1e-6  # ikcore.spatial._SMALL: the series of the Rodrigues coefficients below it
_NEAR_PI = math.pi - 1e-3  # ikcore.spatial._NEAR_PI


@njit(inner=True)
def _log(a, b, c, d, e, f, g, h, i):  # pragma: no cover - compiled
    """:func:`ikcore.spatial.log_so3_floats`: the rotation vector of one rotation (row by row)."""
    cs = (a + e + i - 1.0) * 0.5
    cs = 1.0 if cs > 1.0 else (-1.0 if cs < -1.0 else cs)
    th = math.acos(cs)
    if th > _NEAR_PI:
        # the axis from the symmetric part: n nᵀ = (S − cos θ I) / (1 − cos θ)
        den = max(1.0 - cs, 1e-12)
        n00 = (a - cs) / den
        n11 = (e - cs) / den
        n22 = (i - cs) / den
        s01 = 0.5 * (b + d) / den
        s02 = 0.5 * (c + g) / den
        s12 = 0.5 * (f + h) / den
        if n00 >= n11 and n00 >= n22:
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


@njit(inner=True)
def _rod(x, y, z):  # pragma: no cover - compiled
    """``(a, b, c) = (sin θ / θ, (1 − cos θ) / θ², (θ − sin θ) / θ³)`` of the rotation vector
    (x, y, z) (:func:`ikcore.spatial._rodrigues_coefficients`)."""
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < _SMALL:
        return 1.0 - th2 / 6.0, 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    s = math.sin(th)
    return s / th, (1.0 - math.cos(th)) / (th * th), (th - s) / (th * th * th)


@njit(inner=True)
def _exp_into(x, y, z, a, b, M):  # pragma: no cover - compiled
    """``M[:3, :3] = I + a [r] + b [r]²`` for r = (x, y, z) (exp or, with other a, b, J_l)."""
    # [r] = [[0, −z, y], [z, 0, −x], [−y, x, 0]];  [r]² = r rᵀ − |r|² I
    n2 = x * x + y * y + z * z
    M[0, 0] = 1.0 + b * (x * x - n2)
    M[1, 1] = 1.0 + b * (y * y - n2)
    M[2, 2] = 1.0 + b * (z * z - n2)
    M[0, 1] = -a * z + b * x * y
    M[1, 0] = a * z + b * x * y
    M[0, 2] = a * y + b * x * z
    M[2, 0] = -a * y + b * x * z
    M[1, 2] = -a * x + b * y * z
    M[2, 1] = a * x + b * y * z


@njit(inner=True)
def _frames(MI, MK, q, F, X):  # pragma: no cover - compiled
    """Every joint frame after its motion into F (nb, 3, 4); X (3, 4) scratch."""
    nb = MI.shape[0]
    for i in range(nb):
        p, kd, s = MI[i, 0], MI[i, 1], MI[i, 2]
        # L = K_i · M_i(q) into X
        if kd == 1:  # revolute: K · Rz(q)
            c = math.cos(q[s])
            sn = math.sin(q[s])
            for r in range(3):
                k0, k1 = MK[i, r, 0], MK[i, r, 1]
                X[r, 0] = c * k0 + sn * k1
                X[r, 1] = c * k1 - sn * k0
                X[r, 2] = MK[i, r, 2]
                X[r, 3] = MK[i, r, 3]
        elif kd == 2:  # prismatic: K · Tz(q)
            d = q[s]
            for r in range(3):
                X[r, 0] = MK[i, r, 0]
                X[r, 1] = MK[i, r, 1]
                X[r, 2] = MK[i, r, 2]
                X[r, 3] = MK[i, r, 3] + d * MK[i, r, 2]
        elif kd == 3 or kd == 4:  # ball / free: K · [exp([r]) | t]
            o = 0 if kd == 3 else 3
            x, y, z = q[s + o], q[s + o + 1], q[s + o + 2]
            a, b, _ = _rod(x, y, z)
            # rotation into F[i] (scratch), then X = K · [R | t]
            _exp_into(x, y, z, a, b, F[i])
            t0 = q[s] if kd == 4 else 0.0
            t1 = q[s + 1] if kd == 4 else 0.0
            t2 = q[s + 2] if kd == 4 else 0.0
            for r in range(3):
                k0, k1, k2 = MK[i, r, 0], MK[i, r, 1], MK[i, r, 2]
                for cc in range(3):
                    X[r, cc] = k0 * F[i, 0, cc] + k1 * F[i, 1, cc] + k2 * F[i, 2, cc]
                X[r, 3] = k0 * t0 + k1 * t1 + k2 * t2 + MK[i, r, 3]
        else:  # fixed
            for r in range(3):
                for cc in range(4):
                    X[r, cc] = MK[i, r, cc]
        if p < 0:
            for r in range(3):
                for cc in range(4):
                    F[i, r, cc] = X[r, cc]
        else:
            for r in range(3):
                a0, a1, a2 = F[p, r, 0], F[p, r, 1], F[p, r, 2]
                for cc in range(4):
                    F[i, r, cc] = a0 * X[0, cc] + a1 * X[1, cc] + a2 * X[2, cc]
                F[i, r, 3] += F[p, r, 3]


@njit(inner=True)
def _twists(MI, q, F, TW):  # pragma: no cover - compiled
    """Per q entry k: ``TW[k] = [w (3), u (3), c (3)]`` (see the module docstring)."""
    nb = MI.shape[0]
    for i in range(nb):
        kd, s = MI[i, 1], MI[i, 2]
        if kd == 1 or kd == 2:
            for j in range(9):
                TW[s, j] = 0.0
            for r in range(3):
                TW[s, 3 * (kd - 1) + r] = F[i, r, 2]  # w (revolute) or u (prismatic)
                TW[s, 6 + r] = F[i, r, 3]
        elif kd == 3 or kd == 4:
            o = 0 if kd == 3 else 3
            x, y, z = q[s + o], q[s + o + 1], q[s + o + 2]
            _, b, c = _rod(x, y, z)
            # W = R · J_l(−r): J_l(−r) = I − b [r] + c [r]², read column by column
            n2 = x * x + y * y + z * z
            j00, j11, j22 = 1.0 + c * (x * x - n2), 1.0 + c * (y * y - n2), 1.0 + c * (z * z - n2)
            j01, j10 = b * z + c * x * y, -b * z + c * x * y
            j02, j20 = -b * y + c * x * z, b * y + c * x * z
            j12, j21 = b * x + c * y * z, -b * x + c * y * z
            for e in range(3):
                k = s + o + e
                if e == 0:
                    v0, v1, v2 = j00, j10, j20
                elif e == 1:
                    v0, v1, v2 = j01, j11, j21
                else:
                    v0, v1, v2 = j02, j12, j22
                for r in range(3):
                    TW[k, r] = F[i, r, 0] * v0 + F[i, r, 1] * v1 + F[i, r, 2] * v2
                    TW[k, 3 + r] = 0.0
                    TW[k, 6 + r] = F[i, r, 3]
            if kd == 4:  # translation entries: u = R · exp(−r) e_k
                a, b2, _ = _rod(x, y, z)
                # exp(−r) = I − a [r] + b [r]²
                e00, e11, e22 = 1.0 + b2 * (x * x - n2), 1.0 + b2 * (y * y - n2), 1.0 + b2 * (z * z - n2)
                e01, e10 = a * z + b2 * x * y, -a * z + b2 * x * y
                e02, e20 = -a * y + b2 * x * z, a * y + b2 * x * z
                e12, e21 = a * x + b2 * y * z, -a * x + b2 * y * z
                for e in range(3):
                    k = s + e
                    if e == 0:
                        v0, v1, v2 = e00, e10, e20
                    elif e == 1:
                        v0, v1, v2 = e01, e11, e21
                    else:
                        v0, v1, v2 = e02, e12, e22
                    for r in range(3):
                        TW[k, r] = 0.0
                        TW[k, 3 + r] = F[i, r, 0] * v0 + F[i, r, 1] * v1 + F[i, r, 2] * v2
                        TW[k, 6 + r] = F[i, r, 3]


@njit(inner=True)
def _point_col(TW, k, p0, p1, p2):  # pragma: no cover - compiled
    """Linear Jacobian column k of the world point p: ``w_k × (p − c_k) + u_k``."""
    w0, w1, w2 = TW[k, 0], TW[k, 1], TW[k, 2]
    d0, d1, d2 = p0 - TW[k, 6], p1 - TW[k, 7], p2 - TW[k, 8]
    return w1 * d2 - w2 * d1 + TW[k, 3], w2 * d0 - w0 * d2 + TW[k, 4], w0 * d1 - w1 * d0 + TW[k, 5]


@njit(inner=True)
def _site(F, SK, SB, s, Y):  # pragma: no cover - compiled
    """Site s's world transform into Y (3, 4)."""
    b = SB[s]
    for r in range(3):
        a0, a1, a2 = F[b, r, 0], F[b, r, 1], F[b, r, 2]
        for cc in range(4):
            Y[r, cc] = a0 * SK[s, 0, cc] + a1 * SK[s, 1, cc] + a2 * SK[s, 2, cc]
        Y[r, 3] += F[b, r, 3]


@njit(inner=True)
def _rot_err(A, B, e, r0):  # pragma: no cover - compiled
    """``e[r0:r0+3] = log(R_A R_Bᵀ)`` for the 3×3 parts of A, B."""
    m00 = A[0, 0] * B[0, 0] + A[0, 1] * B[0, 1] + A[0, 2] * B[0, 2]
    m01 = A[0, 0] * B[1, 0] + A[0, 1] * B[1, 1] + A[0, 2] * B[1, 2]
    m02 = A[0, 0] * B[2, 0] + A[0, 1] * B[2, 1] + A[0, 2] * B[2, 2]
    m10 = A[1, 0] * B[0, 0] + A[1, 1] * B[0, 1] + A[1, 2] * B[0, 2]
    m11 = A[1, 0] * B[1, 0] + A[1, 1] * B[1, 1] + A[1, 2] * B[1, 2]
    m12 = A[1, 0] * B[2, 0] + A[1, 1] * B[2, 1] + A[1, 2] * B[2, 2]
    m20 = A[2, 0] * B[0, 0] + A[2, 1] * B[0, 1] + A[2, 2] * B[0, 2]
    m21 = A[2, 0] * B[1, 0] + A[2, 1] * B[1, 1] + A[2, 2] * B[1, 2]
    m22 = A[2, 0] * B[2, 0] + A[2, 1] * B[2, 1] + A[2, 2] * B[2, 2]
    w0, w1, w2 = _log(m00, m01, m02, m10, m11, m12, m20, m21, m22)
    e[r0], e[r0 + 1], e[r0 + 2] = w0, w1, w2


@njit(inner=True)
def _site_jac(TW, mask, SB, s, Y, J, r0, lin, ang, sign, add):  # pragma: no cover - compiled
    """Site s's Jacobian rows (at its world pose Y) into J: the linear rows at r0 (``lin``), then
    the angular rows (``ang``; at r0 + 3 when ``lin``), times ``sign``, added when ``add``."""
    nq = J.shape[1]
    b = SB[s]
    ra = r0 + 3 if lin else r0
    p0, p1, p2 = Y[0, 3], Y[1, 3], Y[2, 3]
    for k in range(nq):
        if mask[b, k]:
            v0, v1, v2 = _point_col(TW, k, p0, p1, p2)
            x0, x1, x2 = TW[k, 0] * sign, TW[k, 1] * sign, TW[k, 2] * sign
            v0, v1, v2 = v0 * sign, v1 * sign, v2 * sign
        else:
            v0 = v1 = v2 = x0 = x1 = x2 = 0.0
        if lin:
            if add:
                J[r0, k] += v0
                J[r0 + 1, k] += v1
                J[r0 + 2, k] += v2
            else:
                J[r0, k], J[r0 + 1, k], J[r0 + 2, k] = v0, v1, v2
        if ang:
            if add:
                J[ra, k] += x0
                J[ra + 1, k] += x1
                J[ra + 2, k] += x2
            else:
                J[ra, k], J[ra + 1, k], J[ra + 2, k] = x0, x1, x2


@njit(inner=True)
def _com(MI, MK, F, mask, TW, GI, g, tg, e, J, want_J, CB):  # pragma: no cover - compiled
    """Goal g, a centre-of-mass goal: its rows of e (and J); CB (nb, 3) scratch (body centres)."""
    nb = MI.shape[0]
    nq = J.shape[1]
    M = 0.0
    c0 = c1 = c2 = 0.0
    for i in range(nb):
        x, y, z = MK[i, 3, 0], MK[i, 3, 1], MK[i, 3, 2]
        for r in range(3):
            CB[i, r] = F[i, r, 0] * x + F[i, r, 1] * y + F[i, r, 2] * z + F[i, r, 3]
        m = MK[i, 3, 3]
        M += m
        c0 += m * CB[i, 0]
        c1 += m * CB[i, 1]
        c2 += m * CB[i, 2]
    if M > 0.0:
        c0, c1, c2 = c0 / M, c1 / M, c2 / M
    else:  # no mass: the mean of the body centres (ikcore.kinematics.center_of_mass)
        c0 = c1 = c2 = 0.0
        for i in range(nb):
            c0 += CB[i, 0]
            c1 += CB[i, 1]
            c2 += CB[i, 2]
        c0, c1, c2 = c0 / nb, c1 / nb, c2 / nb
    r = GI[g, 3]
    ax = GI[g, 4]
    cs = (c0, c1, c2)
    rr = r
    for a in range(3):
        if ax & (1 << a):
            e[rr] = tg[g, a, 3] - cs[a]
            rr += 1
    if not want_J:
        return
    for k in range(nq):
        Mk = 0.0
        s0 = s1 = s2 = 0.0
        for i in range(nb):
            if mask[i, k]:
                m = MK[i, 3, 3]
                Mk += m
                s0 += m * CB[i, 0]
                s1 += m * CB[i, 1]
                s2 += m * CB[i, 2]
        if M > 0.0:
            w0, w1, w2 = TW[k, 0], TW[k, 1], TW[k, 2]
            d0, d1, d2 = s0 - Mk * TW[k, 6], s1 - Mk * TW[k, 7], s2 - Mk * TW[k, 8]
            j0 = (w1 * d2 - w2 * d1 + Mk * TW[k, 3]) / M
            j1 = (w2 * d0 - w0 * d2 + Mk * TW[k, 4]) / M
            j2 = (w0 * d1 - w1 * d0 + Mk * TW[k, 5]) / M
        else:
            j0 = j1 = j2 = 0.0
        js = (j0, j1, j2)
        rr = r
        for a in range(3):
            if ax & (1 << a):
                J[rr, k] = js[a]
                rr += 1


@njit(inner=True)
def _goals_at(MI, MK, SK, SB, mask, GI, tg, q, e, J, want_J, wk):  # pragma: no cover - compiled
    """The stacked errors e (m,) and, with ``want_J``, Jacobian J (m, nq) of the goals GI at q;
    ``tg`` (G, 3, 4) their targets; ``wk`` a work buffer of :func:`tree_work_size` floats."""
    nb = MI.shape[0]
    nq = q.shape[0]
    o = nb * 12
    F = wk[:o].reshape((nb, 3, 4))
    TW = wk[o : o + 9 * nq].reshape((nq, 9))
    o += 9 * nq
    Y = wk[o : o + 12].reshape((3, 4))
    Z = wk[o + 12 : o + 24].reshape((3, 4))
    X = wk[o + 24 : o + 36].reshape((3, 4))
    CB = wk[o + 36 : o + 36 + 3 * nb].reshape((nb, 3))
    _frames(MI, MK, q, F, X)
    if want_J:
        _twists(MI, q, F, TW)
    for g in range(GI.shape[0]):
        kd, sa, sb, r = GI[g, 0], GI[g, 1], GI[g, 2], GI[g, 3]
        if kd == 3:
            _com(MI, MK, F, mask, TW, GI, g, tg, e, J, want_J, CB)
            continue
        _site(F, SK, SB, sa, Y)
        if kd <= 2:
            ro = r + 3 if kd == 2 else r
            if kd != 1:
                e[r] = tg[g, 0, 3] - Y[0, 3]
                e[r + 1] = tg[g, 1, 3] - Y[1, 3]
                e[r + 2] = tg[g, 2, 3] - Y[2, 3]
            if kd != 0:
                _rot_err(tg[g], Y, e, ro)
            if want_J:
                _site_jac(TW, mask, SB, sa, Y, J, r, kd != 1, kd != 0, 1.0, kd < 0)
        else:  # a loop: site b minus site a
            _site(F, SK, SB, sb, Z)
            e[r] = Z[0, 3] - Y[0, 3]
            e[r + 1] = Z[1, 3] - Y[1, 3]
            e[r + 2] = Z[2, 3] - Y[2, 3]
            if kd == 5:
                _rot_err(Z, Y, e, r + 3)
            if want_J:
                # (flags as values, not literals: a literal True / False compiles another copy)
                _site_jac(TW, mask, SB, sa, Y, J, r, kd > 0, kd == 5, 1.0, kd < 0)
                _site_jac(TW, mask, SB, sb, Z, J, r, kd > 0, kd == 5, -1.0, kd > 0)


@njit(inner=True)
def tree_work_size(nb, nq):  # pragma: no cover - compiled
    """Floats of :func:`_goals_at`'s work buffer: frames, twists, three 3×4 poses, body centres."""
    return 12 * nb + 9 * nq + 36 + 3 * nb


#: No entry point of its own: :func:`ikcore.compiled._lm.lm_batch` evaluates the goals of any
#: tree (its start state, with no iteration, is the evaluation; one entry point compiles faster
#: than two that both hold this code).
SIGNATURES: dict[str, str] = {}
