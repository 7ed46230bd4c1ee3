"""The worker process that runs a user's solver file (:mod:`app.features.user_solver`), and the
viewer's handle on it.

The worker side (:func:`_worker_entry`) imports the user's file and answers calls over two pipes;
it never imports GL or UI. The viewer side (:class:`Worker`) starts it, sends a problem and
waits at most the call's time budget, and stops a worker that overruns. The errors the user's
code can cause are defined here, for both sides."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import os
import subprocess
import sys
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ikcore import solvers
from ikcore.compiled import kernels
from ikcore.errors import SolverError
from ikcore.problem import Problem, SolveResult, Status, goal_residuals, stack_goals
from ikcore.solvers.base import SolverInfo

if TYPE_CHECKING:
    from multiprocessing.connection import Connection


class UserSolverError(SolverError):
    """A user's solver file could not be loaded, or one of its solvers misbehaved."""


class UserSolverTimeoutError(UserSolverError):
    """A user solver did not return within its time budget (its worker was stopped)."""


class UserSolverResultError(UserSolverError):
    """A user solver returned something unusable (NaN / inf in q, wrong shape, wrong type)."""


# =============================================================================================
# worker process side (runs the user's code; never imported GL / UI)
# =============================================================================================


def _module_name(path: Path) -> str:
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"ikplay_user_{stem}_{digest}"


def _user_traceback(path: Path, exc: BaseException) -> str:
    """``Type: message (file.py, line N, in func)`` pointing at the deepest frame in the user's file."""
    where = ""
    if isinstance(exc, SyntaxError) and exc.filename and Path(exc.filename).resolve() == path:
        where = f" ({path.name}, line {exc.lineno})"
    else:
        frames = [f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename).resolve() == path]
        if frames:
            f = frames[-1]
            where = f" ({path.name}, line {f.lineno}, in {f.name})"
    msg = str(exc).strip() or "(no message)"
    if isinstance(exc, SyntaxError):
        msg = exc.msg or msg
    return f"{type(exc).__name__}: {msg}{where}"


def _collect(mod: Any, before: Mapping[str, SolverInfo]) -> list[SolverInfo]:
    found: dict[str, SolverInfo] = {}
    for key, info in solvers.SOLVERS.items():
        if before.get(key) is not info:
            found[key] = info
    for attr in ("SOLVER", "SOLVERS"):
        v = getattr(mod, attr, None)
        if v is None:
            continue
        items = v if isinstance(v, (list, tuple)) else [v]
        for info in items:
            if not isinstance(info, SolverInfo):
                raise TypeError(
                    f"{attr} must hold ikcore.solvers.SolverInfo objects, got {type(info).__name__}"
                )
            found[info.key] = info
    if not found:
        raise LookupError(
            "the file defines no solver: set SOLVER = SolverInfo(key=..., name=..., description=..., "
            "params_type=..., solve=...) or call ikcore.solvers.register_solver(...)"
        )
    for info in found.values():
        if not callable(info.solve):
            raise TypeError(f"solver {info.key!r}: solve must be a function")
    return list(found.values())


def _meta(info: SolverInfo) -> dict[str, Any]:
    fields = []
    for f in dataclasses.fields(info.params_type):
        default = f.default if f.default is not dataclasses.MISSING else None
        if default is None and f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        fields.append((f.name, default, dict(f.metadata or {})))
    return {
        "key": info.key,
        "name": info.name,
        "description": info.description,
        "params_name": info.params_type.__name__,
        "fields": fields,
        "stepping": info.start is not None and info.step is not None and info.finish is not None,
        "supports_multi_goal": bool(info.supports_multi_goal),
        "needs_chain": bool(info.needs_chain),
        "analytic": bool(info.analytic),
        "goal_kinds": tuple(k.value for k in info.goal_kinds),
    }


def _as_result(problem: Problem, out: Any, key: str, wall: float) -> Any:
    """Accept a bare q from ``solve``: evaluate the goals and build the SolveResult."""
    if isinstance(out, SolveResult) or not isinstance(out, (np.ndarray, list, tuple)):
        return out
    from ikcore import forward_kinematics

    q = np.asarray(out, dtype=float)
    if q.shape != (problem.model.nq,) or not np.all(np.isfinite(q)):
        return q  # the viewer side reports it
    es, _ = stack_goals(problem, forward_kinematics(problem.model, q))
    pos, ori = [], []
    reports = []
    from ikcore.problem import GoalReport

    for g, e in zip(problem.goals, es, strict=True):
        p, o = (float(v) for v in goal_residuals(g, e))
        pos.append(p)
        ori.append(o)
        met = p <= problem.tol_position and o <= problem.tol_orientation
        reports.append(GoalReport(g.label, g.kind, g.priority, met, p, o, g.hard))
    ok = all(r.met for r in reports)
    lo, hi = problem.lower, problem.upper
    return SolveResult(
        q=q,
        status=Status.CONVERGED if ok else Status.MAX_ITERATIONS,
        position_error=max(pos),
        orientation_error=max(ori),
        iterations=0,
        wall_time=wall,
        active_limits=(q <= lo + 1e-9) | (q >= hi - 1e-9),
        goals=tuple(reports),
        solver=key,
        message="" if ok else "the solver returned a q that leaves a goal unmet",
    )


def _worker_entry(read_fd: str, write_fd: str, path_text: str) -> None:
    """Worker process entry (``python -c``): wrap the inherited pipe ends and serve."""
    from multiprocessing.connection import Connection

    _worker_main(
        Connection(int(read_fd), writable=False), Connection(int(write_fd), readable=False), path_text
    )


def _worker_main(inbox: Connection, conn: Connection, path_text: str) -> None:
    """Worker process: import the user's file, then answer calls until the pipe closes."""
    path = Path(path_text)
    try:
        # ikcore's compiled kernels (numba: ~1 s to import and load from the cache) load here,
        # inside the file's load budget, not in the first call's budget (a student's solve that
        # calls ikcore's kinematics took > 2 s on a loaded machine: "an endless loop?")
        kernels()
        before = dict(solvers.SOLVERS)
        name = _module_name(path)
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot import {path} (not a Python file?)")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        sys.path.insert(0, str(path.parent))
        spec.loader.exec_module(mod)
        infos = {i.key: i for i in _collect(mod, before)}
        conn.send(("ok", [_meta(i) for i in infos.values()]))
    except BaseException as exc:  # the user's import may raise anything, even SystemExit
        conn.send(("error", _user_traceback(path, exc)))
        return
    while True:
        try:
            op, key, args = inbox.recv()
        except (EOFError, OSError):
            return
        try:
            info = infos[key]
            params = info.params_type(**args[-1])
            t0 = time.perf_counter()
            if op == "solve":
                problem, q0, trace, rng = args[:-1]
                out = info.solve(problem, q0, params, trace, rng)
                out = _as_result(problem, out, key, time.perf_counter() - t0)
            elif op == "start":
                problem, q0 = args[:-1]
                out = info.start(problem, q0, params)  # type: ignore[misc]
            elif op == "step":
                problem, state = args[:-1]
                out = info.step(problem, state, params)  # type: ignore[misc]
            elif op == "finish":
                problem, state = args[:-1]
                out = info.finish(problem, state, params)  # type: ignore[misc]
            else:
                raise ValueError(f"unknown worker call {op!r}")
            conn.send(("ok", out))
        except BaseException as exc:
            try:
                conn.send(("error", _user_traceback(path, exc)))
            except Exception:
                return


# =============================================================================================
# viewer side
# =============================================================================================


class Worker:
    """One worker process running one solver file.

    A plain ``python -c`` subprocess (not ``multiprocessing``, whose "spawn" start method
    re-runs the parent's ``__main__`` script) talking pickles over two pipes.
    """

    def __init__(self, path: Path, budget: float) -> None:
        from multiprocessing.connection import Connection

        p2c_r, p2c_w = os.pipe()
        c2p_r, c2p_w = os.pipe()
        root = str(Path(__file__).resolve().parents[1])
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        code = "import sys; from app.features.user_solver_worker import _worker_entry; _worker_entry(*sys.argv[1:])"
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", code, str(p2c_r), str(c2p_w), str(path)],
                pass_fds=(p2c_r, c2p_w),
                stdin=subprocess.DEVNULL,
                env=env,
                close_fds=True,
            )
        finally:
            os.close(p2c_r)
            os.close(c2p_w)
        self._send = Connection(p2c_w, readable=False)
        self._recv = Connection(c2p_r, writable=False)
        self.path = path
        try:
            self.metas: list[dict[str, Any]] = self._answer(budget, "loading the file")
        except BaseException:
            self.close()
            raise

    def _answer(self, budget: float, what: str) -> Any:
        if not self._recv.poll(budget):
            self.close()
            raise UserSolverTimeoutError(
                f"{self.path.name}: {what} took longer than the {budget:g} s time budget "
                "(an endless loop?); the solver process was stopped"
            )
        try:
            kind, value = self._recv.recv()
        except (EOFError, OSError):
            self.close()
            raise UserSolverError(
                f"{self.path.name}: the solver process ended while {what} (exit code {self.proc.returncode})"
            ) from None
        except Exception as exc:  # an answer that cannot be unpickled here (a class of the user's file)
            raise UserSolverResultError(
                f"{self.path.name}: {what} returned an object the viewer cannot read "
                f"({type(exc).__name__}: {exc}); return ikcore types (SolveResult, SolverState) or a q array"
            ) from None
        if kind == "error":
            raise UserSolverError(f"{self.path.name}: {what} failed: {value}")
        return value

    def call(self, op: str, key: str, args: tuple, budget: float) -> Any:
        """Run one call in the worker; raises UserSolverError / UserSolverTimeoutError."""
        if not self.alive:
            raise UserSolverError(f"{self.path.name}: the solver process is not running")
        try:
            self._send.send((op, key, args))
        except (BrokenPipeError, OSError):
            self.close()
            raise UserSolverError(f"{self.path.name}: the solver process has stopped") from None
        except Exception as exc:  # e.g. a parameter value that cannot be pickled
            raise UserSolverError(f"{self.path.name}: cannot send the call to the solver: {exc}") from None
        return self._answer(budget, f"solver {key!r} ({op})")

    @property
    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def close(self) -> None:
        """Stop the process (terminate, then kill) and close the pipes."""
        for c in (self._send, self._recv):
            try:
                c.close()
            except OSError:
                pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(1.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(1.0)
