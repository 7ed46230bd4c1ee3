"""Located problems of the loaders: collect every problem of a file with its place, then raise one.

:class:`FileProblemsError` (a :class:`~ikcore.errors.FileFormatError` listing ``(location,
message)`` pairs), :class:`Problems` (the collector with its typed JSON getters: numbers,
vectors, rotations, transforms, field checks) and :func:`tree_problem` (the depth, key, Unicode
and finiteness rules every JSON-like tree meets before anything walks it). A place is ``file:line``
for XML and text tables, a JSON path such as ``$.model.bodies[3].joint.axis`` for JSON.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError
from ..model import MAX_LENGTH, MAX_REACH
from ..spatial import make_transform

__all__ = [
    "MAX_JSON_DEPTH",
    "FileProblemsError",
    "Problems",
    "problems_of",
    "tree_problem",
    "unicode_problem",
]


Array = NDArray[np.float64]


#: Deepest JSON nesting accepted (a scene needs about 6 levels).
MAX_JSON_DEPTH = 64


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
    as a parsed file (which :func:`~ikcore.io._reading.parse_json` checks the same way).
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
