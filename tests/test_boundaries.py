"""Module boundaries: ikcore never imports the GL / window / UI stack."""

from __future__ import annotations

import subprocess
import sys


def test_import_ikcore_pulls_no_gl_or_ui() -> None:
    code = (
        "import sys, ikcore, ikcore.kinematics, ikcore.presets, ikcore.dh\n"
        "import importlib, pkgutil\n"
        "for m in pkgutil.walk_packages(ikcore.__path__, 'ikcore.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('moderngl', 'glfw', 'imgui_bundle', 'glcontext', 'app')]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"ikcore imported: {out.stdout.strip()}"


def test_ikplay_help_works() -> None:
    out = subprocess.run([sys.executable, "-m", "app.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "render" in out.stdout and "bench" in out.stdout
