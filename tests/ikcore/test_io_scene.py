"""Scene files: schema, lossless round trips, migration, atomic saves, and located errors."""

from __future__ import annotations

import copy
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from ikcore import FileFormatError, JointKind, ModelBuilder, forward_kinematics, presets
from ikcore.io import (
    SCENE_VERSION,
    FileProblemsError,
    Scene,
    load_scene,
    migrate,
    model_from_dict,
    model_to_dict,
    save_scene,
    scene_from_dict,
    scene_to_dict,
)
from ikcore.model import MAX_BODIES, Model
from ikcore.problem import com_goal, foot_plant, loop_closure, orientation_goal, pose_goal, position_goal
from ikcore.spatial import make_transform

from .strategies import random_trees

DATA = Path(__file__).parents[1] / "data"


def assert_same_model(a: Model, b: Model) -> None:
    assert a.name == b.name and a.body_names == b.body_names and a.joint_names == b.joint_names
    assert a.site_names == b.site_names and a.planar == b.planar
    for f in ("parent", "joint_kind", "q_start", "q_width", "site_body"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for f in (
        "joint_axis",
        "T_parent_joint",
        "T_child_joint",
        "lower",
        "upper",
        "rest",
        "body_mass",
        "body_com",
        "T_body_site",
    ):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-15, rtol=0, err_msg=f)


def every_kind_model() -> Model:
    b = ModelBuilder("every_kind")
    b.add_body(
        "base",
        None,
        JointKind.FREE,
        origin=(0, 0, 1),
        lower=[-2, -2, -2, -3, -3, -3],
        upper=[2, 2, 2, 3, 3, 3],
        mass=3.0,
        com=(0, 0, 0.1),
        joint_name="root",
    )
    b.add_body(
        "shoulder",
        "base",
        JointKind.BALL,
        origin=(0.1, 0.2, 0.3),
        rpy=(0.1, 0.2, 0.3),
        lower=[-1, -1.5, -2],
        upper=[1, 1.5, 2],
        rest=[0.1, 0, -0.1],
        mass=1.0,
    )
    b.add_body(
        "arm",
        "shoulder",
        JointKind.REVOLUTE,
        axis=(0.3, 0.4, 0.5),
        origin=(0, 0, -0.3),
        T_child_joint=make_transform((0.01, 0, 0), (0, 0.2, 0)),
        lower=-2.0,
        upper=0.5,
        rest=-0.3,
    )
    b.add_body(
        "slide",
        "arm",
        JointKind.PRISMATIC,
        axis=(0, 0, -1),
        origin=(0, 0, -0.25),
        lower=0.0,
        upper=0.3,
        mass=0.2,
        com=(0, 0, -0.05),
    )
    b.add_body("tool", "slide", JointKind.FIXED, origin=(0, 0, -0.1), rpy=(3.0, 0, 0))
    b.add_body("other_root", None, JointKind.REVOLUTE, axis=(1, 0, 0), origin=(1, 1, 0))
    b.add_site("tip", "tool", position=(0, 0, 0.05), rpy=(0, 0.5, 0))
    b.add_site("marker", "other_root", position=(0, 0.1, 0))
    b.add_site("anchor", "base")
    return b.build()


def every_goal_scene(model: Model) -> Scene:
    T = make_transform((0.2, 0.1, 0.6), (0.1, 0.2, 0.3))
    goals = (
        position_goal("tip", (0.1, 0.2, 0.3), weight=2.0, name="reach"),
        orientation_goal("tip", T[:3, :3], priority=2),
        pose_goal("marker", T, weight=0.5),
        foot_plant("anchor", make_transform((0, 0, 1))),
        com_goal((0, 0, 0.9), axes="xy", priority=0),
        loop_closure("tip", "marker", pose=True, name="closure"),
        replace(position_goal("marker", (1, 1, 0.1)), hard=True),
    )
    return Scene(
        model=model,
        goals=goals,
        solver="prioritized",  # it has hard goals: the blending solvers refuse them among others
        solver_params={"damping": 0.05, "max_step": 0.2},
        camera={
            "target": [0, 0, 1],
            "distance": 3.0,
            "azimuth": -60.0,
            "elevation": 25.0,
            "ortho": False,
            "viewer_extra": {"grid": True},
        },
        display={"show_com": True, "labels": ["tip"]},
        description="every joint and goal kind",
        q=model.rest + 0.01,
        name="every",
        settings={
            "use_limits": False,
            "tol_position": 1e-5,
            "max_iterations": 50,
            "time_budget": None,
            "rest_weight": 0.1,
            "locked": [0, "arm"],
        },
    )


# -- explicit models ----------------------------------------------------------------------------------
def test_explicit_model_round_trip_covers_every_joint_kind() -> None:
    m = every_kind_model()
    d = model_to_dict(m)
    assert {b["joint"]["kind"] for b in d["bodies"]} == {"free", "ball", "revolute", "prismatic", "fixed"}
    m2 = model_from_dict(json.loads(json.dumps(d)))
    assert_same_model(m, m2)
    assert model_to_dict(m2) == d  # a fixed point: saving again gives the same data


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_trees())
def test_random_trees_round_trip(model: Model) -> None:
    m2 = model_from_dict(json.loads(json.dumps(model_to_dict(model))))
    assert_same_model(model, m2)
    q = np.linspace(-1, 1, model.nq)
    np.testing.assert_allclose(
        forward_kinematics(model, q).T_world_body, forward_kinematics(m2, q).T_world_body, atol=1e-12
    )


def test_scene_round_trip_every_goal_kind(tmp_path: Path) -> None:
    scene = every_goal_scene(every_kind_model())
    path = tmp_path / "every.json"
    save_scene(scene, path)
    text1 = path.read_text()
    loaded = load_scene(path)
    assert_same_model(scene.model, loaded.model)
    assert [g.kind for g in loaded.goals] == [g.kind for g in scene.goals]
    for a, b in zip(scene.goals, loaded.goals, strict=True):
        assert (a.site, a.other_site, a.axes, a.loop_pose, a.weight, a.priority, a.hard, a.name) == (
            b.site,
            b.other_site,
            b.axes,
            b.loop_pose,
            b.weight,
            b.priority,
            b.hard,
            b.name,
        )
        np.testing.assert_array_equal(a.target, b.target)
    assert loaded.solver == "prioritized" and loaded.solver_params == scene.solver_params
    assert loaded.camera == scene.camera and loaded.display == scene.display
    assert loaded.settings == scene.settings
    np.testing.assert_array_equal(loaded.q, scene.q)
    assert loaded.source == path and loaded.description == scene.description
    save_scene(loaded, path)
    assert path.read_text() == text1  # byte-identical second save
    prob = loaded.problem()
    assert prob.locked == (0, loaded.model.dof_names.index("arm")) and prob.use_limits is False


def test_preset_reference_stays_a_reference(tmp_path: Path) -> None:
    s = scene_from_dict(
        {
            "version": 1,
            "model": {"preset": "planar_chain", "args": {"n": 4}},
            "goals": [{"kind": "position", "site": "tip", "target": [1, 0, 2]}],
        }
    )
    assert s.model.nq == 4
    d = scene_to_dict(s)
    assert d["model"] == {"preset": "planar_chain", "args": {"n": 4}}


def test_urdf_reference_is_relative_to_the_scene_and_rebased_on_save(tmp_path: Path) -> None:
    src = tmp_path / "a" / "scene.json"
    src.parent.mkdir()
    rel = os.path.relpath(DATA / "two_link.urdf", src.parent)
    src.write_text(
        json.dumps(
            {
                "version": 1,
                "model": {"urdf": rel, "sites": {"mid": {"link": "upper", "xyz": [0, 0, 0.5]}}},
                "goals": [{"kind": "position", "site": "tool", "target": [0.5, 0, 1.0]}],
            }
        )
    )
    s = load_scene(src)
    assert "mid" in s.model.site_names and s.model.nq == 2
    dst = tmp_path / "b" / "c" / "moved.json"
    dst.parent.mkdir(parents=True)
    save_scene(s, dst)
    moved = load_scene(dst)
    assert (
        Path(dst.parent, scene_to_dict(moved)["model"]["urdf"]).resolve()
        == (DATA / "two_link.urdf").resolve()
    )
    assert_same_model(s.model, moved.model)


def test_inline_dh_model() -> None:
    s = scene_from_dict(
        {
            "version": 1,
            "model": {
                "dh": {
                    "convention": "standard",
                    "rows": [{"a": 1.0, "alpha": 0.0, "d": 0.0}, {"a": 1.0, "alpha": 0.0, "d": 0.0}],
                }
            },
        }
    )
    assert s.model.nq == 2 and s.model.site_names == ("tool",)


# -- migration -----------------------------------------------------------------------------------------
def test_migrate_synthetic_version_0() -> None:
    v0 = {
        "version": 0,
        "robot": {"preset": "two_link_arm"},
        "targets": [{"site": "tip", "position": [1, 0, 1]}],
        "solver": "ccd",
        "solver_params": {"stall_patience": 5},
        "description": "old file",
    }
    v1 = migrate(v0)
    assert v1["version"] == SCENE_VERSION == 1
    assert v1["model"] == {"preset": "two_link_arm"}
    assert v1["goals"] == [{"kind": "position", "site": "tip", "target": [1, 0, 1]}]
    assert v1["solver"] == {"name": "ccd", "params": {"stall_patience": 5}}
    assert v0["robot"] == {"preset": "two_link_arm"}  # the input is not modified
    s = scene_from_dict(v0)
    assert s.solver == "ccd" and s.goals[0].site == "tip"
    assert scene_to_dict(s)["version"] == 1


def test_version_errors() -> None:
    with pytest.raises(FileFormatError, match=r"\$\.version: missing"):
        scene_from_dict({"model": {"preset": "panda"}})
    with pytest.raises(FileFormatError, match="newer than this build"):
        scene_from_dict({"version": 99, "model": {"preset": "panda"}})
    with pytest.raises(FileFormatError, match="must be an integer"):
        scene_from_dict({"version": "1", "model": {"preset": "panda"}})
    with pytest.raises(FileFormatError, match="unknown scene version -1"):
        scene_from_dict({"version": -1})


# -- atomic save -----------------------------------------------------------------------------------------
def _scene() -> Scene:
    return scene_from_dict(
        {
            "version": 1,
            "model": {"preset": "two_link_arm"},
            "goals": [{"kind": "position", "site": "tip", "target": [1, 0, 1]}],
        }
    )


@pytest.mark.parametrize("where", ["replace", "fsync", "write"])
def test_atomic_save_survives_a_crash_mid_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str
) -> None:
    path = tmp_path / "scene.json"
    save_scene(_scene(), path)
    before = path.read_bytes()
    changed = replace(_scene(), description="new text")

    def crash(*a, **k):
        raise OSError("simulated crash")

    if where == "replace":
        monkeypatch.setattr(os, "replace", crash)
    elif where == "fsync":
        monkeypatch.setattr(os, "fsync", crash)
    else:
        real_fdopen = os.fdopen

        class HalfWritten:
            """A file object that writes half the text, then the process 'dies'."""

            def __init__(self, fh) -> None:
                self.fh = fh

            def __enter__(self):
                return self

            def __exit__(self, *exc) -> None:
                self.fh.close()

            def write(self, text: str) -> int:
                self.fh.write(text[: len(text) // 2])
                self.fh.flush()
                raise OSError("simulated crash")

        monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: HalfWritten(real_fdopen(fd, *a, **k)))
    with pytest.raises(OSError, match="simulated crash"):
        save_scene(changed, path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]  # no temp file left
    save_scene(changed, path)
    assert load_scene(path).description == "new text"


def test_save_refuses_unwritable_values_before_touching_the_file(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    save_scene(_scene(), path)
    before = path.read_bytes()
    with pytest.raises(FileFormatError, match="non-finite"):
        save_scene(replace(_scene(), camera={"distance": float("nan")}), path)
    assert path.read_bytes() == before


# -- errors -------------------------------------------------------------------------------------------------
def test_every_problem_is_reported_with_its_json_path(tmp_path: Path) -> None:
    bad = {
        "version": 1,
        "model": {
            "bodies": [
                {"name": "a", "parent": None, "joint": {"kind": "revolute", "axis": [0, 0, "z"]}},
                {"name": "b", "parent": "ghost", "joint": {"kind": "wobbly"}},
                {"name": "c", "parent": "a", "joint": {"kind": "prismatic", "axis": [0, 0, 0]}},
                {"name": "d", "parent": "a", "mass": -1, "joint": {"kind": "ball", "lower": [1, 2]}},
                {"name": "a", "parent": None},
            ]
        },
        "goals": [
            {"kind": "position", "site": "tip", "target": [0, 0]},
            {"kind": "jump"},
            {"kind": "com", "target": [0, 0, 0], "weight": 0},
        ],
        "camera": {"distance": -1},
        "q": "zero",
        "problem": {"tol_position": "small", "bogus": 1},
        "extra": 1,
    }
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(FileProblemsError) as info:
        load_scene(path)
    locs = [loc.split(": ", 1)[1] for loc, _ in info.value.problems]
    for expected in [
        "$.extra",
        "$.model.bodies[0].joint.axis[2]",
        "$.model.bodies[1].joint.kind",
        "$.model.bodies[2].joint.axis",
        "$.model.bodies[3].mass",
        "$.model.bodies[3].joint.lower",
        "$.model.bodies[4].name",
        "$.model.bodies[1].parent",
        "$.goals[1].kind",
        "$.goals[2].weight",
        "$.camera.distance",
        "$.q",
        "$.problem.tol_position",
        "$.problem.bogus",
    ]:
        assert expected in locs, (expected, locs)
    assert all(loc.startswith(str(path)) for loc, _ in info.value.problems)
    assert "valid kinds" in str(info.value)


def test_unknown_site_lists_the_valid_ones() -> None:
    with pytest.raises(FileFormatError, match=r"\$\.goals\[0\]\.site: unknown site 'hand'.*'tip'"):
        scene_from_dict(
            {
                "version": 1,
                "model": {"preset": "two_link_arm"},
                "goals": [{"kind": "position", "site": "hand", "target": [1, 0, 1]}],
            }
        )


def test_cycles_and_free_joints_below_the_root() -> None:
    bodies = [
        {"name": "a", "parent": "c"},
        {"name": "b", "parent": "a"},
        {"name": "c", "parent": "b"},
        {"name": "d", "parent": "a", "joint": {"kind": "free"}},
    ]
    with pytest.raises(FileFormatError) as info:
        model_from_dict({"bodies": bodies}, location="m.json")
    text = str(info.value)
    assert "form a cycle" in text and "a free joint may only attach a root" in text


@pytest.mark.parametrize(
    "text, pattern",
    [
        ('{"version": 1, "model": {"preset": "panda"}, "q": [NaN]}', r"bad.json:1:\d+: the number NaN"),
        ('{"version": 1, "model": {"preset": "panda"}, "q": [Infinity]}', "Infinity is not allowed"),
        ('{"version": 1, "model": {"preset": "panda"}, "q": [-Infinity]}', "-Infinity is not allowed"),
        ('{"version": 1, "q": [1e999]}', "1e999 is not allowed"),
        ('{"version": 1,\n "model": {"preset": "panda"},,}', r"bad.json:2:\d+: malformed JSON"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply|nested deeper"),
        ('{"version": 1, "model": {"preset": "panda"}, "x": 1' + "0" * 5000 + "}", "malformed JSON"),
        ("[1, 2]", "must hold a JSON object"),
        ("", "malformed JSON"),
    ],
)
def test_malformed_json(tmp_path: Path, text: str, pattern: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(FileFormatError, match=pattern):
        load_scene(path)


def test_not_text_and_too_big_and_missing(tmp_path: Path) -> None:
    b = tmp_path / "b.json"
    b.write_bytes(b'{"version": 1, "name": "\xff\xfe"}')
    with pytest.raises(FileFormatError, match=r"b.json:1: is not UTF-8"):
        load_scene(b)
    b.write_bytes(bytes(range(256)))
    with pytest.raises(FileFormatError, match="binary file"):
        load_scene(b)
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(21 * 1024 * 1024)
    with pytest.raises(FileFormatError, match=r"21.0 MiB; the limit is 20 MiB"):
        load_scene(big)
    with pytest.raises(FileFormatError, match="not found"):
        load_scene(tmp_path / "nope.json")
    with pytest.raises(FileFormatError, match="directory"):
        load_scene(tmp_path)


def test_a_million_bodies_file_is_refused_while_parsing(tmp_path: Path) -> None:
    path = tmp_path / "huge.json"
    bodies = ",".join(f'{{"name":"{i:x}"}}' for i in range(1_000_000))
    path.write_text('{"version": 1, "model": {"bodies": [' + bodies + "]}}")
    assert path.stat().st_size < 20 * 2**20
    with pytest.raises(FileFormatError, match="more than 200000 objects"):
        load_scene(path)


def test_a_million_bodies_is_refused_before_building() -> None:
    d = {"version": 1, "model": {"bodies": [{"name": "x"}] * 1_000_000}}
    with pytest.raises(
        FileFormatError, match=rf"\$\.model\.bodies: has 1000000 entries; at most {MAX_BODIES}"
    ):
        scene_from_dict(d)
    with pytest.raises(FileFormatError, match="out of range"):
        scene_from_dict({"version": 1, "model": {"preset": "planar_chain", "args": {"n": 1_000_000}}})


def test_preset_references_cannot_name_arbitrary_code() -> None:
    for name in ("__import__", "os.system", "np", "ModelBuilder", "chain"):
        with pytest.raises(FileFormatError, match="unknown preset"):
            scene_from_dict({"version": 1, "model": {"preset": name}})
    with pytest.raises(FileFormatError, match="has no argument 'shell'"):
        scene_from_dict({"version": 1, "model": {"preset": "panda", "args": {"shell": "rm -rf /"}}})


def test_loading_never_changes_the_callers_data_or_scene(tmp_path: Path) -> None:
    good = _scene()
    d = scene_to_dict(good)
    frozen = copy.deepcopy(d)
    scene_from_dict(d)
    assert d == frozen
    d_bad = copy.deepcopy(d)
    d_bad["goals"][0]["target"] = [float("nan")] * 3
    with pytest.raises(FileFormatError):
        scene_from_dict(d_bad)
    assert good.goals[0].target.tolist() == [1, 0, 1]


def test_solver_is_validated_against_the_registry_when_present(monkeypatch: pytest.MonkeyPatch) -> None:
    import dataclasses
    import types

    import ikcore.io.scene_fields as scene_mod

    @dataclasses.dataclass(frozen=True)
    class DlsParams:
        damping: float = 0.1

        def __post_init__(self) -> None:
            if self.damping < 0:
                raise ValueError("damping must be >= 0")

    entry = types.SimpleNamespace(params_type=DlsParams)
    monkeypatch.setattr(scene_mod, "_solver_registry", lambda: {"dls": entry, "ccd": object()})
    base = {"version": 1, "model": {"preset": "two_link_arm"}}
    scene_from_dict({**base, "solver": {"name": "dls", "params": {"damping": 0.2}}})
    scene_from_dict({**base, "solver": {"name": "ccd", "params": {"anything": 1}}})  # no params type known
    with pytest.raises(
        FileFormatError, match=r"\$\.solver\.name: unknown solver 'magic'; valid solvers: dls, ccd"
    ):
        scene_from_dict({**base, "solver": {"name": "magic"}})
    with pytest.raises(FileFormatError, match=r"\$\.solver\.params\.dampnig: solver 'dls' has no parameter"):
        scene_from_dict({**base, "solver": {"name": "dls", "params": {"dampnig": 0.2}}})
    with pytest.raises(FileFormatError, match="damping must be >= 0"):
        scene_from_dict({**base, "solver": {"name": "dls", "params": {"damping": -1}}})


def test_test_data_scenes(tmp_path: Path) -> None:
    s = load_scene(DATA / "scene_urdf.json")
    assert s.model.name == "two_link" and s.model_ref == {"urdf": "two_link.urdf"}
    v0 = load_scene(DATA / "scene_v0.json")
    assert v0.solver == "lm" and len(v0.goals) == 2


def test_presets_module_models_are_unchanged() -> None:
    # the two added presets exist; existing ones still build
    assert presets.four_bar_linkage().nq == 3 and presets.tentacle(30).nq == 30
    q = presets.four_bar_closed_q(0.7)
    m = presets.four_bar_linkage()
    from ikcore import site_positions

    p = site_positions(m, forward_kinematics(m, q))
    np.testing.assert_allclose(p[m.site_index("coupler_end")], p[m.site_index("rocker_end")], atol=1e-12)


# -- one validation path: what check accepts opens; what it refuses, opening refuses (issue 13) -------
# Before: check said "ok" to the first four (the window then crashed), render read the .xacro as
# "malformed JSON" and the /dev/zero link as a DH table, a FIFO hung both, and scene_from_dict let
# RecursionError / a lone surrogate through.

from ikcore.io.check import check_file  # noqa: E402
from ikcore.io.opening import file_kind, open_file  # noqa: E402


def _two_link_scene(**extra: object) -> dict:
    d = {
        "version": 1,
        "model": {
            "name": "arm",
            "bodies": [
                {"name": "upper", "parent": None, "joint": {"kind": "revolute", "axis": [0, 1, 0]}},
                {
                    "name": "lower",
                    "parent": "upper",
                    "joint": {"kind": "prismatic", "axis": [0, 0, 1], "T_parent_joint": {"xyz": [0, 0, 1]}},
                },
            ],
            "sites": [{"name": "tip", "body": "lower", "T_body_site": {"xyz": [0, 0, 1]}}],
        },
        "goals": [{"kind": "position", "site": "tip", "target": [0.5, 0, 1.2]}],
        "solver": {"name": "lm"},
    }
    d.update(extra)
    return d


def _set(d: dict, path: tuple, value: object) -> dict:
    d = copy.deepcopy(d)
    o = d
    for k in path[:-1]:
        o = o[k]
    o[path[-1]] = value
    return d


HOSTILE_SCENES = {
    "origin_1e100": (
        ("model", "bodies", 1, "joint", "T_parent_joint", "xyz", 2),
        1e100,
        r"\$\.model\.bodies\[1\]\.joint\.T_parent_joint\.xyz\[2\]: 1e\+100 is out of range",
    ),
    "site_1e308": (
        ("model", "sites", 0, "T_body_site", "xyz", 2),
        1e308,
        r"\$\.model\.sites\[0\]\.T_body_site\.xyz\[2\]: 1e\+308 is out of range",
    ),
    "prismatic_limits_1e308": (
        ("model", "bodies", 1, "joint", "lower"),
        -1e308,
        r"\$\.model\.bodies\[1\]: body 'lower': lower limit \[-1e\+308\] is out of range",
    ),
    "target_1e308": (
        ("goals", 0, "target", 0),
        1e308,
        r"\$\.goals\[0\]\.target\[0\]: 1e\+308 is out of range",
    ),
    "q_1e308": (("q",), [0.0, 1e308], r"\$\.q\[1\]: 1e\+308 is out of range"),
    "fov_179.9999": (("camera",), {"fov": 179.9999}, r"\$\.camera\.fov: must be <= 170"),
    "surrogate_name": (("name",), "\ud800", r"\$\.name: the string is not valid Unicode"),
    "surrogate_site": (
        ("model", "sites", 0, "name"),
        "tip\udfff",
        r"\$\.model\.sites\[0\]\.name: the string is not valid",
    ),
    "surrogate_key": (("display",), {"\ud800": 1}, r"\$\.display: the key .* is not valid Unicode"),
    "max_iterations": (
        ("problem",),
        {"max_iterations": 10**12},
        r"\$\.problem\.max_iterations: must be <= 100000",
    ),
}


@pytest.mark.parametrize("name", sorted(HOSTILE_SCENES))
def test_hostile_values_are_refused_alike_by_dict_file_and_check(tmp_path: Path, name: str) -> None:
    path, value, pattern = HOSTILE_SCENES[name]
    d = _set(_two_link_scene(), path, value)
    with pytest.raises(FileFormatError, match=pattern):
        scene_from_dict(d, location="s.json")
    f = tmp_path / "s.json"
    f.write_text(json.dumps(d))  # ensure_ascii: a surrogate is written as the escape \ud800
    with pytest.raises(FileFormatError, match=pattern) as info:
        open_file(f)
    ok, lines = check_file(f)
    assert not ok and any(str(f) in ln and __import__("re").search(pattern, ln) for ln in lines), lines
    assert "\n".join(lines).encode("utf-8")  # printable: check no longer crashes printing a name
    assert str(info.value).splitlines()[0] in "\n".join(lines).replace("error: ", "")


def test_the_clean_scene_opens_and_solves(tmp_path: Path) -> None:
    from ikcore import solvers

    f = tmp_path / "s.json"
    f.write_text(json.dumps(_two_link_scene()))
    assert check_file(f)[0]
    scene = open_file(f)
    assert solvers.solve(scene.problem(), scene.start_q, "lm").status.ok


@pytest.mark.parametrize("depth", [65, 1000, 100_000])
def test_deep_dicts_are_a_located_error_not_recursion(depth: int) -> None:
    d: object = 0
    for _ in range(depth):
        d = [d]
    with pytest.raises(
        FileFormatError, match=r"s.json: \$\.display\.x(\[0\])+: nested deeper than 64 levels"
    ):
        scene_from_dict(_two_link_scene(display={"x": d}), location="s.json")


def test_nan_in_a_dict_is_refused_where_it_is() -> None:
    """A script's dict may hold NaN where a file cannot (display options were kept, then Save
    failed); it is refused at its path like the NaN token of a file."""
    with pytest.raises(FileFormatError, match=r"\$\.display\.v\[1\]: the number nan is not allowed"):
        scene_from_dict(_two_link_scene(display={"v": [0, float("nan")]}), location="s.json")


def test_solver_that_cannot_take_the_goals_is_refused_by_opening_too(tmp_path: Path) -> None:
    d = {
        "version": 1,
        "model": {"preset": "two_link_arm"},
        "solver": {"name": "fabrik"},
        "goals": [{"kind": "com", "target": [0, 0, 1]}],
    }
    with pytest.raises(FileFormatError, match=r"\$\.solver\.name: solver 'fabrik' cannot solve this scene"):
        scene_from_dict(d, location="s.json")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_fifo_and_devices_are_refused_without_waiting(tmp_path: Path) -> None:
    import signal

    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    zero = tmp_path / "robot.urdf"
    zero.symlink_to("/dev/zero")
    other = tmp_path / "robot"  # no suffix: decided by content, which is never read from a FIFO
    os.mkfifo(other)
    signal.signal(signal.SIGALRM, lambda *a: (_ for _ in ()).throw(TimeoutError("hung on a FIFO")))
    signal.alarm(20)
    try:
        for f, pattern in ((fifo, "is a FIFO"), (zero, "is a character device"), (other, "is a FIFO")):
            with pytest.raises(FileFormatError, match=pattern + r".*only regular files are read"):
                open_file(f)
            ok, lines = check_file(f)
            assert not ok and pattern in lines[0], lines
    finally:
        signal.alarm(0)


def test_xacro_and_unsupported_kinds(tmp_path: Path) -> None:
    x = tmp_path / "arm.urdf.xacro"
    x.write_text('<robot xmlns:xacro="http://ros.org/wiki/xacro" name="r"/>')
    with pytest.raises(
        FileFormatError, match=r"xacro macros are not expanded.*xacro arm.urdf.xacro > arm.urdf"
    ):
        file_kind(x)
    ok, lines = check_file(x)
    assert not ok and "xacro arm.urdf.xacro > arm.urdf" in lines[0]
    y = tmp_path / "s.yaml"
    y.write_text("a: 1")
    assert "not supported" in check_file(y)[1][0]


def test_file_kind_by_name_then_content(tmp_path: Path) -> None:
    cases = {
        "a.urdf": "<robot/>",
        "a.xml": "<robot/>",
        "a.dh": "0 0 1 0",
        "a.json": '{"version": 1}',
        "a.dh.json": '{"format": "dh", "rows": []}',
        "noext_xml": "\n  <robot/>",
        "noext_json": '{"format": "dh"}',
        "noext_table": "0 0 1 0",
    }
    want = {
        "a.urdf": "urdf",
        "a.xml": "urdf",
        "a.dh": "dh",
        "a.json": "scene",
        "a.dh.json": "dh_json",
        "noext_xml": "urdf",
        "noext_json": "dh_json",
        "noext_table": "dh",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        assert file_kind(tmp_path / name) == want[name], name


def test_save_refuses_what_utf8_cannot_hold_before_writing(tmp_path: Path) -> None:
    """A scene built by a script with a lone surrogate in a goal name: before, Save raised a bare
    UnicodeEncodeError (past update.apply in the viewer); now a located FileFormatError, and the
    previous file is untouched."""
    scene = scene_from_dict(_two_link_scene())
    bad = replace(scene, goals=(replace(scene.goals[0], name="hand\ud800"),))
    f = tmp_path / "s.json"
    f.write_text("previous")
    with pytest.raises(
        FileFormatError, match=r"cannot save scene: \$\.goals\[0\]\.name: the string is not valid"
    ):
        save_scene(bad, f)
    assert f.read_text() == "previous"


def test_a_preset_count_too_large_is_refused_before_building() -> None:
    """n = 3.2e7 (a float) used to build 10,000 bodies (seconds) before the builder refused."""
    with pytest.raises(FileFormatError, match=r"\$\.model\.args\.n: 3.2e\+07 is out of range"):
        scene_from_dict(
            {"version": 1, "model": {"preset": "tentacle", "args": {"n": 3.2e7}}}, location="s.json"
        )


def test_escapes_found_by_the_long_fuzz_run_are_located_errors(tmp_path: Path) -> None:
    """The 50,000-case run found three untyped escapes: a 400-digit integer preset argument
    (OverflowError in float()) and a model path holding a NUL character (ValueError from
    os.stat). Both are now located FileFormatErrors, from a dict and from a file."""
    big = {"version": 1, "model": {"preset": "tentacle", "args": {"n": 10**400}}}
    with pytest.raises(
        FileFormatError, match=r"\$\.model\.args\.n: an integer of 401 digits is out of range"
    ):
        scene_from_dict(big, location="s.json")
    f = tmp_path / "s.json"
    f.write_text(json.dumps(big))
    with pytest.raises(FileFormatError, match=r"\$\.model\.args\.n: an integer of 401 digits"):
        open_file(f)
    nul = {"version": 1, "model": {"dh": "robot.dh\x00"}}
    with pytest.raises(FileFormatError, match=r"s.json: \$\.model\.dh: .* cannot hold a NUL character"):
        scene_from_dict(nul, location="s.json")
    from ikcore.io._reading import read_text

    with pytest.raises(FileFormatError, match="the path holds a NUL character"):
        read_text("a\x00b.json")
