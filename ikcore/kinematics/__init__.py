"""Kinematics of a :class:`~ikcore.model.Model`: the general tree and the compiled serial chain.

* :mod:`ikcore.kinematics.tree` — batched forward kinematics, geometric Jacobians and the centre
  of mass of any tree (every joint kind, every site at once): :func:`forward_kinematics`,
  :func:`site_transforms`, :func:`site_jacobians`, :func:`center_of_mass`, ... (the names below);
* :mod:`ikcore.kinematics.chain` — :class:`~ikcore.kinematics.chain.SerialChain`, ONE chain per
  (model, site) whose path has only revolute, prismatic and fixed joints: pose and Jacobian of
  any batch through the compiled kernel (:mod:`ikcore.compiled`, the kinematics the compiled LM
  iterates on), and the float32 position-only sweeps of the analysis through the same compiled
  kinematics (:mod:`ikcore.compiled._sweep`); every solver and analysis tool takes its single-site
  fast path through it;
* :mod:`ikcore.kinematics.planar` — the planar-chain description (parallel revolute axes) that
  the closed-form solvers, FABRIK and the analysis read.

Derived data (the tree plan, the chains) lives in the model's table of :mod:`ikcore.cache`, never on
the model itself.
"""

from .tree import (
    Kinematics,
    center_of_mass,
    com_jacobian,
    fd_com_jacobian,
    fd_site_jacobian,
    forward_kinematics,
    point_jacobian,
    reach_sphere,
    site_jacobian,
    site_jacobians,
    site_pose_jacobian,
    site_positions,
    site_transforms,
)

__all__ = [
    "Kinematics",
    "center_of_mass",
    "com_jacobian",
    "fd_com_jacobian",
    "fd_site_jacobian",
    "forward_kinematics",
    "point_jacobian",
    "reach_sphere",
    "site_jacobian",
    "site_jacobians",
    "site_pose_jacobian",
    "site_positions",
    "site_transforms",
]
