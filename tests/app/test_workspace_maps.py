"""Issue 13 item 12: a map calls a cell unreachable only when it is (reach ball, or IK from
several seeds); what nobody settled is "not sampled", drawn differently. Checked against an
independent solve (ikcore.solvers' LM from many seeds), on the maps the plot and the viewer show."""

from __future__ import annotations

import numpy as np
import pytest

from app.cli.plot import _COLORMAP_KEYS, cell_values, workspace_slices
from app.features.scenes import load_preset
from app.view import overlays
from ikcore import analysis as an
from ikcore import solvers
from ikcore.kinematics import reach_sphere
from ikcore.problem import Problem, position_goal


def _reaches(model, site: str, p: np.ndarray, tol: float, seeds: int = 24) -> bool:  # type: ignore[no-untyped-def]
    """Independent check: LM with restarts from ``seeds`` random starts gets within ``tol``."""
    pr = Problem(model, (position_goal(site, p),), tol_position=tol, max_iterations=200)
    rng = np.random.default_rng(7)
    for q0 in [model.rest, *model.random_q(rng, seeds)]:
        if solvers.solve(pr, q0, "lm").status.ok:
            return True
    return False


@pytest.fixture(scope="module")
def panda_side():  # type: ignore[no-untyped-def]
    state = load_preset("panda_dh")
    return state, workspace_slices(state)[0].map


def test_the_panda_plot_fills_the_cells_sampling_left_empty(panda_side) -> None:  # type: ignore[no-untyped-def]
    state, m = panda_side
    cs = m.cell_state
    assert cs is not None
    reached = np.argwhere((m.counts == 0) & (cs == an.CELL_IK_REACHED))
    # before: every one of these was a dark "unreachable" cell in `ikplay plot workspace panda`
    assert len(reached) > 100
    values = cell_values(m)
    assert np.all(values[reached[:, 0], reached[:, 1]] > 1.5 / (_COLORMAP_KEYS - 1))  # drawn reachable
    site = state.goals[0].site
    rng = np.random.default_rng(0)
    U, V = np.meshgrid(m.u_centres, m.v_centres)
    for i, j in reached[rng.choice(len(reached), 6, replace=False)]:
        p = m.to_world(np.array([U[i, j], V[i, j]]))
        assert _reaches(state.model, site, p, 0.5 * m.cell_size), (i, j)


def test_a_cell_drawn_unreachable_is_outside_the_ball_or_out_of_reach_of_an_independent_solve(
    panda_side,  # type: ignore[no-untyped-def]
) -> None:
    state, m = panda_side
    site = state.goals[0].site
    values = cell_values(m)
    dark = np.argwhere(values == 0.0)
    assert len(dark) and np.all(m.cell_state[dark[:, 0], dark[:, 1]] == an.CELL_UNREACHABLE)
    c, R = reach_sphere(state.model, site)
    U, V = np.meshgrid(m.u_centres, m.v_centres)
    P = m.to_world(np.stack([U, V], axis=-1))[dark[:, 0], dark[:, 1]]
    inside = dark[np.linalg.norm(P - c, axis=1) < R - m.cell_size]  # settled by IK, not by the ball
    assert len(inside) > 0
    rng = np.random.default_rng(1)
    for i, j in inside[rng.choice(len(inside), 6, replace=False)]:
        p = m.to_world(np.array([U[i, j], V[i, j]]))
        assert not _reaches(state.model, site, p, 0.25 * m.cell_size, seeds=12), (i, j)


def test_cells_nobody_settled_are_not_sampled_not_unreachable() -> None:
    state = load_preset("panda_dh")
    raw = an.reachability_map_2d(state.model, "flange", n_samples=20_000, plane_normal=(0.0, 1.0, 0.0))
    cut = an.verify_empty_cells(state.model, "flange", raw, time_budget=1e-9)  # no time at all
    empty_inside = (raw.counts == 0) & (cut.cell_state != an.CELL_UNREACHABLE)
    assert empty_inside.any()
    assert np.all(cut.cell_state[empty_inside] == an.CELL_NOT_SAMPLED)
    values = cell_values(cut)
    np.testing.assert_allclose(values[empty_inside & ~cut.reachable], 1.0 / (_COLORMAP_KEYS - 1))  # grey
    assert not np.any(values[cut.not_sampled & ~cut.reachable] == 0.0)


def test_the_viewer_draws_the_whole_reach_of_a_ten_link_chain() -> None:
    # before: the sampled region stopped near 7.5 m (stretched poses are rarely sampled) and the
    # band out to 10 m read as unreachable
    state = load_preset("chain10")
    ov = overlays.workspace_overlay(state)
    region = ov.tri_rgba[:, 3] == np.float32(overlays.REGION_RGBA[3])
    r = np.hypot(ov.tri_vertices[region, 0], ov.tri_vertices[region, 2])
    _, R = reach_sphere(state.model, "tip")
    assert r.max() > 0.97 * R
    p = np.array([0.0, 0.0, -0.9 * R])  # straight down, 9 m: reachable (the chain hangs)
    assert _reaches(state.model, "tip", p, 0.05)


def test_a_viewer_slice_fills_its_holes_by_ik() -> None:
    state = load_preset("panda_dh")
    raw = an.reachability_map_2d(
        state.model, "flange", n_samples=30_000, plane_normal=(0.0, 1.0, 0.0), fill=0
    )
    holes = an.enclosed_cells(raw.counts == 0)
    assert holes.sum() > 10  # sparse sampling leaves specks inside the region
    v = an.verify_empty_cells(state.model, "flange", raw, holes_only=True)
    assert np.all(v.cell_state[holes] != an.CELL_NOT_SAMPLED)
    assert (v.cell_state[holes] == an.CELL_IK_REACHED).sum() > 0.5 * holes.sum()
    rest = v.cell_state[(raw.counts == 0) & ~holes]  # not checked by IK: unknown, or outside the ball
    assert np.all((rest == an.CELL_NOT_SAMPLED) | (rest == an.CELL_UNREACHABLE))
    assert np.any(rest == an.CELL_NOT_SAMPLED)
