"""Continuity helpers for the viewer: detect when the chosen solution jumps to another branch.

Between two frames the target moves a little, so a solution that stays on its branch moves a
little in configuration space too. A *branch jump* is a large change of some joint between
frames: ``max_k |Δq_k| > threshold`` with Δq the wrapped difference (revolute joints with limits
spanning less than 2π are not wrapped — they cannot go round). When a site is given, the report
also carries the site's displacement: a big joint change for a small end-effector motion is the
signature of a switch between distinct solutions (elbow up ↔ down), as opposed to a fast drag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics.chain import serial_chain
from ..model import Model
from ._common import config_delta, resolve_site

__all__ = [
    "DEFAULT_JUMP_THRESHOLD",
    "BranchJump",
    "detect_branch_jump",
    "find_branch_jumps",
    "nearest_solution",
]

Array = NDArray[np.float64]

#: Largest per-frame change of one joint (rad, or m for prismatic joints) that is not a jump.
DEFAULT_JUMP_THRESHOLD = 0.5


@dataclass(frozen=True)
class BranchJump:
    """Report of :func:`detect_branch_jump`."""

    jumped: bool
    distance: float
    """wrapped Euclidean norm of Δq (rad / m)."""
    max_joint_delta: float
    """largest |Δq_k| (rad / m)."""
    joint: int
    """q index of that entry."""
    joint_name: str
    delta: Array
    """(nq,) the wrapped difference q_new − q_prev."""
    threshold: float
    site_motion: float | None = None
    """displacement of the site between the two poses (m), when a site was given."""
    message: str = ""


def _site_points(model: Model, s: int, Q: Array) -> Array:
    ch = serial_chain(model, s)
    if ch is not None:
        return np.asarray(ch.positions(Q), dtype=float)
    from ..kinematics import forward_kinematics, site_positions

    return site_positions(model, forward_kinematics(model, Q), [s])[:, 0]


def detect_branch_jump(
    q_prev: ArrayLike,
    q_new: ArrayLike,
    model: Model,
    threshold: float = DEFAULT_JUMP_THRESHOLD,
    *,
    site: str | int | None = None,
    use_limits: bool = True,
) -> BranchJump:
    """Did the configuration jump between two frames? See the module docstring."""
    if not (np.isfinite(threshold) and threshold > 0):
        raise InputError(f"threshold must be a finite number > 0 (rad), got {threshold!r}")
    a = model.check_q(q_prev, "q_prev")
    b = model.check_q(q_new, "q_new")
    if a.ndim != 1 or b.ndim != 1:
        raise InputError(f"q_prev and q_new must be single configurations of shape ({model.nq},)")
    d = config_delta(model, a, b, use_limits)
    if model.nq == 0:
        return BranchJump(False, 0.0, 0.0, -1, "", d, float(threshold))
    k = int(np.argmax(np.abs(d)))
    mx = float(abs(d[k]))
    jumped = mx > threshold
    motion = None
    if site is not None or model.ns:
        s = resolve_site(model, site)
        P = _site_points(model, s, np.stack([a, b]))
        motion = float(np.linalg.norm(P[1] - P[0]))
    name = model.dof_names[k]
    if jumped:
        msg = f"{name} changed by {mx:.3g} (threshold {threshold:.3g})"
        if motion is not None:
            msg += f" while the site moved {motion:.3g} m"
    else:
        msg = "continuous"
    return BranchJump(
        jumped=bool(jumped),
        distance=float(np.linalg.norm(d)),
        max_joint_delta=mx,
        joint=k,
        joint_name=name,
        delta=d,
        threshold=float(threshold),
        site_motion=motion,
        message=msg,
    )


def find_branch_jumps(
    Q: ArrayLike, model: Model, threshold: float = DEFAULT_JUMP_THRESHOLD, *, use_limits: bool = True
) -> NDArray[np.int64]:
    """Frames t (≥ 1) of a sequence Q (T, nq) where Q[t−1] → Q[t] is a jump (vectorised)."""
    Q = model.check_q(Q)
    if Q.ndim != 2 or Q.shape[0] < 2:
        return np.zeros(0, dtype=np.int64)
    d = config_delta(model, Q[:-1], Q[1:], use_limits)
    return (np.flatnonzero(np.abs(d).max(axis=1) > threshold) + 1).astype(np.int64)


def nearest_solution(Q: ArrayLike, q_prev: ArrayLike, model: Model, *, use_limits: bool = True) -> int:
    """Index of the candidate configuration (rows of Q (k, nq)) nearest to q_prev (wrapped
    Euclidean) — pick it to stay on the current branch. −1 when there are no candidates."""
    Q = np.asarray(Q, dtype=float).reshape(-1, model.nq)
    if Q.shape[0] == 0:
        return -1
    q = model.check_q(q_prev, "q_prev")
    return int(np.argmin(np.linalg.norm(config_delta(model, q, Q, use_limits), axis=-1)))
