"""The shipped presets (assets/scenes) and the ``ikplay check`` command."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ikcore import forward_kinematics
from ikcore.io import list_presets, load_scene, preset_path, save_scene, scene_to_dict
from ikcore.io.check import main as check_main
from ikcore.problem import GoalKind, goal_residuals, stack_goals

ROOT = Path(__file__).parents[2]
DATA = ROOT / "tests" / "data"
SHARED = ROOT.parent / "shared" / "urdf"
EXPECTED = [
    "two_link",
    "two_link_unequal",
    "three_link_planar",
    "chain10",
    "panda",
    "panda_dh",
    "ur5",
    "humanoid",
    "four_bar",
    "ball_joint",
    "ball_arm",
    "prism_arm",
    "gantry",
    "telescoping",
    "tentacle",
]
PRESETS = {name: path for name, _, path in list_presets()}


def test_list_presets_gives_the_classroom_scenes_in_menu_order() -> None:
    items = list_presets()
    assert [n for n, _, _ in items] == EXPECTED
    for name, desc, path in items:
        assert path.is_file() and path.stem == name
        assert desc and "\n" not in desc and len(desc) < 100, name
    assert preset_path("panda") == PRESETS["panda"]


@pytest.mark.parametrize("name", EXPECTED)
def test_preset_loads_round_trips_and_its_goals_fit_the_model(name: str, tmp_path: Path) -> None:
    path = PRESETS[name]
    scene = load_scene(path)
    assert scene.goals, "every preset has a default target"
    sites = set(scene.model.site_names)
    for g in scene.goals:
        for s in (g.site, g.other_site):
            assert s is None or s in sites
    # lossless: the canonical form is exactly the file, and a save elsewhere reloads the same
    assert scene_to_dict(scene) == json.loads(path.read_text())
    out = tmp_path / "copy.json"
    save_scene(scene, out)
    again = load_scene(out)
    assert scene_to_dict(again, relative_to=path.parent) == json.loads(path.read_text())
    np.testing.assert_array_equal(again.model.T_parent_joint, scene.model.T_parent_joint)
    assert scene.start_q.shape == (scene.model.nq,)
    assert scene.model.within_limits(scene.start_q)


def _reference_dls(scene, iterations: int = 400) -> float:
    """A plain damped-least-squares loop (independent of ikcore.solvers): worst residual."""
    problem = scene.problem()
    model = problem.model
    q = scene.start_q
    worst = np.inf
    for _ in range(iterations):
        errs, jacs = stack_goals(problem, forward_kinematics(model, q))
        worst = max(
            max(float(np.max(r)) for r in goal_residuals(g, e))
            for g, e in zip(problem.goals, errs, strict=True)
        )
        if worst < 1e-6:
            break
        w = [np.sqrt(g.weight) * (10.0 if g.hard else 1.0) for g in problem.goals]
        e = np.concatenate([wi * ei for wi, ei in zip(w, errs, strict=True)])
        J = np.concatenate([wi * Ji for wi, Ji in zip(w, jacs, strict=True)])
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(J.shape[0]), e)
        step = np.linalg.norm(dq)
        if step > 0.3:
            dq *= 0.3 / step
        q = model.clip_to_limits(q + dq)
    return worst


@pytest.mark.parametrize("name", EXPECTED)
def test_preset_default_target_is_solvable(name: str) -> None:
    scene = load_scene(PRESETS[name])
    assert _reference_dls(scene) < 1e-5, "the default goals are reachable together"


@pytest.mark.parametrize("name", EXPECTED)
def test_preset_solves_with_its_own_solver(name: str) -> None:
    from ikcore import solvers

    scene = load_scene(PRESETS[name])
    info = solvers.SOLVERS[scene.solver]
    problem = scene.problem()
    info.check_problem(problem)
    result = solvers.solve(problem, scene.start_q, info.params_type(**scene.solver_params))
    assert result.status.ok, (scene.solver, result.status, result.message)


def test_humanoid_preset_plants_both_feet_and_keeps_the_com() -> None:
    scene = load_scene(PRESETS["humanoid"])
    kinds = [(g.kind, g.site, g.hard, g.priority) for g in scene.goals]
    assert (GoalKind.POSE, "l_sole", True, 0) in kinds and (GoalKind.POSE, "r_sole", True, 0) in kinds
    assert any(k is GoalKind.COM for k, *_ in kinds)
    assert {s for k, s, *_ in kinds if k is GoalKind.POSITION} == {"l_palm", "r_palm"}


def test_four_bar_starts_closed_and_tentacle_is_long() -> None:
    fb = load_scene(PRESETS["four_bar"])
    assert fb.model_ref is None  # shipped as an explicit model
    loop = [g for g in fb.goals if g.kind is GoalKind.LOOP]
    assert len(loop) == 1 and loop[0].hard
    errs, _ = stack_goals(fb.problem(loop), forward_kinematics(fb.model, fb.start_q))
    assert np.linalg.norm(errs[0]) < 1e-12
    assert load_scene(PRESETS["tentacle"]).model.nb >= 30


# -- ikplay check --------------------------------------------------------------------------------------
def run_check(*args: str) -> tuple[int, str]:
    buf = io.StringIO()
    rc = check_main(list(args), out=buf)
    return rc, buf.getvalue()


def test_check_ok_for_every_preset_and_robot_file() -> None:
    files = [str(p) for p in PRESETS.values()] + [
        str(p) for p in sorted((ROOT / "assets" / "robots").iterdir()) if p.suffix in (".json", ".dh")
    ]
    rc, out = run_check(*files)
    assert rc == 0, out
    assert out.count("ok: ") == len(files)
    assert "ok: " + str(PRESETS["humanoid"]) in out and "40 DOF" in out and "2 foot_plant" in out


def test_check_urdf_prints_summary_and_warnings() -> None:
    rc, out = run_check(str(DATA / "mimic_gripper.urdf"))
    assert rc == 0
    assert out.startswith("ok: ") and "3 bodies, 2 DOF, 2 sites" in out and "1 mimic" in out
    assert "warning: " in out and "mimic_gripper.urdf:12:" in out
    rc, out = run_check("-q", str(DATA / "mimic_gripper.urdf"))
    assert "warning" not in out


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"real robot URDFs not found at {SHARED}")
def test_check_real_urdfs() -> None:
    rc, out = run_check(*(str(SHARED / f"{n}.urdf") for n in ("panda", "sawyer", "laikago")))
    assert rc == 0 and out.count("ok: ") == 3


def test_check_reports_every_problem_and_exits_1(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(
        json.dumps(
            {
                "version": 1,
                "model": {"preset": "two_link_arm"},
                "goals": [
                    {"kind": "position", "site": "hand", "target": [0, 0, 1]},
                    {"kind": "pose", "site": "tip", "target": 3},
                ],
                "camera": {"ortho": "yes"},
            }
        )
    )
    rc, out = run_check(str(bad), str(DATA / "bad" / "many_problems.urdf"), str(PRESETS["panda"]))
    assert rc == 1
    assert f"error: {bad}: $.goals[0].site: unknown site 'hand'" in out
    assert f"error: {bad}: $.goals[1].target" in out and f"error: {bad}: $.camera.ortho" in out
    assert f"{bad}: 3 problems found" in out
    assert out.count("many_problems.urdf:") >= 6
    assert "ok: " + str(PRESETS["panda"]) in out  # later files are still checked


def test_check_flags_a_solver_that_cannot_take_the_goals(tmp_path: Path) -> None:
    f = tmp_path / "s.json"
    f.write_text(
        json.dumps(
            {
                "version": 1,
                "model": {"preset": "two_link_arm"},
                "solver": {"name": "fabrik"},
                "goals": [{"kind": "com", "target": [0, 0, 1]}],
            }
        )
    )
    rc, out = run_check(str(f))
    assert rc == 1 and "$.solver.name" in out


def test_check_bad_usage_and_binary(tmp_path: Path) -> None:
    rc, _ = run_check()
    assert rc == 2
    b = tmp_path / "blob"
    b.write_bytes(b"\x00\x01\x02\xff")
    rc, out = run_check(str(b))
    assert rc == 1 and "binary" in out


def test_ikplay_check_command_line() -> None:
    ok = subprocess.run(
        [sys.executable, "-m", "app.cli", "check", str(PRESETS["two_link"])],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert ok.returncode == 0 and ok.stdout.startswith("ok: "), ok.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "app.cli", "check", str(DATA / "bad" / "cycle.urdf")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert bad.returncode == 1 and "cycle" in bad.stdout and "Traceback" not in bad.stdout + bad.stderr
