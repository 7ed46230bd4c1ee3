"""Singularity and manipulability of a site: singular values, conditioning, velocity ellipsoids.

For the task Jacobian J (m × nq: the chosen rows of the site's geometric Jacobian ``[v; ω]``,
world frame) with singular value decomposition ``J = U Σ Vᵀ`` (σ_1 ≥ … ≥ σ_r, r = min(m, nq)):

* **Yoshikawa manipulability** ``w = √det(J Jᵀ) = σ_1 ⋯ σ_m`` (0 when nq < m or at a singularity).
  Units: product of the rows' units (m per rad for position rows).
* **condition number** ``κ = σ_1 / σ_r`` (∞ at a singularity) and its inverse ``σ_r / σ_1`` ∈ [0, 1],
  the scale-free *nearest-singularity measure* (0 = singular, 1 = isotropic);
  ``σ_r`` itself is the 2-norm distance from J to the nearest rank-deficient matrix.
* **velocity (manipulability) ellipsoid** ``{J_v q̇ : |q̇| ≤ 1}`` of the positional rows J_v (3 × nq):
  principal axes = columns of U, radii = singular values of J_v (zero-padded to 3). A planar
  model also gets the ellipse of its (x, z) rows. The force ellipsoid has the same axes and
  radii 1/σ.
* At a singular pose (rank < min(m, nq)): the **lost directions** (columns of U with σ ≈ 0 — task
  motions no joint velocity produces) and the **dependent columns**: scanning the columns in
  order, a column that lies in the span of the preceding ones while those do not yet span the
  task space is reported with the earlier columns it is a combination of (for the stretched
  2-link arm: column 1 with column 0 — both joints push the tip the same way).

Planar models (a site whose chain turns about ±y in the x–z plane) use the rows x, z (position)
and ry (orientation) by default, because the other rows are identically zero there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics import Kinematics, site_jacobian
from ..kinematics.chain import serial_chain
from ..model import Model
from ._common import planar_geometry, resolve_site

__all__ = ["ROW_NAMES", "Manipulability", "manipulability", "svd_measures", "task_rows"]

Array = NDArray[np.float64]

ROW_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz")

_ROWS = {
    ("position", False): (0, 1, 2),
    ("position", True): (0, 2),
    ("orientation", False): (3, 4, 5),
    ("orientation", True): (4,),
    ("pose", False): (0, 1, 2, 3, 4, 5),
    ("pose", True): (0, 2, 4),
}


def task_rows(rows: str, planar: bool) -> tuple[int, ...]:
    """Indices into ``[vx, vy, vz, wx, wy, wz]`` for ``rows`` ∈ {position, orientation, pose}."""
    key = (str(rows).lower(), bool(planar))
    if key not in _ROWS:
        raise InputError(f"rows {rows!r} invalid; valid: 'position', 'orientation', 'pose'")
    return _ROWS[key]


def svd_measures(J: Array, singular_tol: float = 1e-6) -> dict[str, Array]:
    """Batched singular-value measures of J (..., m, n); never NaN (zero J → singular).

    Returns ``sigma`` (..., min(m, n)) descending, ``yoshikawa``, ``condition``,
    ``inverse_condition``, ``sigma_min``, ``rank`` (all (...)) and ``singular`` (bool (...)).
    """
    J = np.asarray(J, dtype=float)
    m, n = J.shape[-2:]
    if min(m, n) == 0:
        shape = J.shape[:-2]
        z = np.zeros(shape)
        return {
            "sigma": np.zeros((*shape, 0)),
            "yoshikawa": z,
            "condition": np.full(shape, np.inf),
            "inverse_condition": z,
            "sigma_min": z,
            "rank": np.zeros(shape, dtype=np.int64),
            "singular": np.ones(shape, dtype=bool),
        }
    s = np.linalg.svd(J, compute_uv=False)
    smax = s[..., 0]
    smin = s[..., -1]
    thresh = singular_tol * np.maximum(smax, 1e-300)
    rank = np.sum(s > np.maximum(thresh, 1e-14)[..., None], axis=-1)
    singular = rank < min(m, n)
    yosh = np.prod(s, axis=-1) if n >= m else np.zeros(J.shape[:-2])
    inv = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    cond = np.where(singular | (smin <= 0), np.inf, smax / np.where(smin > 0, smin, 1.0))
    return {
        "sigma": s,
        "yoshikawa": yosh,
        "condition": cond,
        "inverse_condition": inv,
        "sigma_min": smin,
        "rank": rank,
        "singular": singular,
    }


@dataclass(frozen=True, eq=False)
class Manipulability:
    """Measures of one pose (or a batch: leading ``...`` dims) — see the module docstring."""

    J: Array
    """(..., m, nq) the task Jacobian (rows ``row_names``)."""
    row_names: tuple[str, ...]
    singular_values: Array
    """(..., min(m, nq)) descending."""
    condition_number: Array
    """(...) σ_max / σ_min; ∞ at a singularity."""
    inverse_condition: Array
    """(...) σ_min / σ_max ∈ [0, 1]: the nearest-singularity measure (0 = singular)."""
    sigma_min: Array
    """(...) smallest singular value: distance to the nearest singular Jacobian."""
    yoshikawa: Array
    """(...) √det(J Jᵀ)."""
    rank: NDArray[np.int64]
    singular: NDArray[np.bool_]
    ellipsoid_axes: Array
    """(..., 3, 3) unit principal axes (columns) of the positional velocity ellipsoid, world frame."""
    ellipsoid_radii: Array
    """(..., 3) its radii (m/s per rad/s), descending, zero-padded."""
    ellipse_axes: Array | None = None
    """(..., 2, 2) planar models: unit axes (columns) of the (x, z) velocity ellipse."""
    ellipse_radii: Array | None = None
    """(..., 2) planar models: its radii."""
    centre: Array | None = None
    """(..., 3) the site position (where to draw the ellipsoid)."""
    null_space: Array | None = None
    """(nq, k) orthonormal basis of the joint motions that do not move the task (single pose)."""
    lost_directions: Array | None = None
    """(m, k) task-space directions with σ ≈ 0 (single pose; k = 0 when not singular)."""
    dependent_columns: tuple[tuple[int, ...], ...] = ()
    """single singular pose: (column, *columns it is a combination of) groups; q indices."""


def _dependent_columns(J: Array, tol: float) -> tuple[tuple[int, ...], ...]:
    m, n = J.shape
    scale = max(float(np.abs(J).max()), 1e-300)
    basis_cols: list[int] = []
    groups: list[tuple[int, ...]] = []
    for k in range(n):
        col = J[:, k]
        if basis_cols:
            B = J[:, basis_cols]
            coef, *_ = np.linalg.lstsq(B, col, rcond=None)
            resid = float(np.linalg.norm(col - B @ coef))
        else:
            coef = np.zeros(0)
            resid = float(np.linalg.norm(col))
        if resid <= tol * scale:
            if len(basis_cols) < m:
                big = np.abs(coef) > 1e-6 * max(float(np.abs(coef).max(initial=0.0)), 1e-300)
                groups.append((k, *[basis_cols[i] for i in np.flatnonzero(big)]))
        else:
            basis_cols.append(k)
    return tuple(groups)


def manipulability(
    model: Model,
    kin_or_q: Kinematics | ArrayLike,
    site: str | int | None = None,
    *,
    rows: str = "position",
    planar: bool | None = None,
    singular_tol: float = 1e-6,
) -> Manipulability:
    """Manipulability measures of ``site`` at a configuration (nq,) / batch (B, nq) / Kinematics.

    ``rows``: "position" (default), "orientation" or "pose"; ``planar`` (default: detected)
    restricts them to the x–z plane's rows. A pose is singular when
    σ_min ≤ ``singular_tol`` · σ_max (or J = 0).
    """
    s = resolve_site(model, site)
    if planar is None:
        planar = planar_geometry(model, s) is not None
    idx = list(task_rows(rows, planar))
    if isinstance(kin_or_q, Kinematics):
        J6 = site_jacobian(model, kin_or_q, s)
        from ..kinematics import site_positions

        centre = site_positions(model, kin_or_q, [s])[..., 0, :]
    else:
        q = model.check_q(kin_or_q)
        Qb = q.reshape(-1, model.nq)
        ch = serial_chain(model, s)
        if ch is not None:
            _, p, J6 = ch.jacobian(Qb)
        else:
            from ..kinematics import forward_kinematics, site_positions

            kin = forward_kinematics(model, Qb)
            J6 = site_jacobian(model, kin, s)
            p = site_positions(model, kin, [s])[:, 0]
        if q.ndim == 1:
            J6, p = J6[0], p[0]
        centre = p
    J = J6[..., idx, :]
    meas = svd_measures(J, singular_tol)
    Jv = J6[..., :3, :]
    U, sv, _ = np.linalg.svd(Jv)
    radii = np.zeros((*Jv.shape[:-2], 3))
    radii[..., : sv.shape[-1]] = sv
    e_axes = e_radii = None
    if planar:
        U2, s2, _ = np.linalg.svd(J6[..., [0, 2], :])
        e_axes = U2
        e_radii = np.zeros((*Jv.shape[:-2], 2))
        e_radii[..., : s2.shape[-1]] = s2
    null = lost = None
    deps: tuple[tuple[int, ...], ...] = ()
    if J.ndim == 2:
        Uf, sf, Vt = np.linalg.svd(J)
        smax = sf[0] if sf.size else 0.0
        thr = max(singular_tol * smax, 1e-14)
        r = int(np.sum(sf > thr))
        null = Vt[r:].T.copy()
        lost = Uf[:, r:].copy()
        if bool(meas["singular"]):
            deps = _dependent_columns(J, max(singular_tol, 1e-9))
    return Manipulability(
        J=J,
        row_names=tuple(ROW_NAMES[i] for i in idx),
        singular_values=meas["sigma"],
        condition_number=meas["condition"],
        inverse_condition=meas["inverse_condition"],
        sigma_min=meas["sigma_min"],
        yoshikawa=meas["yoshikawa"],
        rank=meas["rank"],
        singular=meas["singular"],
        ellipsoid_axes=U,
        ellipsoid_radii=radii,
        ellipse_axes=e_axes,
        ellipse_radii=e_radii,
        centre=np.asarray(centre, dtype=float),
        null_space=null,
        lost_directions=lost,
        dependent_columns=deps,
    )
