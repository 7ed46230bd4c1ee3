"""A seeded mutation fuzzer over every file the loaders read: ``python -m ikcore.fuzz``.

::

    python -m ikcore.fuzz [--long] [--seed N] [--cases N] [--show K] [--jobs J]

Seeds: every shipped preset scene (``assets/scenes``), the scenes, URDFs and DH files of
``tests/data`` and ``assets/robots`` (lesson files join once they exist). Each case mutates one
seed — as a JSON tree (deleted keys and elements, type swaps, NaN / ±inf / huge / negative /
tiny numbers, empty lists, nesting 70 or 1,000 levels deep, lone surrogates such as ``"\\ud800"``
in strings and keys, duplicated elements, unknown keys) or as text (a number token swapped for
NaN / 1e308 / ..., a line deleted or duplicated, a byte flipped, a span deleted, a token
inserted, truncation, invalid UTF-8) — and opens it the way a user would:

* ``dict``: :func:`~ikcore.io.scene.scene_from_dict` on the mutated tree (a script's path);
* ``scene`` / ``urdf`` / ``dh`` files: the mutated text written to a file and opened with
  :func:`~ikcore.io.opening.open_file` — the one loader behind ``ikplay check``, ``ikplay render``
  and the window;
* a few fixed hostile files: a FIFO, a symlink to ``/dev/zero`` named ``.urdf``, a directory,
  an empty file, a ``.xacro``.

Every case must end in one of two ways:

* **refused**: an :class:`~ikcore.errors.IkError` whose message names the place (a
  :class:`~ikcore.errors.FileFormatError` with a location in the file); or
* **accepted**: the scene then works — one solve with the scene's own solver and parameters
  (iterations capped at the window's per-frame 100), finite forward kinematics at the start pose
  and the answer, ``Model.random_q``, the reach sphere of (up to 8) sites, ``check``'s summary line
  and every name encodable as UTF-8, and Save → Open (``scene_to_dict`` → JSON text →
  ``scene_from_dict``) giving the scene back; plus, in the test suite, a headless render
  (``on_accepted``: this module never imports the viewer).

The report counts cases, refused-typed, accepted-ok, untyped exceptions (anything but an
IkError, or an IkError without a location) and accepted-but-broken; the last two must be 0
(exit status 1 otherwise). ``--long`` runs 50,000 cases; the default (the CI size) 2,000.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import random
import re
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FileFormatError, IkError

__all__ = ["Case", "FuzzReport", "exercise", "main", "run", "seeds"]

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


@dataclass
class FuzzReport:
    """Counts of one run. ``untyped`` and ``broken`` hold (case, traceback) for the first few."""

    cases: int = 0
    refused: int = 0
    accepted: int = 0
    untyped: list[tuple[Case, str]] = field(default_factory=list)
    broken: list[tuple[Case, str]] = field(default_factory=list)
    by_kind: Counter = field(default_factory=Counter)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when no case escaped untyped and no accepted case broke."""
        return not self.untyped and not self.broken

    def summary(self) -> str:
        """One line of counts (the figures the issue asks for)."""
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(self.by_kind.items()))
        return (
            f"cases {self.cases}: refused-typed {self.refused}, accepted-ok {self.accepted}, "
            f"untyped exceptions {len(self.untyped)}, accepted-but-broken {len(self.broken)} "
            f"({kinds}; {self.seconds:.1f} s)"
        )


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


# -- running one case --------------------------------------------------------------------------------


def exercise(scene: Any, base_dir: Path | None = None) -> None:
    """Use an accepted scene as the window would (without drawing); raise on anything broken.

    One solve with the scene's solver and parameters from its start pose (iterations capped at
    the window's per-frame 100), finite forward kinematics at the start and the answer,
    ``random_q``, the reach sphere of (up to 8) sites, check's summary and every name as UTF-8, and
    Save → Open returning an equivalent scene.
    """
    from . import solvers
    from .io._writing import dumps_json
    from .io.check import _scene_summary
    from .io.scene import scene_from_dict, scene_to_dict
    from .kinematics import forward_kinematics, reach_sphere, site_positions

    m = scene.model
    q0 = m.clip_to_limits(scene.start_q)
    kin = forward_kinematics(m, q0)
    _finite("FK at the start pose", kin.T_world_frame)
    _finite("sites at the start pose", site_positions(m, kin))
    _finite("random_q", m.random_q(np.random.default_rng(0), 4))
    for s in range(min(m.ns, 8)):
        c, r = reach_sphere(m, s)  # r = inf: unbounded (a free root, an unlimited slider)
        _finite(f"reach sphere centre of site {m.site_names[s]!r}", c)
        if math.isnan(r) or r < 0:
            raise AssertionError(f"reach sphere radius of site {m.site_names[s]!r} is {r!r}")
    _scene_summary(Path("fuzz.json"), scene).encode("utf-8")
    for name in (scene.name, scene.description, m.name, *m.body_names, *m.site_names, *m.dof_names):
        name.encode("utf-8")
    if scene.goals:
        problem = scene.problem()
        problem = replace(problem, max_iterations=min(problem.max_iterations, 100))
        info = solvers.get_solver(scene.solver)
        known = {f for f in info.params_type.__dataclass_fields__}
        params = info.params_type(**{k: v for k, v in scene.solver_params.items() if k in known})
        res = solvers.solve(problem, q0, params)
        _finite("the solution q", res.q)
        _finite("the solution's site positions", site_positions(m, forward_kinematics(m, res.q)))
        for what, v in (("position error", res.position_error), ("orientation error", res.orientation_error)):
            if not math.isfinite(v):
                raise AssertionError(f"{what} is {v!r} (status {res.status})")
    base = scene.source.parent if scene.source else base_dir
    text = dumps_json(scene_to_dict(scene, relative_to=base))
    text.encode("utf-8")
    back = scene_from_dict(json.loads(text), location="saved.json", base_dir=base, source=scene.source)
    if back.model.nq != m.nq or len(back.goals) != len(scene.goals):
        raise AssertionError("Save -> Open changed the scene")


def _finite(what: str, a: Any) -> None:
    arr = np.asarray(a, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise AssertionError(f"{what} is not finite")


def _located(exc: IkError, location: str) -> bool:
    """True when the refusal names its place: a FileFormatError located in the case's file."""
    from .io._problems import problems_of

    if not isinstance(exc, FileFormatError):
        return False
    probs = problems_of(exc)
    # every problem located (a referenced file's problems name that file), the first in this one
    return probs[0][0].startswith(location) and all(loc and msg for loc, msg in probs)


def _special(name: str, folder: Path) -> Path:
    p = folder / name
    if p.exists() or p.is_symlink():
        return p
    if name == "fifo.json":
        if hasattr(os, "mkfifo"):
            os.mkfifo(p)
        else:  # Windows: no FIFOs; an empty file stands in
            p.write_bytes(b"")
    elif name == "zero.urdf":
        if Path("/dev/zero").exists():
            p.symlink_to("/dev/zero")
        else:
            p.write_bytes(b"")
    elif name == "folder.json":
        p.mkdir()
    elif name.endswith(".xacro"):
        p.write_text('<robot xmlns:xacro="http://ros.org/wiki/xacro" name="r"></robot>\n')
    else:
        p.write_bytes(b"")
    return p


def run_case(
    case: Case, folder: Path, on_accepted: Callable[[Any, Case], None] | None = None
) -> tuple[str, str]:
    """``("refused" | "accepted" | "untyped" | "broken", detail)`` for one case."""
    from .io.opening import open_file
    from .io.scene import scene_from_dict

    folder = folder / case.folder
    if case.kind == "dict":
        location = "fuzz.json"
        load: Callable[[], Any] = lambda: scene_from_dict(case.data, location=location, base_dir=folder)  # noqa: E731
    else:
        if case.kind == "special":
            path = _special(case.data, folder)
        else:
            path = folder / f"case{case.suffix}"
            path.write_bytes(case.data)
        location = str(path)
        load = lambda: open_file(path)  # noqa: E731
    try:
        scene = load()
    except IkError as exc:
        if _located(exc, location):
            return "refused", ""
        return "untyped", f"{type(exc).__name__} without a location in {location!r}: {exc}"[:2000]
    except Exception:  # the point of the fuzzer: anything else is a bug
        return "untyped", traceback.format_exc(limit=-6)
    try:
        exercise(scene, folder)
        if on_accepted is not None:
            on_accepted(scene, case)
    except Exception:  # an accepted scene that does not work
        return "broken", traceback.format_exc(limit=-6)
    return "accepted", ""


def run(
    n: int = 2000,
    seed: int = 0,
    *,
    on_accepted: Callable[[Any, Case], None] | None = None,
    keep: int = 20,
    seed_files: dict[str, list[Path]] | None = None,
    progress: Callable[[FuzzReport], None] | None = None,
    shard: tuple[int, int] = (0, 1),
) -> FuzzReport:
    """Run ``n`` cases from ``seed``; returns the counts (the first ``keep`` failures of each
    class with their tracebacks). ``on_accepted(scene, case)`` is called for every accepted
    case (the test suite renders there); an exception it raises counts as broken.
    ``shard=(k, m)`` runs only the cases whose index is k modulo m (see ``--jobs``)."""
    report = FuzzReport()
    t0 = time.perf_counter()
    files = seed_files if seed_files is not None else seeds()
    files.setdefault("special", [])
    with tempfile.TemporaryDirectory(prefix="ikplay-fuzz-") as tmp:
        folder = Path(tmp)
        for ps in files.values():  # a copy of the seeds where they lie, for relative references
            for p in ps:
                dest = folder / _rel(p.parent) / p.name
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(p.read_bytes())
        for case in cases(n, seed, files):
            if case.index % shard[1] != shard[0]:
                continue
            outcome, detail = run_case(case, folder, on_accepted)
            report.cases += 1
            report.by_kind[case.kind] += 1
            if outcome == "refused":
                report.refused += 1
            elif outcome == "accepted":
                report.accepted += 1
            else:
                bucket = report.untyped if outcome == "untyped" else report.broken
                bucket.append((case, detail) if len(bucket) < keep else (case, ""))
            if progress is not None and report.cases % 1000 == 0:
                report.seconds = time.perf_counter() - t0
                progress(report)
    report.seconds = time.perf_counter() - t0
    return report


def _shard(args: tuple[int, int, int, int]) -> FuzzReport:
    n, seed, k, m = args
    return run(n, seed, shard=(k, m), progress=_progress if k == 0 and n >= 5000 else None)


def _progress(r: FuzzReport) -> None:
    print(f"  ... {r.summary()}", file=sys.stderr, flush=True)


def run_parallel(n: int, seed: int, jobs: int) -> FuzzReport:
    """:func:`run` split over ``jobs`` processes (the same cases; the counts are summed)."""
    if jobs <= 1:
        return run(n, seed, progress=_progress if n >= 5000 else None)
    import multiprocessing

    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        parts = pool.map(_shard, [(n, seed, k, jobs) for k in range(jobs)])
    out = FuzzReport()
    for r in parts:
        out.cases += r.cases
        out.refused += r.refused
        out.accepted += r.accepted
        out.untyped += r.untyped
        out.broken += r.broken
        out.by_kind += r.by_kind
    out.seconds = time.perf_counter() - t0
    return out


def describe(case: Case, detail: str) -> str:
    """A failure for the report: the case, its mutations and the traceback."""
    head = f"case {case.index} ({case.kind}, seed {case.seed}): " + "; ".join(case.mutations)
    return head + ("\n" + detail.rstrip() if detail else "")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m ikcore.fuzz``: run the fuzzer, print the counts; exit 1 on any failure."""
    ap = argparse.ArgumentParser(prog="python -m ikcore.fuzz", description=__doc__.split("\n\n")[0])
    ap.add_argument("--long", action="store_true", help="50,000 cases (default: 2,000, the CI size)")
    ap.add_argument("--cases", type=int, default=None, metavar="N", help="number of cases")
    ap.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    ap.add_argument("--show", type=int, default=5, metavar="K", help="failures to print per class")
    ap.add_argument("--jobs", type=int, default=1, metavar="J", help="worker processes (default 1)")
    args = ap.parse_args(argv)
    n = args.cases if args.cases is not None else 50_000 if args.long else 2000
    report = run_parallel(n, args.seed, max(1, args.jobs))
    print(report.summary())
    for title, items in (("untyped", report.untyped), ("accepted-but-broken", report.broken)):
        for case, detail in items[: args.show]:
            print(f"\n{title}: {describe(case, detail)}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
