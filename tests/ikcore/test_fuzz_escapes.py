"""Escapes found by ``python -m ikcore.fuzz --long --seed 2`` (50,000 cases: 5 untyped, 6
accepted-but-broken before these fixes), each now a typed, located refusal."""

from __future__ import annotations

import json

import pytest

from ikcore.errors import IkError
from ikcore.io import scene_from_dict
from ikcore.resources import shipped_dir
from ikcore.solvers.prioritized.params import PrioritizedParams

SCENES = shipped_dir("assets") / "scenes"


def _scene(name: str) -> dict:
    return json.loads((SCENES / f"{name}.json").read_text())


def test_a_site_name_with_a_control_character_is_located() -> None:
    d = _scene("four_bar")
    d["model"]["sites"][0]["name"] = "coupler_end\x00"
    with pytest.raises(IkError, match=r"\$\.model\.sites\[0\]\.name.*control character"):
        scene_from_dict(d)


@pytest.mark.parametrize(
    ("param", "value"),
    [
        ("null_space_tol", []),
        ("null_space_tol", [0.01]),
        ("damping", {}),
        ("stationary_tol", "x"),
        ("null_space_tol", 10**400),
    ],
)
def test_solver_parameters_of_the_wrong_type_are_refused_where_they_are(param: str, value: object) -> None:
    d = _scene("humanoid")
    d["solver"]["params"][param] = value
    with pytest.raises(IkError, match=rf"\$\.solver\.params.*{param}"):
        scene_from_dict(d)
    with pytest.raises(IkError, match=param):
        PrioritizedParams(**{param: value})


def test_fabrik_on_a_prismatic_chain_is_refused_when_the_scene_opens() -> None:
    d = _scene("telescoping")
    d["solver"] = {"name": "fabrik", "params": {}}
    with pytest.raises(IkError, match=r"\$\.solver.*FABRIK handles revolute and ball joints only"):
        scene_from_dict(d)
