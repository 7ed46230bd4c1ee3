"""Small models for the multi-goal tests: a four-bar linkage and a cart with two arms.

(The io engineer builds the preset scene files; these exist only for the tests.)
"""

from __future__ import annotations

import math

import numpy as np

from ikcore import Model, ModelBuilder, forward_kinematics
from ikcore.kinematics import site_transforms

GROUND, CRANK, COUPLER, ROCKER = 1.0, 0.4, 1.0, 0.8


def four_bar() -> Model:
    """A planar crank–rocker four-bar in the x–z plane (pins about +y), cut open at one pin.

    Ground pivots at (0, 0, 0) and (GROUND, 0, 0). Crank (0.4 m) and coupler (1.0 m) form one
    branch, the rocker (0.8 m) the other; the loop closes when site ``coupler_end`` meets site
    ``rocker_end``. 3 DOF, and the closed loop leaves exactly 1 (Grashof: the crank turns fully).
    """
    b = ModelBuilder("four_bar")
    b.add_body("crank", None, "revolute", axis=(0, 1, 0), mass=0.4, com=(0, 0, CRANK / 2))
    b.add_body(
        "coupler",
        "crank",
        "revolute",
        axis=(0, 1, 0),
        origin=(0, 0, CRANK),
        mass=1.0,
        com=(0, 0, COUPLER / 2),
    )
    b.add_body(
        "rocker", None, "revolute", axis=(0, 1, 0), origin=(GROUND, 0, 0), mass=0.8, com=(0, 0, ROCKER / 2)
    )
    b.add_site("crank_end", "crank", position=(0, 0, CRANK))
    b.add_site("coupler_end", "coupler", position=(0, 0, COUPLER))
    b.add_site("rocker_end", "rocker", position=(0, 0, ROCKER))
    b.set_planar()
    return b.build()


def cart_two_arms(arm: float = 0.5) -> Model:
    """A cart sliding along x (z = 1 m) carrying a two-link arm on each side (pins about +y).

    The left arm points along −x, the right along +x; sites ``l_tip`` / ``r_tip`` at the hands.
    Each arm reaches ``2·arm`` from the cart. 5 DOF: cart.x, l_shoulder, l_elbow, r_shoulder,
    r_elbow. Pulling the hands apart beyond reach has a closed-form weighted compromise.
    """
    b = ModelBuilder("cart_two_arms")
    b.add_body("cart", None, "prismatic", axis=(1, 0, 0), origin=(0, 0, 1.0), mass=2.0)
    for side, pitch in (("l", -math.pi / 2), ("r", math.pi / 2)):
        b.add_body(
            f"{side}_upper", "cart", "revolute", axis=(0, 1, 0), rpy=(0, pitch, 0), mass=0.5,
            com=(0, 0, arm / 2), joint_name=f"{side}_shoulder",
        )  # fmt: skip
        b.add_body(
            f"{side}_lower", f"{side}_upper", "revolute", axis=(0, 1, 0), origin=(0, 0, arm), mass=0.5,
            com=(0, 0, arm / 2), joint_name=f"{side}_elbow",
        )  # fmt: skip
        b.add_site(f"{side}_tip", f"{side}_lower", position=(0, 0, arm))
    b.set_planar()
    return b.build()


def site_pose(model: Model, q: np.ndarray, site: str) -> np.ndarray:
    """World transform (4, 4) of one site at q."""
    return site_transforms(model, forward_kinematics(model, q), [model.site_index(site)])[0]
