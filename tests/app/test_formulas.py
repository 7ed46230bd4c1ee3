"""Live formulas and the lecture's overlays: their numbers are ikcore's, frame by frame."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from app.base import actions as A
from app.base.events import MouseButton, MouseMove
from app.base.model_scale import model_scale
from app.base.words import sub
from app.features import formulas as F
from app.features.formulas.context import Formula, Matrix, parse_num
from app.features.scenes import load_preset, preset_menu
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.view.lecture_overlay import COLUMN_LENGTH, lecture_overlay
from app.view.scene_view import build_draw_list
from ikcore import fd_site_jacobian, forward_kinematics, site_jacobian, site_positions
from ikcore.errors import UnknownNameError

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


def _screen(app: Playground, p: np.ndarray) -> tuple[float, float]:
    px, _ = app.state.camera.project(p, W, H)
    return float(px[0, 0]), float(px[0, 1])


def _last_number(line: str, before: str = "") -> float:
    """The last number of a live line (optionally the one right before ``before``)."""
    text = line.split(before)[0] if before else line
    nums = re.findall(r"[−-]?\d+\.\d+", text)
    return parse_num(nums[-1])


def _line(f: Formula, start: str) -> str:
    return next(ln for ln in f.live if isinstance(ln, str) and ln.startswith(start))


def test_the_live_two_link_fk_shows_ikcore_fk_while_the_target_is_dragged(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    app.state.ui.show_formulas = True
    app.state.formulas = ("two_link_fk", "jacobian_2link")
    host.frame([], 1 / 60, app.build)
    start = app.state.target_position(0)
    end = np.array([-0.9, 0.0, 1.2])  # across to the other side of the shoulder
    x0, y0 = _screen(app, start)
    x1, y1 = _screen(app, end)
    host.frame([MouseMove(x0, y0)], 1 / 60, app.build)
    host.frame([MouseButton(0, True)], 1 / 60, app.build)
    seen = []
    m = app.state.model
    for t in np.linspace(0, 1, 10)[1:]:
        host.frame([MouseMove(x0 + t * (x1 - x0), y0 + t * (y1 - y0))], 1 / 60, app.build)
        assert app.state.drag is not None, "the drag must go on (the panel must not take the mouse)"
        fk = site_positions(m, forward_kinematics(m, app.state.q))[0]
        f = next(f for f in app.formulas_shown if f.id == "two_link_fk")
        assert f.applies
        # the numbers on screen are this frame's pose, to the displayed digits
        assert _last_number(_line(f, "p_x ="), " m") == pytest.approx(round(fk[0], 3), abs=1e-9)
        assert _last_number(_line(f, "p_z ="), " m") == pytest.approx(round(fk[2], 3), abs=1e-9)
        th = _line(f, "θ₁ =")
        assert parse_num(re.search(r"θ₁ = ([−\d.]+)", th).group(1)) == pytest.approx(round(app.state.q[0], 3))
        assert parse_num(re.search(r"θ₂ = ([−\d.]+)", th).group(1)) == pytest.approx(round(app.state.q[1], 3))
        # the displayed terms add up to the displayed FK (within their rounding)
        for row in ("p_x =", "p_z ="):
            terms = _line(f, row).split(" = ")[2].replace("− ", "-").replace("−", "-").replace("+ ", "")
            total = sum(float(t) for t in terms.split())
            assert total == pytest.approx(_last_number(_line(f, row), " m"), abs=2e-3)
        # the closed form, term by term, is ikcore's FK (θᵢ = qᵢ for this preset)
        np.testing.assert_allclose(f.values["closed_form"], fk[[0, 2]], atol=1e-12)
        Jf = next(f for f in app.formulas_shown if f.id == "jacobian_2link")
        np.testing.assert_allclose(Jf.values["closed_form"], Jf.values["J"], atol=1e-12)
        seen.append(app.state.q.copy())
    host.frame([MouseButton(0, False)], 1 / 60, app.build)
    assert len({tuple(np.round(q, 4)) for q in seen}) >= 6, "the arm moved during the drag"
    np.testing.assert_allclose(app.end_effector(), end, atol=1e-6)


def _states() -> list:
    return [load_preset(name) for name, _ in preset_menu()]


def test_every_formula_renders_for_every_preset_or_says_it_does_not_apply() -> None:
    applies: dict[str, int] = dict.fromkeys(F.FORMULA_IDS, 0)
    for st in _states():
        st.q = st.model.rest + 0.1  # off the rest pose: nothing accidentally zero
        for f in F.formulas(F.FORMULA_IDS, st):
            assert f.static, f.id
            if f.applies:
                applies[f.id] += 1
                assert f.live and all(isinstance(x, str | Matrix) for x in f.live), f.id
                assert "NaN" not in f.text(), (f.id, st.scene_name)
            else:
                assert f.note.startswith("does not apply here: "), (f.id, st.scene_name, f.note)
                assert "\n" not in f.note
    # every formula applies to some shipped preset, except the timeline's (no preset has one)
    assert [k for k, v in applies.items() if v == 0] == ["smoothness"]


def test_formulas_that_do_not_fit_say_so() -> None:
    panda = load_preset("panda")
    assert not F.formula("two_link_fk", panda).applies
    assert "2-link" in F.formula("two_link_fk", panda).note
    assert not F.formula("ball_rodrigues", panda).applies
    assert not F.formula("prism_column", load_preset("two_link")).applies
    assert F.formula("prism_column", load_preset("telescoping")).applies
    with pytest.raises(UnknownNameError, match="two_link_fk"):
        F.formula("no_such_formula", panda)


def test_the_formula_numbers_are_ikcores() -> None:
    st = load_preset("three_link_planar")
    st.q = np.array([0.3, -0.5, 0.8])
    m = st.model
    kin = forward_kinematics(m, st.q)
    J = site_jacobian(m, kin, 0)[[0, 2]]
    p = site_positions(m, kin)[0]
    fs = {f.id: f for f in F.formulas(F.FORMULA_IDS, st)}
    np.testing.assert_allclose(fs["jacobian"].values["J"], J)
    np.testing.assert_allclose(fs["error"].values["e"], st.target_position(0) - p)
    np.testing.assert_allclose(fs["svd_pinv"].values["sigma"], np.linalg.svd(J, compute_uv=False))
    np.testing.assert_allclose(
        fs["svd_pinv"].values["dtheta"], np.linalg.pinv(J) @ (st.target_position(0) - p)[[0, 2]]
    )
    np.testing.assert_allclose(fs["finite_differences"].values["J_fd"], fd_site_jacobian(m, st.q, 0)[[0, 2]])
    assert fs["finite_differences"].values["difference"] < 1e-6
    # DLS: Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e
    lam = fs["dls"].values["lambda"]
    e = (st.target_position(0) - p)[[0, 2]]
    np.testing.assert_allclose(
        fs["dls"].values["dtheta"], J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(2), e)
    )
    # CCD's angle turns the end effector about the last pin onto the goal's direction
    phi = fs["ccd"].values["phi"]
    q2 = st.q.copy()
    q2[2] += phi
    o = kin.T_world_frame[2, :3, 3]
    p2 = site_positions(m, forward_kinematics(m, q2))[0]
    g = st.target_position(0)
    u, v = (p2 - o)[[0, 2]], (g - o)[[0, 2]]
    assert abs(u[0] * v[1] - u[1] * v[0]) < 1e-9 * np.linalg.norm(u) * np.linalg.norm(v) and u @ v > 0


def test_the_two_link_ik_formula_lists_both_branches_that_reach_the_target() -> None:
    st = load_preset("two_link")
    m = st.model
    f = F.formula("two_link_ik", st)
    assert set(f.values["branches"]) == {"elbow_up", "elbow_down"}
    for name, (t1, t2) in f.values["branches"].items():
        p = site_positions(m, forward_kinematics(m, np.array([t1, t2])))[0]
        np.testing.assert_allclose(p, st.target_position(0), atol=1e-9)
        elbow = forward_kinematics(m, np.array([t1, t2])).T_world_frame[1, :3, 3]
        g = st.target_position(0)
        above = elbow[2] - elbow[0] * g[2] / g[0] > 0  # the line shoulder (origin) → target
        assert above == (name == "elbow_up")
    far = load_preset("two_link")
    far.goals = (far.goals[0].with_target([3.0, 0.0, 0.0]),)
    assert "out of reach" in F.formula("two_link_ik", far).text()


def test_the_formula_panel_follows_the_view_menu_toggle(host: HeadlessHost) -> None:
    app = Playground(load_preset("panda"))
    host.frame([], 1 / 60, app.build)
    assert app.formulas_shown == []
    app.dispatch(A.Toggle("show_formulas"))
    host.run(app.build, frames=2)
    assert [f.id for f in app.formulas_shown] == list(F.usual_formulas(app.state))
    app.state.formulas = ("newton", "two_link_fk")
    host.frame([], 1 / 60, app.build)
    assert [f.id for f in app.formulas_shown] == ["newton", "two_link_fk"]
    assert app.state.error == ""


def test_the_maths_glyphs_are_in_the_ui_font(host: HeadlessHost) -> None:
    from imgui_bundle import imgui

    text = "".join(f.text() for f in F.formulas(F.FORMULA_IDS, load_preset("humanoid")))
    text += "".join(f.text() for f in F.formulas(F.FORMULA_IDS, load_preset("two_link")))
    # the solver panel's descriptions and parameter help are shown as written (app.ui.common.ui_text)
    import dataclasses

    from app.base import solving

    for name in solving.solver_names():
        info = solving.solver_info(name)
        text += info.description
        text += "".join((f.metadata or {}).get("help", "") for f in dataclasses.fields(info.params_type))
    with host.runner.current():
        font = imgui.get_io().fonts.fonts[0]
        missing = sorted({c for c in text if ord(c) > 127 and not font.is_glyph_in_font(ord(c))})
    assert missing == []


# -- the overlays --------------------------------------------------------------------------------------------
def _lecture_state(name: str, q: list[float] | None = None):
    st = load_preset(name)
    if q is not None:
        st.q = np.array(q, dtype=float)
    st.ui.show_angles = st.ui.show_error = st.ui.show_jacobian_columns = True
    return st


@pytest.mark.parametrize(("name", "q"), [("two_link", [0.5, -2.0]), ("three_link_planar", [-0.4, 1.1, 2.9])])
def test_angle_arcs_span_the_joint_angles_from_the_zero_direction(name: str, q: list[float]) -> None:
    st = _lecture_state(name, q)
    ov = lecture_overlay(st)
    assert [a.symbol for a in ov.arcs] == [f"θ{sub(i + 1)}" for i in range(len(q))]
    for arc, theta in zip(ov.arcs, q, strict=True):
        assert arc.angle == pytest.approx(theta)
        v0, v1 = arc.points[0] - arc.centre, arc.points[-1] - arc.centre
        swept = math.atan2(float(arc.axis @ np.cross(v0, v1)), float(v0 @ v1))
        assert swept == pytest.approx(theta, abs=1e-9)
    # the lecture's zero directions: θ₁ from +z (the arm's zero pose points up), θ₂ from link 1
    np.testing.assert_allclose(ov.arcs[0].ref, [0, 0, 1], atol=1e-12)
    link1 = ov.arcs[1].centre - ov.arcs[0].centre
    np.testing.assert_allclose(ov.arcs[1].ref, link1 / np.linalg.norm(link1), atol=1e-12)
    lengths = dict(ov.lengths)
    np.testing.assert_allclose(lengths["l₁"], 1.0)
    assert any(t.startswith("θ₁ = ") for t, _, _ in ov.labels)


def test_the_error_arrow_is_goal_minus_fk_and_the_columns_are_jacobian_columns() -> None:
    st = _lecture_state("panda")
    st.q = st.model.rest + 0.2
    m = st.model
    kin = forward_kinematics(m, st.q)
    p = site_positions(m, kin)[0]
    ov = lecture_overlay(st)
    tip, goal = ov.error
    np.testing.assert_allclose(tip, p)
    np.testing.assert_allclose(goal - tip, st.target_position(0) - p)
    J = site_jacobian(m, kin, 0)[:3]
    movers = [k for k in range(m.nq) if np.linalg.norm(J[:, k]) > 1e-12]  # θ₇ turns about the flange
    assert [c.symbol for c in ov.columns] == [f"θ{sub(k + 1)}" for k in movers] and len(movers) == 6
    lengths = [np.linalg.norm(c.scale * c.vector) for c in ov.columns]
    for k, c in zip(movers, ov.columns, strict=True):
        np.testing.assert_allclose(c.vector, J[:, k])
        np.testing.assert_allclose(c.base, p)
    assert max(lengths) == pytest.approx(COLUMN_LENGTH * model_scale(m))
    # the arrows are drawn: a line from p to p + scale·J[:, k] for every column
    dl = build_draw_list(st)
    seg = dl.line_segments.astype(float)
    for c in ov.columns:
        hit = np.all(np.abs(seg[:, 0] - p) < 1e-5, axis=1) & np.all(
            np.abs(seg[:, 1] - (p + c.scale * c.vector)) < 1e-5, axis=1
        )
        assert hit.any(), c.symbol
    st.ui.show_angles = st.ui.show_error = st.ui.show_jacobian_columns = False
    assert lecture_overlay(st) is None
    assert len(build_draw_list(st).line_segments) < len(seg)


def test_the_overlay_labels_are_written_at_their_points(host: HeadlessHost) -> None:
    app = Playground(_lecture_state("two_link"))
    app.state.q = np.array([0.6, 0.7])  # (the playground solved on opening: pose it after)
    host.run(app.build, frames=2)
    texts = [t for t, _, _ in app.lecture_labels]
    assert any(t.startswith("θ₁ = 0.60") for t in texts)
    assert any(t.startswith("l₂ = 1.00 m") for t in texts)
    assert any(t.startswith("∂p/∂θ₂") for t in texts)
    assert "g" in texts and "p" in texts


def test_a_met_goal_gets_one_quiet_error_label() -> None:
    st = _lecture_state("two_link")
    from app.base import solving

    solving.solve_now(st)  # the analytic solve meets the target exactly
    ov = lecture_overlay(st)
    p, g = ov.error
    assert np.linalg.norm(g - p) < 1e-9
    assert [t for t, _, _ in ov.labels if t.startswith("e ")] == ["e = 0 (the goal is met)"]
    assert "g" not in [t for t, _, _ in ov.labels]


def test_the_overlay_labels_never_overlap_and_the_scale_note_sits_in_the_corner(host: HeadlessHost) -> None:
    from imgui_bundle import imgui

    for name, q in (("two_link", [0.5, 0.3]), ("three_link_planar", [0.4, 0.6, 0.5]), ("panda", None)):
        app = Playground(_lecture_state(name))
        if q is not None:
            app.state.q = np.array(q)
        host.run(app.build, frames=2)
        with host.runner.current():
            boxes = []
            for text, x, y in app.lecture_labels:
                size = imgui.calc_text_size(text)
                boxes.append((x, y, x + size.x, y + size.y))
        assert len(boxes) >= 6
        for i, a in enumerate(boxes):
            for b in boxes[:i]:
                assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (name, a, b)
        note = next((t, x, y) for t, x, y in app.lecture_labels if t.startswith("arrows at the tip"))
        vx, vy, vw, vh = app.view_rect(W, H)
        assert note[1] > vx + 0.5 * vw and note[2] > vy + 0.8 * vh  # the view's bottom-right corner


def test_a_long_arms_pseudo_inverse_is_shown_transposed_with_joint_columns() -> None:
    st = load_preset("chain10")
    st.q = st.model.rest + 0.1
    f = F.formula("svd_pinv", st)
    m = next(x for x in f.live if isinstance(x, Matrix))
    assert m.name == "(J⁺)ᵀ =" and m.col_labels[:2] == ("θ₁", "θ₂") and len(m.cells) == 2  # x, z rows
    np.testing.assert_allclose([parse_num(c) for c in m.cells[0]], np.round(f.values["pinv"].T[0, :8], 3))


@pytest.mark.parametrize("fit", ["spline", "track"])
def test_the_smoothness_formula_reads_the_open_timeline(fit: str) -> None:
    from app.loop import update

    st = load_preset("two_link")
    assert not F.formula("smoothness", st).applies
    path = ((1.4, 0.0, 0.9), (1.0, 0.0, 1.5), (0.3, 0.0, 1.7), (-0.5, 0.0, 1.5))
    update.apply(st, [A.SetTimeline(path, 3.0, 0, fit)])
    tl = st.timeline
    assert tl is not None
    f = F.formula("smoothness", st)
    assert f.applies, f.note
    assert f.values["sum_sq"] == pytest.approx(float(np.sum(np.asarray(tl.errors) ** 2)))
    assert f.values["met"] == int(np.count_nonzero(tl.met))
    poses = np.asarray(tl.poses)
    assert f.values["max_step"] == pytest.approx(float(np.abs(np.diff(poses, axis=0)).max()))
    first = f.live[0]
    if fit == "spline":
        assert first.startswith(f"{np.asarray(tl.control).shape[0]} control points × 2 DOF")
    else:
        assert "solved on its own" in first
