"""ikcore.analysis: reachability, configuration-space maps, manipulability, continuity."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore as ik
import ikcore.analysis as an
from ikcore import presets
from ikcore.analysis._common import planar_geometry
from ikcore.errors import InputError
from ikcore.kinematics.chain import serial_chain
from ikcore.problem import Problem, pose_goal, position_goal
from ikcore.spatial import make_transform, rot_y


def _tip_xz(model: ik.Model, Q: np.ndarray) -> np.ndarray:
    return ik.site_positions(model, ik.forward_kinematics(model, Q))[:, 0][:, [0, 2]]


# -- lean kinematics -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "model",
    [presets.panda(), presets.ur5(), presets.telescoping_arm(), presets.two_link_arm()],
    ids=lambda m: m.name,
)
def test_serial_chain_matches_kinematics(model: ik.Model) -> None:
    rng = np.random.default_rng(0)
    Q = model.random_q(rng, 40)
    kin = ik.forward_kinematics(model, Q)
    T = ik.site_transforms(model, kin, [0])[:, 0]
    J = ik.site_jacobians(model, kin, [0])[:, 0]
    ch = serial_chain(model, 0)
    assert ch is not None
    p, a = ch.positions(Q, approach=True)
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(a, T[:, :3, 2], atol=1e-12)
    p32 = ch.positions(Q, dtype=np.float32)
    np.testing.assert_allclose(p32, T[:, :3, 3], atol=2e-5)
    R, _, J2 = ch.jacobian(Q)
    np.testing.assert_allclose(R, T[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(J2, J, atol=1e-12)
    _, Jv = ch.position_jacobian(Q)
    np.testing.assert_allclose(Jv, J[:, :3], atol=1e-12)


def test_serial_chain_refuses_ball_joints() -> None:
    assert serial_chain(presets.ball_arm(), 0) is None


# -- exact 2-link region -------------------------------------------------------------------------------
def test_two_link_region_without_limits_is_the_annulus() -> None:
    m = presets.two_link_arm(1.0, 0.6)
    ws = an.two_link_region(m)
    assert not ws.limited
    assert ws.r_min == pytest.approx(0.4) and ws.r_max == pytest.approx(1.6)
    rng = np.random.default_rng(1)
    P = rng.uniform(-2, 2, (20_000, 2))
    r = np.hypot(P[:, 0], P[:, 1])
    away = np.abs(r - 0.4) > 1e-6
    away &= np.abs(r - 1.6) > 1e-6
    np.testing.assert_array_equal(ws.contains(P)[away], ((r >= 0.4) & (r <= 1.6))[away])
    # closest point of an outside point: on the circle, along the ray
    q = an.reachability_query(ws, [3.0, 0.0, 0.0])
    assert not q.reachable and q.distance == pytest.approx(1.4)
    np.testing.assert_allclose(q.closest_point, [1.6, 0, 0], atol=1e-12)
    q = an.reachability_query(ws, [0.1, 0.0, 0.1])
    assert q.distance == pytest.approx(0.4 - math.hypot(0.1, 0.1))
    # a point off the arm's plane is not reachable; the distance includes the offset
    q = an.reachability_query(ws, [1.0, 0.3, 0.0])
    assert not q.reachable and q.distance == pytest.approx(0.3)
    # the outline is the two circles
    radii = sorted(float(np.hypot(*line.T).mean()) for line in ws.outline())
    assert radii == pytest.approx([0.4, 1.6])


@pytest.mark.parametrize("limits", [(-1.0, 1.5), (-0.3, 2.9), (0.2, 0.9)])
def test_two_link_region_with_limits_matches_sampled_configurations(limits: tuple[float, float]) -> None:
    lo, hi = limits
    m = ik.chain("lim", [1.0, 0.6], lower=lo, upper=hi)
    ws = an.two_link_region(m)
    assert ws.limited
    rng = np.random.default_rng(2)
    # (1) every reachable configuration's tip is inside
    Q = m.random_q(rng, 40_000)
    tips = _tip_xz(m, Q)
    assert ws.contains(tips, tol=1e-9).all()
    # (2) the exact distance agrees with a dense sampling of the configuration rectangle
    g = np.linspace(lo, hi, 500)
    G1, G2 = np.meshgrid(g, g)
    dense = _tip_xz(m, np.stack([G1.ravel(), G2.ravel()], axis=1))
    P = rng.uniform(-1.8, 1.8, (300, 2))
    step = (hi - lo) / 499 * 1.6  # the sample spacing in metres (at most)
    for p in P:
        inside = bool(ws.contains(p))
        d_dense = float(np.min(np.linalg.norm(dense - p, axis=1)))
        c = ws.closest_point(p)
        d_exact = float(np.linalg.norm(c - p))
        assert ws.contains(c, tol=1e-7)
        if inside:
            assert d_exact == 0.0 and d_dense <= step
            # every returned branch reproduces the point and respects the limits
            A = ws.angles(p)
            assert A.shape[0] >= 1
            Qp = ws.to_q(A, m)
            np.testing.assert_allclose(_tip_xz(m, Qp), np.tile(p, (len(Qp), 1)), atol=1e-9)
            assert m.within_limits(Qp, tol=1e-9).all()
        else:
            assert d_exact > 0.0
            assert d_exact <= d_dense + 1e-9  # the samples lie in the region
            assert d_dense <= d_exact + step
    # the outline lies in the region and on its boundary
    for line in ws.outline():
        assert ws.contains(line, tol=1e-7).all()
    # raster for the viewer: 1 reachable, 2 in the annulus but cut by the limits, 0 outside
    lab, ext = ws.label_grid(resolution=64)
    assert lab.shape == (64, 64) and set(np.unique(lab)) == {0, 1, 2}
    h = (ext[1] - ext[0]) / 64
    i, j = np.argwhere(lab == 2)[0]
    cut = np.array([ext[0] + (j + 0.5) * h, ext[2] + (i + 0.5) * h])
    assert 0.4 <= np.hypot(*cut) <= 1.6 and not ws.contains(cut)


def test_sampled_map_of_two_link_arm_agrees_with_exact_region() -> None:
    m = ik.chain("lim", [1.0, 0.6], lower=-1.0, upper=1.5)
    ws = an.two_link_region(m)
    rm = an.reachability_map_2d(m, n_samples=100_000, resolution=96, rng=3)
    U, V = np.meshgrid(rm.u_centres, rm.v_centres)
    centres = np.stack([U, V], axis=-1)
    exact = ws.contains(centres)
    # cells well inside / well outside (half a diagonal away from the boundary) must agree
    d = np.array([[np.linalg.norm(ws.closest_point(c) - c) for c in row] for row in centres[::4, ::4]])
    far_out = ~exact[::4, ::4] & (d > rm.cell_size)
    assert not rm.reachable[::4, ::4][far_out].any()
    inner = ws.contains(centres[::4, ::4]) & np.array(
        [
            [
                all(ws.contains(c + rm.cell_size * np.array(o)) for o in ((1, 1), (-1, 1), (1, -1), (-1, -1)))
                for c in row
            ]
            for row in centres[::4, ::4]
        ]
    )
    assert rm.reachable[::4, ::4][inner].mean() > 0.98
    assert rm.dexterity is not None and 0.0 <= rm.dexterity.min() <= rm.dexterity.max() <= 1.0
    assert len(rm.outline) >= 1 and len(rm.boundary_cells) > 0


def test_voxels_and_slices_of_a_spatial_arm() -> None:
    m = presets.panda()
    vox = an.reachability_voxels(m, n_samples=30_000, resolution=32, dexterity=True, rng=4)
    assert vox.occupancy.any() and vox.points.shape == (30_000, 3)
    assert vox.dexterity is not None and vox.dexterity.max() <= 1.0
    q_ready = np.array([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4])
    p = ik.site_positions(m, ik.forward_kinematics(m, q_ready))[0]
    res = an.reachability_query(vox, p)
    assert res.reachable and res.distance == 0.0
    far = an.reachability_query(vox, [3.0, 0.0, 0.3])
    assert not far.reachable
    # the Panda reaches about 0.86 m from its shoulder (0.333 m up): the gap is about 3 − 0.86
    assert 1.9 < far.distance < 2.3
    assert len(vox.boundary_voxels()) > 0
    sl = vox.slice_map((0, 0, 0), (0, 1, 0), resolution=64)
    assert sl.reachable.any() and len(sl.outline) >= 1
    np.testing.assert_allclose(sl.axis_u, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(sl.axis_v, [0, 0, 1], atol=1e-12)


# -- configuration-space maps ------------------------------------------------------------------------
def test_error_map_minima_coincide_with_the_solutions() -> None:
    m = presets.two_link_arm(1.0, 0.8)
    target = np.array([0.9, 0.0, 0.7])
    pr = Problem(m, (position_goal("tip", target),))
    cm = an.cspace_map(pr, 0, 1, np.zeros(2), resolution=256)
    assert cm.error.shape == (256, 256)
    sols = an.find_solutions(pr, np.zeros(2))
    assert sols.method == "analytic" and sols.count == 2
    mins = cm.minima()
    assert mins.shape[0] == 2
    h = 2 * math.pi / 255
    for s in sols.solutions:
        d = np.abs(an.wrap_angle(mins[:, :2] - s.q)).max(axis=1)
        assert d.min() < h
    # spot-check the heatmap against plain FK
    rng = np.random.default_rng(5)
    for r, c in rng.integers(0, 256, (20, 2)):
        q = np.array([cm.theta_i[c], cm.theta_j[r]])
        p = ik.site_positions(m, ik.forward_kinematics(m, q))[0]
        assert cm.error[r, c] == pytest.approx(np.linalg.norm(target - p), abs=1e-12)
    # det J = −l1 l2 sin θ2 vanishes on θ2 = 0, ±π: the singular curves are those lines
    assert cm.det is not None
    np.testing.assert_allclose(cm.det, -0.8 * np.sin(cm.theta_j)[:, None] * np.ones((1, 256)), atol=1e-12)
    pts = np.vstack(cm.singular_curves)
    assert np.abs(np.sin(pts[:, 1])).max() < 1e-9
    # stretched (θ2 = 0) and folded (θ2 = ±π, on the border of the map) lines, across the map
    levels = {round(float(v), 6) for v in pts[:, 1]}
    assert levels == {0.0, round(-math.pi, 6), round(math.pi, 6)}
    for line in cm.singular_curves:
        assert np.ptp(line[:, 0]) == pytest.approx(2 * math.pi)
    assert cm.limit_box == (-math.pi, math.pi, -math.pi, math.pi)


def test_separable_map_matches_batched_fk() -> None:
    from ikcore.analysis import cspace

    m = presets.panda()
    pr = Problem(m, (pose_goal("flange", make_transform((0.4, 0.1, 0.5), R=rot_y(2.5))),))
    qb = m.random_q(np.random.default_rng(6))
    fast = an.cspace_map(pr, 5, 1, qb, resolution=(17, 13))
    saved = cspace._separable
    try:
        cspace._separable = lambda *a, **k: None
        slow = an.cspace_map(pr, 5, 1, qb, resolution=(17, 13))
    finally:
        cspace._separable = saved
    np.testing.assert_allclose(fast.error, slow.error, atol=1e-9)
    np.testing.assert_allclose(fast.sigma_min, slow.sigma_min, atol=1e-7)
    assert fast.error.shape == (13, 17)


def test_cspace_map_three_link_and_line_section() -> None:
    m = presets.three_link_planar()
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 1.2]),))
    cm = an.cspace_map(pr, "joint1", "joint3", np.array([0.0, 0.5, 0.0]), resolution=64)
    assert cm.names == ("joint1", "joint3") and cm.det is not None
    assert np.isfinite(cm.sigma_min).all() and (cm.sigma_min >= 0).all()
    q0 = np.array([0.2, 0.4, -0.3])
    ls = an.line_section(pr, q0)
    assert ls.c[0] == 0.0
    p0 = ik.site_positions(m, ik.forward_kinematics(m, q0))[0]
    assert ls.error[0] == pytest.approx(np.linalg.norm(pr.goals[0].target - p0))
    assert ls.linear_error[0] == pytest.approx(ls.error[0])
    k = int(np.argmin(ls.linear_error))
    assert abs(ls.c[k] - ls.c_linear) <= (ls.c[1] - ls.c[0])
    # the first-order model is tangent at c = 0
    assert abs(ls.error[1] - ls.linear_error[1]) < 1e-2 * ls.error[0]
    # a path crossing θ1 = ±π is split there (3.3 rad is drawn at 3.3 − 2π)
    path = an.cspace_path(cm, np.array([[2.9, 0.5, 0.0], [3.1, 0.5, 0.1], [3.3, 0.5, 0.2], [-2.9, 0.5, 0.3]]))
    assert [seg.shape for seg in path] == [(2, 2), (2, 2)]
    np.testing.assert_allclose(path[1][0], [3.3 - 2 * math.pi, 0.2])
    with pytest.raises(InputError):
        an.cspace_map(pr, 0, 0, q0)
    with pytest.raises(InputError):
        an.cspace_map(pr, "elbow", 1, q0)


# -- manipulability ------------------------------------------------------------------------------------
def test_singular_values_vanish_at_the_stretched_pose() -> None:
    m = presets.two_link_arm(1.0, 0.7)
    mm = an.manipulability(m, np.zeros(2))
    assert mm.row_names == ("vx", "vz")
    assert mm.singular_values[-1] == pytest.approx(0.0, abs=1e-12)
    assert bool(mm.singular) and int(mm.rank) == 1
    assert mm.condition_number == math.inf and mm.inverse_condition == 0.0
    assert mm.yoshikawa == pytest.approx(0.0, abs=1e-12)
    assert mm.dependent_columns == ((1, 0),)
    np.testing.assert_allclose(np.abs(mm.lost_directions[:, 0]), [0, 1], atol=1e-12)  # can't move along z
    bent = an.manipulability(m, np.array([0.3, 1.2]))
    assert not bool(bent.singular)
    assert bent.yoshikawa == pytest.approx(1.0 * 0.7 * abs(math.sin(1.2)))  # |det J| = l1 l2 |sin θ2|
    # the Panda at q = 0: joints 1, 3, 5 share the vertical axis
    pm = an.manipulability(presets.panda(), np.zeros(7), rows="pose")
    assert bool(pm.singular) and pm.singular_values[-1] < 1e-12
    assert (2, 0) in pm.dependent_columns


def test_ellipse_axes_match_the_svd() -> None:
    m = presets.panda()
    rng = np.random.default_rng(7)
    Q = m.random_q(rng, 5)
    mm = an.manipulability(m, Q, rows="pose")
    kin = ik.forward_kinematics(m, Q)
    J = ik.site_jacobians(m, kin, [0])[:, 0]
    for b in range(5):
        Jv = J[b, :3]
        U, s, _ = np.linalg.svd(Jv)
        np.testing.assert_allclose(mm.ellipsoid_radii[b], s, atol=1e-12)
        # JJᵀ = U diag(r²) Uᵀ (axes may differ in sign)
        A = mm.ellipsoid_axes[b]
        np.testing.assert_allclose(A @ np.diag(mm.ellipsoid_radii[b] ** 2) @ A.T, Jv @ Jv.T, atol=1e-12)
        np.testing.assert_allclose(np.abs(np.sum(A * U, axis=0)), 1.0, atol=1e-9)
        np.testing.assert_allclose(mm.singular_values[b], np.linalg.svd(J[b], compute_uv=False), atol=1e-12)
        one = an.manipulability(m, Q[b], rows="pose")
        assert float(one.yoshikawa) == pytest.approx(float(mm.yoshikawa[b]))
        assert one.null_space.shape == (7, 1)
        np.testing.assert_allclose(J[b] @ one.null_space, 0.0, atol=1e-12)
    planar = an.manipulability(presets.two_link_arm(), np.array([0.4, 0.9]))
    Jxz = ik.site_jacobian(
        presets.two_link_arm(), ik.forward_kinematics(presets.two_link_arm(), [0.4, 0.9]), 0
    )
    s2 = np.linalg.svd(Jxz[[0, 2]], compute_uv=False)
    np.testing.assert_allclose(planar.ellipse_radii, s2, atol=1e-12)
    A2 = planar.ellipse_axes
    np.testing.assert_allclose(A2 @ np.diag(s2**2) @ A2.T, Jxz[[0, 2]] @ Jxz[[0, 2]].T, atol=1e-12)


# -- degenerate inputs ------------------------------------------------------------------------------
@pytest.mark.parametrize("lengths", [(1.0, 0.0), (0.0, 0.8), (0.0, 0.0), (1.0, 1.0)])
def test_no_nan_on_degenerate_inputs(lengths: tuple[float, float]) -> None:
    m = ik.chain("deg", list(lengths))
    ws = an.two_link_region(m)
    pts = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 0.0], [0.0, 1e-12], [3.0, -1.0]])
    inside = ws.contains(pts)
    assert inside.dtype == bool
    for p in pts:
        c = ws.closest_point(p)
        assert np.isfinite(c).all()
        A = ws.angles(p)
        assert np.isfinite(A).all()
        if A.size:
            np.testing.assert_allclose(_tip_xz(m, ws.to_q(A, m)), np.tile(p, (len(A), 1)), atol=1e-9)
        q = an.reachability_query(ws, [p[0], 0.0, p[1]])
        assert np.isfinite(q.distance) and np.isfinite(q.closest_point).all()
    for line in ws.outline():
        assert np.isfinite(line).all()
    for q in (np.zeros(2), np.array([0.3, -2.0])):
        mm = an.manipulability(m, q, rows="pose")
        for v in (mm.singular_values, mm.condition_number, mm.inverse_condition, mm.yoshikawa):
            assert not np.isnan(v).any()
    pr = Problem(m, (position_goal("tip", [0.0, 0.0, 0.0]),))  # target at the origin
    sols = an.find_solutions(pr, np.zeros(2))
    for s in sols.solutions:
        assert np.isfinite(s.q).all() and not math.isnan(s.manipulability)
    ms = an.find_solutions(pr, np.zeros(2), method="multistart", n_seeds=16)
    assert all(np.isfinite(s.q).all() for s in ms.solutions)
    cm = an.cspace_map(pr, 0, 1, np.zeros(2), resolution=32)
    assert not np.isnan(cm.error).any() and not np.isnan(cm.sigma_min).any()
    rm = an.reachability_map_2d(m, n_samples=2000, resolution=16)
    assert np.isfinite(rm.counts).all()
    if lengths == (1.0, 1.0):
        assert bool(ws.contains([0.0, 0.0])) and sols.count >= 1


# -- continuity -----------------------------------------------------------------------------------------
def test_branch_jump_detection() -> None:
    m = presets.two_link_arm()
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 1.1]),))
    up, down = an.find_solutions(pr, np.zeros(2)).Q
    rep = an.detect_branch_jump(up, down, m)
    assert rep.jumped and rep.joint == 1 and rep.site_motion == pytest.approx(0.0, abs=1e-9)
    assert "joint" in rep.message
    small = an.detect_branch_jump(up, up + 0.01, m)
    assert not small.jumped and small.message == "continuous"
    # wrapping: π − ε to −π + ε is a small step for an unlimited revolute joint
    assert not an.detect_branch_jump([math.pi - 0.01, 0], [-math.pi + 0.01, 0], m).jumped
    # ... but a joint whose limits span less than 2π has to go the long way
    lim = ik.chain("lim", [1.0, 1.0], lower=-3.1, upper=3.1)
    assert an.detect_branch_jump([3.0, 0], [-3.0, 0], lim).jumped
    seq = np.array([up, up + 0.01, down, down + 0.02])
    np.testing.assert_array_equal(an.find_branch_jumps(seq, m), [2])
    assert an.nearest_solution(np.array([down, up]), up + 0.05, m) == 1
    with pytest.raises(InputError):
        an.detect_branch_jump(up, down, m, threshold=-1.0)


def test_planar_model_with_prismatic_joints_gets_an_x_z_map() -> None:
    m = presets.telescoping_arm()  # pin–prism–pin–prism, marked planar
    rm = an.reachability_map_2d(m, n_samples=20_000, rng=8)
    assert rm.shape == (128, 128) and rm.dexterity is not None
    q = np.array([0.4, 0.3, -0.5, 0.2])
    p = ik.site_positions(m, ik.forward_kinematics(m, q))[0]
    assert an.reachability_query(rm, p).reachable
    assert isinstance(an.workspace(m, n_samples=5000), an.ReachMap2D)


def test_planar_geometry_detection() -> None:
    assert planar_geometry(presets.three_link_planar(), 0) is not None
    assert planar_geometry(presets.panda(), 0) is None
    with pytest.raises(InputError):
        an.two_link_region(presets.three_link_planar())


def test_sampling_stops_when_its_time_budget_is_spent() -> None:
    # issue 13: the viewer's workspace sampling of the humanoid took 5.6 s with no bound
    import ikcore.analysis as an_
    from ikcore import presets as pr

    m = pr.ball_arm()  # ball joints: the general FK path, 5,000 configurations per chunk
    site = m.site_names[0]
    pts, _ = an_.sample_site_points(m, site, 40_000, time_budget=1e-9)
    assert 0 < pts.shape[0] < 40_000
    full, _ = an_.sample_site_points(m, site, 40_000)
    assert full.shape[0] == 40_000
    np.testing.assert_array_equal(pts, full[: pts.shape[0]])  # the same samples, fewer of them
