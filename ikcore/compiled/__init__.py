"""The compiled kernels (numba) and the one place that sets the JIT up.

ikcore's hot loops — the Levenberg–Marquardt iteration (one problem, a batch, a traced run) on
a serial chain or on any tree with several goals (:mod:`ikcore.compiled._lm`), and the goal
evaluation of any tree (:mod:`ikcore.compiled._tree`) — are compiled by numba; the rest of
ikcore stays numpy. This module owns how they are compiled:

* **a per-user cache folder**, chosen here before numba is imported: ``$IKPLAY_CACHE_DIR`` if
  set, else ``$XDG_CACHE_HOME/ikplay/numba``, else ``~/.cache/ikplay/numba`` (a
  ``NUMBA_CACHE_DIR`` the user set is respected). The first start compiles the kernels once
  (tens of seconds on a slow machine, see ``make setup``'s warm step); every later process loads
  them from the cache in a fraction of a second.
* **a folder that cannot be written** (read-only home, a sandbox) is not an error: the kernels are
  then compiled in memory, in every process, and :func:`jit_status` says so. Importing ikcore
  never fails because of the cache.
* **numba is imported lazily**: ``import ikcore`` does not pay for it; the first solve that needs
  a kernel does (:func:`kernels`).

``python -m ikcore.compiled --warm`` compiles (or loads) every entry point and prints the time:
``make setup`` runs it, so the first window or test run does not compile. A program that wants
to show a "preparing solvers (once)" screen asks :func:`cache_is_warm` (cheap, never compiles)
and runs :func:`warm` (with a progress callback) in a thread.

**A cold compile in parallel processes**: with a writable cache and two cores or more,
:func:`warm` compiles in worker processes (:func:`_compile_parallel`), each one filling the shared
cache, and then loads everything from it. The work is split into jobs: first the large helpers a
module declares in ``HELPERS`` (each for exactly the argument types its entry points call it
with, so their compiles load it from the cache) and the entry points of the modules that declare
none, then the entry points of the modules that do. Wall time is then about the longest chain of
jobs instead of their sum.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["cache_dir", "cache_is_warm", "jit_status", "kernels", "njit", "warm"]

_STATE: dict[str, Any] = {}
_LOCK = threading.Lock()


def _candidate() -> Path:
    """The cache folder this user's processes share (not created here)."""
    own = os.environ.get("IKPLAY_CACHE_DIR")
    if own:
        return Path(own)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ikplay" / "numba"


def _writable(path: Path) -> bool:
    """``path`` exists (made if needed) and a file can be created in it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError:
        return False
    return True


def cache_dir() -> Path | None:
    """The folder numba caches compiled kernels in, or None when none is writable (the kernels
    are then compiled in memory). Decided once per process, before numba is imported."""
    if "dir" in _STATE:
        return _STATE["dir"]
    user = os.environ.get("NUMBA_CACHE_DIR")
    path = Path(user) if user else _candidate()
    ok = _writable(path)
    _STATE["dir"] = path if ok else None
    _STATE["why"] = "" if ok else f"cache folder {str(path)!r} is not writable: kernels compile in memory"
    if ok and not user:
        os.environ["NUMBA_CACHE_DIR"] = str(path)
    return _STATE["dir"]


def njit(*args: Any, parallel: bool = False, inner: bool = False) -> Any:
    """``numba.njit`` with ikcore's settings: cached on disk when :func:`cache_dir` is writable,
    ``nogil``, no ``fastmath`` (the kernels must give numpy's numbers to rounding).

    ``inner``: a helper only other kernels call, never Python — compiled without numba's
    reference counting (it allocates nothing; its callers hold its arrays) and without the
    Python and C wrappers. Both are code that numba would generate, type and optimise at every
    level of calls, for nothing: ~1.5 s of the cold compile."""
    cache = cache_dir() is not None
    import numba

    if cache:
        if numba.config.CACHE_DIR != os.environ.get("NUMBA_CACHE_DIR", numba.config.CACHE_DIR):
            # numba was imported before us: point its cache at the folder chosen here
            numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
        _content_locator()
    extra = {"_nrt": False, "no_cpython_wrapper": True, "no_cfunc_wrapper": True} if inner else {}
    return numba.njit(*args, cache=cache, nogil=True, parallel=parallel, error_model="numpy", **extra)


#: The kernel modules, compiled in this order by :func:`warm` (each has a ``SIGNATURES`` table);
#: one with ``LAZY = True`` (a solver's own: FABRIK's, the analysis' sweep) only when it is first
#: asked for (:func:`lazy_kernels`) or by :func:`warm`, never by :func:`kernels`.
_MODULES = ("_lm", "_tree", "_nullspace", "_sweep", "_rotations", "_fabrik")
#: The ``LAZY`` ones, named here too so that :func:`cache_is_warm` can tell without importing
#: a kernel module (which imports numba); each module's own ``LAZY`` flag says the same
#: (tests/ikcore/test_cold_compile.py checks that they agree).
_LAZY_MODULES = ("_sweep", "_rotations", "_fabrik")


def _digest() -> str:
    """A short hash of every kernel module's source: the kernels call each other across modules,
    and numba's cache only checks a function's own file, so one digest keys them all."""
    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in _MODULES:
        h.update((here / f"{name}.py").read_bytes())
    h.update((here.parent / "spatial.py").read_bytes())  # (its scalar log / exp are compiled in)
    return h.hexdigest()[:20]


def _content_locator() -> None:
    """Cache ikcore's kernels by the *content* of their source file, not its path and mtime
    (numba's default): an editable checkout, an installed wheel and a copy in a test's temporary
    environment then share one compile. Other numba users keep numba's locators. Built on numba's
    cache-locator interface; where that interface is not there, numba's own locators serve."""
    if _STATE.get("locator"):
        return
    _STATE["locator"] = True
    try:
        from numba.core.caching import CacheImpl, _CacheLocator
    except ImportError:  # pragma: no cover - another numba
        return
    here = os.path.dirname(os.path.abspath(__file__))
    root = cache_dir()

    class _ContentLocator(_CacheLocator):
        def __init__(self, py_file: str) -> None:
            self._digest = _digest()
            self._path = str(Path(str(root)) / f"{Path(py_file).stem}-{self._digest}")

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> str:
            return self._digest

        def get_disambiguator(self) -> str:
            return self._digest[:8]

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> _ContentLocator | None:
            if root is None or os.path.dirname(os.path.abspath(py_file)) != here:
                return None
            try:
                self = cls(py_file)
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    classes = getattr(CacheImpl, "_locator_classes", None)
    if isinstance(classes, list):
        classes.insert(0, _ContentLocator)


def kernels() -> ModuleType:
    """Every entry point of the kernel modules (:mod:`ikcore.compiled._lm`,
    :mod:`ikcore.compiled._tree`), compiled, as attributes of one namespace (imports numba and
    compiles or loads the kernels on first use: :func:`warm`)."""
    mod = _STATE.get("mod")
    if mod is None:
        mod = warm(lazy=False)
    return mod


def lazy_kernels(module: str) -> ModuleType:
    """The entry points of the ``LAZY`` kernel module ``module`` (e.g. ``"_fabrik"``), compiled
    (or loaded from the cache) on first use."""
    mod = _STATE.get(f"ns:{module}")
    if mod is None:
        mod = warm(only=module)
    return mod


def warm(
    progress: Callable[[int, int, str], None] | None = None, *, lazy: bool = True, only: str = ""
) -> ModuleType:
    """Compile (or load from the cache) every entry point of the kernel modules and return the
    non-lazy ones (:func:`kernels`); ``progress(done, total, name)`` is called before each one and
    at the end (``done == total``). Safe from any thread (one at a time); what is compiled stays.
    ``lazy=False``: not the ``LAZY`` modules; ``only``: that module alone (its entry points).

    A cold, writable cache on two cores or more is filled by worker processes first
    (:func:`_compile_parallel`; ``progress`` then counts their jobs, and the entry points load from
    the cache after them); otherwise — one core, ``$IKPLAY_COMPILE_JOBS=1``, a cache that cannot
    be written (in-memory compile), a warm cache — this process compiles or loads each one.

    Each entry point gets exactly its signature in ``SIGNATURES`` and no other: a call with other
    types raises ``TypeError`` instead of compiling a second specialisation in the middle of a
    drag."""
    with _LOCK:
        cache_dir()
        import importlib

        def wanted(m: str) -> bool:
            return f"ns:{m}" not in _STATE and (m == only if only else lazy or m not in _LAZY_MODULES)

        names = tuple(m for m in _MODULES if wanted(m))  # (the modules whose entry points are compiled now)
        mods = [importlib.import_module(f"{__name__}.{m}") for m in names]
        todo = [(mod, name) for mod in mods for name in mod.SIGNATURES]
        pre = 0  # the workers' jobs, counted first
        if (
            names
            and not cache_is_warm(names)
            and cache_dir() is not None
            and _workers() > 1
            and sys.executable
        ):
            phases = jobs(names)
            _STATE["names"] = names
            pre = sum(len(p) for p in phases)
            total = pre + len(todo)
            _compile_parallel(
                phases, _workers(), None if progress is None else lambda i, job: progress(i, total, job)
            )
        for i, (mod, name) in enumerate(todo):
            if progress is not None:
                progress(pre + i, pre + len(todo), name)
            disp = getattr(mod, name)
            disp.compile(mod.SIGNATURES[name])
            disp.disable_compile()
        if progress is not None:
            progress(pre + len(todo), pre + len(todo), "")
        for m, mod in zip(names, mods, strict=True):  # a namespace per module, one of the non-lazy
            entries = {name: getattr(mod, name) for name in mod.SIGNATURES}
            _STATE[f"ns:{m}"] = ns = ModuleType(f"ikcore.compiled.entry_points.{m}")
            vars(ns).update(entries)
            if m not in _LAZY_MODULES:
                vars(_STATE.setdefault("mod", ModuleType("ikcore.compiled.entry_points"))).update(entries)
        _mark_warm(names)
        return _STATE[f"ns:{only}"] if only else _STATE["mod"]


def _workers() -> int:
    """Worker processes of a cold compile: ``$IKPLAY_COMPILE_JOBS``, else the CPUs this process
    may run on (at most 4: there are few long jobs)."""
    n = os.environ.get("IKPLAY_COMPILE_JOBS")
    if n:
        try:
            return max(1, int(n))
        except ValueError:
            from ..errors import InputError

            raise InputError(
                f"IKPLAY_COMPILE_JOBS={n!r} is not a whole number: set it to the number of compile "
                "processes (1: compile in this process) or unset it"
            ) from None
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, 4))


def jobs(modules: tuple[str, ...] = _MODULES) -> list[list[str]]:
    """The cold compile's jobs in two phases, each job ``"module:name"`` (a name of another
    kernel module as ``"_tree._goals_at"``): phase 1 every module's ``HELPERS`` and the entry
    points of the modules without helpers, phase 2 the entry points of the modules with helpers
    (their compile then loads the helpers from the cache)."""
    import importlib

    first: list[str] = []
    second: list[str] = []
    for m in modules:
        mod = importlib.import_module(f"{__name__}.{m}")
        helpers = getattr(mod, "HELPERS", {})
        first += [f"{m}:{h}" for h in helpers]
        (second if helpers else first).extend(f"{m}:{e}" for e in mod.SIGNATURES)
    return [first, second]


def _compile_job(job: str) -> None:
    """Compile one job of :func:`jobs` in this process (into the cache): an entry point for its
    signature, a helper for the argument types in its module's ``HELPERS``."""
    import importlib

    m, name = job.split(":")
    mod = importlib.import_module(f"{__name__}.{m}")
    if name in mod.SIGNATURES:
        getattr(mod, name).compile(mod.SIGNATURES[name])
        return
    from numba.core.sigutils import normalize_signature

    args, _ = normalize_signature(mod.HELPERS[name])
    owner = mod
    for part in name.split(".")[:-1]:  # a helper of another kernel module ("_tree._goals_at")
        owner = importlib.import_module(f"{__name__}.{part}")
    getattr(owner, name.split(".")[-1]).compile(args)


def _worker() -> None:
    """A compile worker of :func:`_compile_parallel`: compiles each job read from stdin, one per
    line, and answers ``ok <job> <CPU seconds>`` or ``error <job> <why>`` on stdout."""
    import time

    cache_dir()
    for line in sys.stdin:
        job = line.strip()
        if not job:
            continue
        try:
            t0 = time.process_time()
            _compile_job(job)
            print(f"ok {job} {time.process_time() - t0:.3f}", flush=True)
        except Exception as exc:  # the parent compiles what is missing itself
            print(f"error {job} {type(exc).__name__}: {exc}".replace("\n", " "), flush=True)


def _compile_parallel(
    phases: list[list[str]], n: int, started: Callable[[int, str], None] | None = None
) -> bool:
    """Fill the cache with the jobs of ``phases`` (:func:`jobs`) in ``n`` worker processes, each
    taking the next job of its phase when it finishes one (a phase starts when the one before is
    done); ``started(done, job)`` when a job is handed out (``done``: jobs finished so far). False
    when a worker died or a job did not compile (the caller then compiles what is missing in its
    own process, as without workers)."""
    env = {**os.environ, "IKPLAY_COMPILE_JOBS": "1"}
    if cache_dir() is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir())
    n = max(1, min(n, max(len(p) for p in phases)))
    # (this very package first on the workers' path: a checkout in their working folder must not
    # stand in for it)
    root = str(Path(__file__).resolve().parents[2])
    boot = f"import sys; sys.path.insert(0, {root!r}); from {__name__} import _worker; _worker()"
    cmd = [sys.executable, "-c", boot]
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(n):
            procs.append(
                subprocess.Popen(
                    cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, bufsize=1
                )
            )
    except OSError:  # no interpreter to start: this process compiles
        for p in procs:
            p.kill()
        return False
    done = 0
    ok = True
    alive = list(procs)
    try:
        for phase in phases:
            queue = list(phase)
            busy: list[subprocess.Popen] = []
            idle = list(alive)
            while queue or busy:
                while queue and idle:
                    p = idle.pop()
                    job = queue.pop(0)
                    if started is not None:
                        started(done, job)
                    try:
                        assert p.stdin is not None
                        p.stdin.write(job + "\n")
                        p.stdin.flush()
                    except OSError:  # the worker died: its job is left to the caller
                        alive.remove(p)
                        ok = False
                        continue
                    busy.append(p)
                if not busy:  # no worker left
                    return False
                p = _first_answer(busy, _JOB_TIMEOUT)
                if p is None:  # no answer for that long: hung workers; this process compiles
                    return False
                busy.remove(p)
                assert p.stdout is not None
                answer = p.stdout.readline()
                while answer and not answer.startswith(("ok ", "error ")):  # (a stray print)
                    answer = p.stdout.readline()
                if not answer:  # the worker died (its job is left to the caller)
                    alive.remove(p)
                    ok = False
                    continue
                ok = ok and answer.startswith("ok ")
                if answer.startswith("ok "):  # (the job's CPU time, for compile_report)
                    parts = answer.split()
                    _STATE.setdefault("jobs", {})[parts[1]] = float(parts[2]) if len(parts) > 2 else 0.0
                done += 1
                idle.append(p)
    finally:
        for p in procs:
            try:
                if p.stdin is not None:
                    p.stdin.close()
            except OSError:
                pass
        for p in procs:
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:  # (a hung worker, or one still compiling)
                p.kill()
                p.wait()
    return ok


#: Seconds without any worker answering after which a cold compile in workers is given up (the
#: process then compiles what is missing itself): far above the longest job (``lm_batch``,
#: ~8 s on an idle core, ~100 s on a machine loaded 5×), so only a hung worker meets it.
_JOB_TIMEOUT = 600.0


def compile_report() -> str:
    """One line on this process's cold compile in workers (empty when there was none): the CPU
    seconds of all jobs, and of the longest chain — the longest job of each phase, about the
    wall time on an otherwise idle machine with a core per worker."""
    times = _STATE.get("jobs")
    if not times:
        return ""
    phases = jobs(_STATE.get("names", _MODULES))
    chain = sum(max((times.get(j, 0.0) for j in p), default=0.0) for p in phases)
    slow = max(times, key=times.__getitem__)
    return (
        f"compile workers: {sum(times.values()):.1f} s CPU in {len(times)} jobs; longest chain "
        f"{chain:.1f} s (longest job {slow} {times[slow]:.1f} s)"
    )


def _first_answer(procs: list[subprocess.Popen], timeout: float) -> subprocess.Popen | None:
    """The first of ``procs`` with a line (or end of file) to read on its stdout; None when none
    has one within ``timeout`` seconds."""
    import selectors

    with selectors.DefaultSelector() as sel:
        for p in procs:
            sel.register(p.stdout, selectors.EVENT_READ, p)  # type: ignore[arg-type]
        ready = sel.select(timeout)
        return ready[0][0].data if ready else None


def _stamp() -> dict[str, Any]:
    """What a warm cache was made for: numba's version, Python's, the kernel source's content."""
    from importlib.metadata import version

    return {"numba": version("numba"), "python": sys.version.split()[0]}


def _marker(module: str) -> Path | None:
    """The file that says kernel module ``module`` is in the cache for this source."""
    d = cache_dir()
    return None if d is None else d / f"ikplay-warm-{_digest()}-{module}.json"


def _mark_warm(modules: tuple[str, ...]) -> None:
    """Record that ``modules`` were compiled or loaded (so the cache holds them), one marker each:
    a process that loads only the solvers' kernels (:func:`kernels`) marks those, and a later
    process that needs only them finds the cache warm, whatever the ``LAZY`` modules' state."""
    stamp = json.dumps(_stamp())
    for module in modules:
        m = _marker(module)
        if m is None:
            return
        try:
            m.write_text(stamp)
        except OSError:
            return


def _non_lazy() -> tuple[str, ...]:
    """The kernel modules :func:`kernels` loads (not the ``LAZY`` ones), without importing any."""
    return tuple(m for m in _MODULES if m not in _LAZY_MODULES)


def cache_is_warm(modules: tuple[str, ...] | None = None) -> bool:
    """True when kernel ``modules`` (default: the solvers' own, what :func:`kernels` loads — not the
    ``LAZY`` ones) are loaded in this process, or the cache holds them for this source, numba
    and Python (markers written by :func:`warm`), so using them does not compile. Cheap (file
    reads; never imports numba, never compiles)."""
    names = _non_lazy() if modules is None else modules
    if all(f"ns:{m}" in _STATE for m in names):
        return True
    want = json.loads(json.dumps(_stamp()))
    for m in names:
        if f"ns:{m}" in _STATE:
            continue
        path = _marker(m)
        if path is None:
            return False
        try:
            if json.loads(path.read_text()) != want:
                return False
        except (OSError, ValueError):
            return False
    return True


# decided when ikcore.solvers is imported (cheap: no numba import), so a test or a program that
# changes HOME / XDG_CACHE_HOME later does not move the cache under a running process
cache_dir()


def jit_status() -> str:
    """One line: where the kernels are cached, or why they compile in memory."""
    d = cache_dir()
    return f"compiled kernels cached in {d}" if d is not None else _STATE["why"]
