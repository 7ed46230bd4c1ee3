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
