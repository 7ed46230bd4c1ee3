"""Installing ikplay as a classroom machine does, and the checks `make test` makes before it starts.

* A normal (non-editable) install — what ``pip install .``, ``pipx install``, a wheel or
  ``pip install git+…`` do — must carry the scenes, robots, sessions, examples and shaders as
  package data: the wheel is built from a copy of the sources, installed into a fresh virtual
  environment, and ``ikplay render two_link`` and ``panda`` (with its meshes) / ``ikplay check panda`` and the student harness run
  from another folder.
  Offline: no build isolation (the test extra brings setuptools), ``--no-deps``, and the
  dependencies come from this environment's site-packages through a ``.pth`` file.
* ``make test`` on a machine without Xvfb stops at once with the one command that installs it,
  before pytest starts (``app.cli.doctor --test``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest

from app.testing.golden import load_png

REPO = Path(__file__).resolve().parents[1]
#: what an sdist / a git clone gives the build (the build reads nothing else)
SOURCES = ("pyproject.toml", "setup.py", "README.md", "ikcore", "app", "assets", "shaders")
#: pip without the network: nothing but the wheel being installed
OFFLINE = ("--no-deps", "--no-index")


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 180):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{cmd} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def _clean_env() -> dict[str, str]:
    """The environment without anything that would point Python at the checkout."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["PYTHONNOUSERSITE"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Build the wheel from a copy of the sources and install it into a fresh venv."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"
    src.mkdir()
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "test-artifacts")
    for name in SOURCES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=junk)
        else:
            shutil.copy2(p, src / name)
    wheels = tmp / "wheels"
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            *OFFLINE,
            "--no-build-isolation",
            str(src),
            "-w",
            str(wheels),
        ],
        cwd=tmp,
    )
    (wheel,) = wheels.glob("ikplay-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp)
    # the dependencies (numpy, moderngl, ...) from this environment, after the new one's own
    # site-packages; ikplay itself comes from the wheel (this environment's copy is editable, and
    # the .pth files of an added folder are not run, so its import hook stays off)
    deps = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    Path(purelib.stdout.strip(), "ikplay_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    _run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", *OFFLINE, str(wheel)],
        cwd=tmp,
        env=_clean_env(),
    )
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return {"wheel": wheel, "bin": env_dir / "bin", "venv": env_dir, "cwd": elsewhere}


def _shipped_files(folder: str) -> set[str]:
    """Every file of the repository's ``folder`` a wheel must carry (relative paths): all but the
    README's pictures, the generator script and caches."""
    root = REPO / folder
    return {
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_file()
        and not {"readme", "__pycache__"} & set(p.relative_to(root).parts)
        and p.name != "generate.py"
        and p.suffix != ".pyc"
    }


def test_the_wheel_carries_the_data_folders(installed: dict[str, Path]) -> None:
    with zipfile.ZipFile(installed["wheel"]) as z:
        names = set(z.namelist())
    assets = {n.removeprefix("ikcore/_data/assets/") for n in names if n.startswith("ikcore/_data/assets/")}
    shaders = {n.removeprefix("app/_data/shaders/") for n in names if n.startswith("app/_data/shaders/")}
    assert assets == _shipped_files("assets")
    assert shaders == _shipped_files("shaders")
    for f in ("scenes/two_link.json", "robots/panda.dh.json", "examples/student_transpose.py"):
        assert f in assets
    assert "mesh.vert.glsl" in shaders


def test_the_installed_package_finds_its_data_through_the_package(installed: dict[str, Path]) -> None:
    code = (
        "import ikcore, app, ikcore.resources as r\n"
        "print(ikcore.__file__); print(app.__file__)\n"
        "print(r.shipped_dir('assets')); print(r.shipped_dir('shaders'))"
    )
    out = _run([str(installed["bin"] / "python"), "-c", code], installed["cwd"], _clean_env())
    ikcore_file, app_file, assets, shaders = (Path(line) for line in out.stdout.split())
    venv_dir = installed["venv"].resolve()
    for p in (ikcore_file, app_file, assets, shaders):
        assert venv_dir in p.resolve().parents, (p, venv_dir)
    assert assets == ikcore_file.parent / "_data" / "assets"
    assert shaders == app_file.parent / "_data" / "shaders"


def test_ikplay_check_panda_from_another_folder(installed: dict[str, Path]) -> None:
    out = _run([str(installed["bin"] / "ikplay"), "check", "panda"], installed["cwd"], _clean_env())
    assert out.stdout.startswith("ok"), out.stdout
    assert "panda" in out.stdout


@pytest.mark.gl
@pytest.mark.parametrize("scene", ["two_link", "panda"])
def test_ikplay_render_from_another_folder(installed: dict[str, Path], tmp_path: Path, scene: str) -> None:
    """The installed command renders the same picture as the checkout (renders are deterministic);
    the panda's, drawn with its meshes, only if the wheel carries the mesh files."""
    cmd = ["render", scene, "-o", "x.png", "--size", "320x200"]
    _run([str(installed["bin"] / "ikplay"), *cmd], installed["cwd"], _clean_env())
    _run([sys.executable, "-m", "app.cli", *cmd], tmp_path)
    got, want = load_png(installed["cwd"] / "x.png"), load_png(tmp_path / "x.png")
    assert got.shape == (200, 320, 3)
    assert got.std() > 5  # a picture, not a cleared framebuffer
    np.testing.assert_array_equal(got, want)


def test_the_checkout_folders_are_found_beside_the_packages() -> None:
    from ikcore.resources import shipped_dir, shipped_dir_candidates

    assert shipped_dir_candidates("assets") == (REPO / "ikcore" / "_data" / "assets", REPO / "assets")
    assert shipped_dir("assets") == REPO / "assets"
    assert shipped_dir("shaders") == REPO / "shaders"


def test_a_stray_folder_beside_an_installed_package_is_not_taken(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """In site-packages, a top-level ``assets/`` may belong to any package: only a checkout's
    (a ``pyproject.toml`` beside it) stands in for the package data."""
    from ikcore import resources
    from ikcore.errors import UnknownNameError

    (tmp_path / "fakepkg").mkdir()
    (tmp_path / "fakepkg" / "__init__.py").write_text("")
    (tmp_path / "assets").mkdir()
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(resources.SHIPPED, "assets", "fakepkg")
    assert resources.shipped_dir("assets") == tmp_path / "fakepkg" / "_data" / "assets"
    (tmp_path / "pyproject.toml").write_text("")
    assert resources.shipped_dir("assets") == tmp_path / "assets"
    with pytest.raises(UnknownNameError, match="'assets', 'shaders'"):
        resources.shipped_dir("fonts")


def _make_test(path_dir: Path) -> subprocess.CompletedProcess[str]:
    """``make test`` with ``PATH`` = ``path_dir`` only and pytest replaced by an echo (the stamp
    counts as up to date, so nothing is installed)."""
    make = shutil.which("make")
    assert make, "make is not installed: sudo apt-get install -y make"
    env = dict(os.environ, PATH=str(path_dir))
    # were the Makefile to ignore PYTEST and run the suite, it would only collect
    env["PYTEST_ADDOPTS"] = "--collect-only -q"
    return subprocess.run(
        [
            make,
            "-C",
            str(REPO),
            "-o",
            ".venv/.ikplay-installed",
            "-o",
            ".venv/.ikplay-robots-installed",
            "test",
            "PYTEST=/bin/echo PYTEST-STARTED",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_make_test_without_xvfb_stops_before_pytest_with_the_install_command(tmp_path: Path) -> None:
    """Item 9: a fresh machine without Xvfb learns it at the start, with the one command."""
    (tmp_path / "bin").mkdir()
    proc = _make_test(tmp_path / "bin")
    assert proc.returncode != 0
    assert "Xvfb is not installed" in proc.stderr
    assert "    sudo apt-get install -y xvfb\n" in proc.stderr
    assert "PYTEST-STARTED" not in proc.stdout
    # with an Xvfb on PATH the same make goes on to the tests
    stub = tmp_path / "bin" / "Xvfb"
    stub.write_text("#!/bin/sh\nexit 0\n")
    stub.chmod(0o755)
    proc = _make_test(tmp_path / "bin")
    assert proc.returncode == 0, proc.stderr
    assert "PYTEST-STARTED -q" in proc.stdout


def test_the_doctor_names_every_missing_piece_in_one_apt_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli import doctor

    monkeypatch.setenv("PATH", "")
    monkeypatch.setattr(doctor, "_loadable", lambda soname, short: soname != "libGL.so.1")
    missing = doctor.check_window_tests()
    assert [m.packages for m in missing] == [("xvfb",), ("libgl1",)]
    assert doctor.install_line(missing + missing) == "sudo apt-get install -y xvfb libgl1"
    assert doctor.main(["--xvfb"]) == 1
    # with EGL missing too: every piece listed, one command for all
    monkeypatch.setattr(doctor, "check_gl", lambda: doctor.Missing("no EGL", doctor.EGL_PACKAGES))
    assert doctor.main(["--gl", "--xvfb"]) == 1
    err = capsys.readouterr().err
    assert "  - no EGL\n  - Xvfb is not installed" in err
    assert "\n    sudo apt-get install -y libegl1 libgl1-mesa-dri libgles2 xvfb libgl1\n" in err
    monkeypatch.undo()
    assert doctor._loadable("libX11.so.6", "X11")  # this machine runs the window tests
    assert not doctor._loadable("libikplay-nope.so.9", "ikplay-nope")
    assert doctor.check_window_tests() == [] and doctor.main(["--gl", "--xvfb"]) == 0


def test_the_installed_student_harness_passes_from_another_folder(installed: dict[str, Path]) -> None:
    """The example solver and its harness as a pipx user has them: inside the installed package."""
    py = str(installed["bin"] / "python")
    where = _run([py, "-c", "import ikcore.resources as r; print(r.shipped_dir('assets'))"], installed["cwd"])
    examples = Path(where.stdout.strip()) / "examples"
    env = dict(_clean_env(), IKPLAY_SOLVER=str(examples / "student_transpose.py"))
    cmd = [py, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "app.testing.pytest_plugin"]
    out = _run([*cmd, str(examples / "test_student_solver.py")], installed["cwd"], env)
    assert out.stdout.strip().splitlines()[-1].startswith("6 passed"), out.stdout[-2000:]
