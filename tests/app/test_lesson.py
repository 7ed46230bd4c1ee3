"""Lesson mode without GL: the format and its located errors, applying a step exactly, reset,
navigation by actions and keys, scripted motions driven by dt, and the shipped lecture's coverage."""

from __future__ import annotations

import copy
import io
import json
from pathlib import Path

import numpy as np
import pytest

from app.base import actions as A
from app.base.events import Key
from app.cli.lesson import check_main
from app.features import lesson as L
from app.loop import update
from app.loop.input import PointerState, view_actions
from ikcore.io._problems import FileProblemsError
from ikcore.problem import Status

SMALL = {
    "format": "ikplay-lesson",
    "version": 1,
    "title": "Small",
    "steps": [
        {
            "id": "fk",
            "title": "Two-link FK",
            "scene": "two_link",
            "text": "First paragraph with θ₁.\n\n• a bullet",
            "concepts": ["two-link-fk"],
            "formulas": ["two_link_fk"],
            "q": [0.3, 0.6],
            "solve": False,
            "view": {"show_workspace": False, "show_frames": True},
            "motion": {"kind": "sweep", "joint": "joint2", "to": 1.2, "duration": 1.0},
        },
        {
            "id": "drag",
            "title": "Drag",
            "solver": "dls",
            "targets": [[1.0, 0.0, 1.0]],
            "tab": "Jacobian",
            "motion": {
                "kind": "drag",
                "path": [[1.0, 0, 1.0], [0.5, 0, 1.5], [0.2, 0, 1.6]],
                "duration": 1.0,
            },
        },
        {
            "id": "iterate",
            "title": "Iterate",
            "solver": {"name": "pinv", "params": {"max_step": 0.3}},
            "targets": [[-1.0, 0.0, 0.5]],
            "view": {"step_mode": True},
            "motion": {"kind": "iterate", "count": 4, "duration": 1.0},
        },
    ],
}


def small() -> L.Lesson:
    return L.lesson_from_dict(copy.deepcopy(SMALL), location="small.json", base_dir=".")


def problems(data: dict) -> list[tuple[str, str]]:
    with pytest.raises(FileProblemsError) as info:
        L.lesson_from_dict(data, location="bad.json", base_dir=".")
    return list(info.value.problems)


def _bad(**changes: object) -> dict:
    d = copy.deepcopy(SMALL)
    for k, v in changes.items():
        if k.startswith("step1_"):
            d["steps"][1][k[6:]] = v
        else:
            d[k] = v
    return d


# ----------------------------------------------------------------------------- format and errors


def test_the_concept_list_is_the_issues_38_in_order() -> None:
    assert len(L.CONCEPT_IDS) == 38 and len(set(L.CONCEPT_IDS)) == 38
    assert L.CONCEPT_IDS[0] == "scene-over-time" and L.CONCEPT_IDS[8] == "two-link-fk"
    assert L.CONCEPT_IDS[17] == "cspace-line" and L.CONCEPT_IDS[-1] == "priorities"


def test_a_step_inherits_the_previous_scene_and_text_splits_into_paragraphs() -> None:
    les = small()
    assert [s.id for s in les.steps] == ["fk", "drag", "iterate"]
    assert les.steps[1].scene_ref == "two_link" and les.steps[1].scene is les.steps[0].scene
    assert les.steps[0].text == ("First paragraph with θ₁.", "• a bullet")
    assert les.steps[0].motion == L.Motion("sweep", 1.0, joint=1, end=1.2)
    assert les.index_of("drag") == 1 and les.index_of(2) == 2


@pytest.mark.parametrize(
    ("data", "where", "words"),
    [
        (_bad(version=2), "$.version", "newer than this build"),
        (_bad(format="scene"), "$.format", "ikplay-lesson"),
        (_bad(steps=[]), "$.steps", "at least one step"),
        (_bad(step1_q=[1.0]), "$.steps[1](drag).q", "must have 2 numbers"),
        (_bad(step1_concepts=["jacobean"]), "$.steps[1](drag).concepts[0]", "valid: scene-over-time"),
        (_bad(step1_formulas=["nope"]), "$.steps[1](drag).formulas[0]", "two_link_fk"),
        (_bad(step1_view={"present": True}), "$.steps[1](drag).view.present", "presenter's own"),
        (_bad(step1_tab="Foo"), "$.steps[1](drag).tab", "Solutions, Jacobian, C-space, Section"),
        (_bad(step1_targets=[[1, 2]]), "$.steps[1](drag).targets[0]", "must have 3 numbers"),
        (_bad(step1_targets=[None, [1, 0, 1]]), "$.steps[1](drag).targets[1]", "has 1 goal(s)"),
        (_bad(step1_solver="nosuch"), "$.steps[1](drag).solver.name", "dls"),
        (_bad(step1_scene="two_lnk"), "$.steps[1](drag).scene", "'two_link'"),
        (
            _bad(step1_scene="three_link_planar", step1_solver="two_link", step1_targets=[]),
            "$.steps[1](drag).solver",
            "cannot solve this scene",
        ),
        (_bad(step1_scene="missing.json"), "$.steps[1](drag).scene", "missing.json"),
        (_bad(step1_id="fk"), "$.steps[1](fk).id", "already the id of step 0"),
        # the step's camera goes through the scene file's camera check (check_camera) and its view
        (_bad(step1_camera="x"), "$.steps[1](drag).camera", "must be an object"),
        (_bad(step1_camera={"distance": -1}), "$.steps[1](drag).camera.distance", "must be > 0"),
        (_bad(step1_camera={"fov": 500}), "$.steps[1](drag).camera.fov", "must be <= 170"),
        (_bad(step1_camera={"target": [1, 2]}), "$.steps[1](drag).camera.target", "must have 3 numbers"),
        (_bad(step1_camera={"ortho": 3}), "$.steps[1](drag).camera.ortho", "must be true or false"),
        (_bad(step1_camera={"azimuth": "left"}), "$.steps[1](drag).camera.azimuth", "must be a number"),
        (_bad(step1_camera={"view": "sideways"}), "$.steps[1](drag).camera.view", "valid: home, front"),
        (_bad(step1_colour=1), "$.steps[1](drag).colour", "valid fields"),
        (
            _bad(step1_motion={"kind": "spin"}),
            "$.steps[1](drag).motion.kind",
            "drag, sweep, iterate, timeline",
        ),
        (
            _bad(step1_motion={"kind": "sweep", "joint": "elbow", "to": 1, "duration": 1}),
            "$.steps[1](drag).motion.joint",
            "joint1, joint2",
        ),
        (
            _bad(step1_motion={"kind": "drag", "path": [[0, 0, 1]], "duration": 1}),
            "$.steps[1](drag).motion.path",
            "at least 2 points",
        ),
        (
            _bad(step1_motion={"kind": "iterate", "count": 3, "duration": 1}),
            "$.steps[1](drag).motion",
            '"step_mode": true',
        ),
    ],
)
def test_bad_lesson_files_give_located_errors(data: dict, where: str, words: str) -> None:
    found = problems(data)
    hits = [msg for loc, msg in found if loc == f"bad.json: {where}"]
    assert hits, f"no problem at {where}; got {found}"
    assert any(words in m for m in hits), hits


def test_a_steps_camera_is_checked_and_applied_with_its_view() -> None:
    """The lesson format's camera check (lesson_format._camera: the scene file's check_camera
    plus the named view): a valid camera reaches the step and its state, a bad one is refused
    at its place, and every bad entry of one camera is reported, not just the first."""
    d = copy.deepcopy(SMALL)
    d["steps"][1]["camera"] = {"view": "side", "distance": 3.0, "fov": 30.0, "target": [0.1, 0.0, 0.4]}
    les = L.lesson_from_dict(d, location="small.json", base_dir=".")
    assert les.steps[1].camera == {"view": "side", "distance": 3.0, "fov": 30.0, "target": [0.1, 0.0, 0.4]}
    cam = L.step_state(les, 1).camera
    assert cam.distance == 3.0 and cam.fov_y == 30.0 and np.allclose(cam.target, [0.1, 0.0, 0.4])
    assert np.isclose(cam.azimuth, 0.0) and np.isclose(cam.elevation, 0.0)  # "side": from +x
    found = problems(_bad(step1_camera={"distance": 0, "fov": 0.5, "elevation": [1], "view": 2}))
    where = {loc.split(": ", 1)[1] for loc, _ in found}
    assert where == {f"$.steps[1](drag).camera.{k}" for k in ("distance", "fov", "elevation", "view")}, found


def test_every_problem_is_reported_at_once() -> None:
    d = _bad(step1_q=[1.0], step1_tab="Foo")
    d["steps"][0]["concepts"] = ["nope"]
    assert len(problems(d)) == 3


def test_ikplay_check_reports_lesson_files(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps(SMALL), encoding="utf-8")
    bad.write_text(json.dumps(_bad(step1_q=[1.0], step1_tab="Foo")), encoding="utf-8")
    out = io.StringIO()
    assert check_main([str(good)], out=out) == 0
    assert out.getvalue().startswith(f"ok: {good}: lesson 'Small': 3 steps")
    out = io.StringIO()
    assert check_main([str(bad), str(good)], out=out) == 1
    lines = out.getvalue().splitlines()
    assert f"error: {bad}: $.steps[1](drag).q: must have 2 numbers, got 1" in lines
    assert any(line.startswith(f"error: {bad}: $.steps[1](drag).tab: unknown tab 'Foo'") for line in lines)
    assert f"{bad}: 2 problems found" in lines
    out = io.StringIO()  # scenes still go through ikcore's check
    assert check_main(["two_link"], out=out) == 0 and "scene 'two_link'" in out.getvalue()


# ----------------------------------------------------------------------------- applying a step


def _fingerprint(state: object) -> tuple:
    s = state  # type: ignore[assignment]
    return (
        s.scene_name,
        s.q.tobytes(),
        tuple(np.asarray(g.target).tobytes() for g in s.goals),
        s.solver,
        tuple(sorted((k, repr(v)) for k, v in s.solver_params.items())),
        repr(s.ui),
        repr(s.camera),
        s.formulas,
        s.use_limits,
        s.rest_weight,
        s.lesson.index,
        s.lesson.clock,
    )


def test_a_step_is_applied_as_it_says() -> None:
    les = small()
    st = L.step_state(les, 0)
    assert st.scene_name == "two_link" and np.array_equal(st.q, [0.3, 0.6])
    assert st.result is None and st.pose_check is not None  # "solve": false shows the pose as set
    assert st.ui.show_frames and not st.ui.show_workspace and st.formulas == ("two_link_fk",)
    st = L.step_state(les, 1)
    assert st.solver == "dls" and st.result is not None and st.result.status is Status.CONVERGED
    assert np.allclose(st.goals[0].target, [1.0, 0.0, 1.0])
    assert st.lesson.tab_request == "Jacobian" and st.ui.show_jacobian_panel
    st = L.step_state(les, 2)
    assert st.ui.step_mode and st.stepper is not None and st.solver_params["max_step"] == 0.3
    assert not st.dirty and not st.undo_stack


def test_reset_restores_the_step_exactly_after_free_interaction() -> None:
    les = small()
    st = L.step_state(les, 1)
    fresh = _fingerprint(st)
    update.apply(
        st,
        [
            A.SetTarget(0, (0.2, 0.0, 1.2)),
            A.SelectSolver("lm"),
            A.Toggle("show_frames"),
            A.OrbitView(40.0, 10.0),
            A.SetJoint(0, 1.0),
        ],
    )
    update.apply(st, L.motion_actions(st, 0.3))
    assert _fingerprint(st) != fresh
    update.apply(st, [A.LessonReset()])
    assert _fingerprint(st) == fresh
    assert _fingerprint(L.step_state(les, 1)) == fresh  # a pure function of the lesson and index


def test_navigation_actions_and_the_users_own_toggles() -> None:
    les = small()
    st = L.step_state(les, 0)
    st.ui.present = True
    update.apply(st, [A.LessonNext()])
    assert st.lesson.index == 1 and st.ui.present  # presentation mode is the presenter's
    update.apply(st, [A.LessonNext(), A.LessonNext()])
    assert st.lesson.index == 2 and "last step" in st.message
    update.apply(st, [A.LessonGo(0), A.LessonPrev()])
    assert st.lesson.index == 0 and "first step" in st.message
    update.apply(st, [A.CloseLesson()])
    assert st.lesson is None and st.scene_name == "two_link"
    update.apply(st, [A.LessonNext()])
    assert "no lesson is open" in st.message


def test_open_lesson_action_and_a_lesson_file_opened_as_a_file(tmp_path: Path) -> None:
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(SMALL), encoding="utf-8")
    st = L.step_state(small(), 0)
    update.apply(st, [A.CloseLesson(), A.OpenSceneFile(str(f))])
    assert st.lesson is not None and st.lesson.lesson.title == "Small" and st.error == ""
    update.apply(st, [A.OpenLesson(str(f), "iterate")])
    assert st.lesson.index == 2
    update.apply(st, [A.OpenLesson(str(tmp_path / "none.json"))])
    assert "could not open the lesson" in st.error and st.lesson.index == 2  # the lesson stays


def _keys(state: object, *names: str) -> list:
    ptr = PointerState()
    events = tuple(e for n in names for e in (Key(n, True), Key(n, False)))
    return view_actions(state, ptr, events, 640, 400)  # type: ignore[arg-type]


def test_keys_page_down_up_and_the_arrows_outside_step_mode() -> None:
    st = L.step_state(small(), 0)
    assert _keys(st, "page_down", "page_up", "right", "left") == [
        A.LessonNext(),
        A.LessonPrev(),
        A.LessonNext(),
        A.LessonPrev(),
    ]
    st = L.step_state(small(), 2)  # step mode: the arrows step the solver, PageDown the lesson
    assert _keys(st, "right", "left", "page_down") == [A.StepForward(), A.StepBack(), A.LessonNext()]
    st.lesson = None  # no lesson: the arrows keep their step-mode meaning
    assert _keys(st, "right") == [A.StepForward()]


# ----------------------------------------------------------------------------- scripted motions


@pytest.mark.parametrize("dt", [1 / 60, 1 / 7, 0.4])
def test_motions_follow_dt_and_end_exactly_at_their_last_point(dt: float) -> None:
    les = small()
    st = L.step_state(les, 0)
    ticks = update.run_motion(st, dt)
    assert ticks == int(np.ceil(1.0 / dt - 1e-9)) and st.q[1] == 1.2 and st.q[0] == 0.3
    st = L.step_state(les, 1)
    update.apply(st, L.motion_actions(st, dt))
    assert st.drag is not None  # a scripted drag is a real drag (the drag's budget, one undo entry)
    update.run_motion(st, dt)
    assert np.array_equal(st.goals[0].target, [0.2, 0.0, 1.6]) and st.drag is None
    assert len(st.undo_stack) == 1 and st.result is not None and st.result.status is Status.CONVERGED
    st = L.step_state(les, 2)
    update.run_motion(st, dt)
    assert st.stepper is not None and st.stepper.index == 4


def test_the_sweep_at_half_time_is_half_way() -> None:
    st = L.step_state(small(), 0)
    update.apply(st, L.motion_actions(st, 0.25))
    update.apply(st, L.motion_actions(st, 0.25))
    assert st.q[1] == pytest.approx(0.6 + 0.5 * (1.2 - 0.6), abs=1e-12)
    assert st.lesson.motion_running and st.lesson.clock == 0.5


# ----------------------------------------------------------------------------- the shipped lecture


def test_the_lecture_covers_every_concept_in_order_and_validates() -> None:
    les = L.load_lesson("lecture")
    named = [c for s in les.steps for c in s.concepts]
    assert set(L.CONCEPT_IDS) <= set(named), set(L.CONCEPT_IDS) - set(named)
    first = [named.index(c) for c in L.CONCEPT_IDS]
    assert first == sorted(first), "the steps follow the lecture's order"
    assert len(les.steps) >= 38 and all(s.text for s in les.steps)
    assert ("lecture", les.title) in L.list_lessons()


def test_the_lecture_names_the_lecture_overlays_and_formulas() -> None:
    les = L.load_lesson("lecture")
    step = les.steps[les.index_of("two-link-fk")]
    assert step.formulas == ("two_link_fk",) and step.view["show_formulas"] and step.view["show_angles"]
    toggles = {k for s in les.steps for k, v in s.view.items() if v}
    assert {"show_angles", "show_error", "show_jacobian_columns", "show_formulas"} <= toggles
    assert {"show_section", "show_timeline", "naive_jacobian", "ball_small_rotation"} <= toggles
    assert {s.motion.kind for s in les.steps if s.motion} == set(L.MOTION_KINDS)


def test_the_readme_example_lesson_is_valid() -> None:
    text = (Path(__file__).parents[2] / "README.md").read_text(encoding="utf-8")
    start = text.index("```json", text.index("## Teaching with ikplay")) + len("```json")
    les = L.lesson_from_dict(json.loads(text[start : text.index("```", start)]), location="README.md")
    assert [s.id for s in les.steps] == ["fk", "newton"]
    st = L.step_state(les, 1)
    assert update.run_motion(st) > 0 and st.stepper.index == 6


def test_ikplay_lesson_without_a_display_says_how_to_export(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from app.cli import lesson as lesson_cli

    f = tmp_path / "mine.json"
    f.write_text(json.dumps(SMALL), encoding="utf-8")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    assert lesson_cli.main([str(f), "--step", "drag"]) == 1
    assert f"ikplay lesson {f} --export mine-handout" in err.getvalue()
