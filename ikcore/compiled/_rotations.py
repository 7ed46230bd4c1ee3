"""The one-joint rotation rules (numba), the one coding of each, shared by CCD and FABRIK.

* :func:`_pin_angle` — the change θ ∈ [a_lo, a_hi] of a pin joint maximising
  ``k1 cos θ + k2 sin θ`` (the objective of a rotation by θ about the pin's axis, with
  ``k1 = Σ w r⊥·s⊥``, ``k2 = a·Σ w r × s``; see :mod:`ikcore.solvers.ccd`).
* :func:`_minimal_rotation` — the minimal rotation taking the direction of x to that of y (about
  x × y; a half turn when they are opposite): a ball joint's best rotation for a single pair.

Both are scalar ``inner`` helpers (:func:`ikcore.compiled.njit`): FABRIK's compiled passes
(:mod:`ikcore.compiled._fabrik`) call them per joint, numba inlining them. CCD's sweep
(:mod:`ikcore.solvers.ccd`, numpy over a batch) calls the batched entry points
:func:`pin_angles` and :func:`minimal_rotations`, a loop over the batch around the same helper.

Compiled lazily (:data:`LAZY`): by the first CCD or FABRIK solve or ``python -m ikcore.compiled
--warm``, not with the LM kernels.
"""

from __future__ import annotations

import math

from . import njit

__all__ = ["LAZY", "SIGNATURES", "minimal_rotations", "pin_angles"]

#: Compiled when CCD or FABRIK first runs (or by ``--warm``), not with the LM kernels.
LAZY = True

_TWO_PI = 2.0 * math.pi

#: The entry points and their one signature each.
SIGNATURES = {
    "pin_angles": "void(float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])",
    "minimal_rotations": "void(float64[:, ::1], float64[:, ::1], float64[:, :, ::1])",
}


@njit(inner=True)
def _pin_angle(k1, k2, a_lo, a_hi):  # pragma: no cover - compiled
    """The change θ ∈ [a_lo, a_hi] maximising ``k1 cos θ + k2 sin θ`` (a_lo ≤ 0 ≤ a_hi, finite,
    rad): θ* = atan2(k2, k1) if allowed, or θ* ∓ 2π (the same angle) if that is; otherwise the
    end with the larger objective — exact, since the objective is unimodal on the circle (and a
    nearly full-turn joint does not flip from one limit to the other across its gap)."""
    th = math.atan2(k2, k1)
    if a_lo <= th <= a_hi:
        return th
    if a_lo <= th - _TWO_PI <= a_hi:
        return th - _TWO_PI
    if a_lo <= th + _TWO_PI <= a_hi:
        return th + _TWO_PI
    f_lo = k1 * math.cos(a_lo) + k2 * math.sin(a_lo)
    f_hi = k1 * math.cos(a_hi) + k2 * math.sin(a_hi)
    return a_hi if f_hi > f_lo else a_lo


@njit(inner=True)
def _axis_angle(x, y, z, th, D):  # pragma: no cover - compiled
    """``D = exp(θ [n])`` (3, 3) for the unit axis n = (x, y, z), θ in rad (Rodrigues)."""
    co = math.cos(th)
    si = math.sin(th)
    c1 = 1.0 - co
    D[0, 0] = co + c1 * x * x
    D[0, 1] = c1 * x * y - si * z
    D[0, 2] = c1 * x * z + si * y
    D[1, 0] = c1 * y * x + si * z
    D[1, 1] = co + c1 * y * y
    D[1, 2] = c1 * y * z - si * x
    D[2, 0] = c1 * z * x - si * y
    D[2, 1] = c1 * z * y + si * x
    D[2, 2] = co + c1 * z * z


@njit(inner=True)
def _minimal_rotation(x0, x1, x2, y0, y1, y2, D):  # pragma: no cover - compiled
    """``D`` (3, 3) = the minimal rotation taking the direction of x to that of y: about x × y by
    atan2(|x × y|, x·y); a half turn about x × e_x (x × e_y when x is along e_x) when y is
    opposite; the identity for a zero vector or y along x. Thresholds relative to |x| and |y|
    (the vectors may be millimetres, or unnormalised cross products)."""
    nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    c0 = x1 * y2 - x2 * y1
    c1 = x2 * y0 - x0 * y2
    c2 = x0 * y1 - x1 * y0
    sn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    xy = x0 * y0 + x1 * y1 + x2 * y2
    par = sn <= 1e-12 * nx * ny
    if nx <= 1e-300 or ny <= 1e-300 or (par and xy > 0):
        _axis_angle(1.0, 0.0, 0.0, 0.0, D)
    elif par:  # opposite: a half turn about x × e_x (or x × e_y when x is along e_x)
        p0, p1, p2 = 0.0, x2, -x1
        if math.sqrt(p0 * p0 + p1 * p1 + p2 * p2) < 1e-9 * nx:
            p0, p1, p2 = -x2, 0.0, x0
        pn = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        _axis_angle(p0 / pn, p1 / pn, p2 / pn, math.pi, D)
    else:
        _axis_angle(c0 / sn, c1 / sn, c2 / sn, math.atan2(sn, xy), D)


@njit
def pin_angles(k1, k2, a_lo, a_hi, out):  # pragma: no cover - compiled
    """``out[b] = _pin_angle(k1[b], k2[b], a_lo[b], a_hi[b])`` for each b (all (B,), rad)."""
    for b in range(out.shape[0]):
        out[b] = _pin_angle(k1[b], k2[b], a_lo[b], a_hi[b])


@njit
def minimal_rotations(X, Y, out):  # pragma: no cover - compiled
    """``out[b]`` (3, 3) = the minimal rotation taking ``X[b]`` to ``Y[b]`` (X, Y (B, 3))."""
    for b in range(out.shape[0]):
        _minimal_rotation(X[b, 0], X[b, 1], X[b, 2], Y[b, 0], Y[b, 1], Y[b, 2], out[b])
