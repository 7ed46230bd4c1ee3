"""The robot gallery: every robot the ``example-robot-data`` package ships, set up for IK.

``pip install ikplay[robots]`` (or ``make robots``) installs `example-robot-data
<https://pypi.org/project/example-robot-data/>`_ (BSD-3-Clause; each robot keeps its own
licence), a 131 MB wheel of URDF / SRDF files and meshes. Its files live in the wheel's
``cmeel.prefix/share/example-robot-data/robots/<package>/`` folders (found through
:mod:`importlib.metadata`; nothing is fetched at run time). This module is pure (no GL): it lists
the robots (:data:`GALLERY`, :func:`list_robots`) and opens one (:func:`open_robot`,
:func:`gallery_scene`):

* **the model**: the URDF through :func:`ikcore.io.urdf.import_urdf` — the root **fixed** for
  arms, hands, mobile bases and benches, **free** (6 DOF) for legged robots, humanoids and
  flying robots; turned Z-up (:data:`~ikcore.io.scene_model.UP_AXES`: the ``human`` model is Y-up) and
  lifted so that the lowest foot stands on z = 0; its rest pose is the **home** posture: the
  SRDF's named ``group_state`` (``half_sitting``, ``standing``, ``default`` ...) where there is
  one, else the URDF's zero pose clipped to the limits;
* **end effectors**: the SRDF's ``<end_effector>`` and ``<gripper>`` links where the SRDF names
  any; else (or for a legged robot whose SRDF names only feet) the tips of the movable chains
  (:func:`ikcore.io.end_effector.chain_tips`: never a finger), without cameras and other sensors, heads
  and wheels; a few robots name theirs in the catalogue (:attr:`GalleryRobot.end_effectors`);
* **goals**: for legged robots and humanoids every foot is **planted** (flat-footed humanoids:
  a hard pose; point feet: a hard position) at its home pose, the centre of mass is held over
  the support (xy), and each other end effector gets a soft goal; arms get one goal per end
  effector — a full pose where at least 6 joints move it, else a position — all placed where
  the home pose puts them, so the robot opens solved.

A scene refers to a gallery robot by name: ``"model": {"robot": "example-robot-data:talos"}``;
saving such a scene writes that reference, never the meshes or the URDF. Without the extra,
opening one raises :class:`~ikcore.errors.MissingExtraError` naming the fix.
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np
from numpy.typing import NDArray

from .errors import MissingExtraError, unknown_name
from .model import Model

if TYPE_CHECKING:
    from .io.visuals import RobotVisuals

__all__ = [
    "DISTRIBUTION",
    "EXCLUDED",
    "GALLERY",
    "INSTALL_HINT",
    "LEGGED_SOLVER_PARAMS",
    "PREFIX",
    "GalleryRobot",
    "RobotSetup",
    "data_dir",
    "gallery_scene",
    "list_robots",
    "main",
    "open_robot",
    "parse_reference",
]

Array = NDArray[np.float64]

#: the PyPI distribution that ships the robots
DISTRIBUTION = "example-robot-data"
#: how a scene names a gallery robot: ``PREFIX + name``
PREFIX = "example-robot-data:"
#: the one line that installs the gallery (every "missing" message names it)
INSTALL_HINT = "pip install ikplay[robots]  (in a checkout: make robots)"
#: where the robots are inside the installed distribution
_ROBOTS_SUBDIR = "cmeel.prefix/share/example-robot-data/robots"

KINDS = ("arm", "legged", "humanoid", "hand", "mobile", "flying", "bench")
#: kinds whose root floats on a 6-DOF free joint (and whose feet are planted when they have any)
FREE_ROOT_KINDS = ("legged", "humanoid", "flying")


@dataclass(frozen=True)
class GalleryRobot:
    """One gallery entry: where its files are inside the distribution, and how it is set up."""

    name: str
    package: str
    """folder under ``robots/`` (``talos_data``)."""
    urdf: str
    """URDF path in the package folder (``robots/talos_reduced.urdf``)."""
    srdf: str | None = None
    """SRDF path in the package folder, or None."""
    kind: str = "arm"
    """one of :data:`KINDS`: decides the root joint and the goals."""
    posture: str | None = None
    """the SRDF ``group_state`` that is home (None: the SRDF's first, or the zero pose)."""
    up: str = "z"
    """the file's up axis (:data:`~ikcore.io.scene_model.UP_AXES`)."""
    end_effectors: tuple[str, ...] = ()
    """links that are the end effectors, when the SRDF / the chain tips would not pick them."""
    feet: tuple[str, ...] = ()
    """links that are the feet, when their names do not say ``foot`` / ``sole`` / ``toe`` ..."""
    title: str = ""
    """a few words for the list (the maker and model)."""

    @property
    def free_root(self) -> bool:
        """True for kinds whose base moves (legged, humanoid, flying)."""
        return self.kind in FREE_ROOT_KINDS

    @property
    def reference(self) -> str:
        """How a scene names this robot (``example-robot-data:talos``)."""
        return PREFIX + self.name


def _r(name, package, urdf, srdf=None, kind="arm", posture=None, **kw) -> tuple[str, GalleryRobot]:
    return name, GalleryRobot(name, package, urdf, srdf, kind, posture, **kw)


# Alex's SRDFs name "LeftGripperYaw", its URDFs "LeftGripperYawLink"
_ALEX = ("LeftGripperYawLink", "RightGripperYawLink")

#: every robot example-robot-data 6 ships as a URDF, by name (the names of its own loaders where
#: it has one). :data:`EXCLUDED` lists the URDF files that are not entries, with the reason.
# fmt: off
GALLERY: dict[str, GalleryRobot] = dict(
    [
        _r("a1", "a1_description", "urdf/a1.urdf", "srdf/a1.srdf", "legged", "standing", title="Unitree A1"),
        _r("alex_nub_hands", "alex_description", "urdf/alex_nub_hands.urdf", "srdf/alex_nub_hands.srdf", "arm", "default", end_effectors=_ALEX, title="Boardwalk Robotics Alex upper body, nub hands"),
        _r("alex_psyonic_hands", "alex_description", "urdf/alex_psyonic_hands.urdf", "srdf/alex_psyonic_hands.srdf", "arm", "default", end_effectors=_ALEX, title="Boardwalk Robotics Alex upper body, Psyonic hands"),
        _r("alex_sake_hands", "alex_description", "urdf/alex_sake_hands.urdf", "srdf/alex_sake_hands.srdf", "arm", "default", end_effectors=_ALEX, title="Boardwalk Robotics Alex upper body, Sake grippers"),
        _r("alexander", "alexander_description", "urdf/alexander_v1.lowerBodyOnly.urdf", "srdf/alexander.srdf", "humanoid", "default", feet=("LEFT_FOOT", "RIGHT_FOOT"), title="IHMC Alexander legs"),
        _r("allegro_left_hand", "allegro_hand_description", "urdf/allegro_left_hand.urdf", None, "hand", title="Wonik Allegro hand, left"),
        _r("allegro_right_hand", "allegro_hand_description", "urdf/allegro_right_hand.urdf", None, "hand", title="Wonik Allegro hand, right"),
        _r("anymal", "anymal_b_simple_description", "robots/anymal.urdf", "srdf/anymal.srdf", "legged", "standing", title="ANYbotics ANYmal B"),
        _r("anymal_kinova", "anymal_b_simple_description", "robots/anymal-kinova.urdf", "srdf/anymal-kinova.srdf", "legged", "standing_with_arm_up", title="ANYmal B with a Kinova arm"),
        _r("anymal_c", "anymal_c_simple_description", "urdf/anymal.urdf", "srdf/anymal.srdf", "legged", "standing", title="ANYbotics ANYmal C"),
        _r("asr_twodof", "asr_twodof_description", "urdf/TwoDofs.urdf", None, "arm", title="a 2-DOF qbmove arm"),
        _r("b1", "b1_description", "urdf/b1.urdf", "srdf/b1.srdf", "legged", "standing", title="Unitree B1"),
        _r("b1_z1", "b1_description", "urdf/b1-z1.urdf", "srdf/b1-z1.srdf", "legged", "standing_with_arm_home", title="Unitree B1 with a Z1 arm"),
        _r("baxter", "baxter_description", "urdf/baxter.urdf", "srdf/baxter_manipulation.srdf", "arm", "neutral", title="Rethink Baxter"),
        _r("bolt", "bolt_description", "robots/bolt.urdf", "srdf/bolt.srdf", "legged", "standing", title="ODRI Bolt biped"),
        _r("borinot", "borinot_description", "urdf/borinot_flying_arm_2.urdf", "srdf/borinot_flying_arm_2.srdf", "flying", "home", title="Borinot aerial robot with a 2-DOF arm"),
        _r("centauro", "centauro_description", "urdf/centauro.urdf", "srdf/centauro.srdf", "legged", "homing_nominal", end_effectors=("ball1_tip", "ball2_tip"), feet=("wheel_1", "wheel_2", "wheel_3", "wheel_4"), title="IIT Centauro"),
        _r("double_pendulum", "double_pendulum_description", "urdf/double_pendulum.urdf", None, "bench", title="a double pendulum"),
        _r("double_pendulum_continuous", "double_pendulum_description", "urdf/double_pendulum_continuous.urdf", None, "bench", title="a double pendulum, unlimited joints"),
        _r("double_pendulum_simple", "double_pendulum_description", "urdf/double_pendulum_simple.urdf", None, "bench", title="a double pendulum, simple geometry"),
        _r("finger_edu", "finger_edu_description", "robots/finger_edu.urdf", "srdf/finger_edu.srdf", "arm", "hanging", title="ODRI FingerEdu (3-DOF)"),
        _r("g1", "g1_description", "urdf/g1_29dof_rev_1_0.urdf", None, "humanoid", title="Unitree G1 (29 DOF)"),
        _r("g1_with_hand", "g1_description", "urdf/g1_29dof_with_hand_rev_1_0.urdf", None, "humanoid", end_effectors=("left_hand_palm_link", "right_hand_palm_link"), title="Unitree G1 with hands"),
        _r("go1", "go1_description", "urdf/go1.urdf", "srdf/go1.srdf", "legged", "standing", title="Unitree Go1"),
        _r("go2", "go2_description", "urdf/go2.urdf", "srdf/go2.srdf", "legged", "standing", title="Unitree Go2"),
        _r("hector", "hector_description", "robots/quadrotor_base.urdf", None, "flying", title="Hector quadrotor"),
        _r("hextilt", "hextilt_description", "urdf/hextilt_flying_arm_5.urdf", "srdf/hextilt_flying_arm_5.srdf", "flying", "home", title="Hextilt aerial robot with a 5-DOF arm"),
        _r("human", "human_description", "robots/human.urdf", None, "humanoid", up="y", title="a human body model"),
        _r("hyq", "hyq_description", "robots/hyq_no_sensors.urdf", "srdf/hyq.srdf", "legged", "standing", title="IIT HyQ"),
        _r("icub", "icub_description", "robots/icub.urdf", "srdf/icub.srdf", "humanoid", "half_sitting", end_effectors=("l_gripper", "r_gripper"), title="IIT iCub"),
        _r("icub_reduced", "icub_description", "robots/icub_reduced.urdf", "srdf/icub.srdf", "humanoid", "half_sitting", end_effectors=("l_gripper", "r_gripper"), title="IIT iCub, reduced"),
        _r("iris", "iris_description", "robots/iris_simple.urdf", None, "flying", title="Iris quadrotor (RotorS)"),
        _r("kinova", "kinova_description", "robots/kinova.urdf", "srdf/kinova.srdf", "arm", "arm_up", title="Kinova Jaco 2 (6-DOF, j2s6s200)"),
        _r("laikago", "laikago_description", "urdf/laikago.urdf", None, "legged", title="Unitree Laikago"),
        _r("panda", "panda_description", "urdf/panda.urdf", "srdf/panda.srdf", "arm", "default", title="Franka Emika Panda"),
        _r("panda_collision", "panda_description", "urdf/panda_collision.urdf", "srdf/panda.srdf", "arm", "default", title="Panda, collision meshes"),
        _r("pr2", "pr2_description", "urdf/pr2.urdf", "srdf/pr2.srdf", "mobile", "tuck_left_arm", title="Willow Garage PR2"),
        _r("quadruped", "quadruped_description", "urdf/quadruped.urdf", None, "legged", title="a simple quadruped"),
        _r("romeo", "romeo_description", "urdf/romeo.urdf", "srdf/romeo.srdf", "humanoid", "half_sitting", title="Aldebaran Romeo"),
        _r("romeo_small", "romeo_description", "urdf/romeo_small.urdf", "srdf/romeo_small.srdf", "humanoid", "half_sitting", end_effectors=("l_gripper", "r_gripper"), title="Romeo, fewer joints"),
        _r("romeo_laas_small", "romeo_description", "urdf/romeo_laas_small.urdf", "srdf/romeo_small.srdf", "humanoid", "half_sitting", end_effectors=("l_gripper", "r_gripper"), title="Romeo, LAAS version"),
        _r("simple_humanoid", "simple_humanoid_description", "urdf/simple_humanoid.urdf", "srdf/simple_humanoid.srdf", "humanoid", "half_sitting", end_effectors=("r_wrist", "l_wrist"), title="a simple humanoid"),
        _r("simple_humanoid_classical", "simple_humanoid_description", "urdf/simple_humanoid_classical.urdf", "srdf/simple_humanoid_classical.srdf", "humanoid", "half_sitting", end_effectors=("r_wrist", "l_wrist"), title="a simple humanoid, classical joints"),
        _r("so100", "so_arm_description", "urdf/so100.urdf", None, "arm", title="SO-ARM100"),
        _r("so101", "so_arm_description", "urdf/so101.urdf", None, "arm", title="SO-ARM101"),
        _r("solo8", "solo_description", "robots/solo.urdf", "srdf/solo.srdf", "legged", "standing", title="ODRI Solo 8"),
        _r("solo12", "solo_description", "robots/solo12.urdf", "srdf/solo.srdf", "legged", "standing", title="ODRI Solo 12"),
        _r("talos", "talos_data", "robots/talos_reduced.urdf", "srdf/talos.srdf", "humanoid", "half_sitting", title="PAL Talos"),
        _r("talos_box", "talos_data", "robots/talos_reduced_box.urdf", "srdf/talos.srdf", "humanoid", "half_sitting", title="Talos, box collisions"),
        _r("talos_reduced_corrected", "talos_data", "robots/talos_reduced_corrected.urdf", "srdf/talos.srdf", "humanoid", "half_sitting", title="Talos, corrected inertias"),
        _r("talos_full", "talos_data", "robots/talos_full_v2.urdf", "srdf/talos.srdf", "humanoid", "half_sitting", title="Talos with finger joints"),
        _r("talos_full_box", "talos_data", "robots/talos_full_v2_box.urdf", "srdf/talos.srdf", "humanoid", "half_sitting", title="Talos with finger joints, box collisions"),
        _r("talos_arm", "talos_data", "robots/talos_left_arm.urdf", "srdf/talos.srdf", "arm", "half_sitting", end_effectors=("gripper_left_base_link",), title="the left arm of Talos"),
        _r("tiago", "tiago_description", "robots/tiago.urdf", None, "mobile", end_effectors=("arm_tool_link",), title="PAL TIAGo"),
        _r("tiago_dual", "tiago_description", "robots/tiago_dual.urdf", None, "mobile", end_effectors=("arm_left_tool_link", "arm_right_tool_link"), title="PAL TIAGo dual-arm"),
        _r("tiago_no_hand", "tiago_description", "robots/tiago_no_hand.urdf", None, "mobile", end_effectors=("arm_tool_link",), title="TIAGo without a hand"),
        _r("tiago_pro", "tiago_pro_description", "robots/tiago_pro.urdf", None, "mobile", end_effectors=("arm_left_tool_link", "arm_right_tool_link"), title="PAL TIAGo Pro"),
        _r("ur3", "ur_description", "urdf/ur3_robot.urdf", None, "arm", title="Universal Robots UR3"),
        _r("ur3_gripper", "ur_description", "urdf/ur3_gripper.urdf", "srdf/ur3_gripper.srdf", "arm", title="UR3 with a gripper"),
        _r("ur3_limited", "ur_description", "urdf/ur3_joint_limited_robot.urdf", None, "arm", title="UR3, joint-limited"),
        _r("ur5", "ur_description", "urdf/ur5_robot.urdf", "srdf/ur5.srdf", "arm", title="Universal Robots UR5"),
        _r("ur5_gripper", "ur_description", "urdf/ur5_gripper.urdf", "srdf/ur5_gripper.srdf", "arm", title="UR5 with a gripper"),
        _r("ur5_limited", "ur_description", "urdf/ur5_joint_limited_robot.urdf", "srdf/ur5_joint_limited_robot.srdf", "arm", title="UR5, joint-limited"),
        _r("ur10", "ur_description", "urdf/ur10_robot.urdf", None, "arm", title="Universal Robots UR10"),
        _r("ur10_limited", "ur_description", "urdf/ur10_joint_limited_robot.urdf", None, "arm", title="UR10, joint-limited"),
        _r("xarm7", "xarm_description", "urdf/xarm7.urdf", "srdf/xarm7.srdf", "arm", "home", title="UFactory xArm 7"),
        _r("z1", "z1_description", "urdf/z1.urdf", "srdf/z1.srdf", "arm", "arm_up", title="Unitree Z1"),
    ]
)
# fmt: on

#: URDF files of the distribution that are not gallery entries, and why (a test keeps this list
#: and :data:`GALLERY` together covering every URDF the installed package ships).
EXCLUDED: dict[str, str] = {
    "iris_description/robots/iris.urdf": "its rotor joints' limits (±1e16) are refused; the gallery's iris is iris_simple.urdf",
    "ur_description/urdf/ur3.urdf": "a wrapper without links (the UR3 is ur3_robot.urdf)",
}
# (cassie_description ships SDF only, with closed chains: not a URDF, so not in the gallery)

_FOOT_NAME = re.compile(r"foot|sole|toe|ankle|contact", re.I)
_NOT_AN_END_EFFECTOR = re.compile(
    r"camera|optical|sensor|imu|range|sonar|laser|lidar|accel|depth|rgb|xtion|stereo|"
    r"head|gaze|neck|display|sellion|wheel|caster|world",
    re.I,
)


# =====================================================================================================
# where the files are
# =====================================================================================================


@functools.cache
def data_dir() -> Path | None:
    """The installed ``robots/`` folder of example-robot-data, or None when it is not installed."""
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return None
    path = Path(str(dist.locate_file(_ROBOTS_SUBDIR)))
    return path if path.is_dir() else None


def _require_dir() -> Path:
    d = data_dir()
    if d is None:
        raise MissingExtraError(
            f"the robot gallery needs the {DISTRIBUTION!r} package, which is not installed; "
            f"install it with: {INSTALL_HINT}"
        )
    return d


def parse_reference(ref: str) -> str:
    """``"example-robot-data:talos"`` → ``"talos"`` (UnknownNameError for an unknown robot or
    source, listing the valid ones)."""
    if not ref.startswith(PREFIX):
        raise unknown_name("robot reference", ref, [PREFIX + n for n in list(GALLERY)[:5]] + ["..."])
    name = ref[len(PREFIX) :]
    if name not in GALLERY:
        raise unknown_name("gallery robot", name, GALLERY)
    return name


def list_robots() -> list[GalleryRobot]:
    """Every gallery entry, by name (works without the extra: the catalogue is code)."""
    return [GALLERY[n] for n in sorted(GALLERY)]


def entry(name: str) -> GalleryRobot:
    """The gallery entry ``name`` (a bare name or ``example-robot-data:NAME``)."""
    if name.startswith(PREFIX):
        return GALLERY[parse_reference(name)]
    if name not in GALLERY:
        raise unknown_name("gallery robot", name, GALLERY)
    return GALLERY[name]


def files(robot: GalleryRobot) -> tuple[Path, Path | None]:
    """``(urdf, srdf or None)`` installed paths (MissingExtraError without the extra)."""
    base = _require_dir() / robot.package
    return base / robot.urdf, (base / robot.srdf if robot.srdf else None)


@functools.cache
def licence(robot_name: str) -> tuple[str, str]:
    """``(SPDX id, text)`` of a robot's licence: the id from its package README's ``license:``
    line, the text of its LICENSE file where the package has one, else the README (which names
    the upstream and the licence). Plus the distribution's own BSD-3-Clause notice."""
    r = entry(robot_name)
    base = _require_dir() / r.package
    readme = base / "README.md"
    text = readme.read_text(encoding="utf-8", errors="replace") if readme.is_file() else ""
    m = re.search(r"^\s*licen[cs]e\s*:\s*(.+?)\s*$", text, re.I | re.M)
    spdx = m.group(1) if m else "unknown"
    lic = base / "LICENSE"
    body = lic.read_text(encoding="utf-8", errors="replace") if lic.is_file() else text
    return spdx, body.strip()


# =====================================================================================================
# opening one
# =====================================================================================================


@dataclass(frozen=True)
class RobotSetup:
    """A gallery robot opened for IK (what :func:`open_robot` returns)."""

    robot: GalleryRobot
    model: Model
    """the model; its rest pose is home (the free root, if any, at q = 0)."""
    end_effectors: tuple[str, ...]
    """site names of the end effectors that are not feet (hands, tools)."""
    feet: tuple[str, ...]
    """site names of the planted feet (legged robots and humanoids)."""
    flat_feet: bool
    """True when the feet are planted by their full pose (soles), False by position (point feet)."""
    warnings: tuple[str, ...]
    urdf: Path
    srdf: Path | None
    visuals: RobotVisuals | None = None
    """the URDF's visual shapes (meshes resolved inside the installed package; never copied)."""

    @property
    def home(self) -> Array:
        """(nq,) the home configuration (the model's rest pose)."""
        return np.array(self.model.rest)


def _posture(model: Model, values: dict[str, tuple[float, ...]], warnings: list[str], where: str) -> Array:
    """The rest pose with the SRDF's 1-DOF joint values set (clipped to the limits)."""
    q = np.array(model.rest, dtype=float)
    for jn, v in values.items():
        try:
            j = model.joint_index(jn)
        except Exception:
            continue  # the SRDF serves several URDFs (solo8 / solo12): joints one lacks are skipped
        if model.q_width[j] != 1 or len(v) != 1:
            continue  # a free joint's 7 numbers: the root is placed by the feet instead
        k = int(model.q_start[j])
        x = float(np.clip(v[0], model.lower[k], model.upper[k]))
        if abs(x - v[0]) > 1e-9:
            warnings.append(f"{where}: joint {jn!r}: home value {v[0]:g} clipped to its limits")
        q[k] = x
    return q


@functools.cache
def open_robot(name: str) -> RobotSetup:
    """Open a gallery robot for IK (see the module docstring). Cached: the model is immutable.

    Raises :class:`~ikcore.errors.MissingExtraError` without the extra, UnknownNameError for a
    name not in :data:`GALLERY`, FileFormatError if an installed file cannot be read.
    """
    from .io.end_effector import chain_tips
    from .io.scene_model import up_transform
    from .io.srdf import load_srdf
    from .io.urdf import import_urdf
    from .kinematics import forward_kinematics, site_positions

    robot = entry(name)
    urdf, srdf_path = files(robot)
    srdf = load_srdf(srdf_path) if srdf_path is not None else None
    warnings: list[str] = []
    R_up = up_transform(robot.up)
    first = import_urdf(urdf, root_free=robot.free_root, root=R_up)
    m0 = first.model
    links = set(m0.body_names)

    # ---- which links are end effectors and feet -------------------------------------------------
    srdf_links: list[str] = []
    if srdf is not None:
        srdf_links = [e.link for e in srdf.end_effectors] + [g.link for g in srdf.grippers]
        for ln in dict.fromkeys(srdf_links):
            if ln not in links:
                warnings.append(f"{srdf_path}: SRDF link {ln!r} is not a link of {urdf.name}; not used")
        srdf_links = [ln for ln in dict.fromkeys(srdf_links) if ln in links]
    tips = [
        (n, b, is_site)
        for n, b, is_site in chain_tips(m0)
        if not _NOT_AN_END_EFFECTOR.search(n) or _FOOT_NAME.search(n)
    ]
    # every site of a freshly imported URDF is named like its link (leaf links, a hand)
    tip_links = [n for n, _, _ in tips]
    legged = robot.kind in ("legged", "humanoid")

    def is_foot(link: str) -> bool:
        return link in robot.feet or (not robot.feet and bool(_FOOT_NAME.search(link)))

    if robot.feet:
        feet_links = [ln for ln in robot.feet if ln in links]
    elif legged:
        feet_links = [ln for ln in srdf_links if is_foot(ln)] or [ln for ln in tip_links if is_foot(ln)]
    else:
        feet_links = []
    if robot.end_effectors:
        hand_links = [ln for ln in robot.end_effectors if ln in links]
    else:
        hand_links = [ln for ln in srdf_links if ln not in feet_links]
        if not hand_links and not (srdf_links and not legged):
            hand_links = [ln for ln in tip_links if ln not in feet_links and not (legged and is_foot(ln))]
    # every chosen link gets a site named like it: a leaf link has one, the others are added
    extra = {
        ln: (ln, np.zeros(3))
        for ln in dict.fromkeys([*feet_links, *hand_links])
        if m0.children[m0.body_index(ln)]
    }
    imp = import_urdf(urdf, root_free=robot.free_root, root=R_up, sites=extra) if extra else first
    model = imp.model
    warnings.extend(imp.warnings)
    feet, hands = tuple(feet_links), tuple(hand_links)

    # ---- home: the SRDF posture, feet on the ground ---------------------------------------------
    q = np.array(model.rest, dtype=float)
    if srdf is not None and srdf.postures:
        state = robot.posture if robot.posture in srdf.postures else next(iter(srdf.postures))
        q = _posture(model, dict(srdf.postures[state]), warnings, str(srdf_path))
    lift = 0.0
    if feet:
        kin = forward_kinematics(model, q)
        lift = -float(site_positions(model, kin, [model.site_index(s) for s in feet])[:, 2].min())
    if abs(lift) > 0:
        T_root = R_up.copy()
        T_root[2, 3] += lift
        imp = import_urdf(urdf, root_free=robot.free_root, root=T_root, sites=extra)
        model = imp.model
    model = replace(model, rest=_frozen(model.clip_to_limits(q)))
    # messages name the files as the package does ("example-robot-data/talos_data/..."), not by
    # the install's absolute path
    root = f"{_require_dir()}{os.sep}"
    shown = tuple(w.replace(root, f"{DISTRIBUTION}/") for w in warnings)
    return RobotSetup(
        robot, model, hands, feet, legged and robot.kind == "humanoid", shown, urdf, srdf_path, imp.visuals
    )


def _frozen(a: Array) -> Array:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


def goals_for(setup: RobotSetup, q: Array | None = None):
    """The default goals of a gallery robot at ``q`` (default: home), placed where ``q`` puts
    each site (so the robot starts solved): feet planted, the centre of mass over them (xy),
    then a goal per end effector."""
    from .kinematics import center_of_mass, forward_kinematics, site_transforms
    from .problem import com_goal, foot_plant, pose_goal, position_goal

    m = setup.model
    q = setup.home if q is None else np.asarray(q, dtype=float)
    kin = forward_kinematics(m, q)
    goals = []
    for s in setup.feet:
        T = site_transforms(m, kin, [m.site_index(s)])[0]
        if setup.flat_feet:
            goals.append(foot_plant(s, T, name=s))
        else:
            g = position_goal(s, T[:3, 3], priority=0, name=s)
            goals.append(replace(g, hard=True))
    if setup.feet:
        goals.append(com_goal(center_of_mass(m, kin), axes="xy", name="balance"))
    for s in setup.end_effectors:
        i = m.site_index(s)
        T = site_transforms(m, kin, [i])[0]
        full = int(m.dof_mask[m.site_body[i]].sum()) >= 6
        goals.append(pose_goal(s, T, name=s) if full else position_goal(s, T[:3, 3], name=s))
    return tuple(goals)


LEGGED_SOLVER_PARAMS = {"feasible_trials": True, "stationary_tol": 0.003, "null_space_tol": 0.01}
"""The prioritized solver's settings of a gallery robot with planted feet — the interactive ones
of the humanoid preset (``assets/scenes/humanoid.json``, its damping aside). With the defaults a
drag re-solve of the Talos iterated until the viewer's per-frame budget ran out (10 ms, 7–16
iterations): the rest prior moves 1 % of the way home per iteration (``rest_weight`` 0.01), and
the default ``null_space_tol`` (1e-4 rad) waits for that creep to settle. With 0.01 a met frame
stops once the goals hold (the prior still acts while the goals move); ``feasible_trials`` keeps
the feet on the ground at every iterate and ``stationary_tol`` ends a drag out of reach as soon as
it is first-order optimal (STALLED) instead of creeping to the budget."""


def gallery_scene(name: str):
    """A :class:`~ikcore.io.scene.Scene` of a gallery robot at home with its default goals
    (:func:`goals_for`); the model is kept as the reference ``{"robot": "example-robot-data:NAME"}``
    so saving writes the name, never the files. The solver is ``prioritized`` when feet are
    planted (hard goals), with :data:`LEGGED_SOLVER_PARAMS`, else ``lm``."""
    from .io.scene import Scene
    from .io.scene_fields import check_scene_solver

    setup = open_robot(entry(name).name)
    r = setup.robot
    goals = goals_for(setup)
    scene = Scene(
        model=setup.model,
        goals=goals,
        solver="prioritized" if setup.feet else "lm",
        solver_params=dict(LEGGED_SOLVER_PARAMS) if setup.feet else {},
        description=f"{r.title or r.name} (example-robot-data, {licence(r.name)[0]})",
        name=r.name,
        model_ref={"robot": r.reference},
        settings={"rest_weight": 0.01} if setup.feet else {},
        # a floating base has a continuum of solutions: the ghosts of "every other" would be noise
        display={"show_com": True, "show_solutions": False} if setup.feet else {},
        warnings=setup.warnings,
        visuals=setup.visuals,
    )
    check_scene_solver(scene, r.reference)
    return scene


# =====================================================================================================
# ikplay robots
# =====================================================================================================


def main(argv: Sequence[str] | None = None, *, out: TextIO | None = None) -> int:
    """``ikplay robots``: one line per gallery robot — name, DOF, end effectors, licence."""
    stream = out if out is not None else sys.stdout
    ap = argparse.ArgumentParser(
        prog="ikplay robots",
        description="List the robot gallery (example-robot-data): name, degrees of freedom, end "
        "effectors, licence. Open one with `ikplay robot NAME`.",
    )
    ap.add_argument("--licence", metavar="NAME", help="print one robot's licence text")
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        if args.licence:
            spdx, text = licence(entry(args.licence).name)
            print(f"{args.licence}: {spdx}\n\n{text}", file=stream)
            return 0
        _require_dir()
        rows = []
        for r in list_robots():
            s = open_robot(r.name)
            dof = s.model.nq - (6 if r.free_root else 0)
            ees = ", ".join([*s.feet, *s.end_effectors]) or "-"
            rows.append((r.name, f"{dof}{'+6' if r.free_root else ''}", r.kind, licence(r.name)[0], ees))
    except Exception as exc:
        from .errors import IkError

        if not isinstance(exc, IkError):
            raise
        print(f"ikplay robots: {exc}", file=sys.stderr)
        return 1
    w = [max(len(row[i]) for row in rows) for i in range(4)]
    print(
        f"{'name':{w[0]}}  {'DOF':>{w[1]}}  {'kind':{w[2]}}  {'licence':{w[3]}}  end effectors", file=stream
    )
    for row in rows:
        print(f"{row[0]:{w[0]}}  {row[1]:>{w[1]}}  {row[2]:{w[2]}}  {row[3]:{w[3]}}  {row[4]}", file=stream)
    print(f"{len(rows)} robots; open one with `ikplay robot NAME`", file=stream)
    return 0
