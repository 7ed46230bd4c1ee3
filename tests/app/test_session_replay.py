"""Recorded sessions: a scripted drag is recorded, replayed headless, and reproduces its frames.

Headless on EGL, never skipped. Small frames (480x300) and few frames keep it quick.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.base.events import MouseButton, MouseMove
from app.cli.replay import parse_frames, replay
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop.session import (
    SESSION_VERSION,
    Recorder,
    SessionError,
    SessionSceneError,
    SessionTruncatedError,
    SessionVersionError,
    load_session,
)
from app.playground import Playground

W, H = 480, 300
KEEP = (0, 5, 11)


def _drag_script(app: Playground) -> list[list]:
    """Frames of events: warm-up, move onto the target, press, drag in 6 steps, release."""
    start = app.state.target_position(0)
    end = np.array([1.0, 0.0, 0.6])
    px, _ = app.state.camera.project(np.stack([start, end]), W, H)
    (x0, y0), (x1, y1) = px[0], px[1]
    frames: list[list] = [[], [MouseMove(float(x0), float(y0))], [MouseButton(0, True)]]
    for t in np.linspace(0, 1, 7)[1:]:
        frames.append([MouseMove(float(x0 + t * (x1 - x0)), float(y0 + t * (y1 - y0)))])
    frames += [[MouseButton(0, False)], [], []]
    return frames


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Record the drag once: the session file, the frames seen while recording, the end q."""
    path = tmp_path_factory.mktemp("session") / "drag.session"
    state = load_preset("two_link")
    rec = Recorder(path, state, size=(W, H), seed=7)
    app = Playground(state)
    build = rec.wrap(app.build, app)
    seen = {}
    with HeadlessHost(W, H) as host:
        host.frame([], 1 / 60, build)  # frame 0 frames the camera: the drag is aimed after it
        seen[0] = host.read_pixels()
        for i, events in enumerate(_drag_script(app)[1:], start=1):
            host.frame(events, 1 / 60, build)
            if i in KEEP:
                seen[i] = host.read_pixels()
    rec.close()
    q0 = load_preset("two_link").q
    return {"path": path, "frames": seen, "q": app.state.q.copy(), "q0": q0, "n": rec.frames}


def test_the_session_file_is_small_versioned_json_lines(recorded: dict) -> None:
    lines = recorded["path"].read_text().splitlines()
    header, end = json.loads(lines[0]), json.loads(lines[-1])
    assert header["format"] == "ikplay-session" and header["version"] == SESSION_VERSION
    assert header["seed"] == 7 and header["size"] == [W, H] and header["solver"] == "two_link"
    assert header["scene"]["model"] == {"preset": "two_link_arm"}
    assert end["end"] is True and end["frames"] == recorded["n"] == len(lines) - 2
    assert recorded["path"].stat().st_size < 20_000
    frame2 = json.loads(lines[3])
    assert frame2["i"] == 2 and frame2["ev"] == [{"type": "mouse_button", "button": 0, "pressed": True}]


def test_the_drag_did_move_the_arm(recorded: dict) -> None:
    assert not np.allclose(recorded["q"], recorded["q0"], atol=1e-3)


def test_replay_reproduces_the_recorded_frames_and_end_state(recorded: dict) -> None:
    session = load_session(recorded["path"])
    result = replay(session, keep=KEEP)
    np.testing.assert_array_equal(result.end_q, recorded["q"])
    assert result.end_error == 0.0
    for i in KEEP:
        assert np.array_equal(result.images[i], recorded["frames"][i]), (
            f"frame {i} differs from the recording"
        )
    assert len(result.log) == recorded["n"]
    assert result.log[-1]["status"] == "converged"


def test_replaying_twice_gives_identical_png_bytes(recorded: dict, tmp_path: Path) -> None:
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "app.cli",
                "replay",
                str(recorded["path"]),
                "--out",
                str(out),
                "--frames",
                "0,5,last",
                "--log",
                str(out / "log.csv"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        assert "end state matches the recording" in r.stdout
        outs.append(out)
    names = sorted(p.name for p in outs[0].glob("*.png"))
    assert names == ["frame_00000.png", "frame_00005.png", f"frame_{recorded['n'] - 1:05d}.png"]
    for name in names:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    log = (outs[0] / "log.csv").read_text().splitlines()
    assert log[0].startswith("frame,time,solver,status,iterations,position_error,orientation_error,q0,q1")
    assert len(log) == recorded["n"] + 1


def test_replay_writes_a_gif_and_a_json_log(recorded: dict, tmp_path: Path) -> None:
    gif, log = tmp_path / "drag.gif", tmp_path / "log.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "replay",
            str(recorded["path"]),
            "--frames",
            "none",
            "--gif",
            str(gif),
            "--gif-every",
            "2",
            "--gif-scale",
            "0.5",
            "--log",
            str(log),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.size == (W // 2, H // 2)
        # every 2nd of 12 frames; Pillow merges identical consecutive frames (the still start and end)
        assert 3 <= im.n_frames <= (recorded["n"] + 1) // 2
        total_ms = 0
        for k in range(im.n_frames):
            im.seek(k)
            total_ms += im.info["duration"]
        assert abs(total_ms - recorded["n"] * 1000 / 60) <= recorded["n"]  # ms rounding per frame
    rows = json.loads(log.read_text())
    assert len(rows) == recorded["n"] and {"q0", "q1", "status", "position_error"} <= set(rows[-1])
    np.testing.assert_allclose([rows[-1]["q0"], rows[-1]["q1"]], recorded["q"])


# -------------------------------------------------------------------------------- bad sessions


def _run_replay(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", "replay", str(path), "--frames", "none"],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_a_truncated_session_is_a_clear_error(recorded: dict, tmp_path: Path) -> None:
    text = recorded["path"].read_text()
    cut = tmp_path / "cut.session"
    cut.write_text(text[: len(text) // 2])  # ends mid-line
    with pytest.raises(SessionTruncatedError, match="cut off"):
        load_session(cut)
    no_end = tmp_path / "no_end.session"
    no_end.write_text("".join(text.splitlines(keepends=True)[:-1]))
    with pytest.raises(SessionTruncatedError, match="no end line"):
        load_session(no_end)
    partial = load_session(no_end, allow_truncated=True)
    assert len(partial.frames) == recorded["n"] and partial.end is None
    lines = text.splitlines(keepends=True)
    mid_frame = tmp_path / "mid_frame.session"
    mid_frame.write_text("".join(lines[:6]) + lines[6][:10])  # killed while writing frame 5
    assert len(load_session(mid_frame, allow_truncated=True).frames) == 5
    r = _run_replay(cut)
    assert r.returncode == 1 and "cut off" in r.stderr and "Traceback" not in r.stderr


def test_another_format_version_is_a_clear_error(recorded: dict, tmp_path: Path) -> None:
    lines = recorded["path"].read_text().splitlines()
    header = json.loads(lines[0])
    header["version"] = SESSION_VERSION + 1
    p = tmp_path / "v2.session"
    p.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    with pytest.raises(SessionVersionError, match="version"):
        load_session(p)
    r = _run_replay(p)
    assert r.returncode == 1 and "format version" in r.stderr and "Traceback" not in r.stderr


def test_a_changed_model_is_reported_not_replayed_wrongly(recorded: dict, tmp_path: Path) -> None:
    lines = recorded["path"].read_text().splitlines()
    header = json.loads(lines[0])
    header["model_sha256"] = "0" * 64
    p = tmp_path / "changed.session"
    p.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    with pytest.raises(SessionSceneError, match="has changed since"):
        load_session(p).build_state()


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("", "empty file"),
        ("hello\n", "not JSON"),
        ('{"format": "something-else"}\n', "not an ikplay session"),
        (b"\xff\xfe\x00garbage", "not UTF-8"),
    ],
)
def test_garbage_is_a_typed_error(tmp_path: Path, content: str | bytes, match: str) -> None:
    p = tmp_path / "bad.session"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(SessionError, match=match):
        load_session(p)


def test_a_bad_event_names_its_line(recorded: dict, tmp_path: Path) -> None:
    lines = recorded["path"].read_text().splitlines()
    lines[3] = json.dumps(
        {"i": 2, "dt": 0.016, "ev": [{"type": "mouse_button", "button": 9, "pressed": True}]}
    )
    p = tmp_path / "bad_event.session"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(SessionError, match="line 4: bad frame"):
        load_session(p)


def test_frame_selection() -> None:
    assert parse_frames("0,10,last", 20) == [0, 10, 19]
    assert parse_frames("all", 3) == [0, 1, 2]
    assert parse_frames("-1", 5) == [4]
    with pytest.raises(ValueError, match="out of range"):
        parse_frames("99", 5)
    with pytest.raises(ValueError, match="not a frame number"):
        parse_frames("ten", 5)


def test_a_session_with_a_user_solver_replays_only_when_the_file_is_given(tmp_path: Path) -> None:
    from app.base import actions as A
    from app.features import user_solver

    solver = Path(__file__).resolve().parents[2] / "assets" / "examples" / "student_transpose.py"
    path = tmp_path / "mine.session"
    state = load_preset("two_link")
    rec = Recorder(path, state, size=(W, H))
    app = Playground(state)
    app.dispatch(A.LoadUserSolver(str(solver)))  # as `ikplay --solver FILE --record ...` does
    try:
        with HeadlessHost(W, H) as host:
            host.run(rec.wrap(app.build, app), 3)
            app.dispatch(A.SetTarget(0, (1.0, 0.0, 0.9)))
            host.run(rec.wrap(app.build, app), 2)
        rec.close()
        assert app.state.solver == "student_jt"
    finally:
        user_solver.unload_all()
    session = load_session(path)
    assert isinstance(session.frames[0].actions[0], A.LoadUserSolver)
    r = _run_replay(path)
    assert r.returncode == 1 and "pass --solver" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "app.cli", "replay", str(path), "--frames", "none", "--solver", str(solver)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert "solver student_jt" in r.stdout and "end state matches" in r.stdout


def test_a_session_can_start_with_another_solver(recorded: dict) -> None:
    session = load_session(recorded["path"]).with_solver("dls")
    assert session.build_state().solver == "dls" and session.end is None
    result = replay(session)
    assert result.log[-1]["solver"] == "dls" and result.log[-1]["status"] == "converged"


@pytest.mark.window
def test_the_window_records_a_session_that_replays(tmp_path: Path) -> None:
    """``ikplay --record FILE`` in a real glfw window (Xvfb), stopped with Ctrl+C."""
    import os
    import shutil
    import signal
    import time

    env = dict(os.environ)
    xvfb = None
    if not env.get("DISPLAY"):
        exe = shutil.which("Xvfb")
        if exe is None:
            pytest.fail("DISPLAY is not set and Xvfb is not installed: `apt-get install -y xvfb`")
        n = next(
            k
            for k in range(150, 400)
            if not Path(f"/tmp/.X11-unix/X{k}").exists() and not Path(f"/tmp/.X{k}-lock").exists()
        )
        xvfb = subprocess.Popen(
            [exe, f":{n}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 15
        while not Path(f"/tmp/.X11-unix/X{n}").exists():
            assert time.monotonic() < deadline, "Xvfb did not start"
            time.sleep(0.05)
        env["DISPLAY"] = f":{n}"
    session = tmp_path / "window.session"
    try:
        p = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "two_link", "--record", str(session), "--size", "400x260"],
            env={**env, "XDG_STATE_HOME": str(tmp_path / "state")},
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not session.exists() or session.read_text().count("\n") < 20):
            time.sleep(0.1)
        p.send_signal(signal.SIGINT)  # Ctrl+C: the recording is closed properly
        _, err = p.communicate(timeout=30)
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(10)
    assert p.returncode == 130, err
    assert "recorded" in err
    s = load_session(session)
    assert len(s.frames) >= 19 and s.size == (400, 260) and s.end is not None
    result = replay(s, keep=(len(s.frames) - 1,))
    assert result.end_error == 0.0
