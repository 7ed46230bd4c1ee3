"""The first start's "preparing solvers (once)" screen: shown while the kernels compile in a
thread (frames keep coming), skipped when the cache is warm, left when the window closes."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import ikcore.compiled
from app.base.palette import DARK
from app.cli.run import prepare_solvers
from app.hosts.headless import HeadlessHost
from app.loop.warmup import Warmup
from app.ui.preparing import preparing_lines

W, H = 640, 400


class _Host:
    """The two calls of the window host that :func:`prepare_solvers` uses, over a headless one."""

    def __init__(self, host: HeadlessHost, close_after: int | None = None) -> None:
        self.host, self.frames, self.close_after = host, 0, close_after
        self.shots: list[np.ndarray] = []
        """the pixels of the 4th frame (read here: a GL context belongs to its thread)."""

    def should_close(self) -> bool:
        return self.close_after is not None and self.frames >= self.close_after

    def step(self, build) -> None:
        self.host.frame([], 1 / 60, build)
        self.frames += 1
        if self.frames == 4:
            self.shots.append(self.host.read_pixels())


def _slow_warm(release: threading.Event):
    """A stand-in for :func:`ikcore.compiled.warm`: three 'kernels', the last one waits for
    ``release`` (so the test decides when the compile ends)."""

    def warm(progress=None):
        for i, name in enumerate(("lm_one", "lm_batch", "lm_trace")):
            if progress is not None:
                progress(i, 3, name)
            if i == 2:
                release.wait(10.0)
            else:
                time.sleep(0.05)
        if progress is not None:
            progress(3, 3, "")

    return warm


def test_the_screen_shows_while_the_kernels_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    release = threading.Event()
    monkeypatch.setattr(ikcore.compiled, "cache_is_warm", lambda: False)
    monkeypatch.setattr(ikcore.compiled, "warm", _slow_warm(release))
    with HeadlessHost(W, H, msaa=0) as hh:
        host = _Host(hh)

        def release_later() -> None:  # let a few frames draw, then end the compile
            while host.frames < 5:
                time.sleep(0.01)
            release.set()

        t = threading.Thread(target=release_later)
        t.start()
        assert prepare_solvers(host) is True
        t.join()
    assert host.frames >= 4, "the window kept drawing frames while the kernels compiled"
    img = host.shots[0].astype(int)
    bg = np.round(np.array(DARK.background) * 255).astype(int)
    centre = img[H // 2 - 40 : H // 2 + 40, W // 2 - 150 : W // 2 + 150]
    corner = img[:20, :20]
    assert np.abs(corner - bg).max() <= 2, "the background is the playground's"
    assert (np.abs(centre - bg).max(axis=-1) > 40).mean() > 0.05, "the dialog is drawn in the centre"


def test_a_warm_cache_loads_the_kernels_at_once_without_the_screen(monkeypatch: pytest.MonkeyPatch) -> None:
    """No dialog frame, and the kernels are loaded (from the cache: no progress callback, no
    compile thread) before the first solve, whose time the status bar shows — it showed
    "solve 799 ms" for a 4-iteration solve when the load happened inside it."""
    monkeypatch.setattr(ikcore.compiled, "cache_is_warm", lambda: True)
    monkeypatch.setitem(ikcore.compiled._STATE, "mod", None)  # not loaded in this process yet
    loads: list[object] = []

    def load(progress=None, **_kw):  # (kernels() passes lazy=False)
        loads.append(progress)
        return object()

    monkeypatch.setattr(ikcore.compiled, "warm", load)
    with HeadlessHost(W, H, msaa=0) as hh:
        host = _Host(hh)
        assert prepare_solvers(host) is True
    assert host.frames == 0
    assert loads == [None]


def test_closing_the_window_while_compiling_leaves(monkeypatch: pytest.MonkeyPatch) -> None:
    release = threading.Event()
    monkeypatch.setattr(ikcore.compiled, "cache_is_warm", lambda: False)
    monkeypatch.setattr(ikcore.compiled, "warm", _slow_warm(release))
    try:
        with HeadlessHost(W, H, msaa=0) as hh:
            host = _Host(hh, close_after=3)
            assert prepare_solvers(host) is False
        assert host.frames == 3
    finally:
        release.set()


def test_the_lines_say_which_kernel_and_a_failure() -> None:
    w = Warmup()
    w.started = time.perf_counter()
    assert "starting the compiler" in preparing_lines(w)[-1]
    w.done, w.total, w.name = 1, 3, "lm_batch"
    assert preparing_lines(w)[-1].startswith("kernel 2 of 3: lm_batch")
    w.error = "TypingError: no"
    assert preparing_lines(w)[-1] == "compiling failed: TypingError: no"
