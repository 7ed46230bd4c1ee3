"""Bad models and bad q raise the typed ikcore errors with messages that name the place."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore import IkError, ModelError, ShapeError, presets


def _builder() -> ik.ModelBuilder:
    b = ik.ModelBuilder("m")
    b.add_body("base", None, "revolute", axis=(0, 0, 1))
    return b


def test_cycle_is_named() -> None:
    b = ik.ModelBuilder("m")
    b.add_body("a", "c", "revolute")
    b.add_body("b", "a", "revolute")
    b.add_body("c", "b", "revolute")
    with pytest.raises(ModelError, match=r"cycle \(.*a.*b.*c"):
        b.build()


def test_unknown_parent_lists_known_bodies() -> None:
    b = _builder()
    b.add_body("arm", "nope", "revolute")
    with pytest.raises(ModelError, match=r"body 'arm': unknown parent 'nope'; known bodies: arm, base"):
        b.build()


def test_duplicate_name() -> None:
    b = _builder()
    b.add_body("base", None, "prismatic")
    with pytest.raises(ModelError, match="duplicate body name 'base'"):
        b.build()


@pytest.mark.parametrize("axis", [(0, 0, 0), (np.nan, 0, 1), (np.inf, 0, 0)])
def test_bad_axis(axis: tuple[float, float, float]) -> None:
    with pytest.raises(ModelError, match=r"body 'arm': joint axis .* must be finite and non-zero"):
        _builder().add_body("arm", "base", "revolute", axis=axis)


def test_nan_length() -> None:
    with pytest.raises(ModelError, match=r"body 'arm'.*NaN"):
        _builder().add_body("arm", "base", "revolute", origin=(0, 0, np.nan))
    with pytest.raises(ModelError, match="link 1 length nan"):
        ik.chain("c", [1.0, float("nan")])


def test_lower_above_upper() -> None:
    with pytest.raises(ModelError, match=r"body 'arm': lower limit \[1.0\] exceeds upper limit \[-1.0\]"):
        _builder().add_body("arm", "base", "revolute", lower=1.0, upper=-1.0)


def test_unknown_joint_kind_lists_valid() -> None:
    with pytest.raises(ModelError, match="unknown joint kind 'screw'; valid kinds: fixed, revolute"):
        _builder().add_body("arm", "base", "screw")


def test_free_joint_only_at_root() -> None:
    b = _builder()
    b.add_body("floating", "base", "free")
    with pytest.raises(ModelError, match="free joint may only attach a body to the world"):
        b.build()


def test_bad_placement_rotation() -> None:
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(ModelError, match="T_parent_joint rotation part is not a proper rotation"):
        _builder().add_body("arm", "base", "revolute", T_parent_joint=T)


def test_site_on_unknown_body() -> None:
    b = _builder()
    b.add_site("tip", "ghost")
    with pytest.raises(ModelError, match="site 'tip': unknown body 'ghost'"):
        b.build()


def test_empty_model() -> None:
    with pytest.raises(ModelError, match="has no bodies"):
        ik.ModelBuilder("empty").build()


def test_q_of_wrong_shape_names_the_layout() -> None:
    m = presets.two_link_arm()
    with pytest.raises(ShapeError, match=r"needs \(2,\) or \(B, 2\) — entries: joint1, joint2"):
        ik.forward_kinematics(m, np.zeros(3))
    with pytest.raises(ShapeError):
        ik.forward_kinematics(m, np.zeros((2, 2, 2)))


def test_nan_q_is_rejected() -> None:
    m = presets.two_link_arm()
    with pytest.raises(ik.InputError, match=r"q\[1\] \(joint2\) is not finite"):
        ik.forward_kinematics(m, [0.0, np.nan])


def test_unknown_site_lists_valid_names() -> None:
    m = presets.two_link_arm()
    kin = ik.forward_kinematics(m, [0.0, 0.0])
    with pytest.raises(ik.UnknownNameError, match="unknown site 'hand'; valid site names: 'tip'"):
        ik.site_jacobian(m, kin, "hand")


def test_every_error_is_an_ikerror() -> None:
    for cls in (
        ModelError,
        ShapeError,
        ik.InputError,
        ik.UnknownNameError,
        ik.SolverError,
        ik.FileFormatError,
    ):
        assert issubclass(cls, IkError)


# -- numbers bounded to physical ranges, names valid Unicode (issue 13, item 3) -------------------------
# Before: each of these built a model, which then broke the viewer (OverflowError in random_q,
# NaN in the generated chain code, ValueError in the workspace, LinAlgError in the first solve).


@pytest.mark.parametrize(
    "kw, pattern",
    [
        (
            {"origin": (0.0, 0.0, 1e100)},
            r"body 'arm': joint origin translation \[0.0, 0.0, 1e\+100\] m is out of range",
        ),
        ({"origin": (1e308, 0.0, 0.0)}, r"body 'arm'.*within ±1e\+06 m"),
        (
            {"kind": "prismatic", "lower": -1e308, "upper": 1e308},
            r"body 'arm': lower limit \[-1e\+308\] is out of range",
        ),
        (
            {"kind": "prismatic", "lower": 0.0, "upper": 2e6},
            r"body 'arm': upper limit \[2000000.0\] is out of range",
        ),
        ({"rest": 1e7}, r"body 'arm': rest value \[10000000.0\] must be finite and within"),
        ({"mass": 1e300}, r"body 'arm': mass 1e\+300 kg must be finite, >= 0 and at most"),
        ({"com": (0.0, 1e9, 0.0)}, r"body 'arm': com \[0.0, 1000000000.0, 0.0\] m must be finite and within"),
        (
            {"T_child_joint": np.diag([1.0, 1.0, 1.0, 1.0]) + np.eye(4, k=3) * 5e6},
            r"T_child_joint translation",
        ),
    ],
)
def test_out_of_range_numbers_are_refused_by_name(kw: dict, pattern: str) -> None:
    b = _builder()
    kind = kw.pop("kind", "revolute")
    with pytest.raises(ModelError, match=pattern):
        b.add_body("arm", "base", kind, **kw)


def test_site_offset_out_of_range() -> None:
    b = _builder()
    with pytest.raises(
        ModelError, match=r"site 'tip': position translation \[0.0, 0.0, 1e\+308\] m is out of range"
    ):
        b.add_site("tip", "base", position=(0.0, 0.0, 1e308))


def test_bounds_hold_for_every_way_of_making_a_model() -> None:
    """The Model constructor validates, so dataclasses.replace (a UI edit) cannot bypass it."""
    from dataclasses import replace

    m = presets.two_link_arm()
    T = np.array(m.T_parent_joint)
    T[1, 0, 3] = 1e100
    with pytest.raises(ModelError, match=r"body 'link2' \(joint '\w+'\): T_parent_joint translation"):
        replace(m, T_parent_joint=T)
    lo = np.array(m.lower)
    lo[0] = np.nan
    with pytest.raises(ModelError, match="must not be NaN"):
        replace(m, lower=lo)
    Ts = np.array(m.T_body_site)
    Ts[0, 2, 3] = np.inf
    with pytest.raises(ModelError, match="site 'tip': T_body_site has non-finite entries"):
        replace(m, T_body_site=Ts)


def test_a_model_at_the_bounds_works() -> None:
    """±1e6 m placements and prismatic limits: finite FK, random_q and a solve (no overflow)."""
    from ikcore import solvers
    from ikcore.problem import Problem, position_goal

    b = ik.ModelBuilder("big")
    b.add_body("slide", None, "prismatic", axis=(1, 0, 0), lower=-1e6, upper=1e6, origin=(0, 0, 1e6))
    b.add_body("arm", "slide", "revolute", axis=(0, 1, 0), origin=(1e6, 0, 0))
    b.add_site("tip", "arm", position=(0, 0, 1e6))
    m = b.build()
    assert np.all(np.isfinite(m.random_q(np.random.default_rng(0), 100)))
    res = solvers.solve(Problem(m, (position_goal("tip", (5e5, 0, 1.5e6)),)), m.rest, "lm")
    assert np.all(np.isfinite(res.q)) and np.isfinite(res.position_error)


@pytest.mark.parametrize("bad", ["\ud800", "arm\udfff"])
def test_names_must_be_valid_unicode(bad: str) -> None:
    with pytest.raises(ModelError, match="is not valid Unicode"):
        _builder().add_body(bad, "base")
    with pytest.raises(ModelError, match="is not valid Unicode"):
        _builder().add_body("arm", "base", joint_name=bad)
    with pytest.raises(ModelError, match="is not valid Unicode"):
        _builder().add_site(bad, "base")
    with pytest.raises(ModelError, match=r"model name .* is not valid Unicode"):
        ik.ModelBuilder(bad).add_body("a", None).build()


def test_a_huge_axis_entry_normalises_instead_of_overflowing() -> None:
    """axis (0, 1, -1e308): before, its norm overflowed to inf, the axis became zero and forward
    kinematics NaN (found by the fuzzer); now it is scaled first and normalises to (0, 0, -1)."""
    b = ik.ModelBuilder("m")
    b.add_body("a", None, "revolute", axis=(0.0, 1.0, -1e308))
    b.add_site("tip", "a", position=(1.0, 0.0, 0.0))
    m = b.build()
    np.testing.assert_allclose(m.joint_axis[0], [0.0, 0.0, -1.0], atol=1e-300)
    T = ik.forward_kinematics(m, [0.5]).T_world_frame
    assert np.all(np.isfinite(T))
    with pytest.raises(ModelError, match="must be finite and non-zero"):
        ik.ModelBuilder("m").add_body("a", None, "revolute", axis=(0.0, 0.0, 1e-10))


def test_the_default_goal_of_a_long_robot_can_be_saved_and_read_back(tmp_path) -> None:
    """A 3-link chain of 1e6 m links puts its tip 3e6 m out: goal targets are bounded by
    MAX_REACH (what any valid model reaches), not by one link's MAX_LENGTH (found by the fuzzer:
    a DH robot's default goal could not be saved and reopened)."""
    from ikcore.io import load_scene, save_scene
    from ikcore.io.opening import open_file

    dh = tmp_path / "long.dh"
    dh.write_text("1e6 0 0 0\n1e6 0 0 0\n1e6 0 0 0\n")
    scene = open_file(dh)
    x = float(np.asarray(scene.goals[0].target).reshape(-1)[0])  # a position goal (3 DOF)
    assert x == pytest.approx(3e6)
    save_scene(scene, tmp_path / "long.json")
    back = load_scene(tmp_path / "long.json").goals[0].target
    assert float(np.asarray(back).reshape(-1)[0]) == pytest.approx(3e6)


@pytest.mark.parametrize("bad", ["panda\x00", "arm\n2", "x\x7f"])
def test_names_hold_no_control_characters(bad: str) -> None:
    """A DH table named "panda\\x00" loaded, then the first solve raised ValueError compiling
    the chain code named after the model (the --long fuzz run, seed 1, case 30991)."""
    with pytest.raises(ModelError, match="holds the control character"):
        ik.ModelBuilder(bad).add_body("a", None).build()
    with pytest.raises(ModelError, match="holds the control character"):
        _builder().add_body(bad, "base")
