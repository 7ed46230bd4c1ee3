"""Saving files (``atomic_write_text`` / ``save_scene``): leftovers of a killed save are cleaned,
mode and symlinks are kept, and a missing folder is a typed error that says what to do."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ikcore.errors import IkError, InputError, SaveError
from ikcore.io import _writing
from ikcore.io._writing import STALE_TEMP_SECONDS, atomic_write_text
from ikcore.io.scene import load_scene, save_scene, scene_from_dict

ROOT = Path(__file__).parents[2]

_SCENE = {
    "version": 1,
    "model": {"preset": "two_link_arm"},
    "goals": [{"kind": "position", "site": "tip", "target": [1, 0, 1]}],
}

# a child that saves a big scene and is SIGKILLed while the temp file is half written
_CHILD = r"""
import os, sys, time
from ikcore.io.scene import save_scene, scene_from_dict
real_fsync = os.fsync
def hang(fd):  # the data is in the temp file, the rename has not happened: "die" here
    print("writing", flush=True)
    time.sleep(120)
os.fsync = hang
scene = scene_from_dict({"version": 1, "model": {"preset": "two_link_arm"},
                         "description": "x" * 2_000_000,
                         "goals": [{"kind": "position", "site": "tip", "target": [1, 0, 1]}]})
save_scene(scene, sys.argv[1])
"""


def _temps(folder: Path, name: str = "scene.json") -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name.startswith(f".{name}.") and p.name.endswith(".tmp"))


def _age(path: Path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_a_save_killed_mid_write_leaves_a_temp_that_a_later_save_removes(tmp_path: Path) -> None:
    """Failed before: the killed save's ``.scene.json.*.tmp`` (here 2 MB) stayed for ever."""
    path = tmp_path / "scene.json"
    save_scene(scene_from_dict(_SCENE), path)
    before = path.read_bytes()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "writing"
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert path.read_bytes() == before  # the kill never damages the saved file
    (leak,) = _temps(tmp_path)
    assert leak.stat().st_size > 2_000_000
    # other files that must survive the clean-up
    fresh = tmp_path / ".scene.json.0123456789abcdef.tmp"  # a concurrent save still writing
    fresh.write_text("in progress")
    other_target = tmp_path / ".other.json.0123456789abcdef.tmp"
    similar = tmp_path / ".scene.json.bak.0123456789abcdef.tmp"  # the temp of scene.json.bak
    user_file = tmp_path / ".scene.json.notes.tmp"
    for p in (other_target, similar, user_file):
        p.write_text("keep")
        _age(p, 10 * STALE_TEMP_SECONDS)

    save_scene(scene_from_dict(_SCENE), path)  # within the stale age: the leftover may still be live
    assert leak.exists()
    _age(leak, STALE_TEMP_SECONDS + 60)
    save_scene(scene_from_dict({**_SCENE, "description": "later"}), path)
    assert not leak.exists()
    assert {p.name for p in tmp_path.iterdir()} == {
        "scene.json",
        fresh.name,
        other_target.name,
        similar.name,
        user_file.name,
    }
    assert all(p.read_text() == "keep" for p in (other_target, similar, user_file))
    assert load_scene(path).description == "later"


def test_mkstemp_leftovers_of_earlier_versions_are_cleaned_too(tmp_path: Path) -> None:
    path = tmp_path / "scene.json"
    old = tmp_path / ".scene.json.k3_x9abq.tmp"  # tempfile.mkstemp's 8 characters
    old.write_text("half")
    _age(old, 2 * STALE_TEMP_SECONDS)
    atomic_write_text(path, "{}\n")
    assert not old.exists() and path.read_text() == "{}\n"


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    try:
        yield
    finally:
        os.umask(old)


def test_an_existing_file_keeps_its_mode(tmp_path: Path, umask_027) -> None:
    """Failed before: every save made the file 0600 (tempfile.mkstemp's mode)."""
    path = tmp_path / "scene.json"
    for mode in (0o644, 0o600, 0o664, 0o755):
        path.write_text("old")
        path.chmod(mode)
        save_scene(scene_from_dict(_SCENE), path)
        assert path.stat().st_mode & 0o7777 == mode


def test_a_new_file_gets_the_umask_default_mode(tmp_path: Path, umask_027) -> None:
    """Failed before: a new file was 0600 whatever the umask (here 027: a new file is 0640)."""
    path = tmp_path / "new.json"
    save_scene(scene_from_dict(_SCENE), path)
    assert path.stat().st_mode & 0o7777 == 0o640


def test_a_symlink_stays_a_symlink_and_its_target_is_written(tmp_path: Path) -> None:
    """Failed before: os.replace put a plain file where the link was; the target kept old text."""
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "scene.json"
    target.write_text("old")
    target.chmod(0o640)
    link = tmp_path / "scene.json"
    link.symlink_to(Path("real") / "scene.json")  # a relative link
    chain = tmp_path / "chain.json"
    chain.symlink_to(link.name)  # a link to the link
    save_scene(scene_from_dict(_SCENE), link)
    assert link.is_symlink() and os.readlink(link) == str(Path("real") / "scene.json")
    assert load_scene(target).goals[0].site == "tip"
    assert target.stat().st_mode & 0o7777 == 0o640
    atomic_write_text(chain, "via chain\n")
    assert chain.is_symlink() and link.is_symlink() and target.read_text() == "via chain\n"
    assert _temps(tmp_path) == [] and _temps(tmp_path / "real") == []
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(Path("real") / "made.json")
    atomic_write_text(dangling, "created\n")
    assert dangling.is_symlink() and (tmp_path / "real" / "made.json").read_text() == "created\n"


def test_a_missing_folder_is_a_typed_error_naming_it_and_the_fix(tmp_path: Path) -> None:
    """Failed before: a bare FileNotFoundError ('[Errno 2] No such file or directory: ...tmp')."""
    missing = tmp_path / "no" / "such"
    with pytest.raises(SaveError) as info:
        save_scene(scene_from_dict(_SCENE), missing / "scene.json")
    msg = str(info.value)
    assert f"the folder {missing} does not exist" in msg and f"mkdir -p '{missing}'" in msg
    assert isinstance(info.value, IkError) and isinstance(info.value, OSError)  # old handlers still work
    assert not (tmp_path / "no").exists()
    a_file = tmp_path / "plain.txt"
    a_file.write_text("x")
    with pytest.raises(SaveError, match=f"the folder {a_file} is not a folder"):
        atomic_write_text(a_file / "scene.json", "{}")
    with pytest.raises(SaveError, match="it is a folder; choose a file name"):
        atomic_write_text(tmp_path, "{}")


def test_text_that_cannot_be_encoded_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    """Failed before: UnicodeEncodeError (not an IkError) from inside the write."""
    path = tmp_path / "scene.json"
    path.write_text("old")
    with pytest.raises(InputError, match="not valid Unicode"):
        atomic_write_text(path, '{"name": "\ud800"}')
    assert path.read_text() == "old" and _temps(tmp_path) == []


def test_an_error_mid_write_is_a_save_error_and_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "scene.json"
    path.write_text("old")

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_writing.os, "fsync", full)
    with pytest.raises(SaveError, match="is full; free some space"):
        atomic_write_text(path, "new")
    monkeypatch.undo()
    assert path.read_text() == "old" and _temps(tmp_path) == []
