"""The docked panels' backgrounds drawn opaque, pre-blended over the 3D view's clear colour
(app/ui/common.py ``docked_background``; issues 17/18: the panels' fill on llvmpipe): the same
picture as the translucent backgrounds, within one 8-bit step at anti-aliased corners."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.ui import bars, common

W, H = 960, 540


def _frame(present: bool) -> tuple[np.ndarray, dict[str, int]]:
    with HeadlessHost(W, H, msaa=0) as host:
        app = Playground(open_scene("panda"))
        app.state.ui.show_jacobian_panel = True  # the analysis window, docked too
        app.state.ui.present = present
        host.run(app.build, 4)
        return host.read_pixels(4), dict(host.runner.imgui_renderer.last_counts)


@pytest.mark.parametrize("present", [False, True])
def test_opaque_docked_backgrounds_leave_the_same_pixels(
    monkeypatch: pytest.MonkeyPatch, present: bool
) -> None:
    opaque, opaque_counts = _frame(present)
    plain = contextlib.nullcontext  # the style's own (translucent) window background
    monkeypatch.setattr(common, "docked_background", lambda behind: plain())
    monkeypatch.setattr(bars, "docked_background", lambda behind: plain())
    translucent, translucent_counts = _frame(present)
    diff = np.abs(opaque.astype(int) - translucent.astype(int)).max(axis=2)
    assert diff.max() <= 1  # rounding at the windows' anti-aliased corners
    assert (diff > 0).mean() < 1e-3
    if present:  # the projector theme's windows are opaque already: nothing changes
        assert opaque_counts == translucent_counts
    else:  # Model, Solver, Analysis and the status bar are drawn without blending now
        assert opaque_counts["opaque_draws"] >= translucent_counts["opaque_draws"] + 4


def test_opaque_over_is_the_blend_of_the_stored_bytes() -> None:
    # 33/255 at alpha 240/255 over 30/255: 33·240/255 + 30·15/255 = 32.82 -> 33
    assert common.opaque_over((0.13, 0.135, 0.15, 0.94), (0.118, 0.125, 0.141)) == (
        33 / 255,
        34 / 255,
        38 / 255,
        1.0,
    )
    assert common.opaque_over((1.0, 0.0, 0.0, 0.5), (0.0, 0.0, 1.0)) == (128 / 255, 0.0, 127 / 255, 1.0)
    assert common.opaque_over((0.2, 0.4, 0.6, 1.0), (0.9, 0.9, 0.9)) == (51 / 255, 102 / 255, 153 / 255, 1.0)
