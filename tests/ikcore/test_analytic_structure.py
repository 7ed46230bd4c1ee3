"""The analytic solvers' structure test counts moving joints only: fixed joints are rigid offsets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ikcore as ik
from ikcore.errors import SolverError
from ikcore.io.urdf import load_urdf
from ikcore.problem import Problem, pose_goal, position_goal
from ikcore.solvers import solve

_DATA = Path(__file__).resolve().parents[1] / "data"


def _planar_urdf(n: int) -> str:
    """n pins about y with links along z, a fixed root joint (the importer adds one too) and a
    fixed tool frame."""
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 2))
    joints = '<joint name="mount" type="fixed"><parent link="l0"/><child link="l1"/>' \
             '<origin xyz="0.2 0 0.1"/></joint>'  # fmt: skip
    for i in range(1, n):
        joints += (f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                   f'<origin xyz="0 0 {0.5 if i > 1 else 0.0}"/><axis xyz="0 1 0"/>'
                   '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')  # fmt: skip
    joints += (f'<joint name="j{n}" type="continuous"><parent link="l{n}"/><child link="l{n + 1}"/>'
               '<origin xyz="0 0 0.5"/><axis xyz="0 1 0"/></joint>')  # fmt: skip
    joints += (f'<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="l{n + 1}"/>'
               '<child link="tool"/><origin xyz="0 0 0.4"/></joint>')  # fmt: skip
    return f'<?xml version="1.0"?><robot name="planar{n}">{links}{joints}</robot>'


@pytest.mark.parametrize(("n", "key"), [(2, "two_link"), (3, "three_link")])
def test_a_planar_urdf_with_fixed_joints_is_taken_by_the_analytic_solver(n: int, key: str) -> None:
    m, _ = load_urdf(_planar_urdf(n))
    assert m.nq == n and m.nb > n  # fixed joints are in the model
    site = m.site_names[-1]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = m.random_q(rng) * 0.8
        T = ik.site_transforms(m, ik.forward_kinematics(m, q), [m.site_index(site)])[0]
        goal = position_goal(site, T[:3, 3]) if n == 2 else pose_goal(site, T)
        r = solve(Problem(m, (goal,)), None, key)
        assert r.status.ok, (key, r.status, r.message)
        T2 = ik.site_transforms(m, ik.forward_kinematics(m, r.q), [m.site_index(site)])[0]
        assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 1e-9


def test_non_parallel_axes_are_still_refused_with_the_reason() -> None:
    m, _ = load_urdf(_DATA / "two_link.urdf")  # its elbow frame is turned: the axes are not parallel
    with pytest.raises(SolverError, match=r"parallel axes.*fixed joints do not count"):
        solve(Problem(m, (position_goal(m.site_names[-1], [0.3, 0.0, 1.2]),)), None, "two_link")
