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
"""

from __future__ import annotations

import hashlib
import json
import os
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


#: The kernel modules, compiled in this order by :func:`warm` (each has a ``SIGNATURES`` table).
_MODULES = ("_lm", "_tree", "_nullspace")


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
        mod = warm()
    return mod


def warm(progress: Callable[[int, int, str], None] | None = None) -> ModuleType:
    """Compile (or load from the cache) every entry point of the kernel modules and return them
    (:func:`kernels`); ``progress(done, total, name)`` is called before each one and at the end
    (``done == total``). Safe from any thread (one at a time); a second call returns at once.

    Each entry point gets exactly its signature in ``SIGNATURES`` and no other: a call with other
    types raises ``TypeError`` instead of compiling a second specialisation in the middle of a
    drag."""
    with _LOCK:
        mod = _STATE.get("mod")
        if mod is not None:
            return mod
        cache_dir()
        import importlib

        mods = [importlib.import_module(f"{__name__}.{m}") for m in _MODULES]
        todo = [(mod, name) for mod in mods for name in mod.SIGNATURES]
        for i, (mod, name) in enumerate(todo):
            if progress is not None:
                progress(i, len(todo), name)
            disp = getattr(mod, name)
            disp.compile(mod.SIGNATURES[name])
            disp.disable_compile()
        if progress is not None:
            progress(len(todo), len(todo), "")
        _mark_warm()
        _STATE["mod"] = out = ModuleType("ikcore.compiled.entry_points")
        for mod, name in todo:
            setattr(out, name, getattr(mod, name))
        return out


def _stamp() -> dict[str, Any]:
    """What a warm cache was made for: numba's version, Python's, the kernel source's content."""
    from importlib.metadata import version

    return {"numba": version("numba"), "python": sys.version.split()[0]}


def _marker() -> Path | None:
    d = cache_dir()
    return None if d is None else d / f"ikplay-warm-{_digest()}.json"


def _mark_warm() -> None:
    m = _marker()
    if m is None:
        return
    try:
        m.write_text(json.dumps(_stamp()))
    except OSError:
        pass


def cache_is_warm() -> bool:
    """True when the kernels are loaded in this process, or the cache holds them for this
    source, numba and Python (written by :func:`warm`), so the first solve does not compile.
    Cheap (a file read; never imports numba, never compiles)."""
    if _STATE.get("mod") is not None:
        return True
    m = _marker()
    if m is None:
        return False
    try:
        return json.loads(m.read_text()) == json.loads(json.dumps(_stamp()))
    except (OSError, ValueError):
        return False


# decided when ikcore.solvers is imported (cheap: no numba import), so a test or a program that
# changes HOME / XDG_CACHE_HOME later does not move the cache under a running process
cache_dir()


def jit_status() -> str:
    """One line: where the kernels are cached, or why they compile in memory."""
    d = cache_dir()
    return f"compiled kernels cached in {d}" if d is not None else _STATE["why"]
