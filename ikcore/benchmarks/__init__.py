"""Benchmarks that print figures (``ikplay bench ...``). Numbers, never pass/fail.

Each benchmark module has ``run(quick: bool) -> list[dict]`` (one dict a table row) and the
shared :func:`print_table` / :func:`write_json` helpers keep the output uniform.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

__all__ = ["machine_info", "print_table", "time_call", "write_json"]


def time_call(fn: Callable[[], object], *, repeat: int = 200, warmup: int = 20) -> np.ndarray:
    """Wall times (seconds) of ``repeat`` calls of ``fn`` after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeat)
    for i in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def print_table(rows: Sequence[dict], columns: Sequence[str] | None = None, title: str = "") -> None:
    """Print rows as an aligned text table (floats with 4 significant digits)."""
    if not rows:
        return
    cols = list(columns or rows[0].keys())

    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    if title:
        print(title)
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)))


def machine_info() -> dict:
    """Python, numpy and CPU facts recorded beside benchmark figures."""
    import os

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }


def write_json(path: str | Path, name: str, rows: Sequence[dict]) -> None:
    """Write ``{"benchmark": name, "machine": ..., "rows": rows}`` to ``path``."""
    Path(path).write_text(
        json.dumps({"benchmark": name, "machine": machine_info(), "rows": list(rows)}, indent=2)
    )
