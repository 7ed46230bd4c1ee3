"""Writing the loaders' files: the canonical JSON text and the atomic, crash-safe file write.

:func:`dumps_json` (shortest exact floats, short arrays and objects on one line, so ``save →
load → save`` reproduces the same bytes) and :func:`atomic_write_text` (temp file in the same
folder, fsync, :func:`os.replace`; symlinks and modes kept, stale temp files of killed saves
removed; :class:`~ikcore.errors.SaveError` naming the fix).
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import secrets
import stat
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SaveError

__all__ = ["STALE_TEMP_SECONDS", "atomic_write_text", "dumps_json"]


# -- writing -----------------------------------------------------------------------------------------


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def dumps_json(obj: Any, indent: int = 2) -> str:
    """JSON text for humans: short arrays of scalars (and matrices' rows) on one line.

    Floats use ``repr`` (shortest round-trip form), so writing then reading is exact. NaN and
    infinities are refused (:class:`ValueError`) — callers write ``null`` for unlimited values.
    """
    return _dump(obj, 0, indent) + "\n"


def _scalar(v: Any) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"cannot write the non-finite number {v!r} to JSON")
    return json.dumps(v, ensure_ascii=False, allow_nan=False)


def _dump(obj: Any, level: int, indent: int) -> str:
    pad = " " * (indent * (level + 1))
    end = " " * (indent * level)
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    if isinstance(obj, np.generic):
        obj = obj.item()
    if _is_scalar(obj):
        return _scalar(obj)
    if isinstance(obj, (list, tuple)):
        if not obj:
            return "[]"
        if all(_is_scalar(v) for v in obj):
            one = "[" + ", ".join(_scalar(v) for v in obj) + "]"
            if len(one) <= 100:
                return one
        if all(isinstance(v, (list, tuple)) and all(_is_scalar(x) for x in v) for v in obj) and len(obj) <= 4:
            inner = ",\n".join(pad + "[" + ", ".join(_scalar(x) for x in v) + "]" for v in obj)
            return "[\n" + inner + "\n" + end + "]"
        inner = ",\n".join(pad + _dump(v, level + 1, indent) for v in obj)
        return "[\n" + inner + "\n" + end + "]"
    if isinstance(obj, Mapping):
        if not obj:
            return "{}"
        items = [
            f"{pad}{json.dumps(str(k), ensure_ascii=False)}: {_dump(v, level + 1, indent)}"
            for k, v in obj.items()
        ]
        one = "{" + ", ".join(i.strip() for i in items) + "}"
        if len(one) <= 90 and all(
            _is_scalar(v) or (isinstance(v, list) and all(map(_is_scalar, v))) for v in obj.values()
        ):
            return one
        return "{\n" + ",\n".join(items) + "\n" + end + "}"
    raise ValueError(f"cannot write {type(obj).__name__} to JSON")


#: A temp file of :func:`atomic_write_text` older than this (s) is a leftover of a killed save.
STALE_TEMP_SECONDS = 300.0


def _temp_pattern(name: str) -> re.Pattern[str]:
    """Names of the temp files a save of ``name`` makes: ``.NAME.<16 hex>.tmp`` (this scheme) or
    ``.NAME.<8 of [a-z0-9_]>.tmp`` (``tempfile.mkstemp``'s, used by earlier versions)."""
    return re.compile(rf"\.{re.escape(name)}\.(?:[0-9a-f]{{16}}|[a-z0-9_]{{8}})\.tmp")


def _remove_stale_temps(folder: Path, name: str, now: float) -> None:
    """Delete this target's temp files that no save can still be writing (older than
    :data:`STALE_TEMP_SECONDS`); a concurrent save's fresh temp file is left alone."""
    pattern = _temp_pattern(name)
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > STALE_TEMP_SECONDS:
                os.unlink(entry.path)
        except OSError:
            pass


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically: a temp file in the same
    folder, fsync, :func:`os.replace`, fsync of the folder.

    A crash or an exception leaves any previous file untouched. What the save keeps:

    * **symlinks**: a link at ``path`` stays a link; the file it points to is replaced.
    * **mode**: an existing file keeps its permission bits; a new file gets the default mode of
      a new file (``0o666`` minus the umask), not ``tempfile``'s ``0o600``.
    * **no leaked temp files**: an exception removes the temp file at once. A process killed
      mid-write (SIGKILL, power loss) cannot clean up, and no portable scheme avoids a named temp
      file (``O_TMPFILE`` + ``linkat`` is Linux-only and cannot replace an existing file), so the
      next save of the same file deletes that file's temp files (``.NAME.<random>.tmp``) older
      than :data:`STALE_TEMP_SECONDS` — a younger one may belong to a save still running.

    Raises :class:`~ikcore.errors.SaveError` (an ``OSError``) naming the file or folder and the
    fix — a missing folder, a folder path that is a file, a target that is a folder, no
    permission, a full disk — and :class:`~ikcore.errors.InputError` for text that cannot be
    encoded (a lone surrogate), before anything is written.
    """
    shown = Path(path)
    target = Path(os.path.realpath(shown)) if shown.is_symlink() else shown
    folder = target.parent if str(target.parent) else Path(".")
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InputError(
            f"cannot save {shown}: the text is not valid Unicode ({exc.reason} at character {exc.start})"
        ) from None
    if not folder.is_dir():
        why = "is not a folder" if folder.exists() else "does not exist"
        raise SaveError(
            f"cannot save {shown}: the folder {folder} {why}; create it first "
            f"(mkdir -p '{folder}') or choose another folder"
        )
    if target.is_dir():
        raise SaveError(f"cannot save {shown}: it is a folder; choose a file name inside it")
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        mode = None  # a new file: os.open's 0o666 minus the umask
    now = time.time()
    _remove_stale_temps(folder, target.name, now)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        tmp = folder / f".{target.name}.{secrets.token_hex(8)}.tmp"
        try:
            fd = os.open(tmp, flags, 0o666)
            break
        except FileExistsError:  # pragma: no cover - 64 random bits
            continue
        except OSError as exc:
            raise SaveError(f"cannot save {shown}: {_why(exc, folder)}") from None
    try:
        if mode is not None:
            try:
                os.chmod(tmp, mode)
            except OSError:  # a file system without Unix modes (FAT, some network mounts)
                pass
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, SaveError):
            raise SaveError(f"cannot save {shown}: {_why(exc, folder)}") from exc
        raise
    try:  # make the rename itself durable where the platform allows it
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def _why(exc: OSError, folder: Path) -> str:
    """A save's OSError in words, with the fix where there is one."""
    if isinstance(exc, PermissionError):
        return f"no permission to write in {folder} ({exc.strerror}); choose another folder"
    if exc.errno == errno.ENOSPC:
        return f"the disk holding {folder} is full; free some space and save again"
    return exc.strerror or str(exc)
