"""Every file ikplay writes or reads on request is announced with its full path in the status
bar, and a recording shows a red REC mark there (issue 15). F12 screenshots go to the pictures
folder, not wherever ikplay was started."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from app.base import actions as A
from app.cli.render import render_state
from app.cli.run import screenshot_path
from app.features.scenes import load_preset
from app.loop import update


def test_a_bare_screenshot_name_goes_to_the_pictures_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_PICTURES_DIR", str(tmp_path / "pics"))
    monkeypatch.chdir(tmp_path)
    p = screenshot_path("ikplay-two_link-000001.png")
    assert p == tmp_path / "pics" / "ikplay" / "ikplay-two_link-000001.png"
    monkeypatch.delenv("XDG_PICTURES_DIR")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert screenshot_path("a.png") == tmp_path / "home" / "Pictures" / "ikplay" / "a.png"
    # a path with a folder is kept, made absolute
    assert screenshot_path("out/a.png") == tmp_path / "out" / "a.png"
    assert screenshot_path(tmp_path / "b.png") == tmp_path / "b.png"


def test_save_and_open_name_the_full_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    state = load_preset("two_link")
    update.apply(state, [A.SaveScene("mine.json")])
    assert state.message == f"saved {tmp_path / 'mine.json'}"
    update.apply(state, [A.OpenSceneFile("mine.json")])
    assert state.message == f"opened {tmp_path / 'mine.json'}"
    assert os.path.isabs(state.message.split(" ", 1)[1])


def test_recording_shows_a_red_rec_mark_in_the_status_bar() -> None:
    def status_bar(recording: str | None) -> np.ndarray:
        state = load_preset("two_link")
        state.recording = recording
        return render_state(state, (960, 540), frames=2)[-26:, :60].astype(int)

    off, on = status_bar(None), status_bar("/tmp/drag.session")
    red = lambda px: (px[..., 0] > 180) & (px[..., 1] < 110) & (px[..., 2] < 110)  # noqa: E731
    assert red(on).sum() >= 20 and red(off).sum() == 0
