"""The cold compile of :mod:`ikcore.compiled` in parallel worker processes: the jobs and their two
phases, the workers filling the shared cache, :func:`~ikcore.compiled.warm` using them (and its
progress counting their jobs), and the helpers' declared argument types being the ones the entry
points call them with (otherwise the entry point's compile would compile the helper again)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from ikcore import compiled
from ikcore.compiled import _lm, cache_dir, jobs, kernels


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "IKPLAY_COMPILE_JOBS")}
    env.update(extra)
    return env


def test_a_cold_compile_builds_the_helpers_first_then_the_entry_points_that_call_them() -> None:
    import importlib

    first, second = jobs()
    entry = {
        f"{m}:{name}"
        for m in compiled._MODULES
        for name in importlib.import_module(f"ikcore.compiled.{m}").SIGNATURES
    }
    assert {f"_lm:{h}" for h in _lm.HELPERS} <= set(first)
    assert "_lm:_tree._goals_at" in first and "_lm:_damped" in first
    helpers = {
        f"{m}:{h}"
        for m in compiled._MODULES
        for h in getattr(importlib.import_module(f"ikcore.compiled.{m}"), "HELPERS", {})
    }
    assert entry == (set(first) | set(second)) - helpers
    assert "_lm:lm_batch" in second and "_lm:lm_batch" not in first
    assert len(first + second) == len(set(first + second))  # nothing compiled twice


def test_the_declared_helper_types_are_the_ones_lm_batch_calls_them_with() -> None:
    """Each helper in ``HELPERS`` has exactly one compile in the cache, for its declared types: a
    declaration that drifted from lm_batch's call would leave two (the workers' and lm_batch's
    own), or one of other types (a cache filled in one process)."""
    from numba.core.sigutils import normalize_signature

    from ikcore.compiled import _tree

    assert cache_dir() is not None
    kernels()
    for name, sig in _lm.HELPERS.items():
        owner = _tree if name.startswith("_tree.") else _lm
        disp = getattr(owner, name.split(".")[-1])
        index = disp._cache._cache_file._load_index()
        args = tuple(normalize_signature(sig)[0])
        assert [key[0] for key in index] == [args], (name, list(index))


def test_compile_workers_fill_the_cache_phase_by_phase(tmp_path) -> None:
    """Two workers take the first phase's jobs, the second phase starts when both are done, each
    compile lands in the (fresh) cache folder; a job that cannot compile reports failure."""
    code = textwrap.dedent(
        """
        import json
        from ikcore.compiled import _compile_parallel
        events = []
        ok = _compile_parallel(
            [["_lm:_converged", "_lm:_clamp_step"], ["_lm:_work_size"]], 2,
            lambda done, job: events.append([done, job]),
        )
        from ikcore.compiled import _STATE
        times = dict(_STATE["jobs"])
        bad = _compile_parallel([["_lm:_no_such_kernel"]], 2)
        print(json.dumps([ok, bad, events, times]))
        """
    )
    cache = tmp_path / "cache"
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(IKPLAY_CACHE_DIR=str(cache)), capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    ok, bad, events, times = json.loads(out.stdout.splitlines()[-1])
    assert ok is True and bad is False
    assert sorted(times) == ["_lm:_clamp_step", "_lm:_converged", "_lm:_work_size"]
    assert all(t > 0.0 for t in times.values())  # (each job's CPU seconds, from its worker)
    assert sorted(j for _, j in events[:2]) == ["_lm:_clamp_step", "_lm:_converged"]
    assert events[2] == [2, "_lm:_work_size"]  # (after both of phase 1)
    for name in ("_converged", "_clamp_step", "_work_size"):
        assert list(cache.glob(f"_lm-*/_lm.{name}-*.nbi")), name  # written by a worker


def _warm_with_workers(extra_env: dict[str, str]) -> dict:
    """warm() in a fresh process that thinks its (warm) cache is cold, with _compile_parallel
    recorded instead of run (the cache then serves every entry point)."""
    code = textwrap.dedent(
        """
        import json
        import ikcore.compiled as c
        calls, progress = [], []
        def fake(phases, n, started=None):
            calls.append([phases, n])
            for i, job in enumerate(j for p in phases for j in p):
                started(i, job)
            return True
        c.cache_is_warm = lambda *names: False
        c._compile_parallel = fake
        c.warm(lambda i, n, name: progress.append([i, n, name]))
        print(json.dumps({"calls": calls, "progress": progress, "jobs": c.jobs()}))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(**extra_env), capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def test_warm_compiles_in_workers_when_the_cache_is_cold_and_counts_their_jobs() -> None:
    import importlib

    kernels()  # (the cache this test's processes load from)
    # every kernel module's entry points, in warm()'s order
    entries = [
        n for m in compiled._MODULES for n in importlib.import_module(f"ikcore.compiled.{m}").SIGNATURES
    ]
    r = _warm_with_workers({"IKPLAY_COMPILE_JOBS": "2"})
    assert r["calls"] == [[r["jobs"], 2]]
    n_jobs = sum(len(p) for p in r["jobs"])
    total = n_jobs + len(entries)
    assert {n for _, n, _ in r["progress"]} == {total}
    assert [i for i, _, _ in r["progress"]] == sorted(i for i, _, _ in r["progress"])
    assert r["progress"][-1] == [total, total, ""]
    assert [name for _, _, name in r["progress"][n_jobs:-1]] == entries
    # one worker: this process compiles (or loads) every entry point itself, as before
    r1 = _warm_with_workers({"IKPLAY_COMPILE_JOBS": "1"})
    assert r1["calls"] == []
    assert r1["progress"][-1] == [len(entries), len(entries), ""]


def test_workers_that_die_leave_their_jobs_to_the_caller_without_a_hang(tmp_path) -> None:
    """Workers that exit at once (here: an "interpreter" that is ``true``) make the call return
    False — warm() then compiles in its own process — instead of waiting for their answers."""
    code = textwrap.dedent(
        """
        import sys
        from ikcore.compiled import _compile_parallel
        sys.executable = "true"
        print(_compile_parallel([["_lm:_converged", "_lm:_clamp_step"], ["_lm:_work_size"]], 2))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(IKPLAY_CACHE_DIR=str(tmp_path / "c")), capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == "False"


def test_a_compile_jobs_setting_that_is_no_number_is_a_typed_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from ikcore.errors import InputError

    monkeypatch.setenv("IKPLAY_COMPILE_JOBS", "two")
    with pytest.raises(InputError, match="IKPLAY_COMPILE_JOBS='two' is not a whole number"):
        compiled._workers()
    monkeypatch.setenv("IKPLAY_COMPILE_JOBS", "3")
    assert compiled._workers() == 3


def test_workers_that_hang_are_given_up_and_killed(tmp_path) -> None:
    """Workers that start but never answer (here: an "interpreter" that sleeps) make the call
    return False after the job timeout — warm() then compiles in its own process — and are
    killed, instead of blocking the first solve forever (before: a select and a wait without
    timeouts)."""
    code = textwrap.dedent(
        """
        import sys, time
        import ikcore.compiled as c
        sleeper = sys.argv[1]
        sys.executable = sleeper
        c._JOB_TIMEOUT = 1.0
        t0 = time.monotonic()
        print(c._compile_parallel([["_lm:_converged", "_lm:_clamp_step"]], 2), time.monotonic() - t0)
        """
    )
    sleeper = tmp_path / "sleeper"
    sleeper.write_text("#!/bin/sh\nexec sleep 600\n")
    sleeper.chmod(0o755)
    out = subprocess.run(
        [sys.executable, "-c", code, str(sleeper)], env=_env(IKPLAY_CACHE_DIR=str(tmp_path / "c")),
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    ok, seconds = out.stdout.split()[-2:]
    assert ok == "False" and float(seconds) < 60, out.stdout


def test_a_process_that_loads_only_the_solvers_kernels_marks_them_warm(tmp_path) -> None:
    """The first solve of a process loads the solvers' kernels (not the LAZY modules); it marks
    them, so the next process finds the cache warm and starts no compile workers (before: the
    one marker waited for every module, LAZY ones included, and every process started workers
    again). A LAZY module is still cold until something loads it."""
    code = textwrap.dedent(
        """
        import ikcore.compiled as c
        calls = []
        real = c._compile_parallel
        def counted(*a, **k):
            calls.append(1)
            return real(*a, **k)
        c._compile_parallel = counted
        before = c.cache_is_warm()
        c.kernels()
        print(before, len(calls), c.cache_is_warm(), c.cache_is_warm(("_fabrik",)))
        """
    )
    env = _env(IKPLAY_CACHE_DIR=str(tmp_path / "c"), IKPLAY_COMPILE_JOBS="1")
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900
        )
        assert out.returncode == 0, out.stderr
        runs.append(out.stdout.split()[-4:])
    assert runs[0] == ["False", "0", "True", "False"]  # cold: compiled in-process (one job), then marked
    assert runs[1] == ["True", "0", "True", "False"]  # warm from the markers: nothing to compile


def test_the_lazy_modules_are_named_once_as_each_module_flags_itself() -> None:
    import importlib

    flagged = {
        m
        for m in compiled._MODULES
        if getattr(importlib.import_module(f"ikcore.compiled.{m}"), "LAZY", False)
    }
    assert flagged == set(compiled._LAZY_MODULES)


def test_asking_whether_the_cache_is_warm_never_imports_numba(tmp_path) -> None:
    """The window asks before it opens (the "preparing solvers" screen); the answer is file reads
    (before: it imported every kernel module, and with them numba, to read their LAZY flags)."""
    code = "import sys, ikcore.compiled as c; c.cache_is_warm(); c.cache_is_warm(('_fabrik',)); print('numba' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(IKPLAY_CACHE_DIR=str(tmp_path / "c")), capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == "False"
