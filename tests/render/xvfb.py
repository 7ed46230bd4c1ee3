"""Start a private ``Xvfb`` for the window tests (they fail, never skip, without it)."""

import json
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def free_display() -> int:
    """A display number with no X socket or lock file."""
    for n in range(99, 300):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number in :99..:299")


@contextmanager
def private_xvfb(screen: str = "1280x800x24", *, missing_hint: str = "") -> Iterator[str]:
    """Run ``Xvfb`` on a free display with one screen of ``screen`` (WxHxDepth); yields
    ``":N"`` once its socket exists, and stops it afterwards."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.fail(f"Xvfb is not installed: install xvfb (`apt-get install -y xvfb`){missing_hint}")
    n = free_display()
    proc = subprocess.Popen(
        [xvfb, f":{n}", "-screen", "0", screen, "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    sock = Path(f"/tmp/.X11-unix/X{n}")
    deadline = time.monotonic() + 15
    while not sock.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            pytest.fail(f"Xvfb :{n} did not start: {err[-2000:]}")
        time.sleep(0.05)
    try:
        yield f":{n}"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_probe(module: str, args: list[str], env: dict[str, str], out_dir: Path) -> dict:
    """Run a window probe (``python -m module *args``) on a display given by ``env``; fail with
    its output if it fails, else return the ``result.json`` it wrote into ``out_dir``."""
    proc = subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, f"{module} failed:\n{proc.stdout}\n{proc.stderr}"
    return json.loads((out_dir / "result.json").read_text())
