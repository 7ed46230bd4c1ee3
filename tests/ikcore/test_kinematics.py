"""Forward kinematics and Jacobians: closed forms, published poses, FD oracles, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ikcore as ik
from ikcore import presets
from ikcore.spatial import exp_so3, make_transform, rot_x, rot_z

from .strategies import random_q, random_trees


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    assert a.shape == b.shape
    if a.size == 0:
        return 0.0
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def test_two_link_matches_lecture_closed_form() -> None:
    l1, l2 = 1.3, 0.7
    m = presets.two_link_arm(l1, l2)
    rng = np.random.default_rng(1)
    Q = rng.uniform(-np.pi, np.pi, (500, 2))
    p = ik.site_positions(m, ik.forward_kinematics(m, Q))[:, 0]
    t1, t2 = Q[:, 0], Q[:, 1]
    px = l1 * np.sin(t1) + l2 * np.sin(t1 + t2)
    pz = l1 * np.cos(t1) + l2 * np.cos(t1 + t2)
    np.testing.assert_allclose(p[:, 0], px, atol=1e-12)
    np.testing.assert_allclose(p[:, 2], pz, atol=1e-12)
    np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-12)


def test_two_link_jacobian_matches_lecture_derivative() -> None:
    l1, l2 = 1.0, 0.8
    m = presets.two_link_arm(l1, l2)
    t1, t2 = 0.4, -1.1
    J = ik.site_jacobian(m, ik.forward_kinematics(m, [t1, t2]), "tip")
    # d(px, pz)/d(θ1, θ2) from the closed form
    expected = np.array(
        [
            [l1 * math.cos(t1) + l2 * math.cos(t1 + t2), l2 * math.cos(t1 + t2)],
            [-l1 * math.sin(t1) - l2 * math.sin(t1 + t2), -l2 * math.sin(t1 + t2)],
        ]
    )
    np.testing.assert_allclose(J[[0, 2]], expected, atol=1e-12)
    np.testing.assert_allclose(J[3:], [[0, 0], [1, 1], [0, 0]], atol=1e-12)


def _panda_reference(q: np.ndarray) -> np.ndarray:
    """Independent modified-DH product for the Panda (Franka's published table)."""
    a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
    d = [0.333, 0, 0.316, 0, 0.384, 0, 0]
    al = [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]
    T = np.eye(4)
    for i in range(7):
        Ti = np.eye(4)
        Ti[:3, :3] = rot_x(al[i]) @ rot_z(q[i])
        Ti[:3, 3] = [a[i], -math.sin(al[i]) * d[i], math.cos(al[i]) * d[i]]
        T = T @ Ti
    return T @ make_transform((0, 0, 0.107))


def test_panda_known_poses() -> None:
    m = presets.panda()
    T0 = ik.site_transforms(m, ik.forward_kinematics(m, np.zeros(7)))[0]
    np.testing.assert_allclose(T0[:3, 3], [0.088, 0.0, 0.926], atol=1e-12)
    # Franka's "ready" pose: flange at (0.3069, 0, 0.5903), pointing down
    q_ready = np.array([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4])
    T = ik.site_transforms(m, ik.forward_kinematics(m, q_ready))[0]
    np.testing.assert_allclose(T[:3, 3], [0.30689, 0.0, 0.59028], atol=1e-4)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
    rng = np.random.default_rng(3)
    for q in m.random_q(rng, 50):
        Tm = ik.site_transforms(m, ik.forward_kinematics(m, q))[0]
        np.testing.assert_allclose(Tm, _panda_reference(q), atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(model=random_trees(), seed=st.integers(0, 10_000))
def test_site_jacobians_match_finite_differences(model: ik.Model, seed: int) -> None:
    q = random_q(model, seed)
    kin = ik.forward_kinematics(model, q)
    for s in range(model.ns):
        J = ik.site_jacobian(model, kin, s)
        J_fd = ik.fd_site_jacobian(model, q, s, eps=1e-6)
        assert _rel_err(J, J_fd) < 1e-6, (model.name, s)
    J_all = ik.site_jacobians(model, kin, np.arange(model.ns))
    for s in range(model.ns):
        np.testing.assert_allclose(J_all[s], ik.site_jacobian(model, kin, s), atol=1e-14)


@settings(max_examples=150, deadline=None)
@given(model=random_trees(), seed=st.integers(0, 10_000))
def test_com_jacobian_matches_finite_differences(model: ik.Model, seed: int) -> None:
    q = random_q(model, seed)
    kin = ik.forward_kinematics(model, q)
    J = ik.com_jacobian(model, kin)
    assert _rel_err(J, ik.fd_com_jacobian(model, q)) < 1e-6
    sub = model.body_names[-1]
    assert _rel_err(ik.com_jacobian(model, kin, sub), ik.fd_com_jacobian(model, q, subtree=sub)) < 1e-6


@settings(max_examples=60, deadline=None)
@given(model=random_trees(), seed=st.integers(0, 10_000))
def test_batched_fk_and_jacobians_equal_the_loop(model: ik.Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-1.5, 1.5, (7, model.nq))
    kin = ik.forward_kinematics(model, Q)
    Js = ik.site_jacobians(model, kin, np.arange(model.ns))
    Jc = ik.com_jacobian(model, kin)
    for i in range(len(Q)):
        k1 = ik.forward_kinematics(model, Q[i])
        np.testing.assert_allclose(kin.T_world_body[i], k1.T_world_body, atol=1e-12)
        np.testing.assert_allclose(Js[i], ik.site_jacobians(model, k1, np.arange(model.ns)), atol=1e-12)
        np.testing.assert_allclose(Jc[i], ik.com_jacobian(model, k1), atol=1e-12)


def test_ball_joint_exact_derivative_away_from_zero() -> None:
    """The small-angle form dp = −[p]·dr would be wrong at |r| = 2; J_l(r) makes it exact."""
    b = ik.ModelBuilder("ball")
    b.add_body("arm", None, "ball")
    b.add_site("tip", "arm", position=(0.3, -0.2, 1.0))
    m = b.build()
    q = np.array([1.2, -0.9, 1.3])
    J = ik.site_jacobian(m, ik.forward_kinematics(m, q), "tip")
    J_fd = ik.fd_site_jacobian(m, q, "tip")
    assert _rel_err(J, J_fd) < 1e-7
    p = ik.site_positions(m, ik.forward_kinematics(m, q))[0]
    small_angle = -np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    assert np.abs(J[:3] - small_angle).max() > 0.1  # the approximation really differs here


def test_fk_of_ball_joint_is_rodrigues() -> None:
    b = ik.ModelBuilder("ball")
    b.add_body("arm", None, "ball", origin=(0, 0, 0.5))
    m = b.build()
    r = np.array([0.3, 0.2, -0.4])
    T = ik.forward_kinematics(m, r).T_world_body[0]
    np.testing.assert_allclose(T[:3, :3], exp_so3(r), atol=1e-14)
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.5], atol=1e-14)


def test_center_of_mass_of_two_link() -> None:
    m = presets.two_link_arm(1.0, 1.0)  # uniform rods of mass 1
    c = ik.center_of_mass(m, ik.forward_kinematics(m, [0.0, math.pi / 2]))
    # rod 1 centre (0, 0, 0.5), rod 2 centre (0.5, 0, 1.0)
    np.testing.assert_allclose(c, [0.25, 0, 0.75], atol=1e-12)


def test_massless_tree_com_is_finite() -> None:
    b = ik.ModelBuilder("massless")
    b.add_body("a", None, "revolute", axis=(0, 1, 0))
    m = b.build()
    kin = ik.forward_kinematics(m, [0.2])
    assert np.all(np.isfinite(ik.center_of_mass(m, kin)))
    assert np.all(ik.com_jacobian(m, kin) == 0)


def test_fk_does_not_mutate_input() -> None:
    m = presets.panda()
    q = np.full(7, 0.1)
    q_copy = q.copy()
    ik.site_jacobian(m, ik.forward_kinematics(m, q), 0)
    np.testing.assert_array_equal(q, q_copy)


def test_model_arrays_are_read_only() -> None:
    m = presets.panda()
    with pytest.raises(ValueError):
        m.lower[0] = 0.0
    with pytest.raises(AttributeError):
        m.name = "other"  # type: ignore[misc]


def test_q_layout_names_every_entry() -> None:
    m = presets.humanoid()
    assert len(m.dof_names) == m.nq == 40
    assert m.dof_names[:6] == ("root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz")
    assert m.joint_slice("l_elbow").stop - m.joint_slice("l_elbow").start == 1
    assert m.dof_names[m.joint_slice("l_elbow")] == ("l_elbow",)


def test_ur5_home_pose() -> None:
    m = presets.ur5()
    p = ik.site_positions(m, ik.forward_kinematics(m, np.zeros(6)))[0]
    # standard-DH UR5 at zero: x = a2 + a3, y = -(d4 + d6), z = d1 - d5
    np.testing.assert_allclose(p, [-0.81725, -0.19145, 0.089159 - 0.09465], atol=1e-9)


@pytest.mark.parametrize(
    "model", [presets.panda(), presets.planar_chain(12), presets.ur5(), presets.humanoid()]
)
def test_lean_site_pose_jacobian_equals_general_path(model: ik.Model) -> None:
    rng = np.random.default_rng(7)
    for q in model.random_q(rng, 20):
        kin = ik.forward_kinematics(model, q)
        for s in range(model.ns):
            T, J = ik.site_pose_jacobian(model, q, s)
            np.testing.assert_allclose(T, ik.site_transforms(model, kin, [s])[0], atol=1e-12)
            np.testing.assert_allclose(J, ik.site_jacobian(model, kin, s), atol=1e-12)


def test_lean_path_masks_entries_that_do_not_move_the_site() -> None:
    b = ik.ModelBuilder("fork")
    b.add_body("base", None, "revolute", axis=(0, 0, 1))
    b.add_body("left", "base", "revolute", axis=(0, 1, 0), origin=(0, 0.2, 0.5))
    b.add_body("right", "base", "revolute", axis=(0, 1, 0), origin=(0, -0.2, 0.5))
    b.add_site("l", "left", position=(0, 0, 0.4))
    m = b.build()
    q = np.array([0.3, -0.4, 0.9])
    _, J = ik.site_pose_jacobian(m, q, "l")
    assert np.all(J[:, 2] == 0.0)  # the right branch's joint does not move the left site
    np.testing.assert_allclose(J, ik.fd_site_jacobian(m, q, "l"), atol=1e-8)
    with pytest.raises(ik.InputError):
        ik.site_pose_jacobian(m, [0.0, np.nan, 0.0], "l")


@pytest.mark.parametrize(
    "model",
    [
        presets.two_link_arm(1.0, 0.8),
        presets.panda(),
        presets.telescoping_arm(),
        presets.ur5(),
        presets.ball_arm(),
    ],
)
def test_reach_sphere_contains_every_reachable_point(model: ik.Model) -> None:
    centre, radius = ik.reach_sphere(model, 0)
    Q = model.random_q(np.random.default_rng(2), 20_000)
    p = ik.site_positions(model, ik.forward_kinematics(model, Q), [0])[:, 0]
    d = np.linalg.norm(p - centre, axis=1)
    assert d.max() <= radius + 1e-9
    assert d.max() > 0.8 * radius  # and it is not a uselessly loose bound


def test_reach_sphere_of_a_free_root_is_unbounded() -> None:
    _, r = ik.reach_sphere(presets.humanoid(), "l_palm")
    assert r == float("inf")
