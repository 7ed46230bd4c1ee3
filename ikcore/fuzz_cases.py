"""The fuzzer's cases (:mod:`ikcore.fuzz` runs them): seed files, mutations, fixed hostile files.

:func:`seeds` collects every shipped preset scene (``assets/scenes``), the scenes, URDFs and DH
files of ``tests/data`` and ``assets/robots``. :func:`cases` yields reproducible :class:`Case` objects
(the same for the same seed): first the :data:`SPECIAL` hostile files (a FIFO, a symlink to
``/dev/zero`` named ``.urdf``, a directory, empty files, a ``.xacro``), then one mutation of a seed
each — as a JSON tree (:func:`mutate_tree`: deleted keys and elements, type swaps,
:data:`HOSTILE_NUMBERS` / :data:`HOSTILE_VALUES`, deep nesting, lone surrogates, duplicated
elements, unknown keys) or as text (:func:`mutate_bytes`: :data:`HOSTILE_TOKENS` for number
tokens, lines deleted or duplicated, flipped bytes, deleted spans, :data:`INSERTS`, truncation,
invalid UTF-8).
"""

from __future__ import annotations

import copy
import json
import math
import random
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import IkError

__all__ = ["Case", "cases", "mutate_bytes", "mutate_tree", "seeds"]

ROOT = Path(__file__).resolve().parents[1]

#: Numbers the fuzzer puts where numbers (or anything) were.
HOSTILE_NUMBERS: tuple[Any, ...] = (
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e100,
    -1e100,
    1e7,
    -1.0,
    -1e-300,
    0,
    -0.0,
    5e-324,
    2**63,
    10**400,
    179.9999,
    1e6,
)
#: Other values for type swaps.
HOSTILE_VALUES: tuple[Any, ...] = (
    None,
    True,
    False,
    "",
    "x",
    "\ud800",
    "tip\udfff",
    [],
    {},
    [1, 2, 3],
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    {"xyz": [0, 0, 1e308]},
    {"rpy": [math.nan, 0, 0]},
    "revolute",
    "prismatic",
    "free",
    "fixed",
    "panda",
    "lm",
    "fabrik",
)
#: Text tokens swapped in for a number in a file.
HOSTILE_TOKENS = ("NaN", "nan", "inf", "-inf", "1e308", "-1e308", "1e100", "1e999", "-5", "0", "1e7", "x", "")
#: Byte strings inserted into a file.
INSERTS = (
    b"<",
    b">",
    b'"',
    b"{",
    b"}",
    b"[",
    b"]",
    b",",
    b":",
    b"NaN",
    b"-1e999",
    b"\x00",
    b"\xff",
    b"\xed\xa0\x80",  # a surrogate encoded as UTF-8 (invalid)
    b'"\\ud800"',
    b"&lol;",
    b"<!ENTITY x 'y'>",
    b"null",
    b"  ",
    b"0",
    b"[" * 70 + b"]" * 70,
    b"\n",
)


@dataclass(frozen=True)
class Case:
    """One fuzz case: what it mutates and how (for the report), and its input."""

    index: int
    kind: str
    """"dict", "scene", "urdf", "dh", "dh_json" or "special"."""
    seed: str
    """the seed file's name."""
    mutations: tuple[str, ...]
    data: Any
    """the mutated tree (dict cases) or bytes (file cases); for "special", the file's name."""
    suffix: str = ".json"
    folder: str = "."
    """where the case's file is written, relative to the run's copy of the repository (the
    seed's own folder, so its relative references resolve)."""


# -- seeds -------------------------------------------------------------------------------------------


def seeds(root: Path = ROOT) -> dict[str, list[Path]]:
    """The seed files by kind: ``scene``, ``urdf``, ``dh``, ``dh_json`` (and ``lesson`` when
    ``assets/lessons`` exists). Missing folders are skipped (an installed package has no tests/)."""
    data, robots = root / "tests" / "data", root / "assets" / "robots"
    scenes = sorted((root / "assets" / "scenes").glob("*.json"))
    scenes += [p for p in sorted(data.glob("*.json")) if _is_scene(p)]
    out = {
        "scene": scenes,
        "urdf": sorted(data.glob("*.urdf")),
        "dh": sorted(robots.glob("*.dh")),
        "dh_json": sorted(robots.glob("*.dh.json")),
    }
    out = {k: [p for p in v if _loads(p)] for k, v in out.items()}
    # lessons are not scenes (their loader is the app's, app.features.lesson_format): they are fuzzed as
    # the JSON files they are, through open_file, which must refuse them with a typed error
    out["lesson"] = sorted((root / "assets" / "lessons").glob("*.json"))
    return {k: v for k, v in out.items() if v}


def _loads(p: Path) -> bool:
    """Seeds must open as they are (a scene pointing at a robot outside the repository does not)."""
    from .io.opening import open_file

    try:
        open_file(p)
    except IkError:
        return False
    return True


def _is_scene(p: Path) -> bool:
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(d, dict) and "version" in d and d.get("format") != "dh"


# -- mutations ---------------------------------------------------------------------------------------


def _paths(obj: Any, max_depth: int = 40) -> list[tuple]:
    """Every path (tuple of keys / indices) into a tree, iteratively, at most ``max_depth`` deep."""
    out: list[tuple] = []
    stack: list[tuple[Any, tuple]] = [(obj, ())]
    while stack:
        o, prefix = stack.pop()
        out.append(prefix)
        if len(prefix) >= max_depth:
            continue
        if isinstance(o, dict):
            stack.extend((v, (*prefix, k)) for k, v in o.items())
        elif isinstance(o, list):
            stack.extend((v, (*prefix, i)) for i, v in enumerate(o))
    return out


def _nest(value: Any, depth: int, rng: random.Random) -> Any:
    for _ in range(depth):
        value = [value] if rng.random() < 0.5 else {"x": value}
    return value


def mutate_tree(data: Any, rng: random.Random, n_ops: int | None = None) -> tuple[Any, tuple[str, ...]]:
    """A mutated deep copy of a JSON tree and the list of what was done."""
    d = copy.deepcopy(data)
    done: list[str] = []
    for _ in range(n_ops or rng.randint(1, 4)):
        paths = [q for q in _paths(d) if q]  # (never the root itself)
        if not paths:
            break
        path = rng.choice(paths)
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        old = parent[key]
        where = "$" + "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in path)
        r = rng.random()
        if isinstance(old, (int, float)) and not isinstance(old, bool) and r < 0.45:
            factor = rng.choice([-1.0, 1e6, 1e100, 1e308, None, None, math.nan])
            try:
                new = rng.choice(HOSTILE_NUMBERS) if factor is None else old * factor
            except OverflowError:  # an int of 400 digits times a float
                new = math.inf
            parent[key] = new
            done.append(f"{where}: number {old!r} -> {new!r}")
        elif r < 0.55:
            del parent[key]
            done.append(f"{where}: deleted")
        elif r < 0.7:
            parent[key] = copy.deepcopy(rng.choice(HOSTILE_NUMBERS + HOSTILE_VALUES))
            done.append(f"{where}: -> {parent[key]!r}"[:120])
        elif r < 0.75:
            depth = rng.choice([70, 1000])
            parent[key] = _nest(old, depth, rng)
            done.append(f"{where}: nested {depth} deep")
            break  # the last operation: the tree is now too deep to walk again cheaply
        elif r < 0.8:
            parent[key] = [] if isinstance(old, list) else {} if isinstance(old, dict) else []
            done.append(f"{where}: emptied")
        elif r < 0.86 and isinstance(parent, dict):
            bad = rng.choice(["\ud800", "x\udc00", "zz", ""])
            parent[bad] = copy.deepcopy(old)
            done.append(f"{where}: extra key {bad!r}")
        elif r < 0.9 and isinstance(old, str):
            parent[key] = old + rng.choice(["\ud800", "\udfff", "\n", "é", " ", "\x00"])
            done.append(f"{where}: string {parent[key]!r}")
        elif isinstance(parent, list):
            parent.insert(key, copy.deepcopy(old))
            done.append(f"{where}: duplicated")
        else:
            parent[key] = [old] if rng.random() < 0.5 else {"x": old}
            done.append(f"{where}: wrapped")
    return d, tuple(done)


_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def mutate_bytes(data: bytes, rng: random.Random, n_ops: int | None = None) -> tuple[bytes, tuple[str, ...]]:
    """Mutated file bytes and the list of what was done."""
    b = bytearray(data)
    done: list[str] = []
    for _ in range(n_ops or rng.randint(1, 3)):
        if not b:
            break
        r = rng.random()
        if r < 0.4:
            nums = list(_NUMBER.finditer(bytes(b)))
            if nums:
                m = rng.choice(nums)
                tok = rng.choice(HOSTILE_TOKENS).encode()
                b[m.start() : m.end()] = tok
                done.append(f"number {m.group().decode()} at {m.start()} -> {tok.decode()!r}")
                continue
        i = rng.randrange(len(b))
        if r < 0.5:
            lines = bytes(b).split(b"\n")
            k = rng.randrange(len(lines))
            if rng.random() < 0.5:
                del lines[k]
                done.append(f"line {k + 1} deleted")
            else:
                lines.insert(k, lines[k])
                done.append(f"line {k + 1} duplicated")
            b = bytearray(b"\n".join(lines))
        elif r < 0.6:
            b[i] ^= 1 << rng.randrange(8)
            done.append(f"bit flipped at {i}")
        elif r < 0.72:
            n = rng.randint(1, 40)
            del b[i : i + n]
            done.append(f"{n} bytes deleted at {i}")
        elif r < 0.88:
            tok = rng.choice(INSERTS)
            b[i:i] = tok
            done.append(f"inserted {tok[:12]!r} at {i}")
        elif r < 0.94:
            del b[i:]
            done.append(f"truncated at {i}")
        else:
            j = min(len(b), i + rng.randint(1, 200))
            b[j:j] = b[i:j]
            done.append(f"bytes {i}..{j} duplicated")
    return bytes(b), tuple(done)


def _rel(folder: Path) -> str:
    try:
        return folder.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return "."


def _dumps(tree: Any) -> bytes | None:
    """JSON text of a mutated tree as a file would hold it (NaN written as NaN, surrogates as
    ``\\ud800`` escapes); None when the tree is too deep for the encoder."""
    try:
        return json.dumps(tree, allow_nan=True).encode("ascii")  # (indenting 1000 levels is slow)
    except (RecursionError, ValueError, OverflowError):
        return None


# -- cases -------------------------------------------------------------------------------------------


SPECIAL = (
    "fifo.json",
    "zero.urdf",
    "folder.json",
    "empty.json",
    "robot.urdf.xacro",
    "empty.urdf",
    "blank.dh",
)


def cases(n: int, seed: int, seed_files: dict[str, list[Path]] | None = None) -> Iterator[Case]:
    """``n`` cases, the same for the same ``seed`` (and seed files): the fixed hostile files
    first, then mutations cycling through dict / scene / urdf / dh kinds."""
    rng = random.Random(seed)
    files = seed_files if seed_files is not None else seeds()
    trees = {
        p: json.loads(p.read_text(encoding="utf-8"))
        for k in ("scene", "dh_json", "lesson")
        for p in files.get(k, [])
    }
    blobs = {p: p.read_bytes() for ps in files.values() for p in ps}
    plan = [
        k
        for k in ("dict", "scene", "urdf", "dh", "dict", "scene", "urdf", "dh_json")
        if k == "dict" or files.get(k)
    ]
    if "lesson" in files:
        plan.append("lesson")
    for i in range(n):
        if i < len(SPECIAL):
            yield Case(i, "special", SPECIAL[i], ("hostile file",), SPECIAL[i], Path(SPECIAL[i]).suffix)
            continue
        kind = plan[i % len(plan)]
        if kind == "dict":
            p = rng.choice(files["scene"])
            tree, done = mutate_tree(trees[p], rng)
            yield Case(i, "dict", p.name, done, tree, folder=_rel(p.parent))
            continue
        p = rng.choice(files[kind])
        suffix = ".dh.json" if kind == "dh_json" else ".json" if kind in ("scene", "lesson") else "." + kind
        blob: bytes | None = None
        if p in trees and rng.random() < 0.5:
            tree, done = mutate_tree(trees[p], rng)
            blob = _dumps(tree)
        if blob is None:
            blob, done = mutate_bytes(blobs[p], rng)
        yield Case(i, kind, p.name, done, blob, suffix, _rel(p.parent))
