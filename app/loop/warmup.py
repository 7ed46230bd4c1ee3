"""The first start's compile of ikcore's kernels, in a thread, so the window never freezes.

ikcore compiles its hot kernels with numba once per machine (:mod:`ikcore.compiled`; later starts
load them from the per-user cache in well under a second). When the cache is cold, the window
shows "preparing solvers (once)" (:mod:`app.ui.preparing`) while :class:`Warmup` compiles in a
background thread, and only then opens the playground, whose first solve needs the kernels.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field


@dataclass
class Warmup:
    """A compile of every kernel, run in a daemon thread; its progress read by the frame loop.

    Attributes:
        done, total: kernels compiled so far, of how many (0, 0 before the first report).
        name: the kernel being compiled now ("" when finished).
        error: why the compile failed (the solves then report it as usual), or None.
        started: ``time.perf_counter()`` when :meth:`start` ran (s).
    """

    done: int = 0
    total: int = 0
    name: str = ""
    error: str | None = None
    started: float = 0.0
    _thread: threading.Thread | None = field(default=None, repr=False)

    @staticmethod
    def needed() -> bool:
        """True when the kernels are neither loaded nor in the cache (a cheap file check; it never
        compiles): the first solve would compile, so the screen should show."""
        from ikcore.compiled import cache_is_warm

        return not cache_is_warm()

    def start(self) -> Warmup:
        """Start compiling in a background thread (returns self)."""
        self.started = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="ikplay-warmup", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        from ikcore.compiled import warm

        try:
            warm(self._progress)
        except Exception as exc:  # shown on the screen; the solves report it again
            self.error = f"{type(exc).__name__}: {exc}"

    def _progress(self, done: int, total: int, name: str) -> None:
        self.done, self.total, self.name = done, total, name

    @property
    def finished(self) -> bool:
        """True once the thread has ended (compiled, or failed: see :attr:`error`)."""
        return self._thread is not None and not self._thread.is_alive()

    @property
    def elapsed(self) -> float:
        """Seconds since :meth:`start`."""
        return time.perf_counter() - self.started

    @property
    def fraction(self) -> float:
        """How far the compile is, in [0, 1]."""
        return 1.0 if self.finished else (self.done / self.total if self.total else 0.0)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the compile ends (or ``timeout`` s); True when it has."""
        if self._thread is not None:
            self._thread.join(timeout)
        return self.finished
