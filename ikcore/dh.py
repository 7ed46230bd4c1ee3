"""Denavit–Hartenberg tables → :class:`~ikcore.model.Model`.

Two conventions, one row per joint, lengths in metres and angles in radians:

* ``"standard"`` (distal, Denavit–Hartenberg 1955 / Spong): the transform from frame i−1 to i is
  ``Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)``; joint i turns about z_{i−1}.
* ``"modified"`` (proximal, Craig 1989 — used by Franka Emika): it is
  ``Rx(α_{i−1}) · Tx(a_{i−1}) · Rz(θ_i) · Tz(d_i)``; joint i turns about z_i.

``θ_i`` (revolute) or ``d_i`` (prismatic) is the joint variable plus the row's constant offset.
Body i's frame is DH frame i, so sites and masses given in DH frames keep their meaning.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ModelError
from .model import JointKind, Model
from .model_builder import ModelBuilder
from .spatial import make_transform, rot_x, rot_z

__all__ = ["DHRow", "model_from_dh"]


@dataclass(frozen=True)
class DHRow:
    """One joint of a DH table. ``theta``/``d`` are the constant offsets of the row."""

    a: float
    alpha: float
    d: float
    theta: float = 0.0
    kind: str = "revolute"
    lower: float | None = None
    upper: float | None = None
    name: str | None = None


def _tz(d: float) -> np.ndarray:
    return make_transform((0.0, 0.0, d))


def _tx(a: float) -> np.ndarray:
    return make_transform((a, 0.0, 0.0))


def _rz(t: float) -> np.ndarray:
    return make_transform(R=rot_z(t))


def _rx(t: float) -> np.ndarray:
    return make_transform(R=rot_x(t))


def model_from_dh(
    name: str,
    rows: Sequence[DHRow | Mapping[str, object]],
    *,
    convention: str = "standard",
    tool: ArrayLike | None = None,
    base: ArrayLike | None = None,
    site: str = "tool",
) -> Model:
    """Build a serial-chain model from a DH table.

    ``tool`` (4×4, optional) places the site ``site`` in the last DH frame (e.g. the Panda's
    flange, Tz(0.107)); ``base`` (4×4) places frame 0 in the world.
    """
    conv = convention.lower()
    if conv not in ("standard", "modified"):
        raise ModelError(f"unknown DH convention {convention!r}; valid: 'standard', 'modified'")
    if not rows:
        raise ModelError(f"DH table of {name!r} has no rows")
    b = ModelBuilder(name)
    T_base = np.eye(4) if base is None else np.asarray(base, dtype=float)
    prev: str | None = None
    prev_tail = T_base  # for standard DH: the fixed part of the previous row
    for i, raw in enumerate(rows):
        row = raw if isinstance(raw, DHRow) else DHRow(**raw)  # type: ignore[arg-type]
        vals = np.array([row.a, row.alpha, row.d, row.theta], dtype=float)
        if not np.all(np.isfinite(vals)):
            raise ModelError(f"DH row {i} of {name!r} has a non-finite entry: {vals.tolist()}")
        kind = JointKind.parse(row.kind)
        if kind not in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            raise ModelError(f"DH row {i}: kind must be revolute or prismatic, got {row.kind!r}")
        bname = row.name or f"link{i + 1}"
        if conv == "modified":
            # parent frame i-1 -> joint frame i = Rx(α_{i-1}) Tx(a_{i-1}) [Rz(θ0) Tz(d0)]
            Tp = (T_base if i == 0 else np.eye(4)) @ _rx(row.alpha) @ _tx(row.a) @ _rz(row.theta) @ _tz(row.d)
            Tc = np.eye(4)
        else:
            # joint turns about z_{i-1}; fixed tail Tz(d) Tx(a) Rx(α) leads to frame i
            Tp = prev_tail @ _rz(row.theta)
            tail = _tz(row.d) @ _tx(row.a) @ _rx(row.alpha)
            Tc = np.linalg.inv(tail)
            prev_tail = np.eye(4)
        b.add_body(
            bname,
            prev,
            kind,
            axis=(0.0, 0.0, 1.0),
            T_parent_joint=Tp,
            T_child_joint=Tc,
            lower=row.lower,
            upper=row.upper,
            joint_name=f"{bname}_joint" if row.name else f"joint{i + 1}",
        )
        prev = bname
    assert prev is not None
    b.add_site(site, prev, T_body_site=np.eye(4) if tool is None else tool)
    return b.build()
