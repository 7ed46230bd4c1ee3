"""Shared helpers of the loaders: safe file reading, strict JSON, problem collection, a JSON writer.

Every loader is a pure function of its input: it reads, validates and returns new objects, or
raises an :class:`~ikcore.errors.IkError` subclass naming the file and the place (``file:line``
for XML and text tables, a JSON path such as ``$.model.bodies[3].joint.axis`` for JSON).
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
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError, InputError, SaveError
from ..model import MAX_BODIES, MAX_LENGTH, MAX_REACH
from ..spatial import make_transform

__all__ = [
    "MAX_FILE_BYTES",
    "FileProblemsError",
    "Problems",
    "dumps_json",
    "parse_json",
    "read_text",
    "tree_problem",
]

Array = NDArray[np.float64]

#: Largest file any loader reads (bytes). Bigger files are rejected before reading.
MAX_FILE_BYTES = 20 * 1024 * 1024

#: Deepest JSON nesting accepted (a scene needs about 6 levels).
MAX_JSON_DEPTH = 64

#: Most JSON objects ``{...}`` one file may hold (a 10 000-body scene needs about 50 000).
MAX_JSON_OBJECTS = 200_000


class FileProblemsError(FileFormatError):
    """One or more problems found in one file. ``problems`` lists ``(location, message)`` pairs.

    ``location`` (inherited) is the first problem's location; ``str(err)`` lists every problem,
    one per line, each as ``location: message``.
    """

    def __init__(self, problems: Iterable[tuple[str, str]]) -> None:
        self.problems: tuple[tuple[str, str], ...] = tuple(problems)
        if not self.problems:
            self.problems = (("", "unknown problem"),)
        lines = [f"{loc}: {msg}" if loc else msg for loc, msg in self.problems]
        text = lines[0] if len(lines) == 1 else f"{len(lines)} problems:\n  " + "\n  ".join(lines)
        super().__init__(text, "")
        self.location = self.problems[0][0]


def problems_of(exc: FileFormatError) -> tuple[tuple[str, str], ...]:
    """The ``(location, message)`` list of any FileFormatError (one entry for a plain one)."""
    if isinstance(exc, FileProblemsError):
        return exc.problems
    msg = str(exc)
    loc = getattr(exc, "location", "")
    if loc and msg.startswith(loc + ": "):
        msg = msg[len(loc) + 2 :]
    return ((loc, msg),)


class Problems:
    """Collects problems found while validating one file (so a check can report them all)."""

    def __init__(self, file: str = "") -> None:
        self.file = file
        self.items: list[tuple[str, str]] = []

    def loc(self, where: str) -> str:
        """``file: where`` (or ``where`` alone when there is no file name)."""
        if self.file and where:
            return f"{self.file}: {where}" if where.startswith("$") else f"{self.file}:{where}"
        return self.file or where

    def add(self, where: str, message: str) -> None:
        """Record one problem at ``where`` (a JSON path like ``$.goals[0]`` or a line number)."""
        self.items.append((self.loc(where), message))

    def extend(self, exc: FileFormatError) -> None:
        """Record every problem of an error raised by a nested loader."""
        self.items.extend(problems_of(exc))

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        """Raise :class:`FileProblemsError` listing everything collected, if anything was."""
        if self.items:
            raise FileProblemsError(self.items)

    # -- typed getters: each records a problem and returns None when the value is unusable ---------
    def number(
        self,
        value: object,
        where: str,
        *,
        minimum: float | None = None,
        positive: bool = False,
        maximum: float | None = None,
        bound: float | None = None,
    ) -> float | None:
        """A finite float (JSON int or float, not bool); optionally ``>= minimum`` / ``> 0`` /
        ``<= maximum`` / within ``±bound``."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(where, f"must be a number, got {_describe(value)}")
            return None
        try:
            v = float(value)
        except OverflowError:
            self.add(where, "number is too large")
            return None
        if not math.isfinite(v):
            self.add(where, f"must be finite, got {v!r}")
            return None
        if positive and not v > 0:
            self.add(where, f"must be > 0, got {v!r}")
            return None
        if minimum is not None and v < minimum:
            self.add(where, f"must be >= {minimum}, got {v!r}")
            return None
        if maximum is not None and v > maximum:
            self.add(where, f"must be <= {maximum:g}, got {v!r}")
            return None
        if bound is not None and abs(v) > bound:
            self.add(where, f"{v!r} is out of range: must lie within ±{bound:g}")
            return None
        return v

    def integer(
        self, value: object, where: str, *, minimum: int | None = None, maximum: int | None = None
    ) -> int | None:
        """A JSON integer (not bool), optionally within ``[minimum, maximum]``."""
        if isinstance(value, bool) or not isinstance(value, int):
            self.add(where, f"must be an integer, got {_describe(value)}")
            return None
        if minimum is not None and value < minimum:
            self.add(where, f"must be >= {minimum}, got {_describe(value)}")
            return None
        if maximum is not None and value > maximum:
            self.add(where, f"must be <= {maximum}, got {_describe(value)}")
            return None
        return value

    def string(self, value: object, where: str, *, nonempty: bool = True) -> str | None:
        """A (non-empty) string."""
        if not isinstance(value, str):
            self.add(where, f"must be a string, got {_describe(value)}")
            return None
        if nonempty and not value.strip():
            self.add(where, "must be a non-empty string")
            return None
        bad = unicode_problem(value)
        if bad:
            self.add(where, bad)
            return None
        return value

    def boolean(self, value: object, where: str) -> bool | None:
        """A JSON true/false."""
        if not isinstance(value, bool):
            self.add(where, f"must be true or false, got {_describe(value)}")
            return None
        return value

    def mapping(self, value: object, where: str) -> dict[str, Any] | None:
        """A JSON object."""
        if not isinstance(value, dict):
            self.add(where, f"must be an object {{...}}, got {_describe(value)}")
            return None
        return value

    def array(self, value: object, where: str, *, max_len: int | None = None) -> list[Any] | None:
        """A JSON array (optionally at most ``max_len`` long)."""
        if not isinstance(value, list):
            self.add(where, f"must be an array [...], got {_describe(value)}")
            return None
        if max_len is not None and len(value) > max_len:
            self.add(where, f"has {len(value)} entries; at most {max_len} are allowed")
            return None
        return value

    def vector(self, value: object, where: str, n: int, *, bound: float | None = None) -> Array | None:
        """An array of exactly ``n`` finite numbers (each within ``±bound`` when given)."""
        arr = self.array(value, where)
        if arr is None:
            return None
        if len(arr) != n:
            self.add(where, f"must have {n} numbers, got {len(arr)}")
            return None
        out = [self.number(v, f"{where}[{i}]", bound=bound) for i, v in enumerate(arr)]
        if any(v is None for v in out):
            return None
        return np.array(out, dtype=float)

    def matrix(self, value: object, where: str, rows: int, cols: int) -> Array | None:
        """An array of ``rows`` arrays of ``cols`` finite numbers."""
        arr = self.array(value, where)
        if arr is None:
            return None
        if len(arr) != rows:
            self.add(where, f"must be a {rows}x{cols} matrix ({rows} rows), got {len(arr)} rows")
            return None
        out = [self.vector(r, f"{where}[{i}]", cols) for i, r in enumerate(arr)]
        if any(r is None for r in out):
            return None
        return np.array(out, dtype=float)

    def rotation(self, value: object, where: str) -> Array | None:
        """A rotation: a 3x3 matrix or ``{"rpy": [roll, pitch, yaw]}`` (radians, URDF order)."""
        if isinstance(value, dict):
            self.keys(value, where, required=("rpy",), optional=())
            rpy = self.vector(value.get("rpy"), f"{where}.rpy", 3) if "rpy" in value else None
            return None if rpy is None else make_transform(rpy=rpy)[:3, :3]
        R = self.matrix(value, where, 3, 3)
        if R is None:
            return None
        if not _is_rotation(R):
            self.add(where, "is not a rotation matrix (orthonormal with determinant +1)")
            return None
        return R

    def transform(self, value: object, where: str, *, target: bool = False) -> Array | None:
        """A rigid transform: a 4x4 matrix or ``{"xyz": [...], "rpy": [...]}`` (both optional).

        The translation (m) must lie within ±:data:`~ikcore.model.MAX_LENGTH` per coordinate (a
        placement), or ±:data:`~ikcore.model.MAX_REACH` for a ``target`` (a goal pose)."""
        limit = MAX_REACH if target else MAX_LENGTH
        if isinstance(value, dict):
            self.keys(value, where, required=(), optional=("xyz", "rpy"))
            xyz = self.vector(value["xyz"], f"{where}.xyz", 3, bound=limit) if "xyz" in value else np.zeros(3)
            rpy = self.vector(value["rpy"], f"{where}.rpy", 3) if "rpy" in value else None
            if xyz is None or ("rpy" in value and rpy is None):
                return None
            return make_transform(xyz, rpy)
        T = self.matrix(value, where, 4, 4)
        if T is None:
            return None
        if not _is_rotation(T[:3, :3]):
            self.add(where, "rotation part is not a rotation (orthonormal with determinant +1)")
            return None
        if not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0]):
            self.add(where, "last row must be [0, 0, 0, 1]")
            return None
        if np.any(np.abs(T[:3, 3]) > limit):
            self.add(
                where,
                f"translation {T[:3, 3].tolist()} m is out of range: each coordinate "
                f"must lie within ±{limit:g} m",
            )
            return None
        return T

    def keys(
        self, obj: Mapping[str, Any], where: str, *, required: Iterable[str], optional: Iterable[str]
    ) -> bool:
        """Report missing required and unknown fields of an object; True when all is well."""
        req = list(required)
        valid = [*req, *optional]
        ok = True
        for k in req:
            if k not in obj:
                self.add(f"{where}.{k}", "missing (required)")
                ok = False
        for k in obj:
            if k not in valid:
                self.add(f"{where}.{k}", f"unknown field {k!r}; valid fields: {', '.join(valid)}")
                ok = False
        return ok


def _is_rotation(R: Array) -> bool:
    if not np.all(np.abs(R) <= 1.0 + 1e-6):  # (also keeps R @ R.T from overflowing on 1e308)
        return False
    return bool(np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0)


def _describe(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        s = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {s!r}"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def unicode_problem(text: str) -> str:
    """Why ``text`` is not valid Unicode ("" when it is): a lone surrogate such as the JSON escape
    ``"\\ud800"`` decodes to a str that cannot be printed, drawn or written back as UTF-8."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        return (
            f"is not valid Unicode: a lone surrogate {text[exc.start]!r} at character {exc.start} "
            "(a JSON escape such as \\ud800 without its pair); use real UTF-8 text"
        )
    return ""


def tree_problem(obj: Any, root: str = "$", *, max_depth: int = MAX_JSON_DEPTH) -> tuple[str, str] | None:
    """The first ``(json_path, message)`` that makes a JSON-like tree unusable, or None.

    Checks, without recursion (so a 100 000-level tree is fine to inspect): nesting deeper than
    ``max_depth``, object keys that are not strings, strings or keys that are not valid
    Unicode, and NaN / infinite floats (which a parsed file cannot hold either). Every loader of dicts calls this first, so a dict from a script meets the same rules
    as a parsed file (which :func:`parse_json` checks the same way).
    """
    stack: list[tuple[Any, str, int]] = [(obj, root, 1)]
    while stack:
        o, path, d = stack.pop()
        if isinstance(o, str):
            bad = unicode_problem(o)
            if bad:
                return path, f"the string {bad}"
        elif isinstance(o, float) and not math.isfinite(o):
            return path, f"the number {o!r} is not allowed (JSON numbers are finite; null = unlimited)"
        elif isinstance(o, (dict, list, tuple)):
            if d > max_depth:
                return path, f"nested deeper than {max_depth} levels (a scene needs about 6)"
            if isinstance(o, dict):
                for k, v in o.items():
                    if not isinstance(k, str):
                        return path, f"object key {k!r} is not a string"
                    bad = unicode_problem(k)
                    if bad:
                        return path, f"the key {k!r} {bad}"
                    stack.append((v, f"{path}.{k}", d + 1))
            else:
                stack.extend((v, f"{path}[{i}]", d + 1) for i, v in enumerate(o))
    return None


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
