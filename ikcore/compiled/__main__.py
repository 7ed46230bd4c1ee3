"""``python -m ikcore.compiled --warm``: compile (or load from the cache) every kernel once and
print how long it took and where the cache is — ``make setup`` runs it, so the first window or
test run does not wait for the compiler."""

from __future__ import annotations

import argparse
import time

from . import jit_status, kernels


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ikcore.compiled", description=__doc__)
    ap.add_argument("--warm", action="store_true", help="compile or load every kernel now")
    args = ap.parse_args(argv)
    print(jit_status())
    if args.warm:
        t0 = time.perf_counter()
        kernels()
        print(f"kernels ready in {time.perf_counter() - t0:.1f} s (numba import included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
