"""Plain references the kernels are checked against: written from the definitions, with the
tree kinematics (ikcore.kinematics) and numpy's batched SO(3) log, never with the code under
test."""

from __future__ import annotations

import numpy as np

import ikcore as ik
from ikcore.problem import GoalKind
from ikcore.spatial import log_so3


def single_goal_error(
    model: ik.Model, Q: np.ndarray, site: int, kind: GoalKind, target: np.ndarray
) -> np.ndarray:
    """The error rows e (B, m) of one goal at configurations Q (B, nq): ``e = desired − current``,
    position ``t − p`` (m), orientation ``log(R_t Rᵀ)`` (rad, world frame), a pose both."""
    T = ik.site_transforms(model, ik.forward_kinematics(model, Q), [site])[:, 0]
    if kind is GoalKind.POSITION:
        return target - T[:, :3, 3]
    Rt = target if kind is GoalKind.ORIENTATION else target[:3, :3]
    w = log_so3(Rt[None] @ np.swapaxes(T[:, :3, :3], 1, 2))
    if kind is GoalKind.ORIENTATION:
        return w
    return np.concatenate([target[:3, 3] - T[:, :3, 3], w], axis=1)


def single_goal_jacobian(model: ik.Model, Q: np.ndarray, site: int, kind: GoalKind) -> np.ndarray:
    """The goal's rows of the site's world Jacobian (B, m, nq): linear rows for a position,
    angular for an orientation, both for a pose."""
    J = ik.site_jacobians(model, ik.forward_kinematics(model, Q), [site])[:, 0]
    return {GoalKind.POSITION: J[:, :3], GoalKind.ORIENTATION: J[:, 3:]}.get(kind, J)
