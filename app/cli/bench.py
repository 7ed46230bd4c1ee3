"""``ikplay bench NAME [--quick] [--json PATH]``: run benchmarks and print their tables."""

from __future__ import annotations

import argparse
import importlib

BENCHES = {
    "kinematics": ("ikcore.benchmarks.kinematics",),
    # the humanoid rows (several goals + COM, tracking) belong to the solver table (issue 4)
    "solvers": ("ikcore.benchmarks.solvers", "ikcore.benchmarks.humanoid"),
    "analysis": ("ikcore.benchmarks.analysis",),
    "viewer": ("app.cli.bench_viewer",),
    # ikcore against roboticstoolbox-python / ikpy / pinocchio when installed (not part of "all")
    "peers": ("ikcore.benchmarks.peers",),
}
ALL = ("kinematics", "solvers", "analysis", "viewer")


def main(argv: list[str]) -> int:
    """Run one benchmark (or ``all``); print a table and optionally write JSON."""
    from ikcore.benchmarks import print_table, write_json

    ap = argparse.ArgumentParser(prog="ikplay bench", description=__doc__)
    ap.add_argument("name", choices=[*BENCHES, "all"])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    ap.add_argument("--json", metavar="PATH", help="also write the rows as JSON")
    ap.add_argument("--urdf", metavar="PATH", help="peers: the Panda URDF to use (default: the shipped one)")
    args = ap.parse_args(argv)
    names = list(ALL) if args.name == "all" else [args.name]
    for name in names:
        rows: list[dict] = []
        for module in BENCHES[name]:
            extra = {"urdf": args.urdf} if name == "peers" and args.urdf else {}
            part = importlib.import_module(module).run(quick=args.quick, **extra)
            print_table(part, title=f"== bench {name} ({module.rsplit('.', 1)[-1]})")
            print()
            rows += part
        if args.json:
            path = args.json if len(names) == 1 else args.json.replace(".json", f".{name}.json")
            write_json(path, name, rows)
    return 0
