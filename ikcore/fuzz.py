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

The seeds, mutations and hostile files are built in :mod:`ikcore.fuzz_cases`; this module
opens each case and judges it (:func:`exercise`, :func:`run`), counts (:class:`FuzzReport`)
and is the command (:func:`main`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FileFormatError, IkError
from .fuzz_cases import Case, _rel, cases, seeds

__all__ = ["FuzzReport", "exercise", "main", "run"]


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
