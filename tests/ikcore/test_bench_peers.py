"""The peer benchmark's judge and its rows (the peers themselves are optional: `ikplay[peers]`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from defusedxml import ElementTree as SafeET

from ikcore.benchmarks import peers
from ikcore.io import open_file

PANDA = Path(__file__).resolve().parents[2].parent / "shared" / "urdf" / "panda.urdf"


@pytest.fixture(scope="module")
def judge() -> peers.Judge:
    return peers.Judge(open_file(PANDA).model)


def test_bare_urdf_keeps_the_kinematics_and_drops_the_meshes(tmp_path: Path) -> None:
    bare = peers.bare_urdf(PANDA, tmp_path)
    root, src = SafeET.parse(str(bare)).getroot(), SafeET.parse(str(PANDA)).getroot()
    assert not list(root.iter("visual")) and not list(root.iter("collision"))
    assert list(src.iter("visual"))  # the original has them
    assert [j.get("name") for j in root.iter("joint")] == [j.get("name") for j in src.iter("joint")]
    a, b = open_file(bare).model, open_file(PANDA).model
    q = b.random_q(np.random.default_rng(0))
    assert np.allclose(peers.Judge(a).pose(q[:7]), peers.Judge(b).pose(q[:7]))


def test_the_judge_uses_the_tolerances_and_the_limits(judge: peers.Judge) -> None:
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.6])
    T = judge.pose(q)
    assert judge(q, T) == (True, True)
    # a joint off by 1e-2 rad moves the grasp frame by more than 1e-4 m / 1e-3 rad
    assert judge(q + np.array([0, 0, 0, 0, 0, 0, 1e-2]), T) == (False, False)
    assert judge(np.full(7, np.nan), T) == (False, False)
    assert judge(q[:6], T) == (False, False)
    # the same pose reached with joint 7 past its limit (2.9671 rad): reached, not in limits
    q_out = q.copy()
    q_out[6] = 3.05
    assert judge(q_out, judge.pose(q_out)) == (True, False)


def test_rows_without_the_peers_say_how_to_install_them(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(peers, "_version", lambda dist: "" if dist != "ikplay" else "0")
    rows = peers.run(quick=True, urdf=PANDA)
    by = {(r["solver"], r["start"]): r for r in rows}
    for mode in ("home", "track"):
        assert by[("ikcore lm", mode)]["success %"] == 100.0
        assert by[("ikcore lm", mode)]["n"] == 100
    assert by[("ikcore lm", "track")]["jumps"] == 0
    assert by[("ikcore lm (batch)", "home")]["in-limits %"] >= 99.0
    for name, (dist, _) in peers.PEERS.items():
        assert f"pip install {dist}" in by[(name, "home")]["note"]


def test_the_default_robot_is_the_shipped_panda() -> None:
    path = peers.default_urdf()
    assert path.name == "panda.urdf" and "assets" in path.parts
    assert peers.Judge(open_file(path).model).site >= 0
