"""DH files (JSON and text tables, standard and modified) against the presets built in code."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ikcore import FileFormatError, forward_kinematics, presets, site_transforms
from ikcore.io import dh_from_dict, dh_from_text, load_dh
from ikcore.model import Model

ROBOTS = Path(__file__).parents[2] / "assets" / "robots"
SHARED = Path(__file__).parents[2].parent / "shared" / "urdf"


def assert_same_fk(a: Model, b: Model, site_a: str, site_b: str, n: int = 25) -> None:
    assert a.nq == b.nq
    np.testing.assert_allclose(a.lower, b.lower)
    np.testing.assert_allclose(a.upper, b.upper)
    rng = np.random.default_rng(3)
    for _ in range(n):
        q = a.random_q(rng)
        Ta = site_transforms(a, forward_kinematics(a, q))[a.site_index(site_a)]
        Tb = site_transforms(b, forward_kinematics(b, q))[b.site_index(site_b)]
        np.testing.assert_allclose(Ta, Tb, atol=1e-12)


def test_panda_dh_file_matches_the_preset() -> None:
    m = load_dh(ROBOTS / "panda.dh.json")
    assert m.name == "panda" and m.site_names == ("flange",)
    assert_same_fk(m, presets.panda(), "flange", "flange")
    # Franka's documented flange position at q = 0
    T = site_transforms(m, forward_kinematics(m, np.zeros(7)))[0]
    np.testing.assert_allclose(T[:3, 3], [0.088, 0, 0.926], atol=1e-12)


@pytest.mark.parametrize("fname", ["ur5.dh.json", "ur5.dh"])
def test_ur5_dh_files_match_the_preset(fname: str) -> None:
    m = load_dh(ROBOTS / fname)
    assert_same_fk(m, presets.ur5(), "tool", "tool")


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"real robot URDFs not found at {SHARED}")
def test_panda_dh_file_matches_the_panda_urdf_flange() -> None:
    from ikcore.io import load_urdf

    dh = load_dh(ROBOTS / "panda.dh.json")
    urdf, _ = load_urdf(SHARED / "panda.urdf")
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = dh.random_q(rng)
        T8 = forward_kinematics(urdf, np.r_[q, 0, 0]).T_world_body[urdf.body_index("panda_link8")]
        np.testing.assert_allclose(site_transforms(dh, forward_kinematics(dh, q))[0], T8, atol=1e-9)


def test_text_table_degrees_prismatic_and_unlimited() -> None:
    text = """
    # a SCARA-like arm: two pins, a prismatic quill, degrees
    name: scara
    convention: standard
    angles: deg
    site: quill_tip
    tool: 0 0 -0.05
    0.4  0    0.3  0   revolute   -120 120  shoulder
    0.3  180  0    0   revolute   -  -      elbow
    0    0    0    0   prismatic  0   0.2   quill
    """
    m = dh_from_text(text, location="scara.dh")
    assert m.name == "scara" and m.body_names == ("shoulder", "elbow", "quill")
    np.testing.assert_allclose(m.lower, [np.radians(-120), -np.inf, 0.0])
    np.testing.assert_allclose(m.upper, [np.radians(120), np.inf, 0.2])
    T = site_transforms(m, forward_kinematics(m, [0.0, 0.0, 0.1]))[0]
    # links along x; alpha = 180° at the elbow flips z, so the quill (d = 0.1) slides *down* from
    # z = 0.3 and the tool offset Tz(-0.05) points back *up*
    np.testing.assert_allclose(T[:3, 3], [0.7, 0, 0.3 - 0.1 + 0.05], atol=1e-12)


def test_modified_and_standard_agree_on_a_planar_arm() -> None:
    std = dh_from_dict(
        {"convention": "standard", "rows": [{"a": 1, "alpha": 0, "d": 0}, {"a": 0.5, "alpha": 0, "d": 0}]}
    )
    mod = dh_from_dict(
        {
            "convention": "modified",
            "rows": [{"a": 0, "alpha": 0, "d": 0}, {"a": 1, "alpha": 0, "d": 0}],
            "tool": {"xyz": [0.5, 0, 0]},
        }
    )
    for q in ([0.3, -0.4], [1.0, 2.0]):
        a = site_transforms(std, forward_kinematics(std, q))[0]
        b = site_transforms(mod, forward_kinematics(mod, q))[0]
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_dh_json_problems_are_all_located(tmp_path: Path) -> None:
    bad = {
        "format": "dh",
        "convention": "sideways",
        "angles": "grad",
        "rows": [
            {"a": "x", "alpha": 0, "d": 0},
            {"a": 0, "alpha": 0},
            {"a": 0, "alpha": 0, "d": 0, "kind": "ball"},
            {"a": 0, "alpha": 0, "d": 0, "lower": 1, "upper": -1},
            {"a": 0, "alpha": 0, "d": 0, "twist": 1},
        ],
    }
    path = tmp_path / "bad.dh.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(FileFormatError) as info:
        load_dh(path)
    locs = [loc.split(": ", 1)[1] for loc, _ in info.value.problems]
    for expected in (
        "$.convention",
        "$.angles",
        "$.rows[0].a",
        "$.rows[1].d",
        "$.rows[2].kind",
        "$.rows[3]",
        "$.rows[4].twist",
    ):
        assert expected in locs, (expected, locs)


def test_dh_text_problems_have_line_numbers() -> None:
    text = (
        "convention: standard\ncolour: red\n0 0 0\n0 0 0 x revolute\n0 0 0 0 screw\n0 0 0 0 revolute 1 -1\n"
    )
    with pytest.raises(FileFormatError) as info:
        dh_from_text(text, location="t.dh")
    locs = [loc for loc, _ in info.value.problems]
    assert locs == ["t.dh:2", "t.dh:3", "t.dh:4", "t.dh:5", "t.dh:6"]
    with pytest.raises(FileFormatError, match="no table rows"):
        dh_from_text("name: empty\n", location="e.dh")
    with pytest.raises(FileFormatError, match="inf"):
        dh_from_text("0 0 inf 0\n", location="i.dh")
