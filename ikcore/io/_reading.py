"""Safe reading of the loaders' input: size-capped UTF-8 text files and strict, bounded JSON.

:func:`read_text` (regular files only, size cap before reading, strict UTF-8, no NUL bytes),
:func:`decode_text` (the same rules for bytes) and :func:`parse_json` (no NaN / Infinity, no
overflowing numbers, bounded depth and object count; errors located at ``file:line:column``).
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from ..errors import FileFormatError
from ..model import MAX_BODIES
from ._problems import tree_problem

__all__ = ["MAX_FILE_BYTES", "MAX_JSON_OBJECTS", "decode_text", "parse_json", "read_text"]


#: Largest file any loader reads (bytes). Bigger files are rejected before reading.
MAX_FILE_BYTES = 20 * 1024 * 1024


#: Most JSON objects ``{...}`` one file may hold (a 10 000-body scene needs about 50 000).
MAX_JSON_OBJECTS = 200_000


# -- reading -----------------------------------------------------------------------------------------


def read_text(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES, what: str = "file") -> str:
    """Read a UTF-8 text file safely: size cap first, then strict decoding, no NUL bytes.

    Raises :class:`~ikcore.errors.FileFormatError` (missing file, directory, too big, not text).
    """
    p = Path(path)
    name = str(p)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise FileFormatError(f"{what} not found", name) from None
    except OSError as exc:
        raise FileFormatError(f"cannot read {what}: {exc.strerror or exc}", name) from None
    except ValueError:  # "embedded null byte": no file system can name such a file
        raise FileFormatError(f"cannot read {what}: the path holds a NUL character", repr(name)) from None
    if p.is_dir():
        raise FileFormatError(f"is a directory, not a {what}", name)
    if not stat.S_ISREG(st.st_mode):
        raise FileFormatError(_not_regular(st.st_mode, what), name)
    if st.st_size > max_bytes:
        raise FileFormatError(
            f"{what} is {st.st_size / 2**20:.1f} MiB; the limit is {max_bytes / 2**20:g} MiB", name
        )
    try:
        # O_NONBLOCK: should the path have become a FIFO since the stat, opening it must not wait
        # for a writer; fstat on the open file then refuses it.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise FileFormatError(f"cannot read {what}: {exc.strerror or exc}", name) from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise FileFormatError(_not_regular(st.st_mode, what), name)
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise FileFormatError(f"cannot read {what}: {exc.strerror or exc}", name) from None
    if len(data) > max_bytes:
        raise FileFormatError(f"{what} is larger than the {max_bytes / 2**20:g} MiB limit", name)
    return decode_text(data, name, what=what)


def _not_regular(mode: int, what: str) -> str:
    kinds = (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    kind = next((k for test, k in kinds if test(mode)), "not a regular file")
    return f"is {kind}, not a regular {what}; only regular files are read (save the data to a file)"


def decode_text(data: bytes, name: str = "", *, what: str = "file") -> str:
    """Decode bytes as UTF-8 text (BOM allowed); binary data → FileFormatError with its line."""
    if b"\x00" in data:
        line = data[: data.index(b"\x00")].count(b"\n") + 1
        raise FileFormatError(
            f"contains NUL bytes: this is a binary file, not a text {what}", _at(name, line)
        )
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise FileFormatError(
            f"is not UTF-8 text (bad byte 0x{data[exc.start]:02x} at offset {exc.start}); "
            f"save the {what} as UTF-8",
            _at(name, line),
        ) from None
    return text


def _at(name: str, line: int) -> str:
    return f"{name}:{line}" if name else f"line {line}"


def _reject_constant(token: str) -> float:
    raise _JsonConstantError(token)


class _JsonConstantError(ValueError):
    def __init__(self, token: str) -> None:
        super().__init__(token)
        self.token = token


def _checked_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _JsonConstantError(text)
    return v


class _TooManyObjectsError(ValueError):
    pass


def parse_json(text: str, name: str = "", *, max_objects: int = MAX_JSON_OBJECTS) -> Any:
    """Parse strict JSON: no NaN / Infinity literals, no overflowing numbers, bounded depth and
    at most ``max_objects`` objects (so an absurd file is refused while parsing, before any
    model is built).

    Errors are :class:`~ikcore.errors.FileFormatError` located at ``file:line:column``.
    """
    count = 0

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        nonlocal count
        count += 1
        if count > max_objects:
            raise _TooManyObjectsError
        return dict(items)

    try:
        data = json.loads(
            text, parse_constant=_reject_constant, parse_float=_checked_float, object_pairs_hook=pairs
        )
    except _TooManyObjectsError:
        raise FileFormatError(
            f"JSON holds more than {max_objects} objects; scenes this large are not supported "
            f"(at most {MAX_BODIES} bodies)",
            name or "JSON",
        ) from None
    except _JsonConstantError as exc:
        line, col = _find_token(text, exc.token)
        raise FileFormatError(
            f"the number {exc.token} is not allowed (JSON numbers must be finite; "
            "use null for 'unlimited' limits)",
            f"{name}:{line}:{col}" if name else f"line {line}:{col}",
        ) from None
    except json.JSONDecodeError as exc:
        raise FileFormatError(
            f"malformed JSON: {exc.msg}", f"{name}:{exc.lineno}:{exc.colno}" if name else f"line {exc.lineno}"
        ) from None
    except RecursionError:
        raise FileFormatError("JSON is nested too deeply", name or "JSON") from None
    except ValueError as exc:  # e.g. an integer with too many digits
        raise FileFormatError(f"malformed JSON: {exc}", name or "JSON") from None
    bad = tree_problem(data)
    if bad is not None:
        where, msg = bad
        raise FileFormatError(msg, f"{name}: {where}" if name else where)
    return data


def _find_token(text: str, token: str) -> tuple[int, int]:
    i = text.find(token)
    if i < 0:
        return 1, 1
    line = text.count("\n", 0, i) + 1
    return line, i - (text.rfind("\n", 0, i) + 1) + 1
