"""The soak script runs (a few frames only; the real soak is `python -m app.cli.soak`, not a test)."""

from __future__ import annotations

import math

import pytest

from app.cli import soak


def test_a_short_soak_reports_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    res = soak.soak(90, (200, 120), seed=1, report_every=30, warmup=30, probe_every=30)
    out = capsys.readouterr().out
    assert out.count("at the reference state after malloc_trim") == 3  # warm-up, 60, 90
    assert res["frames"] == 90 and res["warmup_frames"] == 30 and res["size"] == "200x120"
    assert res["probe_frames"] >= 3 * soak.SETTLE_FRAMES
    assert res["gl_errors"] == 0 and res["nan_frames"] == 0
    for key in ("growth_mb", "growth_raw_mb", "rss_ref_after_warmup_mb", "rss_end_raw_mb"):
        assert math.isfinite(res[key]) and res["rss_ref_end_mb"] > 50, key
    assert res["gl_objects_created_after_warmup"] == dict.fromkeys(
        ("buffers", "textures", "renderbuffers", "framebuffers", "vertex arrays"), 0
    )  # persistent renderers: nothing is created per frame or per scene


def test_the_allocator_helpers_work_on_glibc() -> None:
    assert soak.malloc_trim() is True
    heap = soak.heap_in_use_mb()
    assert heap is not None and 1 < heap < soak._rss_mb()
    anon, file = soak._smaps_mb()
    assert anon is not None and file is not None and anon > 0 and file > 0
