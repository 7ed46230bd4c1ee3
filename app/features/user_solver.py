"""Bring-your-own solver: load a user's solver file, run it out of process, reload it on change.

Loading user code happens only on an explicit request (``ikplay --solver FILE``, the "Load
solver…" menu item, ``ikplay replay|plot --solver FILE``). Nothing here scans folders.

The solver file
---------------
A Python file that implements the :mod:`ikcore.solvers` interface, either by defining
``SOLVER = SolverInfo(...)`` (or ``SOLVERS = [SolverInfo(...), ...]``) or by calling
:func:`ikcore.solvers.register_solver` at import time. ``solve(problem, q0, params, trace, rng)``
returns a :class:`~ikcore.problem.SolveResult` (or, for convenience, just the final ``q``: the
loader then evaluates the goals and fills in the result). ``start`` / ``step`` / ``finish`` are
optional (step mode). See ``assets/examples/student_transpose.py``.

Each solver is listed in :data:`ikcore.solvers.SOLVERS` under its own key with
``family="user"``; a key that a built-in solver already uses is refused.

Isolation and the time budget (the trade-off)
---------------------------------------------
The user's file is imported and run **only in a worker process** (one per file, a plain
``python -c`` subprocess talking pickles over two pipes); the viewer's process never executes it. Every call
(``solve``, ``start``, ``step``, ``finish``) sends the problem (≈ 4 kB pickled for the Panda)
and waits at most ``time_budget`` seconds (:data:`DEFAULT_TIME_BUDGET`) for the answer; a call
that does not return in time — an endless loop — gets its worker killed, and the next call
starts a fresh one. Costs: ≈ 0.3–0.6 s to start a worker (once per load / reload / timeout) and
≈ 0.2–0.5 ms of pickling and IPC per call, which is small next to a frame. The alternative, a
thread with a timeout, is cheaper but cannot stop a runaway loop (Python threads cannot be
killed: it would burn a core until the app exits) and lets a crash (``sys.exit``,
``os._exit``, a segfault in an extension) take the viewer down; a worker process contains both.
The worker and its protocol are :mod:`app.features.user_solver_worker`.

Errors
------
Everything the user's code does wrong becomes a :class:`UserSolverError` (an
:class:`~ikcore.errors.SolverError`, so every ``IkError`` handler in the app catches it) whose
message names the file, the solver key and — for exceptions — the line in the user's file.
A non-finite or wrongly shaped ``q`` is :class:`UserSolverResultError`; an overrun of the time
budget is :class:`UserSolverTimeoutError`. The viewer shows these in the error popup and keeps the
previously selected solver (:func:`select_user_solver`, :func:`poll`).

State
-----
Loaded files live in a module-level table that mirrors :data:`ikcore.solvers.SOLVERS`, which is
itself process-global (a solver registered for one window is listed in every window).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.features.user_solver_worker import (
    UserSolverError,
    UserSolverResultError,
    UserSolverTimeoutError,
    Worker,
)
from ikcore import solvers
from ikcore.errors import IkError
from ikcore.problem import GoalKind, Problem, SolveResult
from ikcore.solvers.base import SolverInfo, SolverParams, SolverState

if TYPE_CHECKING:
    from app.base.state import AppState

__all__ = [
    "DEFAULT_TIME_BUDGET",
    "LOAD_TIME_BUDGET",
    "USER_FAMILY",
    "UserSolverError",
    "UserSolverFile",
    "UserSolverResultError",
    "UserSolverTimeoutError",
    "is_user_solver",
    "load_solver_file",
    "load_user_solver",
    "loaded_files",
    "poll",
    "select_user_solver",
    "unload_all",
    "unload_solver_file",
]

USER_FAMILY = "user"
"""``SolverInfo.family`` of every solver loaded from a user's file."""

DEFAULT_TIME_BUDGET = 2.0
"""Seconds one call of a user solver may take before its worker is stopped."""

LOAD_TIME_BUDGET = 20.0
"""Seconds to start a worker and import the file (includes Python and numpy start-up)."""


def _file_signature(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


def _params_type(meta: Mapping[str, Any]) -> type[SolverParams]:
    """A viewer-side twin of the user's params class (same fields, defaults and slider metadata)."""
    fields = []
    for name, default, md in meta["fields"]:
        tp: Any = type(default) if default is not None else Any
        fields.append((name, tp, field(default=default, metadata=md)))
    cls = dataclasses.make_dataclass(meta["params_name"], fields, bases=(SolverParams,), frozen=True)
    cls.__module__ = __name__
    cls.__qualname__ = f"user.{meta['params_name']}"
    return cls


@dataclass
class UserSolverFile:
    """One loaded solver file: its worker, the keys it registered and its last error.

    Attributes:
        path: the file (absolute).
        keys: registry keys of its solvers, in file order.
        time_budget: seconds per call.
        error: the last problem (load, reload or a call), "" when none; shown in the UI.
        failed_keys: keys whose last call failed since :func:`poll` last looked (the viewer
            then switches back to the previous solver).
        previous_solver: the solver that was selected before one of this file's was.
    """

    path: Path
    time_budget: float = DEFAULT_TIME_BUDGET
    keys: list[str] = field(default_factory=list)
    error: str = ""
    failed_keys: dict[str, str] = field(default_factory=dict)
    previous_solver: str | None = None
    signature: tuple[int, int] | None = None
    reloads: int = 0
    _worker: Worker | None = field(default=None, repr=False)
    _metas: list[dict[str, Any]] = field(default_factory=list, repr=False)

    # ------------------------------------------------------------------ loading
    def load(self) -> list[str]:
        """(Re)start the worker, import the file and (re)register its solvers. Returns the keys.

        On failure raises :class:`UserSolverError`; solvers registered by an earlier successful
        load stay registered and working (the previous version is kept).
        """
        if not self.path.is_file():
            raise UserSolverError(f"solver file not found: {self.path}")
        sig = _file_signature(self.path)
        worker = Worker(self.path, LOAD_TIME_BUDGET)  # raises; the old worker keeps running
        metas = worker.metas
        try:
            for m in metas:
                existing = solvers.SOLVERS.get(m["key"])
                if existing is not None and existing.family != USER_FAMILY:
                    raise UserSolverError(
                        f"{self.path.name}: solver key {m['key']!r} is a built-in solver's; "
                        "choose another key (e.g. 'my_" + m["key"] + "')"
                    )
                owner = _owner_of(m["key"])
                if owner is not None and owner is not self:
                    raise UserSolverError(
                        f"{self.path.name}: solver key {m['key']!r} is already used by {owner.path.name}"
                    )
            infos = [self._proxy(m) for m in metas]
        except BaseException:
            worker.close()
            raise
        old, self._worker = self._worker, worker
        if old is not None:
            old.close()
        new_keys = [i.key for i in infos]
        for k in self.keys:
            if k not in new_keys:
                _unregister(k)
        for info in infos:
            solvers.register_solver(info, replace=True)
        self.keys, self._metas = new_keys, metas
        self.signature = sig
        self.error = ""
        self.failed_keys.clear()
        return new_keys

    def changed(self) -> bool:
        """True when the file's mtime or size differs from the loaded version (one ``stat``)."""
        return _file_signature(self.path) != self.signature

    def close(self) -> None:
        """Stop the worker and remove this file's solvers from the registry."""
        for k in self.keys:
            _unregister(k)
        self.keys = []
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    # ------------------------------------------------------------------ calls
    def _call(self, op: str, key: str, args: tuple) -> Any:
        try:
            if self._worker is None or not self._worker.alive:
                self._worker = Worker(self.path, LOAD_TIME_BUDGET)
            return self._worker.call(op, key, args, self.time_budget)
        except UserSolverError as exc:
            self.error = str(exc)
            self.failed_keys[key] = str(exc)
            raise

    def _fail(self, key: str, message: str) -> UserSolverResultError:
        exc = UserSolverResultError(f"{self.path.name}: solver {key!r} {message}")
        self.error = str(exc)
        self.failed_keys[key] = str(exc)
        return exc

    def _check_q(self, key: str, problem: Problem, q: Any, what: str) -> None:
        arr = np.asarray(q, dtype=float) if isinstance(q, (np.ndarray, list, tuple)) else None
        nq = problem.model.nq
        if arr is None or arr.shape != (nq,):
            shape = None if arr is None else arr.shape
            raise self._fail(key, f"returned a {what} whose q has shape {shape}, expected ({nq},)")
        if not np.all(np.isfinite(arr)):
            raise self._fail(
                key, f"returned a non-finite q (NaN or inf) from {what}: {np.round(arr, 4).tolist()}"
            )

    def _proxy(self, meta: Mapping[str, Any]) -> SolverInfo:
        key = meta["key"]
        ptype = _params_type(meta)
        me = self

        def _solve(problem: Problem, q0: Any, p: SolverParams, trace: bool, rng: Any) -> SolveResult:
            out = me._call("solve", key, (problem, np.asarray(q0, float), trace, rng, dataclasses.asdict(p)))
            if isinstance(out, np.ndarray):
                me._check_q(key, problem, out, "solve")
            if not isinstance(out, SolveResult):
                raise me._fail(
                    key, f"solve returned {type(out).__name__}, expected a SolveResult or a q array"
                )
            me._check_q(key, problem, out.q, "solve")
            if not (math.isfinite(out.position_error) and math.isfinite(out.orientation_error)):
                raise me._fail(key, "reported a non-finite error in its SolveResult")
            return out

        def _state(out: Any, problem: Problem, what: str) -> SolverState:
            if not isinstance(out, SolverState):
                raise me._fail(key, f"{what} returned {type(out).__name__}, expected a SolverState")
            me._check_q(key, problem, out.q, what)
            return out

        def _start(problem: Problem, q0: Any, p: SolverParams) -> SolverState:
            return _state(
                me._call("start", key, (problem, np.asarray(q0, float), dataclasses.asdict(p))),
                problem,
                "start",
            )

        def _step(problem: Problem, state: SolverState, p: SolverParams) -> SolverState:
            return _state(me._call("step", key, (problem, state, dataclasses.asdict(p))), problem, "step")

        def _finish(problem: Problem, state: SolverState, p: SolverParams) -> SolveResult:
            out = me._call("finish", key, (problem, state, dataclasses.asdict(p)))
            if not isinstance(out, SolveResult):
                raise me._fail(key, f"finish returned {type(out).__name__}, expected a SolveResult")
            me._check_q(key, problem, out.q, "finish")
            return out

        stepping = bool(meta["stepping"])
        return SolverInfo(
            key=key,
            name=f"{meta['name']} (user)",
            description=f"{meta['description']}  [{self.path.name}]",
            params_type=ptype,
            solve=_solve,
            start=_start if stepping else None,
            step=_step if stepping else None,
            finish=_finish if stepping else None,
            supports_multi_goal=meta["supports_multi_goal"],
            analytic=meta["analytic"],
            needs_chain=meta["needs_chain"],
            goal_kinds=tuple(GoalKind(v) for v in meta["goal_kinds"]),
            family=USER_FAMILY,
        )


_FILES: dict[Path, UserSolverFile] = {}


def _owner_of(key: str) -> UserSolverFile | None:
    for f in _FILES.values():
        if key in f.keys:
            return f
    return None


def _unregister(key: str) -> None:
    """Remove a user solver from the registry (built-in solvers are never removed here)."""
    info = solvers.SOLVERS.get(key)
    if info is not None and info.family == USER_FAMILY:
        solvers.unregister_solver(key)


# =============================================================================================
# public functions
# =============================================================================================


def load_solver_file(path: str | os.PathLike[str], *, time_budget: float | None = None) -> UserSolverFile:
    """Load (or reload) a solver file and register its solvers; returns the loaded file.

    ``time_budget``: seconds per call (default :data:`DEFAULT_TIME_BUDGET`).

    Raises :class:`UserSolverError` (file missing, syntax error, exception at import, no solver
    defined, a key taken by a built-in solver, import slower than :data:`LOAD_TIME_BUDGET`).
    """
    time_budget = DEFAULT_TIME_BUDGET if time_budget is None else float(time_budget)
    p = Path(path).expanduser().resolve()
    if p.suffix != ".py":
        raise UserSolverError(f"a solver file must be a Python file ending in .py, got {p.name!r}")
    f = _FILES.get(p)
    if f is None:
        f = UserSolverFile(p, time_budget=float(time_budget))
        f.load()  # raises before anything is registered
        _FILES[p] = f
    else:
        f.time_budget = float(time_budget)
        f.load()
        f.reloads += 1
    return f


def unload_solver_file(path: str | os.PathLike[str]) -> None:
    """Stop a file's worker and unregister its solvers (no-op when not loaded)."""
    f = _FILES.pop(Path(path).expanduser().resolve(), None)
    if f is not None:
        f.close()


def unload_all() -> None:
    """Unload every user solver file (tests; app exit)."""
    for p in list(_FILES):
        unload_solver_file(p)


def loaded_files() -> list[UserSolverFile]:
    """The loaded solver files, in load order."""
    return list(_FILES.values())


def is_user_solver(key: str) -> bool:
    """True when ``key`` names a solver loaded from a user's file."""
    info = solvers.SOLVERS.get(key)
    return info is not None and info.family == USER_FAMILY


_last_builtin: dict[int, str] = {}
"""id(state) -> the last built-in solver :func:`poll` saw selected (the fallback)."""


def _fallback_solver(state: AppState, avoid: str) -> str:
    """The solver to go back to: the one selected before the user's, else the first built-in
    that takes the problem."""
    owner = _owner_of(avoid)
    for cand in (owner.previous_solver if owner is not None else None, _last_builtin.get(id(state))):
        if cand and cand != avoid and cand in solvers.SOLVERS and not is_user_solver(cand):
            return cand
    from app.base import solving

    problem = solving.make_problem(state)
    for key, info in solvers.SOLVERS.items():
        if info.family == USER_FAMILY:
            continue
        try:
            info.check_problem(problem)
        except IkError:
            continue
        return key
    return "lm"


def _switch_back(state: AppState, failed: str, message: str) -> None:
    from app.base import solving

    back = _fallback_solver(state, failed)
    state.solver = back
    state.solver_params = solving.default_params(solving.solver_info(back))
    state.stepper = None
    state.error = f"{message}\nSwitched back to {solving.solver_info(back).name}."
    state.message = f"user solver {failed!r} failed; back to {back}"


def select_user_solver(state: AppState, key: str, record: Callable[[AppState], None] | None = None) -> bool:
    """Select a user solver after a trial solve of the current goals from the current pose.

    On success the trial's result is kept (no second solve needed) and True is returned when the
    caller should still re-solve (step mode). On any error the previously selected solver stays,
    ``state.error`` explains, and False is returned. ``record`` (e.g. the update step's undo
    recorder) is called before the state changes.
    """
    from app.base import solving

    prev = state.solver
    try:
        info = solving.solver_info(key)
        params = solving.default_params(info)
    except IkError as exc:
        state.error = str(exc)
        return False
    old_solver, old_params = state.solver, state.solver_params
    state.solver, state.solver_params = key, params
    try:
        result = solving.solve(state)
    except IkError as exc:
        state.solver, state.solver_params = old_solver, old_params
        owner = _owner_of(key)
        if owner is not None:
            owner.failed_keys.pop(key, None)
        state.error = f"{exc}\nThe solver {solving.solver_info(prev).name!r} stays selected."
        state.message = f"user solver {key!r} failed"
        return False
    state.solver, state.solver_params = old_solver, old_params
    if record is not None:
        record(state)
    owner = _owner_of(key)
    if owner is not None and not is_user_solver(prev):
        owner.previous_solver = prev
    state.solver, state.solver_params = key, params
    if state.ui.step_mode:
        return True
    state.q = result.q.copy()
    state.result = result
    state.message = f"using your solver {info.name}"
    return False


def load_user_solver(
    state: AppState,
    path: str,
    *,
    select: bool = True,
    time_budget: float | None = None,
    record: Callable[[AppState], None] | None = None,
) -> bool:
    """The update step's handler of ``LoadUserSolver``: load, register, optionally select.

    Errors go to ``state.error`` (the popup) and never escape; the selected solver is unchanged
    unless the new one loaded and solved the current goals. Returns True when the goals must be
    solved again.
    """
    try:
        f = load_solver_file(path, time_budget=time_budget)
    except IkError as exc:
        state.error = f"Could not load your solver: {exc}"
        state.message = "loading the solver file failed"
        return False
    state.message = f"loaded {f.path.name}: {', '.join(f.keys)}"
    if select and f.keys:
        return select_user_solver(state, f.keys[0], record)
    return state.solver in f.keys


def poll(state: AppState) -> bool:
    """The per-frame check (the update step's ``PollUserSolvers``): cheap when nothing changed.

    * a file whose mtime or size changed is reloaded; a failed reload keeps the previous version
      and shows why;
    * when the selected solver is a user solver whose last call failed (raised, timed out,
      returned NaN), the previous solver is selected again and the error shown.

    Returns True when the goals must be solved again (the selected solver was reloaded or
    replaced).
    """
    resolve = False
    if not is_user_solver(state.solver):
        _last_builtin[id(state)] = state.solver
    for f in list(_FILES.values()):
        if f.changed():
            try:
                f.load()
                f.reloads += 1
                state.message = f"reloaded {f.path.name}"
                if state.solver in f.keys:
                    resolve = True
            except IkError as exc:
                f.signature = _file_signature(f.path)  # report once per edit, not every frame
                f.error = str(exc)
                state.error = f"Reloading your solver failed; the previous version stays loaded.\n{exc}"
        if state.solver in f.failed_keys:
            _switch_back(state, state.solver, f.failed_keys.pop(state.solver))
            resolve = True
        f.failed_keys.clear()
    if state.solver not in solvers.SOLVERS:
        _switch_back(state, state.solver, f"the solver {state.solver!r} is no longer loaded")
        resolve = True
    return resolve


def describe(files: Sequence[UserSolverFile] | None = None) -> list[str]:
    """One line per loaded file (for the UI and the CLI): name, keys, status."""
    out = []
    for f in loaded_files() if files is None else files:
        status = f"error: {f.error}" if f.error else "ok"
        out.append(f"{f.path.name}: {', '.join(f.keys) or '(none)'} — {status}")
    return out
