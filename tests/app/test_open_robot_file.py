"""A URDF / DH file opened on its own: the default goal sits on the natural end effector (never a
finger) and is a full pose only where the chain can hold one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore import forward_kinematics, site_transforms
from ikcore.problem import GoalKind, Status

ROOT = Path(__file__).parents[2]
DATA = ROOT / "tests" / "data"
SHARED = ROOT.parent / "shared" / "urdf"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"real robot URDFs not found at {SHARED} (../shared/urdf beside the repo)"
)


def _goal(path: Path) -> tuple[str, GoalKind]:
    state = open_scene(path)
    (g,) = state.goals
    m = state.model
    T = site_transforms(m, forward_kinematics(m, state.q))[m.site_index(g.site)]
    target = g.target if g.kind == GoalKind.POSITION else g.target[:3, 3]
    np.testing.assert_allclose(target, T[:3, 3], atol=1e-12)  # the arm starts solved
    return g.site, g.kind


@pytest.mark.parametrize(
    "path, site, kind",
    [
        (DATA / "arm_gripper.urdf", "hand", GoalKind.POSE),  # 6 DOF: a full pose
        (DATA / "two_link.urdf", "tool", GoalKind.POSITION),  # 2 DOF cannot hold a 6-D pose
        (DATA / "mimic_gripper.urdf", "left", GoalKind.POSITION),
        (ROOT / "assets" / "robots" / "ur5.dh", "tool", GoalKind.POSE),
        # the shipped Panda (every clone): the hand's grasp frame, not a finger
        (ROOT / "assets" / "robots" / "panda" / "urdf" / "panda.urdf", "panda_hand_tcp", GoalKind.POSE),
    ],
)
def test_default_goal_of_a_robot_file(path: Path, site: str, kind: GoalKind) -> None:
    """Before: a pose goal on the site moved by most joints, whatever the DOF (two_link got an
    unreachable-in-general 6-D pose goal; arm_gripper's goal sat on a gripper pad)."""
    assert _goal(path) == (site, kind)


@needs_shared
@pytest.mark.parametrize(
    "name, site, kind",
    [
        ("panda", "panda_grasptarget", GoalKind.POSE),  # was panda_leftfinger
        ("sawyer", "right_l6", GoalKind.POSE),
        ("laikago", "FR_lower_leg", GoalKind.POSITION),  # a 3-DOF leg
    ],
)
def test_default_goal_of_real_robots(name: str, site: str, kind: GoalKind) -> None:
    assert _goal(SHARED / f"{name}.urdf") == (site, kind)


W, H = 640, 400


@pytest.fixture(scope="module")
def host():
    with HeadlessHost(W, H) as h:
        yield h


@pytest.mark.parametrize("path", sorted(DATA.glob("*.urdf")), ids=lambda p: p.name)
def test_every_project_urdf_opens_renders_and_shows_its_goal(host: HeadlessHost, path: Path) -> None:
    """Every URDF the tests ship loads, renders headless and starts solved, its goal in view."""
    app = Playground(open_scene(path))
    host.run(app.build, frames=2)
    assert app.state.result is not None and app.state.result.status is Status.CONVERGED
    img = host.read_pixels()
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a picture, not a blank frame
    px, _ = app.state.camera.project(app.end_effector(), W, H)
    assert 0 <= px[0, 0] < W and 0 <= px[0, 1] < H
