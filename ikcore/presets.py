"""Classroom models built in code: the lecture's arm, planar chains, real robot arms.

These are the kinematic models; the scene files in ``assets/`` (targets, solver, camera) refer to
them. Every function returns a fresh immutable :class:`~ikcore.model.Model`.
"""

from __future__ import annotations

import math

import numpy as np

from .dh import DHRow, model_from_dh
from .model import JointKind, Model
from .model_builder import ModelBuilder, chain
from .spatial import make_transform

__all__ = [
    "PANDA_LOWER",
    "PANDA_UPPER",
    "ball_arm",
    "ball_joint",
    "four_bar_linkage",
    "gantry",
    "humanoid",
    "panda",
    "planar_chain",
    "prism_arm",
    "telescoping_arm",
    "tentacle",
    "three_link_planar",
    "two_link_arm",
    "ur5",
]

_P2 = math.pi / 2
#: Franka Emika Panda, Franka's published modified (Craig) DH table: (a_{i-1} m, α_{i-1} rad, d_i m).
PANDA_DH = (
    (0.0, 0.0, 0.333),
    (0.0, -_P2, 0.0),
    (0.0, _P2, 0.316),
    (0.0825, _P2, 0.0),
    (-0.0825, -_P2, 0.384),
    (0.0, _P2, 0.0),
    (0.088, _P2, 0.0),
)
#: UR5, Universal Robots' published standard DH table: (a_i m, α_i rad, d_i m).
UR5_DH = (
    (0.0, _P2, 0.089159),
    (-0.425, 0.0, 0.0),
    (-0.39225, 0.0, 0.0),
    (0.0, _P2, 0.10915),
    (0.0, -_P2, 0.09465),
    (0.0, 0.0, 0.0823),
)
#: Franka Emika Panda joint limits (rad), from Franka's published robot specification.
PANDA_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def two_link_arm(l1: float = 1.0, l2: float = 1.0) -> Model:
    """The lecture's 2-segment arm: Z-up, in the x–z plane, angles measured from the z axis.

    Pins turn about +y, so with θ1 = q[0] (shoulder) and θ2 = q[1] (elbow) the tip is at
    ``p_x = l1 sin θ1 + l2 sin(θ1 + θ2)``, ``p_z = l1 cos θ1 + l2 cos(θ1 + θ2)``. Site: "tip".
    """
    return chain("two_link_arm", [l1, l2], axis=(0.0, 1.0, 0.0))


def three_link_planar(lengths: tuple[float, float, float] = (1.0, 0.8, 0.5)) -> Model:
    """A 3-link planar arm in the x–z plane (same convention as :func:`two_link_arm`)."""
    return chain("three_link_planar", list(lengths), axis=(0.0, 1.0, 0.0))


def planar_chain(n: int = 10, length: float = 1.0, name: str | None = None) -> Model:
    """An n-link planar chain of equal links (FABRIK's classic case; 100 links for stress)."""
    return chain(name or f"chain{n}", [length] * n, axis=(0.0, 1.0, 0.0))


def panda() -> Model:
    """A Franka-Panda-like 7-DOF arm: Franka's published modified-DH parameters and limits.

    Site "flange" at Tz(0.107) from frame 7 (at q = 0 it is at (0.088, 0, 0.926) m).
    """
    table = PANDA_DH
    rows = [
        DHRow(
            a=a,
            alpha=al,
            d=d,
            lower=float(PANDA_LOWER[i]),
            upper=float(PANDA_UPPER[i]),
            name=f"panda_link{i + 1}",
        )
        for i, (a, al, d) in enumerate(table)
    ]
    return model_from_dh(
        "panda", rows, convention="modified", tool=make_transform((0, 0, 0.107)), site="flange"
    )


def ur5() -> Model:
    """A UR5-like 6-DOF industrial arm from Universal Robots' published standard DH table."""
    table = UR5_DH
    lim = 2 * math.pi
    rows = [
        DHRow(a=a, alpha=al, d=d, lower=-lim, upper=lim, name=f"ur5_link{i + 1}")
        for i, (a, al, d) in enumerate(table)
    ]
    return model_from_dh("ur5", rows, convention="standard", site="tool")


def ball_arm(upper: float = 0.35, fore: float = 0.3, hand: float = 0.1) -> Model:
    """Shoulder (ball) – elbow (pin) – wrist (ball): a 7-DOF human-like arm hanging along −z."""
    b = ModelBuilder("ball_arm")
    b.add_body(
        "upper_arm",
        None,
        JointKind.BALL,
        origin=(0, 0, 1.2),
        lower=-2.0,
        upper=2.0,
        mass=2.0,
        com=(0, 0, -upper / 2),
    )
    b.add_body(
        "forearm",
        "upper_arm",
        JointKind.REVOLUTE,
        axis=(0, 1, 0),
        origin=(0, 0, -upper),
        lower=-2.6,
        upper=0.0,
        mass=1.2,
        com=(0, 0, -fore / 2),
        joint_name="elbow",
    )
    b.add_body(
        "hand",
        "forearm",
        JointKind.BALL,
        origin=(0, 0, -fore),
        lower=-1.0,
        upper=1.0,
        mass=0.4,
        com=(0, 0, -hand / 2),
        joint_name="wrist",
    )
    b.add_site("palm", "hand", position=(0, 0, -hand))
    return b.build()


def telescoping_arm() -> Model:
    """A pin–prism–pin–prism arm: two telescoping segments (prismatic limits 0.2–1.0 m)."""
    b = ModelBuilder("telescoping_arm")
    b.add_body(
        "base_link",
        None,
        JointKind.REVOLUTE,
        axis=(0, 1, 0),
        mass=0.5,
        com=(0, 0, 0.25),
        joint_name="shoulder",
    )
    b.add_body(
        "boom",
        "base_link",
        JointKind.PRISMATIC,
        axis=(0, 0, 1),
        origin=(0, 0, 0.5),
        lower=0.0,
        upper=0.8,
        mass=0.4,
        com=(0, 0, 0.2),
        joint_name="extend1",
    )
    b.add_body(
        "fore",
        "boom",
        JointKind.REVOLUTE,
        axis=(0, 1, 0),
        origin=(0, 0, 0.4),
        lower=-2.5,
        upper=2.5,
        mass=0.3,
        com=(0, 0, 0.2),
        joint_name="elbow",
    )
    b.add_body(
        "tip_slide",
        "fore",
        JointKind.PRISMATIC,
        axis=(0, 0, 1),
        origin=(0, 0, 0.4),
        lower=0.0,
        upper=0.6,
        mass=0.2,
        com=(0, 0, 0.1),
        joint_name="extend2",
    )
    b.add_site("tip", "tip_slide", position=(0, 0, 0.2))
    b.set_planar()
    return b.build()


def ball_joint(length: float = 1.0) -> Model:
    """One ball joint at the origin and one link along +z: the joint-kinds / Rodrigues slides.

    q is the joint's rotation vector r (3,) (rad, unlimited); the tip is at
    ``exp([r]) · (0, 0, length)`` (Rodrigues), so it stays on a sphere of radius ``length`` and
    turning about the link itself does not move it (the position Jacobian has rank 2).
    Joint "ball", site "tip".
    """
    b = ModelBuilder("ball_joint")
    b.add_body("link", None, JointKind.BALL, mass=1.0, com=(0, 0, length / 2), joint_name="ball")
    b.add_site("tip", "link", position=(0, 0, length))
    return b.build()


def prism_arm(base: float = 0.8, travel: float = 1.0) -> Model:
    """A pin then a prism: the polar arm of the prismatic-Jacobian slide (x–z plane, Z-up).

    θ = q[0] turns about +y from the z axis, d = q[1] ∈ [0, travel] slides along the link, the
    tip is at ``(base + d) · (sin θ, 0, cos θ)``. Jacobian columns: ``(base + d)(cos θ, 0, −sin θ)``
    for the pin, the link's axis ``(sin θ, 0, cos θ)`` for the prism. Joints "pin", "prism";
    site "tip".
    """
    b = ModelBuilder("prism_arm")
    b.add_body(
        "link", None, JointKind.REVOLUTE, axis=(0, 1, 0), mass=0.6, com=(0, 0, base / 2), joint_name="pin"
    )
    b.add_body(
        "slide",
        "link",
        JointKind.PRISMATIC,
        axis=(0, 0, 1),
        origin=(0, 0, base / 2),
        lower=0.0,
        upper=travel,
        mass=0.3,
        com=(0, 0, base / 4),
        joint_name="prism",
    )
    b.add_site("tip", "slide", position=(0, 0, base / 2))
    b.set_planar()
    return b.build()


def gantry(x_travel: float = 1.0, z_travel: float = 1.2, height: float = 0.3) -> Model:
    """Two prisms, along x then z: a purely prismatic (Cartesian) robot in the x–z plane.

    The tip is at ``(x, 0, height + z)`` with x = q[0] ∈ [−x_travel, x_travel] and
    z = q[1] ∈ [0, z_travel]: FK is linear, the Jacobian is constant (the two axes), one Newton
    step solves any reachable target. Joints "x", "z"; site "tip".
    """
    b = ModelBuilder("gantry")
    b.add_body(
        "carriage",
        None,
        JointKind.PRISMATIC,
        axis=(1, 0, 0),
        lower=-x_travel,
        upper=x_travel,
        mass=1.0,
        joint_name="x",
    )
    b.add_body(
        "lift",
        "carriage",
        JointKind.PRISMATIC,
        axis=(0, 0, 1),
        origin=(0, 0, height),
        lower=0.0,
        upper=z_travel,
        mass=0.5,
        joint_name="z",
    )
    b.add_site("tip", "lift", position=(0, 0, 0))
    b.set_planar()
    return b.build()


def humanoid() -> Model:
    """A humanoid-like tree: free pelvis, spine (ball), head, two arms (ball–pin–ball), two legs
    (ball hip, pin knee, ball ankle). 6 + 3 + 3 + 2·7 + 2·7 = 40 DOF. Sites: hands, feet, head.

    Standing at q = rest, Z-up, feet on z = 0, facing +x. Masses roughly follow human segment
    proportions for a 70 kg figure (for centre-of-mass goals).
    """
    b = ModelBuilder("humanoid")
    hip_h = 0.93
    b.add_body(
        "pelvis",
        None,
        JointKind.FREE,
        origin=(0, 0, hip_h),
        mass=11.0,
        com=(0, 0, 0.05),
        lower=[-3, -3, -3, -math.pi, -math.pi, -math.pi],
        upper=[3, 3, 3, math.pi, math.pi, math.pi],
        joint_name="root",
    )
    b.add_body(
        "torso",
        "pelvis",
        JointKind.BALL,
        origin=(0, 0, 0.1),
        lower=-0.6,
        upper=0.6,
        mass=26.0,
        com=(0, 0, 0.22),
        joint_name="spine",
    )
    b.add_body(
        "head",
        "torso",
        JointKind.BALL,
        origin=(0, 0, 0.5),
        lower=-0.8,
        upper=0.8,
        mass=5.0,
        com=(0, 0, 0.1),
        joint_name="neck",
    )
    b.add_site("head_top", "head", position=(0, 0, 0.22))
    for side, sy in (("l", 1.0), ("r", -1.0)):
        b.add_body(
            f"{side}_upper_arm",
            "torso",
            JointKind.BALL,
            origin=(0, sy * 0.2, 0.45),
            lower=[-2.5, -2.5, -2.5],
            upper=[2.5, 2.5, 2.5],
            mass=2.0,
            com=(0, 0, -0.14),
            joint_name=f"{side}_shoulder",
        )
        b.add_body(
            f"{side}_forearm",
            f"{side}_upper_arm",
            JointKind.REVOLUTE,
            axis=(0, 1, 0),
            origin=(0, 0, -0.29),
            lower=-2.6,
            upper=0.0,
            mass=1.2,
            com=(0, 0, -0.12),
            joint_name=f"{side}_elbow",
        )
        b.add_body(
            f"{side}_hand",
            f"{side}_forearm",
            JointKind.BALL,
            origin=(0, 0, -0.26),
            lower=-1.0,
            upper=1.0,
            mass=0.5,
            com=(0, 0, -0.06),
            joint_name=f"{side}_wrist",
        )
        b.add_site(f"{side}_palm", f"{side}_hand", position=(0, 0, -0.1))
        b.add_body(
            f"{side}_thigh",
            "pelvis",
            JointKind.BALL,
            origin=(0, sy * 0.1, -0.05),
            lower=[-1.0, -1.8, -1.0],
            upper=[1.0, 1.2, 1.0],
            mass=7.0,
            com=(0, 0, -0.2),
            joint_name=f"{side}_hip",
        )
        b.add_body(
            f"{side}_shin",
            f"{side}_thigh",
            JointKind.REVOLUTE,
            axis=(0, 1, 0),
            origin=(0, 0, -0.42),
            lower=0.0,
            upper=2.5,
            mass=3.5,
            com=(0, 0, -0.2),
            joint_name=f"{side}_knee",
        )
        b.add_body(
            f"{side}_foot",
            f"{side}_shin",
            JointKind.BALL,
            origin=(0, 0, -0.40),
            lower=-0.8,
            upper=0.8,
            mass=1.0,
            com=(0.05, 0, -0.04),
            joint_name=f"{side}_ankle",
        )
        b.add_site(f"{side}_sole", f"{side}_foot", position=(0.0, 0, -0.06))
    return b.build()


def four_bar_linkage(
    ground: float = 1.0, crank: float = 0.4, coupler: float = 1.0, rocker: float = 0.8
) -> Model:
    """A planar four-bar linkage (x–z plane, pins about +y), built as a tree plus a loop goal.

    Fixed pivots A = (0, 0, 0) and D = (ground, 0, 0). The crank turns at A, the coupler hangs
    from the crank's tip, the rocker turns at D. The loop closes when site "coupler_end" (the
    coupler's far end) meets site "rocker_end" (the rocker's tip): scenes add a
    :func:`~ikcore.problem.loop_closure` goal between them. Site "coupler_point" is a tracer on
    the coupler (its path is the classic coupler curve). The defaults satisfy Grashof's condition
    (shortest + longest ≤ sum of the other two), so the crank turns fully.
    """
    b = ModelBuilder("four_bar_linkage")
    b.add_body(
        "crank", None, JointKind.REVOLUTE, axis=(0, 1, 0), mass=crank, com=(0, 0, crank / 2), joint_name="A"
    )
    b.add_body(
        "coupler",
        "crank",
        JointKind.REVOLUTE,
        axis=(0, 1, 0),
        origin=(0, 0, crank),
        mass=coupler,
        com=(0, 0, coupler / 2),
        joint_name="B",
    )
    b.add_body(
        "rocker",
        None,
        JointKind.REVOLUTE,
        axis=(0, 1, 0),
        origin=(ground, 0, 0),
        mass=rocker,
        com=(0, 0, rocker / 2),
        joint_name="D",
    )
    b.add_site("coupler_end", "coupler", position=(0, 0, coupler))
    b.add_site("coupler_point", "coupler", position=(-0.25 * coupler, 0, 0.5 * coupler))
    b.add_site("rocker_end", "rocker", position=(0, 0, rocker))
    b.set_planar()
    return b.build()


def four_bar_closed_q(
    theta_crank: float,
    ground: float = 1.0,
    crank: float = 0.4,
    coupler: float = 1.0,
    rocker: float = 0.8,
    *,
    elbow_up: bool = True,
) -> np.ndarray:
    """q = (A, B, D) closing the loop of :func:`four_bar_linkage` for a crank angle (rad).

    Angles are measured from +z about +y (the lecture's convention). Raises ModelError when the
    crank angle cannot be assembled.
    """
    from .errors import ModelError

    P = crank * np.array([math.sin(theta_crank), math.cos(theta_crank)])  # crank tip (x, z)
    D = np.array([ground, 0.0])
    dvec = D - P
    dist = float(np.linalg.norm(dvec))
    if dist > coupler + rocker or dist < abs(coupler - rocker) or dist == 0.0:
        raise ModelError(f"the four-bar cannot be assembled at crank angle {theta_crank}")
    # circle(P, coupler) ∩ circle(D, rocker)
    a = (coupler**2 - rocker**2 + dist**2) / (2 * dist)
    h = math.sqrt(max(coupler**2 - a**2, 0.0))
    mid = P + a * dvec / dist
    perp = np.array([-dvec[1], dvec[0]]) / dist
    Q = mid + (h if elbow_up else -h) * perp
    if Q[1] < mid[1] and elbow_up:
        Q = mid - h * perp
    cp = Q - P
    ang_coupler = math.atan2(cp[0], cp[1])
    rq = Q - D
    ang_rocker = math.atan2(rq[0], rq[1])
    return np.array([theta_crank, ang_coupler - theta_crank, ang_rocker])


def tentacle(n: int = 32, length: float = 2.4, taper: float = 0.35) -> Model:
    """A 3D tentacle of ``n`` segments (≥ 2) rising along +z: pins alternately about x and y.

    Segment lengths shrink linearly so the tip segment is ``taper`` times the base one, and sum
    to ``length`` (m). Each pin is limited to ±0.6 rad; masses follow the lengths. Site "tip".
    """
    from .errors import ModelError

    if int(n) != n or n < 2:
        raise ModelError(f"tentacle needs an integer n >= 2 segments, got {n!r}")
    n = int(n)
    w = np.linspace(1.0, taper, n)
    lengths = length * w / w.sum()
    b = ModelBuilder(f"tentacle{n}")
    prev: str | None = None
    prev_len = 0.0
    for i, L in enumerate(lengths):
        axis = (1.0, 0.0, 0.0) if i % 2 == 0 else (0.0, 1.0, 0.0)
        name = f"seg{i + 1}"
        b.add_body(
            name,
            prev,
            JointKind.REVOLUTE,
            axis=axis,
            origin=(0, 0, prev_len),
            lower=-0.6,
            upper=0.6,
            mass=float(L),
            com=(0, 0, float(L) / 2),
            joint_name=f"j{i + 1}",
        )
        prev, prev_len = name, float(L)
    assert prev is not None
    b.add_site("tip", prev, position=(0, 0, prev_len))
    return b.build()
