"""The 3D view's per-model preparation of a robot's meshes is made once and gives what a fresh one gives."""

import dataclasses

import numpy as np

import app.view.scene_view as view
from app.features.scenes import load_preset


def _fields(dl):  # type: ignore[no-untyped-def]
    return {f.name: getattr(dl, f.name) for f in dataclasses.fields(dl)}


def test_the_meshes_are_prepared_once_per_model_and_draw_as_a_fresh_preparation() -> None:
    state = load_preset("panda")
    ghosts = [state.model.clip_to_limits(state.q + d) for d in (0.2, -0.25)]
    view._PLACED.clear()
    first = view.build_draw_list(state, ghosts=ghosts)
    lv = view.robot_meshes(state)
    assert lv is not None
    prepared = view._placed(state.model, lv)
    assert len(view._PLACED) == 2  # the arm's meshes and the ghosts' simplified ones
    state.q = state.model.clip_to_limits(state.q + 0.1)  # the next frame: another pose
    moved = view.build_draw_list(state, ghosts=ghosts)
    assert view._placed(state.model, lv) is prepared and len(view._PLACED) == 2
    view._PLACED.clear()
    fresh = view.build_draw_list(state, ghosts=ghosts)
    for name, value in _fields(fresh).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, getattr(moved, name)), name
    assert fresh.meshes == moved.meshes
    assert not np.array_equal(first.mesh_transform, moved.mesh_transform)  # it did move
    # another model with the same visuals (an edited copy) gets its own preparation
    other = dataclasses.replace(state.model)
    assert view._placed(other, lv) is not view._placed(state.model, lv)
