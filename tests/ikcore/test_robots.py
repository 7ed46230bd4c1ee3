"""The robot gallery (ikcore.robots, ikcore.io.srdf): every robot example-robot-data ships loads,
passes `ikplay check` and solves a reachable target on each of its end effectors from home.

The gallery is the optional extra ``ikplay[robots]``; the test setup (``make test``, CI) installs
it, so these tests require it: without it they fail with the install line, never skip.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest

from ikcore import robots
from ikcore.errors import FileFormatError, MissingExtraError, UnknownNameError
from ikcore.io.check import check_file
from ikcore.io.check import main as check_main
from ikcore.io.end_effector import _FINGER_NAME
from ikcore.io.scene import load_scene, save_scene, scene_from_dict
from ikcore.io.scene_model import up_transform
from ikcore.io.srdf import parse_srdf
from ikcore.kinematics import center_of_mass, forward_kinematics, site_transforms
from ikcore.model import JointKind
from ikcore.problem import GoalKind
from ikcore.solvers import solve, solver_for
from ikcore.spatial import pose_error

DATA = robots.data_dir()
if DATA is None:  # the test setup installs the extra: its absence is a failure, never a skip
    raise RuntimeError(f"the robot gallery tests need the robots extra: {robots.INSTALL_HINT}")

NAMES = sorted(robots.GALLERY)


def test_the_gallery_lists_every_urdf_the_package_ships() -> None:
    shipped = {str(p.relative_to(DATA)) for p in DATA.glob("*/*/*.urdf")}
    listed = {f"{r.package}/{r.urdf}" for r in robots.GALLERY.values()}
    assert listed <= shipped, listed - shipped
    assert shipped - listed == set(robots.EXCLUDED), shipped - listed - set(robots.EXCLUDED)
    assert len(robots.GALLERY) >= 60


def _goal_errors(model, goal, q) -> tuple[float, float]:
    """(position error m, orientation error rad) of one goal at q, by an independent FK."""
    kin = forward_kinematics(model, q)
    if goal.kind is GoalKind.COM:
        c = center_of_mass(model, kin)
        axes = ["xyz".index(a) for a in goal.axes]
        return float(np.linalg.norm((c - goal.target)[axes])), 0.0
    T = site_transforms(model, kin, [model.site_index(goal.site)])[0]
    if goal.kind is GoalKind.POSITION:
        return float(np.linalg.norm(T[:3, 3] - goal.target)), 0.0
    err = pose_error(T, goal.target)
    return float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))


@pytest.mark.parametrize("name", NAMES)
def test_every_gallery_robot_loads_checks_and_solves_a_reachable_target_on_each_end_effector(
    name: str,
) -> None:
    setup = robots.open_robot(name)
    scene = robots.gallery_scene(name)
    model = setup.model
    ok, lines = check_file(f"example-robot-data:{name}")
    assert ok, lines
    # opens solved: every goal holds at home
    for g in scene.goals:
        pos, rot = _goal_errors(model, g, setup.home)
        assert pos < 1e-9 and rot < 1e-9, (g.name, pos, rot)
    sites = [*setup.feet, *setup.end_effectors]
    assert sites, "a gallery robot needs at least one end effector"
    if setup.robot.kind != "hand" and name != "finger_edu":  # never a finger (unless it is one:
        # a bare hand's chains are its fingers, and ODRI's Finger is a 3-DOF finger robot)
        assert not [s for s in setup.end_effectors if _FINGER_NAME.search(s)], setup.end_effectors
    # root fixed for arms, free for legged robots / humanoids / drones
    root_kind = JointKind(int(model.joint_kind[0]))
    assert root_kind is (JointKind.FREE if setup.robot.free_root else JointKind.FIXED)
    # a reachable target: every goal placed by FK of a random within-limits q near home
    rng = np.random.default_rng(sum(map(ord, name)))
    q_near = model.clip_to_limits(setup.home + rng.normal(0.0, 0.1, model.nq))
    goals = robots.goals_for(setup, q_near)
    problem = scene.problem(goals)
    _, params = solver_for(scene.solver)
    if any(f.name == "restart_budget" for f in dataclasses.fields(params)):
        # the auto restarts are bounded by wall-clock time (0.1 s by default): a loaded CI
        # machine must not turn a slow restart into a failure, so the test gives them 10 s
        params = dataclasses.replace(params, restart_budget=10.0)
    result = solve(problem, setup.home, params)
    assert result.status.value == "converged", (result.status, result.message)
    assert np.all(model.within_limits(result.q))
    for g in goals:
        pos, rot = _goal_errors(model, g, result.q)
        assert pos <= problem.tol_position * 1.01 and rot <= problem.tol_orientation * 1.01, (
            g.name,
            pos,
            rot,
        )


def test_end_effectors_come_from_the_srdf_and_feet_are_planted_on_the_ground() -> None:
    talos = robots.open_robot("talos")
    assert set(talos.feet) == {"left_sole_link", "right_sole_link"}  # SRDF <end_effector>
    assert set(talos.end_effectors) == {"gripper_left_base_link", "gripper_right_base_link"}  # <gripper>
    assert robots.open_robot("panda").end_effectors == ("panda_hand_tcp",)  # not a finger
    scene = robots.gallery_scene("talos")
    kinds = [(g.kind, g.hard, g.priority) for g in scene.goals]
    assert kinds.count((GoalKind.POSE, True, 0)) == 2 and scene.solver == "prioritized"
    assert any(g.kind is GoalKind.COM and g.axes == "xy" for g in scene.goals)
    # the home posture is the SRDF's half_sitting: knee bent 0.859395 rad
    k = talos.model.joint_slice("leg_left_4_joint").start
    assert talos.home[k] == pytest.approx(0.859395)
    for name in ("talos", "solo12", "go2", "human", "laikago"):
        s = robots.open_robot(name)
        kin = forward_kinematics(s.model, s.home)
        z = site_transforms(s.model, kin, [s.model.site_index(f) for f in s.feet])[:, 2, 3]
        assert z.min() == pytest.approx(0.0, abs=1e-12), name
        assert center_of_mass(s.model, kin)[2] > 0.1, name  # standing, not lying


def test_a_y_up_robot_stands_up_and_the_up_axis_is_a_scene_field(tmp_path: Path) -> None:
    human = robots.open_robot("human")  # published Y-up
    assert human.robot.up == "y"
    kin = forward_kinematics(human.model, human.home)
    head = site_transforms(human.model, kin, [human.model.site_index("middle_head")])[0][:3, 3]
    assert head[2] > 1.3  # the head is up, at a person's height
    # the scene field: the same URDF by file with "up": "y" puts the head at +z too
    urdf, _ = robots.files(human.robot)
    for up, axis in (("y", 2), ("z", 1)):
        scene = scene_from_dict({"version": 1, "model": {"urdf": str(urdf), "up": up}}, location="s.json")
        kin = forward_kinematics(scene.model, scene.model.rest)
        T = site_transforms(scene.model, kin, [scene.model.site_index("middle_head")])[0]
        assert abs(T[axis, 3]) == pytest.approx(float(np.max(np.abs(T[:3, 3])))), up
    np.testing.assert_allclose(up_transform("y")[:3, :3] @ [0, 1, 0], [0, 0, 1])
    np.testing.assert_allclose(up_transform("x")[:3, :3] @ [1, 0, 0], [0, 0, 1])
    with pytest.raises(FileFormatError, match=r"\$\.model\.up: unknown up axis 'w'"):
        scene_from_dict({"version": 1, "model": {"urdf": str(urdf), "up": "w"}}, location="s.json")


def test_a_scene_references_a_gallery_robot_by_name_and_saving_copies_no_mesh(tmp_path: Path) -> None:
    scene = robots.gallery_scene("talos")
    out = tmp_path / "mine" / "talos.json"
    out.parent.mkdir()
    save_scene(scene, out)
    assert [p.name for p in out.parent.iterdir()] == ["talos.json"]
    text = out.read_text()
    data = json.loads(text)
    assert data["model"] == {"robot": "example-robot-data:talos"}
    assert str(DATA) not in text and ".stl" not in text.lower()
    again = load_scene(out)
    np.testing.assert_array_equal(again.model.T_parent_joint, scene.model.T_parent_joint)
    assert again.model.site_names == scene.model.site_names and len(again.goals) == len(scene.goals)
    ok, lines = check_file(out)
    assert ok, lines
    with pytest.raises(FileFormatError, match=r"\$\.model\.robot: unknown gallery robot 'nope'"):
        scene_from_dict({"version": 1, "model": {"robot": "example-robot-data:nope"}}, location="s.json")


def test_without_the_extra_every_entry_point_names_the_install_line(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = tmp_path / "talos.json"
    ref.write_text(json.dumps({"version": 1, "model": {"robot": "example-robot-data:talos"}}))
    monkeypatch.setattr(robots, "data_dir", lambda: None)
    robots.open_robot.cache_clear()
    robots.licence.cache_clear()
    try:
        for call in (lambda: robots.open_robot("talos"), lambda: load_scene(ref)):
            with pytest.raises(MissingExtraError, match=r"pip install ikplay\[robots\]"):
                call()
        out = io.StringIO()
        assert check_main([str(ref)], out=out) == 1
        assert "pip install ikplay[robots]" in out.getvalue()
        assert robots.main([]) == 1
        assert "pip install ikplay[robots]" in capsys.readouterr().err
        assert len(robots.list_robots()) == len(robots.GALLERY)  # the list itself needs no files
    finally:
        robots.open_robot.cache_clear()
        robots.licence.cache_clear()


def test_ikplay_robots_lists_name_dof_end_effectors_and_licence() -> None:
    out = io.StringIO()
    assert robots.main([], out=out) == 0
    text = out.getvalue()
    for name in NAMES:
        assert f"\n{name} " in text
    line = next(ln for ln in text.splitlines() if ln.startswith("talos "))
    assert "32+6" in line and "Apache-2.0" in line and "left_sole_link" in line
    out = io.StringIO()
    assert robots.main(["--licence", "panda"], out=out) == 0
    assert "Apache License" in out.getvalue()
    with pytest.raises(UnknownNameError, match="valid gallery robot names"):
        robots.entry("nope")


def test_the_srdf_reader_reads_what_the_gallery_needs_and_locates_problems() -> None:
    s = parse_srdf(
        """<?xml version="1.0"?>
<robot name="r">
  <virtual_joint name="root" type="floating" parent_frame="world" child_link="base"/>
  <end_effector name="lf" parent_link="lf_foot" group="lf_leg"/>
  <gripper name="g"><position>0 0 0 0 0 0 1</position><link name="hand"/></gripper>
  <group_state name="stand" group="all">
    <joint name="root" value="0 0 1 0 0 0 1"/>
    <joint name="knee" value="0.5"/>
  </group_state>
  <disable_collisions link1="a" link2="b" reason="Adjacent"/>
</robot>"""
    )
    assert [(e.name, e.link) for e in s.end_effectors] == [("lf", "lf_foot")]
    assert [g.link for g in s.grippers] == ["hand"] and s.floating
    assert s.postures == {"stand": {"root": (0, 0, 1, 0, 0, 0, 1), "knee": (0.5,)}}
    with pytest.raises(FileFormatError, match=r"x\.srdf:3: <end_effector> needs a non-empty 'parent_link'"):
        parse_srdf('<robot name="r">\n\n<end_effector name="a"/></robot>', "x.srdf")
    with pytest.raises(FileFormatError, match=r"x\.srdf:2: .*not a list of numbers"):
        parse_srdf(
            '<robot>\n<group_state name="s"><joint name="j" value="up"/></group_state></robot>', "x.srdf"
        )
    with pytest.raises(FileFormatError, match="unsafe XML refused"):
        parse_srdf('<!DOCTYPE r [<!ENTITY a "b">]><robot>&a;</robot>', "x.srdf")


def _scene_params(scene):
    """The scene's solver with the scene's own parameters (what the viewer solves with)."""
    _, params = solver_for(scene.solver)
    known = {f.name for f in dataclasses.fields(params)}
    return dataclasses.replace(params, **{k: v for k, v in scene.solver_params.items() if k in known})


def test_the_talos_scene_tracks_a_drag_in_a_few_iterations_per_frame_with_its_feet_held() -> None:
    # issue 17: with the solver's defaults the rest prior's null-space creep (a step of 1 % of the
    # way to home per iteration, stopped only below null_space_tol = 1e-4) kept every frame of a
    # drag iterating until the viewer's 10 ms budget ran out (7-16 iterations; 100 without a
    # budget). The gallery's legged scenes carry the humanoid preset's interactive settings.
    # Counts, not time: no time budget, the viewer's cap of 100 iterations per frame.
    scene = robots.gallery_scene("talos")
    params = _scene_params(scene)
    hand = next(i for i, g in enumerate(scene.goals) if g.name == "gripper_left_base_link")
    T0 = np.array(scene.goals[hand].target)
    q = scene.model.rest
    iters = []
    for k in range(30):  # a circle of 5 cm radius in 30 frames (~1 cm per frame)
        a = 2 * np.pi * k / 30
        T = T0.copy()
        T[:3, 3] += 0.05 * np.array([0.0, np.sin(a), 1.0 - np.cos(a)])
        goals = list(scene.goals)
        goals[hand] = goals[hand].with_target(T)
        problem = dataclasses.replace(scene.problem(tuple(goals)), max_iterations=100, time_budget=None)
        res = solve(problem, q, params)
        assert res.status.value == "converged", (k, res.status, res.message)
        assert max(g.position_residual for g in res.goals if g.hard) <= 1e-6, k
        q = res.q
        iters.append(res.iterations)
    assert max(iters) <= 6, iters


def test_the_talos_scene_settles_a_far_drag_honestly_with_its_feet_held() -> None:
    # a drag mostly out of reach (ikcore.benchmarks.humanoid.far_drag_targets): every frame ends
    # CONVERGED, or STALLED (the feet hold the hand back: never UNREACHABLE) well before the
    # viewer's cap of 100 iterations — before: 35 iterations median, frames ending at the cap
    from ikcore.benchmarks.humanoid import far_drag_targets

    scene = robots.gallery_scene("talos")
    params = _scene_params(scene)
    hand = next(i for i, g in enumerate(scene.goals) if g.name == "gripper_left_base_link")
    T0 = np.array(scene.goals[hand].target)
    q = scene.model.rest
    iters, statuses = [], set()
    for p in far_drag_targets(T0[:3, 3], 30):
        T = T0.copy()
        T[:3, 3] = p
        goals = list(scene.goals)
        goals[hand] = goals[hand].with_target(T)
        problem = dataclasses.replace(scene.problem(tuple(goals)), max_iterations=100, time_budget=None)
        res = solve(problem, q, params)
        assert max(g.position_residual for g in res.goals if g.hard) <= 1e-6
        statuses.add(res.status.value)
        iters.append(res.iterations)
        q = res.q
    assert statuses <= {"converged", "stalled"} and "stalled" in statuses, statuses
    assert float(np.median(iters)) <= 10 and max(iters) < 100, iters
