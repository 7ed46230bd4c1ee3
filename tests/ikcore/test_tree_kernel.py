"""The compiled tree evaluator (:mod:`ikcore.compiled._tree`, behind :class:`ikcore.goals.GoalStack`)
against the numpy tree kinematics (:mod:`ikcore.kinematics.tree`: every joint kind, the centre of
mass), on models with free and ball joints (the humanoid, Talos), prismatic joints, a massless
tree and no joints at all; one configuration, a batch, per-sample targets."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import ModelBuilder, forward_kinematics, presets, robots
from ikcore.errors import ShapeError
from ikcore.goals import GoalStack, StackKinematics
from ikcore.kinematics import center_of_mass, com_jacobian, site_jacobians, site_transforms
from ikcore.problem import com_goal, loop_closure, orientation_goal, pose_goal, position_goal
from ikcore.spatial import exp_so3


def _every_joint_kind():
    """A free root, a ball joint, a prismatic, a revolute and a fixed joint; one massless body."""
    b = ModelBuilder("kinds")
    b.add_body("base", None, "free", mass=2.0, com=(0.0, 0.05, 0.1))
    b.add_body(
        "ball", "base", "ball", origin=(0.1, 0.0, 0.3), rpy=(0.2, -0.1, 0.3), mass=1.0, com=(0, 0, 0.1)
    )
    b.add_body(
        "slide", "ball", "prismatic", axis=(0.2, 1, 0), origin=(0, 0, 0.2), lower=-0.3, upper=0.3, mass=0.5
    )
    b.add_body(
        "arm", "slide", "revolute", axis=(1, 0, 0.3), origin=(0, 0.1, 0.1), lower=-2, upper=2, mass=0.0
    )
    b.add_body("tool", "arm", "fixed", origin=(0.0, 0.0, 0.25), rpy=(0.0, 0.4, 0.0), mass=0.3)
    b.add_body(
        "side", "base", "revolute", axis=(0, 1, 0), origin=(0.0, -0.2, 0.0), lower=-2, upper=2, mass=0.7
    )
    b.add_site("tip", "tool", position=(0.02, 0.0, 0.05))
    b.add_site("hand", "side", position=(0.0, 0.0, -0.3), rpy=(0.3, 0.0, 0.0))
    b.add_site("top", "base", position=(0.0, 0.0, 0.4))
    return b.build()


def _massless():
    b = ModelBuilder("massless")
    b.add_body("a", None, "revolute", axis=(0, 0, 1), mass=0.0)
    b.add_body("b", "a", "ball", origin=(0.3, 0, 0), mass=0.0)
    b.add_site("tip", "b", position=(0.2, 0.0, 0.0))
    return b.build()


def _talos():
    return robots.open_robot("talos").model


MODELS = {"kinds": _every_joint_kind, "massless": _massless, "humanoid": presets.humanoid, "talos": _talos,
          "panda": presets.panda}  # fmt: skip


def _goals(m, rng):
    s = list(m.site_names)
    T = site_transforms(m, forward_kinematics(m, m.random_q(rng)))
    a, b = s[0], s[-1]
    return [
        pose_goal(a, T[0]),
        position_goal(b, T[-1][:3, 3] + 0.1),
        orientation_goal(b, T[-1][:3, :3]),
        com_goal([0.1, -0.05, 0.7], axes="xz"),
        loop_closure(a, b, pose=True),
        loop_closure(b, a),
        com_goal([0.0, 0.0, 0.5]),
    ]


def _reference(m, goals, Q, targets):
    """Stacked e (B, m) and J (B, m, nq) from the numpy tree functions and the definitions; the
    rotation rows as the rotations they stand for (``(B, G, 3, 3)`` of R_desired, R_current)."""
    kin = forward_kinematics(m, Q)
    T = site_transforms(m, kin)
    Js = site_jacobians(m, kin, np.arange(m.ns))
    c, Jc = center_of_mass(m, kin), com_jacobian(m, kin)
    names = list(m.site_names)
    es, Jl, rots = [], [], []
    for g, t in zip(goals, targets, strict=True):
        a = names.index(g.site) if g.site else None
        if g.kind.value == "com":
            ax = {"xz": [0, 2], "xyz": [0, 1, 2]}[g.axes]
            es.append((t - c)[:, ax])
            Jl.append(Jc[:, ax])
        elif g.kind.value == "loop":
            b = names.index(g.other_site)
            es.append(T[:, b, :3, 3] - T[:, a, :3, 3])
            Jl.append((Js[:, a] - Js[:, b])[:, : 6 if g.loop_pose else 3])
            if g.loop_pose:
                es.append(np.full((Q.shape[0], 3), np.nan))
                rots.append((sum(e.shape[1] for e in es) - 3, T[:, b, :3, :3], T[:, a, :3, :3]))
        elif g.kind.value == "position":
            es.append(t - T[:, a, :3, 3])
            Jl.append(Js[:, a, :3])
        elif g.kind.value == "orientation":
            es.append(np.full((Q.shape[0], 3), np.nan))
            rots.append(
                (sum(e.shape[1] for e in es) - 3, np.broadcast_to(t, (Q.shape[0], 3, 3)), T[:, a, :3, :3])
            )
            Jl.append(Js[:, a, 3:])
        else:
            es.append(t[..., :3, 3] - T[:, a, :3, 3])
            es.append(np.full((Q.shape[0], 3), np.nan))
            rots.append((sum(e.shape[1] for e in es) - 3, np.broadcast_to(t[..., :3, :3], (Q.shape[0], 3, 3)),
                         T[:, a, :3, :3]))  # fmt: skip
            Jl.append(Js[:, a])
    return np.concatenate(es, axis=1), np.concatenate(Jl, axis=1), rots


def _check(e, J, ref) -> None:
    e_ref, J_ref, rots = ref
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
    length = ~np.isnan(e_ref)
    np.testing.assert_allclose(e[length], e_ref[length], rtol=0, atol=1e-12)
    for r0, Rt, Rc in rots:
        # the rotation still to go: exp(w) R_current = R_desired (compared as rotations: near a
        # half turn the log's numbers depend on rounding by 1 / sin θ, the rotation does not)
        w = e[:, r0 : r0 + 3]
        assert np.all(np.linalg.norm(w, axis=1) <= np.pi + 1e-12)
        np.testing.assert_allclose(exp_so3(w) @ Rc, Rt, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_compiled_stack_matches_the_numpy_tree_kinematics(name: str) -> None:
    m = MODELS[name]()
    rng = np.random.default_rng(5)
    goals = _goals(m, rng)
    stack = GoalStack(m, goals)
    Q = m.random_q(rng, 24)
    targets = [g.target for g in goals]
    e, J = stack.evaluate(Q)
    _check(e, J, _reference(m, goals, Q, targets))
    # one configuration: the same numbers as its row of the batch, errors() then jacobian() too
    for i in (0, 7):
        e1, J1 = stack.evaluate(Q[i])
        np.testing.assert_array_equal(e1, e[i])
        np.testing.assert_array_equal(J1, J[i])
        e2, kin = stack.errors(Q[i])
        np.testing.assert_array_equal(e2, e[i])
        np.testing.assert_array_equal(stack.jacobian(kin), J[i])
        # a numpy forward kinematics is accepted too (only its q is read)
        np.testing.assert_array_equal(stack.jacobian(forward_kinematics(m, Q[i])), J[i])


def test_per_sample_targets_and_their_shapes() -> None:
    """Every sample its own targets (the spline optimiser), mixed with shared ones; a position
    target given as a pose; a mismatch of samples and configurations is a typed error."""
    m = presets.humanoid()
    rng = np.random.default_rng(8)
    goals = _goals(m, rng)
    stack = GoalStack(m, goals)
    B = 9
    Q = m.random_q(rng, B)
    P = site_transforms(m, forward_kinematics(m, m.random_q(rng, B)))[:, 0]  # (B, 4, 4)
    targets = [P, P[:, :3, 3] + 0.05, P[:, :3, :3], rng.normal(size=(B, 3)), None, None, goals[6].target]
    e, J = stack.evaluate(Q, targets)
    _check(e, J, _reference(m, goals, Q, targets))
    as_pose = list(targets)
    as_pose[1] = P.copy()
    as_pose[1][:, :3, 3] = targets[1]
    np.testing.assert_array_equal(stack.evaluate(Q, as_pose)[0], e)
    # prepared once, the same numbers
    np.testing.assert_array_equal(stack.errors(Q, stack.prepare(targets))[0], e)
    with pytest.raises(ShapeError, match="one target per configuration"):
        stack.evaluate(Q[:4], targets)


def test_the_kinematics_it_returns_computes_frames_only_when_read() -> None:
    """errors() hands back a Kinematics whose numpy frames are computed on first read and equal
    forward_kinematics'."""
    m = presets.humanoid()
    stack = GoalStack(m, _goals(m, np.random.default_rng(1)))
    q = m.random_q(np.random.default_rng(2))
    _, kin = stack.errors(q)
    assert isinstance(kin, StackKinematics) and "_frames" not in kin.__dict__
    np.testing.assert_array_equal(kin.T_world_frame, forward_kinematics(m, q).T_world_frame)
    np.testing.assert_array_equal(center_of_mass(m, kin), center_of_mass(m, forward_kinematics(m, q)))


def test_a_model_without_joints() -> None:
    b = ModelBuilder("rock")
    b.add_body("rock", None, "fixed", mass=1.0, com=(0.0, 0.0, 0.1))
    b.add_site("top", "rock", position=(0.0, 0.0, 0.2))
    m = b.build()
    stack = GoalStack(m, [position_goal("top", [0.0, 0.0, 1.0]), com_goal([0.0, 0.0, 0.0])])
    e, J = stack.evaluate(np.zeros(0))
    np.testing.assert_allclose(e, [0.0, 0.0, 0.8, 0.0, 0.0, -0.1], atol=1e-15)
    assert J.shape == (6, 0)
