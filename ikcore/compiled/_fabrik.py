"""FABRIK's passes, compiled (numba): the one coding of each, for one problem and a batch.

:func:`planar_pass` — one FABRIK iteration (backward and forward pass) of B problems on a planar
chain, the formulas of :mod:`ikcore.solvers.fabrik_planar` (its module docstring gives the
maths): points in the chain's plane as ``(x, y)``, link k of length ``l_k`` at the absolute angle
``θ_k = ψ_k + Σ_{i≤k} s_i q_i``. A single solve, a drag and the step mode are a batch of one;
a batch loops over its problems here, each with its own target or all with one.

:func:`spatial_pass` — one constrained-FABRIK iteration of B problems on a spatial serial chain
of pins and balls, the formulas of :mod:`ikcore.solvers.fabrik_spatial` (the points from the
tree kinematics of :mod:`ikcore.compiled._tree`, its data described in the function's docstring);
its pin rule and single-pair rotation are CCD's, the one coding in :mod:`ikcore.compiled._rotations`.

The planar pass's data (prepared once per solve by :mod:`ikcore.solvers.fabrik_planar`):

* ``G`` (6, n): per chain joint its link length l_k (m), ψ_k (rad), s_k = ±1, lower and upper
  limit (±inf where none) and free (1) / locked (0);
* ``qidx`` (n,): the q entry of each chain joint;
* ``Q`` (B, nq) the configurations, ``T`` (B or 1, 2) the in-plane targets (m), ``out`` (B, nq)
  the new configurations (written whole).

Like the other kernels (:mod:`ikcore.compiled._lm`): written over scalars (no slice
assignment, no array expressions), explicit signatures, compiled lazily — the first FABRIK solve
or ``python -m ikcore.compiled --warm`` (:data:`LAZY`).
"""

from __future__ import annotations

import math

import numpy as np

from . import njit
from ._rotations import _axis_angle, _minimal_rotation, _pin_angle
from ._tree import _exp_into, _frames, _log, _rod, _site

__all__ = ["LAZY", "SIGNATURES", "planar_pass", "spatial_pass"]

#: Compiled when FABRIK first runs (or by ``--warm``), not with the LM kernels.
LAZY = True

_EPS = 1e-12  # lengths and distances at or below this count as zero
_TWO_PI = 2.0 * math.pi

#: The entry points and their one signature each.
SIGNATURES = {
    "planar_pass": "void(float64[:, ::1], int64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])",
    "spatial_pass": "void(int64[:, ::1], float64[:, :, ::1], float64[:, :, ::1], int64[::1], int64[:, ::1], "
    "float64[::1], float64[:, ::1], int64, float64, float64[:, ::1], float64[:, ::1], float64[:, ::1])",
}


@njit
def planar_pass(G, qidx, Q, T, out):  # pragma: no cover - compiled
    """One FABRIK iteration of each problem b: ``Q[b]`` → ``out[b]`` (see the module docstring).

    A target with ``|t| ≥ Σ l_k`` stretches the chain straight at it (every link at the angle
    of t; Σ l_k ≈ 0 and t at the base: the directions kept). Otherwise the backward pass
    ``P_n ← t``, ``P_k ← P_{k+1} + l_k (P_k − P_{k+1}) / |P_k − P_{k+1}|`` (a zero-length link:
    ``P_k ← P_{k+1}``; coincident points: ``P_k ← P_{k+1} − l_k e^{iθ_k}``), then the forward pass
    from the base: link k pointed at the backward point ``B_{k+1}`` seen from the new ``P_k``
    (where they coincide, or l_k = 0, the link keeps θ_k), its joint read as
    ``q_k ← q_k + s_k wrap(φ_k − ψ_k − Σ_{i<k} s_i q'_i − s_k q_k)`` with wrap to [−π, π), clamped
    to the limits (a locked joint keeps q_k), and ``P_{k+1}`` placed from the clamped value."""
    B, nq = Q.shape
    n = qidx.shape[0]
    nt = T.shape[0]
    total = 0.0
    for k in range(n):
        total += G[0, k]
    th = np.empty(n)
    bx = np.empty(n + 1)
    by = np.empty(n + 1)
    for b in range(B):
        tx = T[b if nt > 1 else 0, 0]
        ty = T[b if nt > 1 else 0, 1]
        for c in range(nq):
            out[b, c] = Q[b, c]
        acc = 0.0
        for k in range(n):  # absolute link angles
            acc += G[2, k] * Q[b, qidx[k]]
            th[k] = G[1, k] + acc
        dist = math.hypot(tx, ty)
        far = dist >= total
        if not far:  # the points, then the backward pass on them
            bx[0] = 0.0
            by[0] = 0.0
            for k in range(n):
                bx[k + 1] = bx[k] + G[0, k] * math.cos(th[k])
                by[k + 1] = by[k] + G[0, k] * math.sin(th[k])
            bx[n] = tx
            by[n] = ty
            for k in range(n - 1, -1, -1):
                L = G[0, k]
                if L <= _EPS:
                    bx[k] = bx[k + 1]
                    by[k] = by[k + 1]
                    continue
                dx = bx[k] - bx[k + 1]
                dy = by[k] - by[k + 1]
                r = math.hypot(dx, dy)
                if r > _EPS:
                    bx[k] = bx[k + 1] + L * dx / r
                    by[k] = by[k + 1] + L * dy / r
                else:  # coincident points: the link keeps its direction
                    bx[k] = bx[k + 1] - L * math.cos(th[k])
                    by[k] = by[k + 1] - L * math.sin(th[k])
        aim = math.atan2(ty, tx) if far else 0.0
        keep = far and dist <= _EPS
        cx = 0.0
        cy = 0.0
        acc = 0.0
        for k in range(n):  # the forward pass
            j = qidx[k]
            qj = Q[b, j]
            s = G[2, k]
            qk = qj
            if G[5, k] != 0.0:
                if far:
                    ang = th[k] if keep else aim
                elif G[0, k] <= _EPS:
                    ang = th[k]
                else:
                    gx = bx[k + 1] - cx
                    gy = by[k + 1] - cy
                    ang = th[k] if math.hypot(gx, gy) <= _EPS else math.atan2(gy, gx)
                x = ang - G[1, k] - acc - s * qj
                w = (x + math.pi) % _TWO_PI - math.pi
                qk = qj + s * w
                if qk < G[3, k]:
                    qk = G[3, k]
                if qk > G[4, k]:
                    qk = G[4, k]
            out[b, j] = qk
            if k == n - 1:
                break  # the site's new position is not needed
            acc += s * qk
            a = G[1, k] + acc
            cx += G[0, k] * math.cos(a)
            cy += G[0, k] * math.sin(a)


@njit(inner=True)
def _wahba2(X, Y, w, A, D):  # pragma: no cover - compiled
    """``D`` = the rotation maximising Σ_i w_i y_i·(D x_i) for two pairs (rows of X, Y (2, 3));
    A (3, 3) scratch. Where neither the x's nor the y's are parallel, H = Σ w y xᵀ has rank 2
    with null vectors n_x = x_1 × x_2 (right) and n_y = y_1 × y_2 (left), so the best rotation
    takes n̂_x to +n̂_y or to −n̂_y: for each, the minimal such rotation A and then the best turn
    φ about n̂_y of the in-plane vectors ``r_i = A x_i`` onto y_i, ``φ = atan2(k2, k1)`` with
    ``k1 = Σ w r·y``, ``k2 = Σ w n̂_y·(r × y)``, worth ``hypot(k1, k2)`` — the larger of the two
    is the optimum (the SVD solution's σ_1 + σ_2). When the x's or the y's are parallel (rank 1:
    every rotation taking the one line onto the other is optimal) the minimal one, from x' to
    H x' (or Hᵀ y' to y')."""
    cx0 = X[0, 1] * X[1, 2] - X[0, 2] * X[1, 1]
    cx1 = X[0, 2] * X[1, 0] - X[0, 0] * X[1, 2]
    cx2 = X[0, 0] * X[1, 1] - X[0, 1] * X[1, 0]
    cy0 = Y[0, 1] * Y[1, 2] - Y[0, 2] * Y[1, 1]
    cy1 = Y[0, 2] * Y[1, 0] - Y[0, 0] * Y[1, 2]
    cy2 = Y[0, 0] * Y[1, 1] - Y[0, 1] * Y[1, 0]
    nx0 = math.sqrt(X[0, 0] * X[0, 0] + X[0, 1] * X[0, 1] + X[0, 2] * X[0, 2])
    nx1 = math.sqrt(X[1, 0] * X[1, 0] + X[1, 1] * X[1, 1] + X[1, 2] * X[1, 2])
    ny0 = math.sqrt(Y[0, 0] * Y[0, 0] + Y[0, 1] * Y[0, 1] + Y[0, 2] * Y[0, 2])
    ny1 = math.sqrt(Y[1, 0] * Y[1, 0] + Y[1, 1] * Y[1, 1] + Y[1, 2] * Y[1, 2])
    ncx = math.sqrt(cx0 * cx0 + cx1 * cx1 + cx2 * cx2)
    ncy = math.sqrt(cy0 * cy0 + cy1 * cy1 + cy2 * cy2)
    if ncx <= 1e-12 * nx0 * nx1 or ncy <= 1e-12 * ny0 * ny1:
        # rank 1: x' = the x line, y' = H x' (or y' the y line, x' = Hᵀ y')
        byx = ncx <= 1e-12 * nx0 * nx1
        Pl, Ot = (X, Y) if byx else (Y, X)  # the parallel pair, the other
        i = (0 if nx0 >= nx1 else 1) if byx else (0 if ny0 >= ny1 else 1)
        a0, a1, a2 = Pl[i, 0], Pl[i, 1], Pl[i, 2]
        f0 = w[0] * (Pl[0, 0] * a0 + Pl[0, 1] * a1 + Pl[0, 2] * a2)
        f1 = w[1] * (Pl[1, 0] * a0 + Pl[1, 1] * a1 + Pl[1, 2] * a2)
        u0, u1, u2 = (
            f0 * Ot[0, 0] + f1 * Ot[1, 0],
            f0 * Ot[0, 1] + f1 * Ot[1, 1],
            f0 * Ot[0, 2] + f1 * Ot[1, 2],
        )
        if byx:
            _minimal_rotation(a0, a1, a2, u0, u1, u2, D)
        else:
            _minimal_rotation(u0, u1, u2, a0, a1, a2, D)
        return
    n0, n1, n2 = cy0 / ncy, cy1 / ncy, cy2 / ncy
    best = -1.0
    for sg in (1.0, -1.0):  # n̂_x → ±n̂_y
        _minimal_rotation(cx0, cx1, cx2, sg * cy0, sg * cy1, sg * cy2, A)
        k1 = 0.0
        k2 = 0.0
        for p in range(2):
            x0, x1, x2 = X[p, 0], X[p, 1], X[p, 2]
            r0 = A[0, 0] * x0 + A[0, 1] * x1 + A[0, 2] * x2
            r1 = A[1, 0] * x0 + A[1, 1] * x1 + A[1, 2] * x2
            r2 = A[2, 0] * x0 + A[2, 1] * x1 + A[2, 2] * x2
            y0, y1, y2 = Y[p, 0], Y[p, 1], Y[p, 2]
            k1 += w[p] * (r0 * y0 + r1 * y1 + r2 * y2)
            k2 += w[p] * (n0 * (r1 * y2 - r2 * y1) + n1 * (r2 * y0 - r0 * y2) + n2 * (r0 * y1 - r1 * y0))
        f = math.hypot(k1, k2)
        if f > best:  # D = Rot(n̂_y, φ) A
            best = f
            _axis_angle(n0, n1, n2, math.atan2(k2, k1), D)
            for j in range(3):
                d0 = D[0, 0] * A[0, j] + D[0, 1] * A[1, j] + D[0, 2] * A[2, j]
                d1 = D[1, 0] * A[0, j] + D[1, 1] * A[1, j] + D[1, 2] * A[2, j]
                d2 = D[2, 0] * A[0, j] + D[2, 1] * A[1, j] + D[2, 2] * A[2, j]
                A[0, j], A[1, j], A[2, j] = d0, d1, d2
            for i in range(3):
                for j in range(3):
                    D[i, j] = A[i, j]


@njit(inner=True)
def _mat3(A, B, C):  # pragma: no cover - compiled
    """``C = A B`` for 3×3 blocks; C is neither."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit
def spatial_pass(MI, MK, SK, SB, JI, lengths, L, site, ws, Q, T, out):  # pragma: no cover - compiled
    """One constrained-FABRIK iteration of each problem b on a spatial chain of pins and balls:
    ``Q[b]`` → ``out[b]``, targets T (B or 1, 3) — the formulas of
    :mod:`ikcore.solvers.fabrik_spatial` (its module docstring gives the maths).

    The tree's arrays ``MI`` … ``SB`` (:func:`ikcore.goals.tree_arrays`) give the joint frames
    and the site ``site``; ``JI`` (5, n) per moving joint on the path: its body, ball (1) / pin
    (0), q start, aimed point m and moving (some entry free); ``lengths`` (n,) |P_{k+1} − P_k|;
    ``L`` (3, nq) lower and upper limits and free (1) / locked (0) per q entry; ``ws`` the site's
    weight in each joint's fit.

    Backward pass on the points (``B_n = t``; ``B_0`` not needed), then the forward pass keeping
    the rigid motion ``x ↦ R x + t`` of everything outboard: joint k sees its centre
    ``c = R P_k + t``, axis ``R a_k`` and vectors ``r_i = R (P_i − P_k)`` to its aimed point (and
    the site when ws > 0), with goals ``s_i = B_i − c``; a pin turns by the best allowed angle
    (:func:`ikcore.compiled._rotations._pin_angle` of ``k1 = Σ w r⊥·s⊥``, ``k2 = Σ w a·(r × s)``; kept when both vanish), a
    ball by the best rotation Δ* composed as ``exp(q') = R_wjᵀ Δ* R_wj exp(q)``, clipped per
    entry; then ``R ← Δ R``, ``t ← Δ (t − c) + c`` with the rotation Δ actually applied."""
    B, nq = Q.shape
    n = JI.shape[1]
    nt = T.shape[0]
    nb = MI.shape[0]
    F = np.empty((nb, 3, 4))
    X = np.empty((3, 4))
    Y = np.empty((3, 4))
    P = np.empty((n + 1, 3))
    Bk = np.empty((n + 1, 3))
    R = np.empty((3, 3))
    tr = np.empty(3)
    rr = np.empty((2, 3))
    ss = np.empty((2, 3))
    wv = np.empty(2)
    D = np.empty((3, 3))
    Fr = np.empty((3, 3))
    M1 = np.empty((3, 3))
    M2 = np.empty((3, 3))
    M3 = np.empty((3, 3))
    for b in range(B):
        q = Q[b]
        o = out[b]
        for c in range(nq):
            o[c] = q[c]
        if n == 0:
            continue
        tb = b if nt > 1 else 0
        _frames(MI, MK, q, F, X)
        _site(F, SK, SB, site, Y)
        for k in range(n):
            for i in range(3):
                P[k, i] = F[JI[0, k], i, 3]
        for i in range(3):
            P[n, i] = Y[i, 3]
            Bk[n, i] = T[tb, i]
        for k in range(n - 1, 0, -1):  # the backward pass
            Lk = lengths[k]
            if Lk <= _EPS:
                for i in range(3):
                    Bk[k, i] = Bk[k + 1, i]
                continue
            r2 = 0.0
            for i in range(3):
                d0 = P[k, i] - Bk[k + 1, i]
                r2 += d0 * d0
            r = math.sqrt(r2)
            for i in range(3):
                if r > _EPS:
                    Bk[k, i] = Bk[k + 1, i] + (P[k, i] - Bk[k + 1, i]) * (Lk / r)
                else:  # coincident points: keep the link's direction
                    Bk[k, i] = Bk[k + 1, i] - (P[k + 1, i] - P[k, i])
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
            tr[i] = 0.0
        for k in range(n):  # the forward pass
            if JI[4, k] == 0:
                continue  # a locked joint carries its frame
            m, s0 = JI[3, k], JI[2, k]
            npt = 1 if (ws <= 0.0 or m == n) else 2
            wv[0] = 1.0
            wv[1] = ws
            body = JI[0, k]
            c0 = R[0, 0] * P[k, 0] + R[0, 1] * P[k, 1] + R[0, 2] * P[k, 2] + tr[0]
            c1 = R[1, 0] * P[k, 0] + R[1, 1] * P[k, 1] + R[1, 2] * P[k, 2] + tr[1]
            c2 = R[2, 0] * P[k, 0] + R[2, 1] * P[k, 1] + R[2, 2] * P[k, 2] + tr[2]
            for p in range(npt):
                i = m if p == 0 else n
                e0, e1, e2 = P[i, 0] - P[k, 0], P[i, 1] - P[k, 1], P[i, 2] - P[k, 2]
                for j in range(3):
                    rr[p, j] = R[j, 0] * e0 + R[j, 1] * e1 + R[j, 2] * e2
                ss[p, 0] = Bk[i, 0] - c0
                ss[p, 1] = Bk[i, 1] - c1
                ss[p, 2] = Bk[i, 2] - c2
            for i in range(3):  # Fr = R · (the joint frame's rotation after its motion)
                for j in range(3):
                    Fr[i, j] = R[i, 0] * F[body, 0, j] + R[i, 1] * F[body, 1, j] + R[i, 2] * F[body, 2, j]
            if JI[1, k] != 0:  # ball: Δ* (Wahba), composed into the joint rotation, clipped
                if npt == 1:
                    _minimal_rotation(rr[0, 0], rr[0, 1], rr[0, 2], ss[0, 0], ss[0, 1], ss[0, 2], M2)
                else:
                    _wahba2(rr, ss, wv, M1, M2)
                x, y, z = q[s0], q[s0 + 1], q[s0 + 2]
                ra, rb, _ = _rod(-x, -y, -z)
                _exp_into(-x, -y, -z, ra, rb, D)
                _mat3(Fr, D, M1)  # R_wj = Fr exp(−q): the joint frame before its motion
                _mat3(M2, Fr, D)  # Δ* Fr
                for i in range(3):  # R_wjᵀ, then R_wjᵀ Δ* Fr
                    for j in range(3):
                        M3[i, j] = M1[j, i]
                _mat3(M3, D, M2)
                w0, w1, w2 = _log(
                    M2[0, 0], M2[0, 1], M2[0, 2], M2[1, 0], M2[1, 1], M2[1, 2], M2[2, 0], M2[2, 1], M2[2, 2]
                )
                for i in range(3):
                    v = w0 if i == 0 else (w1 if i == 1 else w2)
                    v = min(max(v, L[0, s0 + i]), L[1, s0 + i])
                    o[s0 + i] = v if L[2, s0 + i] != 0.0 else q[s0 + i]
                x, y, z = o[s0], o[s0 + 1], o[s0 + 2]
                ra, rb, _ = _rod(x, y, z)
                _exp_into(x, y, z, ra, rb, M2)
                _mat3(M1, M2, D)  # R_wj exp(q')
                for i in range(3):  # Frᵀ, then Δ = R_wj exp(q') Frᵀ
                    for j in range(3):
                        M3[i, j] = Fr[j, i]
                _mat3(D, M3, M2)
                for i in range(3):
                    for j in range(3):
                        D[i, j] = M2[i, j]
            else:  # pin about the axis a = Fr's z
                a0, a1, a2 = Fr[0, 2], Fr[1, 2], Fr[2, 2]
                k1 = 0.0
                k2 = 0.0
                sc = 0.0
                for p in range(npt):
                    r0, r1, r2_ = rr[p, 0], rr[p, 1], rr[p, 2]
                    s0_, s1, s2 = ss[p, 0], ss[p, 1], ss[p, 2]
                    ra_ = r0 * a0 + r1 * a1 + r2_ * a2
                    sa = s0_ * a0 + s1 * a1 + s2 * a2
                    rs = r0 * s0_ + r1 * s1 + r2_ * s2
                    x0 = a1 * r2_ - a2 * r1  # a × r
                    x1 = a2 * r0 - a0 * r2_
                    x2 = a0 * r1 - a1 * r0
                    k1 += wv[p] * (rs - ra_ * sa)
                    k2 += wv[p] * (x0 * s0_ + x1 * s1 + x2 * s2)
                    sc += wv[p] * math.sqrt((r0 * r0 + r1 * r1 + r2_ * r2_) * (s0_ * s0_ + s1 * s1 + s2 * s2))
                # r or s along the axis (k1 = k2 = 0) or already aligned: keep q, so nothing drifts
                if not math.hypot(k1, k2) - k1 > 1e-12 * sc + 1e-300:
                    continue
                qj = q[s0]
                th = _pin_angle(k1, k2, max(L[0, s0] - qj, -_TWO_PI), min(L[1, s0] - qj, _TWO_PI))
                o[s0] = qj + th
                _axis_angle(a0, a1, a2, th, D)
            if k == n - 1:
                break  # the site's new position is not needed
            for j in range(3):  # R ← Δ R, t ← Δ (t − c) + c
                r0, r1, r2_ = R[0, j], R[1, j], R[2, j]
                for i in range(3):
                    M1[i, j] = D[i, 0] * r0 + D[i, 1] * r1 + D[i, 2] * r2_
            u0, u1, u2 = tr[0] - c0, tr[1] - c1, tr[2] - c2
            tr[0] = D[0, 0] * u0 + D[0, 1] * u1 + D[0, 2] * u2 + c0
            tr[1] = D[1, 0] * u0 + D[1, 1] * u1 + D[1, 2] * u2 + c1
            tr[2] = D[2, 0] * u0 + D[2, 1] * u1 + D[2, 2] * u2 + c2
            for i in range(3):
                for j in range(3):
                    R[i, j] = M1[i, j]
