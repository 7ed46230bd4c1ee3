"""``ikplay plot``: the data behind the plots, and the PNGs drawn with ImPlot headless."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from app.cli.plot import convergence_data, plot_convergence, workspace_slices
from app.features.scenes import load_preset


def test_convergence_covers_every_solver_that_takes_the_goals() -> None:
    data = convergence_data(load_preset("panda"))
    keys = {c.key for c in data.curves}
    assert {"lm", "dls", "pinv", "transpose"} <= keys
    assert "fabrik" in data.skipped and "position" in data.skipped["fabrik"]  # pose goal: refused
    assert "two_link" in data.skipped
    lm = next(c for c in data.curves if c.key == "lm")
    assert lm.status == "converged" and lm.error[-1] < 1e-4 < lm.error[0]
    assert np.all(np.diff(lm.iterations) == 1)
    for c in data.curves:
        assert np.all(c.error > 0) and np.all(np.isfinite(c.error))


def test_analytic_solvers_appear_as_one_step() -> None:
    data = convergence_data(load_preset("two_link"))
    c = next(c for c in data.curves if c.key == "two_link")
    assert len(c.error) == 2 and c.error[-1] < 1e-9 and c.status == "converged"


def test_workspace_slices_contain_the_reachable_target() -> None:
    (s,) = workspace_slices(load_preset("three_link_planar"), n_samples=20_000)
    cell = s.map.cell_of(np.asarray(s.target_uv))
    assert cell is not None and s.map.reachable[cell]
    slices = workspace_slices(load_preset("panda"), n_samples=20_000)
    assert len(slices) == 2 and all(sl.map.reachable.any() for sl in slices)


def test_plots_are_written_and_deterministic(tmp_path: Path) -> None:
    state = load_preset("two_link")
    a = plot_convergence(state, tmp_path / "a.png", (500, 300))
    b = plot_convergence(load_preset("two_link"), tmp_path / "b.png", (500, 300))
    assert a.read_bytes() == b.read_bytes()
    img = np.asarray(Image.open(a))
    assert img.shape == (300, 500, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 30


def test_the_plot_command(tmp_path: Path) -> None:
    out = tmp_path / "ws.png"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "plot",
            "workspace",
            "panda",
            "-o",
            str(out),
            "--size",
            "600x300",
            "--samples",
            "20000",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out))
    assert img.shape == (300, 600, 3)
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "plot",
            "convergence",
            "no_such_scene",
            "-o",
            str(tmp_path / "x.png"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 1 and "unknown preset" in bad.stderr and "Traceback" not in bad.stderr
