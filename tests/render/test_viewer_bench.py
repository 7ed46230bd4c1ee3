"""``ikplay bench viewer`` measures what it says: frames of a drag in progress, one solve each."""

import pytest

from app.benchmarks import bench_scene


@pytest.mark.parametrize("scene", ["two_link", "panda", "humanoid"])
def test_the_viewer_bench_drags_and_solves_every_frame(scene: str) -> None:
    # the bench grabs the target (it raises if the press missed) and every move re-solves,
    # so its frame times include the solve a user's drag pays for
    r = bench_scene(scene, frames=8, msaa=0)  # 1280 × 720: the targets are clear of the panels
    assert r["frames"] == 8
    assert r["solves"] == 8
    assert r["solve_ms_median"] > 0.0


@pytest.mark.parametrize("mode", ["present", "race"])
def test_the_presentation_and_race_rows_drag_too(mode: str) -> None:
    r = bench_scene("two_link", frames=6, msaa=0, mode=mode)
    assert r["scene"] == f"two_link ({mode})"
    assert r["frames"] == 6 and r["solves"] == 6
