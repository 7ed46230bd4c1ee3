"""``ikplay bench viewer`` measures what it says: frames of a drag in progress, one solve each."""

import pytest

from app.cli.bench_viewer import bench_scene


@pytest.mark.parametrize("scene", ["two_link", "panda", "humanoid"])
def test_the_viewer_bench_drags_and_solves_every_frame(scene: str) -> None:
    # the bench grabs the target (it raises if the press missed) and every move re-solves,
    # so its frame times include the solve a user's drag pays for
    r = bench_scene(scene, frames=8, msaa=0)  # 1280 × 720: the targets are clear of the panels
    assert r["frames"] == 8
    assert r["solves"] == 8
    assert r["solve_ms_median"] > 0.0
    assert r["cpu_ms_median"] > 0.0  # the process's CPU time per frame, every thread's


def test_the_humanoid_row_drags_the_hand_far_and_the_feet_stay_planted() -> None:
    # issue 13: the hand is dragged far (a quarter of the bench's loop: 0.8 m across and 0.6 m up,
    # beyond reach), and the row reports the largest foot error over every frame's answer
    r = bench_scene("humanoid", frames=30, msaa=0)
    assert r["solves"] == 30
    assert r["drag_span_m"] > 0.8, r["drag_span_m"]
    assert isinstance(r["max_hard_error_m"], float)
    assert r["max_hard_error_m"] <= 1e-6, r["max_hard_error_m"]


@pytest.mark.parametrize("mode", ["present", "race"])
def test_the_presentation_and_race_rows_drag_too(mode: str) -> None:
    r = bench_scene("two_link", frames=6, msaa=0, mode=mode)
    assert r["scene"] == f"two_link ({mode})"
    assert r["frames"] == 6 and r["solves"] == 6


def test_the_panda_rows_draw_its_meshes_and_the_skeleton_row_none() -> None:
    # issue 17: the panda row is the meshed Panda (its 11 visual meshes, ghosts included), the
    # skeleton row the same drag with the capsules (K)
    meshed = bench_scene("panda", frames=4, msaa=0)
    skeleton = bench_scene("panda", frames=4, msaa=0, mode="skeleton")
    assert meshed["mesh_triangles"] >= 2364  # the shipped collision STLs: 2,364 triangles
    assert skeleton["mesh_triangles"] == 0 and skeleton["scene"] == "panda (skeleton)"
    assert meshed["solves"] == 4 and skeleton["solves"] == 4


def test_the_talos_row_drags_a_gripper_with_its_meshes_and_its_feet_held() -> None:
    # issue 17: a gallery humanoid with meshes (the robots extra is part of `make test`)
    from app.cli.bench_viewer import TALOS

    r = bench_scene(TALOS, frames=6, msaa=0)
    assert r["solves"] == 6
    assert r["mesh_triangles"] > 10_000
    assert r["max_hard_error_m"] <= 1e-6, r["max_hard_error_m"]


def test_the_rows_say_how_many_ghost_instances_the_last_frame_drew() -> None:
    # the live solution search is time-budgeted, so the ghosts a row draws vary with the load
    r = bench_scene("two_link", frames=4, msaa=0, mode="race")  # a race: a ghost per other solver
    assert r["ghost_instances"] > 0
