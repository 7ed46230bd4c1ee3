"""The ``ikplay`` command as a user meets it (subprocesses, as from a shell)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image


def _run(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, env=env, timeout=120
    )


def test_without_a_display_ikplay_says_so_and_suggests_render() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = _run(env=env)
    assert out.returncode == 1
    assert "no display" in out.stderr and "ikplay render" in out.stderr
    assert "Traceback" not in out.stderr


def test_render_writes_a_png_headless(tmp_path: Path) -> None:
    png = tmp_path / "two_link.png"
    out = _run("render", "two_link", "-o", str(png), "--size", "640x400")
    assert out.returncode == 0, out.stderr
    img = np.asarray(Image.open(png))
    assert img.shape == (400, 640, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_render_of_an_unknown_scene_is_a_clear_error(tmp_path: Path) -> None:
    out = _run("render", "no_such_scene", "-o", str(tmp_path / "x.png"))
    assert out.returncode == 1
    assert "unknown preset 'no_such_scene'" in out.stderr and "two_link" in out.stderr
    assert "Traceback" not in out.stderr


def test_bench_prints_a_table_and_writes_json(tmp_path: Path) -> None:
    import json

    path = tmp_path / "kin.json"
    out = _run("bench", "kinematics", "--quick", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert "fk_jac_us_median" in out.stdout
    rows = json.loads(path.read_text())["rows"]
    assert {r["model"] for r in rows} >= {"panda", "chain100"}
    assert all(r["batch_configs_per_s"] > 0 for r in rows)


def test_window_msaa_choice() -> None:
    from app.cli.run import choose_msaa

    assert choose_msaa("auto", "llvmpipe (LLVM 15.0.6, 256 bits)") == 0
    assert choose_msaa("auto", "NVIDIA GeForce RTX 3080/PCIe/SSE2") == 2
    assert choose_msaa("4", "llvmpipe") == 4


def test_output_to_a_closed_pipe_exits_quietly() -> None:
    """``ikplay check F | head -c3``: before, a BrokenPipeError traceback (issue 13)."""
    scene = str(Path(__file__).parents[2] / "assets" / "scenes" / "two_link.json")
    cmd = f"{sys.executable} -m app.cli check {' '.join([scene] * 600)} | head -c3"
    out = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert out.stdout == "ok:"
    assert out.stderr == "", out.stderr


def test_check_render_and_the_window_agree_on_refusals(tmp_path: Path) -> None:
    """One loader: every file check refuses, render and the window's File > Open refuse with the
    same located message (and the window keeps its scene). Before: render said "malformed JSON"
    for a .xacro, read a .urdf link to /dev/zero as a DH table, and accepted a fov of 179.9999
    that check had passed too; the window then crashed (issue 13)."""
    import json

    from app.base import actions as A
    from app.features.scenes import open_scene
    from app.loop import update
    from ikcore.io.check import check_file

    files = []
    x = tmp_path / "arm.urdf.xacro"
    x.write_text('<robot xmlns:xacro="http://ros.org/wiki/xacro" name="r"/>')
    files.append(x)
    z = tmp_path / "zero.urdf"
    z.symlink_to("/dev/zero")
    files.append(z)
    fov = tmp_path / "fov.json"
    fov.write_text(
        json.dumps({"version": 1, "model": {"preset": "two_link_arm"}, "camera": {"fov": 179.9999}})
    )
    files.append(fov)
    far = tmp_path / "far.json"
    far.write_text(
        json.dumps(
            {
                "version": 1,
                "model": {
                    "bodies": [
                        {"name": "a", "joint": {"kind": "revolute", "T_parent_joint": {"xyz": [0, 0, 1e100]}}}
                    ]
                },
            }
        )
    )
    files.append(far)
    state = open_scene("two_link")
    for f in files:
        ok, lines = check_file(f)
        assert not ok
        first = lines[0].removeprefix("error: ")
        render = _run("render", str(f), "-o", str(tmp_path / "x.png"))
        assert render.returncode == 1 and "Traceback" not in render.stderr
        assert first in render.stderr, (first, render.stderr)
        update.apply(state, [A.OpenSceneFile(str(f))])
        assert first in state.error and state.scene_name == "two_link"
        state.error = ""


def test_ikplay_uses_one_blas_thread_unless_the_user_chose() -> None:
    probe = "import app.cli, os, numpy; print(os.environ['OPENBLAS_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"
    out = subprocess.run(
        [sys.executable, "-c", probe],
        env={**env, "OPENBLAS_NUM_THREADS": "2"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "2"
