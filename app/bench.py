"""``ikplay bench NAME [--quick] [--json PATH]``: run benchmarks and print their tables."""

from __future__ import annotations

import argparse
import importlib

BENCHES = {
    "kinematics": "ikcore.benchmarks.kinematics",
    "solvers": "ikcore.benchmarks.solvers",
    "analysis": "ikcore.benchmarks.analysis",
    "viewer": "app.benchmarks",
}


def main(argv: list[str]) -> int:
    """Run one benchmark (or ``all``); print a table and optionally write JSON."""
    from ikcore.benchmarks import print_table, write_json

    ap = argparse.ArgumentParser(prog="ikplay bench", description=__doc__)
    ap.add_argument("name", choices=[*BENCHES, "all"])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    ap.add_argument("--json", metavar="PATH", help="also write the rows as JSON")
    args = ap.parse_args(argv)
    names = list(BENCHES) if args.name == "all" else [args.name]
    status = 0
    for name in names:
        try:
            mod = importlib.import_module(BENCHES[name])
        except ModuleNotFoundError:
            print(f"bench {name}: not yet available in this build")
            status = 2
            continue
        rows = mod.run(quick=args.quick)
        print_table(rows, title=f"== bench {name}")
        print()
        if args.json:
            path = args.json if len(names) == 1 else args.json.replace(".json", f".{name}.json")
            write_json(path, name, rows)
    return status
