"""``python -m ikcore.compiled --warm``: compile (or load from the cache) every kernel once and
print how long it took and where the cache is — ``make setup`` runs it, so the first window or
test run does not wait for the compiler."""

from __future__ import annotations

import argparse
import time

from . import cache_is_warm, compile_report, jit_status, warm


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ikcore.compiled", description=__doc__)
    ap.add_argument("--warm", action="store_true", help="compile or load every kernel now")
    args = ap.parse_args(argv)
    print(jit_status())
    print("cache warm" if cache_is_warm() else "cache cold: the first solve compiles the kernels (~20 s)")
    if args.warm:
        t0 = time.perf_counter()
        warm(lambda i, n, name: print(f"  [{i}/{n}] {name}" if name else "  done", flush=True))
        print(f"kernels ready in {time.perf_counter() - t0:.1f} s (numba import included)")
        if compile_report():
            print(compile_report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
