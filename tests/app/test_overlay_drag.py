"""Issue 18: while a target is dragged, a spatial arm's workspace section follows it without
settling its holes by IK in the frame (tens of ms each time); the holes are drawn "not sampled"
(never unreachable), and the section is settled once the drag stops. Sections are kept per 2°
of bearing, so dragging back and forth computes each once."""

from __future__ import annotations

import numpy as np

from app.base.state import DragState
from app.features.scenes import load_preset
from app.view import overlays


def _drag(state) -> DragState:  # type: ignore[no-untyped-def]
    p = np.asarray(state.target_position(0), dtype=float)
    return DragState(0, p, np.array([0.0, 1.0, 0.0]), np.zeros(3))


def _grey(ov: overlays.Overlay) -> int:
    return int(np.all(ov.tri_rgba == np.float32(overlays.NOT_SAMPLED_RGBA), axis=1).sum())


def test_a_dragged_section_leaves_its_holes_not_sampled_until_the_drag_stops(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    state = load_preset("panda_dh")
    state.ui.show_workspace = True
    settled: list[float] = []
    verify = overlays.an.verify_empty_cells

    def counting(*a, **kw):  # type: ignore[no-untyped-def]
        settled.append(kw.get("time_budget"))
        return verify(*a, **kw)

    # a sparse voxel map (20,000 samples) leaves holes inside the section for IK to settle
    sparse = overlays.an.reachability_voxels(state.model, state.goals[0].site, n_samples=20_000, rng=0)
    monkeypatch.setattr(overlays.an, "workspace", lambda *a, **kw: sparse)
    cache = overlays.OverlayCache(drag_verify_budget=0.0)
    monkeypatch.setattr(overlays.an, "verify_empty_cells", counting)
    state.drag = _drag(state)
    dragged = cache.workspace(state)  # the first frame shows the section at this bearing
    assert settled == [], "no IK in a dragged frame"
    assert _grey(dragged) > 0, "its holes are drawn not sampled (grey), not left dark"
    assert cache.workspace(state) is dragged, "the same bearing reuses the section"
    state.drag = None
    still = cache.workspace(state)
    assert settled == [overlays.HEADLESS_VERIFY_BUDGET_S], "settled once the drag stops"
    assert _grey(still) < _grey(dragged)
    assert cache.workspace(state) is still


def test_headless_caches_settle_every_section_even_while_dragging() -> None:
    # reproducible renders: without a drag budget the dragged section is settled like any other
    state = load_preset("panda_dh")
    state.ui.show_workspace = True
    cache = overlays.OverlayCache()
    state.drag = _drag(state)
    dragged = cache.workspace(state)
    state.drag = None
    assert cache.workspace(state) is dragged
