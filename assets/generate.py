"""Regenerate the shipped preset scenes (assets/scenes/*.json) and DH files (assets/robots/).

Run from the repository root: ``.venv/bin/python assets/generate.py``. Every default target is
computed by forward kinematics from a known configuration, so each preset's goals are reachable
(and mutually consistent) by construction. The files are written in the canonical form of
:func:`ikcore.io.scene_to_dict`, so loading and saving them reproduces the same bytes.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ikcore import center_of_mass, forward_kinematics, presets, site_transforms  # noqa: E402
from ikcore.dh import DHRow  # noqa: E402
from ikcore.io import Scene, import_urdf, load_dh, save_scene  # noqa: E402
from ikcore.io._writing import atomic_write_text, dumps_json  # noqa: E402
from ikcore.io.dh_file import dh_to_dict  # noqa: E402
from ikcore.problem import (  # noqa: E402
    com_goal,
    foot_plant,
    loop_closure,
    orientation_goal,
    pose_goal,
    position_goal,
)
from ikcore.spatial import make_transform  # noqa: E402

SCENES = ROOT / "assets" / "scenes"
#: The humanoid preset's solver settings for dragging (issue 13): every trial point projected back
#: onto the feet (held to constraint_tol = 2e-7 m at every iterate); a frame's solve settles once
#: the reach is first-order optimal to 3e-3 (relative gradient; measured on a far drag: 3
#: iterations per frame, the reach within 0.1 mm median / 9 mm worst of a fully settled solve, and
#: the next frame goes on from there); the rest-pose pull stops once its step is below 1e-2 rad
#: (with rest_weight 0.01 it otherwise creeps for hundreds of iterations); damping 0.3 starts
#: where the out-of-reach frames end up (fewer rejected first steps).
HUMANOID_SOLVER_PARAMS = {
    "damping": 0.3,
    "feasible_trials": True,
    "stationary_tol": 3e-3,
    "null_space_tol": 1e-2,
}
ROBOTS = ROOT / "assets" / "robots"


def site_T(model, q, site):
    return site_transforms(model, forward_kinematics(model, q))[model.site_index(site)]


def r(x, nd=6):
    """Round targets so the files stay readable (the goals stay reachable to ~1e-6 m)."""
    return np.round(np.asarray(x, dtype=float), nd)


def rot_r(R):
    """A rounded target rotation, re-orthonormalised so the file holds an exact rotation."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    return U @ Vt


def pose_r(T):
    out = np.eye(4)
    out[:3, :3] = rot_r(T[:3, :3])
    out[:3, 3] = r(T[:3, 3])
    return out


def cam(target, distance, az, el, ortho=False, half=None):
    c = {
        "target": [float(v) for v in target],
        "distance": distance,
        "azimuth": az,
        "elevation": el,
        "ortho": ortho,
    }
    if half is not None:
        c["ortho_half_height"] = half
    return c


def write_dh() -> None:
    ROBOTS.mkdir(parents=True, exist_ok=True)
    panda_table = presets.PANDA_DH
    rows = [
        DHRow(
            a=a,
            alpha=al,
            d=d,
            theta=0.0,
            lower=float(presets.PANDA_LOWER[i]),
            upper=float(presets.PANDA_UPPER[i]),
            name=f"panda_link{i + 1}",
        )
        for i, (a, al, d) in enumerate(panda_table)
    ]
    d = dh_to_dict(
        "panda",
        rows,
        convention="modified",
        tool=make_transform((0, 0, 0.107)),
        site="flange",
        description="Franka Emika Panda: Franka's published modified (Craig) DH table and joint limits",
    )
    atomic_write_text(ROBOTS / "panda.dh.json", dumps_json(d))
    ur5_table = presets.UR5_DH
    lim = 2 * math.pi
    rows = [
        DHRow(a=a, alpha=al, d=d, theta=0.0, lower=-lim, upper=lim, name=f"ur5_link{i + 1}")
        for i, (a, al, d) in enumerate(ur5_table)
    ]
    d = dh_to_dict(
        "ur5",
        rows,
        convention="standard",
        site="tool",
        description="Universal Robots UR5: the published standard DH table, joints ±360°",
    )
    atomic_write_text(ROBOTS / "ur5.dh.json", dumps_json(d))
    text = [
        "# Universal Robots UR5, standard DH (Universal Robots' published table), angles in degrees",
        "name: ur5",
        "convention: standard",
        "angles: deg",
        "site: tool",
        "#   a          alpha   d          theta  kind      lower   upper  name",
    ]
    for i, (a, al, dd) in enumerate(ur5_table):
        text.append(
            f"    {a:<10g} {math.degrees(al):<7g} {dd:<10g} 0      revolute  -360    360    ur5_link{i + 1}"
        )
    atomic_write_text(ROBOTS / "ur5.dh", "\n".join(text) + "\n")


def scenes() -> list[tuple[str, Scene]]:
    out = []

    m = presets.two_link_arm()
    q = np.array([0.5, 1.0])
    out.append(
        (
            "two_link",
            Scene(
                model=m,
                model_ref={"preset": "two_link_arm"},
                name="two_link",
                description="The lecture's 2-segment arm in 2D (Z-up, x–z plane) with the analytic solver",
                goals=(position_goal("tip", r(site_T(m, q, "tip")[:3, 3])),),
                solver="two_link",
                camera=cam((0, 0, 0.8), 5.0, -90.0, 0.0, ortho=True, half=1.6),
                display={"view": "2d", "plane": "xz", "show_workspace": True},
            ),
        )
    )

    m = presets.three_link_planar()
    q = np.array([0.3, 0.8, 0.6])
    T = site_T(m, q, "tip")
    out.append(
        (
            "three_link_planar",
            Scene(
                model=m,
                model_ref={"preset": "three_link_planar"},
                name="three_link_planar",
                description="A 3-link planar arm reaching a point with a given tip orientation",
                goals=(
                    position_goal("tip", r(T[:3, 3])),
                    orientation_goal("tip", rot_r(T[:3, :3]), weight=0.5),
                ),
                solver="dls",
                camera=cam((0, 0, 1.0), 6.0, -90.0, 0.0, ortho=True, half=2.0),
                display={"view": "2d", "plane": "xz"},
            ),
        )
    )

    m = presets.planar_chain(10)
    q = np.full(10, 0.25)
    out.append(
        (
            "chain10",
            Scene(
                model=m,
                model_ref={"preset": "planar_chain", "args": {"n": 10}},
                name="chain10",
                description="A 10-link planar chain for comparing FABRIK with the Jacobian methods",
                goals=(position_goal("tip", r(site_T(m, q, "tip")[:3, 3])),),
                solver="fabrik",
                camera=cam((0, 0, 4.0), 25.0, -90.0, 0.0, ortho=True, half=8.0),
                display={"view": "2d", "plane": "xz"},
            ),
        )
    )

    # the shipped Panda (example-robot-data's panda_description, with its meshes): the goal on the
    # hand's grasp frame (panda_hand_tcp, 0.1034 m beyond the hand: between the finger tips), the
    # fingers locked half open (they do not move the grasp frame)
    m = import_urdf(ROBOTS / "panda" / "urdf" / "panda.urdf").model
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6, 0.02, 0.02])
    ready = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.02, 0.02]
    out.append(
        (
            "panda",
            Scene(
                model=m,
                model_ref={"urdf": "../robots/panda/urdf/panda.urdf"},
                name="panda",
                description="Franka Emika Panda with its meshes (URDF, real limits): full pose goal on the grasp frame",
                goals=(pose_goal("panda_hand_tcp", pose_r(site_T(m, q, "panda_hand_tcp"))),),
                solver="lm",
                q=np.array(ready),
                settings={"locked": ["panda_finger_joint1", "panda_finger_joint2"]},
                camera=cam((0.15, 0, 0.45), 1.7, -50.0, 20.0),
            ),
        )
    )

    m = load_dh(ROBOTS / "panda.dh.json")
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])
    ready = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
    out.append(
        (
            "panda_dh",
            Scene(
                model=m,
                model_ref={"dh": "../robots/panda.dh.json"},
                name="panda_dh",
                description="Franka Emika Panda (7 DOF, Franka's DH parameters and limits): full pose goal",
                goals=(pose_goal("flange", pose_r(site_T(m, q, "flange"))),),
                solver="lm",
                q=np.array(ready),
                camera=cam((0, 0, 0.5), 2.2, -50.0, 20.0),
            ),
        )
    )

    m = load_dh(ROBOTS / "ur5.dh.json")
    q = np.array([0.4, -1.2, 1.4, -1.6, -1.57, 0.3])
    out.append(
        (
            "ur5",
            Scene(
                model=m,
                model_ref={"dh": "../robots/ur5.dh.json"},
                name="ur5",
                description="UR5-like 6-DOF industrial arm (published standard DH): full pose goal",
                goals=(pose_goal("tool", pose_r(site_T(m, q, "tool"))),),
                solver="dls",
                q=np.array([0.0, -1.570796, 1.570796, -1.570796, -1.570796, 0.0]),
                camera=cam((0, 0, 0.3), 2.2, -60.0, 20.0),
            ),
        )
    )

    m = presets.humanoid()
    rest = m.rest.copy()
    kin0 = forward_kinematics(m, rest)
    q = rest.copy()
    for joint, vals in (
        ("l_shoulder", (0.0, -1.3, 0.0)),
        ("r_shoulder", (0.0, -0.9, 0.3)),
        ("l_elbow", (-0.9,)),
        ("r_elbow", (-1.2,)),
    ):
        q[m.joint_slice(joint)] = vals
    kin = forward_kinematics(m, q)
    Ts = site_transforms(m, kin)
    feet = site_transforms(m, kin0)
    com = center_of_mass(m, kin)
    goals = (
        foot_plant("l_sole", pose_r(feet[m.site_index("l_sole")]), name="left foot"),
        foot_plant("r_sole", pose_r(feet[m.site_index("r_sole")]), name="right foot"),
        position_goal("l_palm", r(Ts[m.site_index("l_palm")][:3, 3]), name="left hand"),
        position_goal("r_palm", r(Ts[m.site_index("r_palm")][:3, 3]), name="right hand"),
        com_goal(r(com), axes="xy", name="balance"),
    )
    out.append(
        (
            "humanoid",
            Scene(
                model=m,
                model_ref={"preset": "humanoid"},
                name="humanoid",
                description="A humanoid: feet planted, hands reaching, centre of mass kept over the feet",
                goals=goals,
                # the feet are hard goals: only the null-space solver keeps them exactly planted
                # (DLS & co. refuse hard goals among several); tuned for dragging: every trial point
                # projected back onto the feet, settled once the reach is first-order optimal
                solver="prioritized",
                solver_params=dict(HUMANOID_SOLVER_PARAMS),
                settings={"rest_weight": 0.01},
                camera=cam((0, 0, 0.9), 4.0, -60.0, 15.0),
                display={"show_com": True},
            ),
        )
    )

    m = presets.four_bar_linkage()
    q0 = presets.four_bar_closed_q(0.3)
    q1 = presets.four_bar_closed_q(1.2)
    out.append(
        (
            "four_bar",
            Scene(
                model=m,
                model_ref=None,
                name="four_bar",
                description="A four-bar linkage: a closed loop (tree + loop-closure goal), drag the coupler",
                goals=(
                    loop_closure("coupler_end", "rocker_end", name="loop"),
                    position_goal(
                        "coupler_point", r(site_T(m, q1, "coupler_point")[:3, 3]), name="coupler point"
                    ),
                ),
                solver="prioritized",  # the loop closure is hard: DLS & co. refuse it among two goals
                q=q0,
                camera=cam((0.5, 0, 0.5), 5.0, -90.0, 0.0, ortho=True, half=1.2),
                display={"view": "2d", "plane": "xz"},
            ),
        )
    )

    m = presets.ball_arm()
    q = np.array([0.4, 0.2, 0.1, -1.2, 0.2, 0.1, 0.0])
    out.append(
        (
            "ball_arm",
            Scene(
                model=m,
                model_ref={"preset": "ball_arm"},
                name="ball_arm",
                description="Shoulder (ball), elbow (pin), wrist (ball): a 7-DOF human-like arm, pose goal",
                goals=(pose_goal("palm", pose_r(site_T(m, q, "palm"))),),
                solver="dls",
                camera=cam((0, 0, 0.9), 2.0, -60.0, 15.0),
            ),
        )
    )

    m = presets.telescoping_arm()
    q = np.array([0.5, 0.4, -0.8, 0.3])
    out.append(
        (
            "telescoping",
            Scene(
                model=m,
                model_ref={"preset": "telescoping_arm"},
                name="telescoping",
                description="A telescoping arm: pin, prism, pin, prism (prismatic limits shown)",
                goals=(position_goal("tip", r(site_T(m, q, "tip")[:3, 3])),),
                solver="dls",
                camera=cam((0, 0, 0.8), 5.0, -90.0, 0.0, ortho=True, half=1.6),
                display={"view": "2d", "plane": "xz"},
            ),
        )
    )

    m = presets.tentacle(32)
    q = 0.35 * np.sin(np.arange(32) / 3.0)
    out.append(
        (
            "tentacle",
            Scene(
                model=m,
                model_ref={"preset": "tentacle", "args": {"n": 32}},
                name="tentacle",
                description="A 32-link 3D tentacle (pins alternately about x and y) for CCD and FABRIK",
                goals=(position_goal("tip", r(site_T(m, q, "tip")[:3, 3])),),
                solver="ccd",
                camera=cam((0, 0, 1.2), 5.0, -60.0, 15.0),
            ),
        )
    )
    return out


def main() -> None:
    write_dh()
    SCENES.mkdir(parents=True, exist_ok=True)
    for name, scene in scenes():
        # model references are written relative to the scenes folder
        save_scene(Scene(**{**scene.__dict__, "source": SCENES / f"{name}.json"}), SCENES / f"{name}.json")
        print("wrote", SCENES / f"{name}.json")


if __name__ == "__main__":
    main()
