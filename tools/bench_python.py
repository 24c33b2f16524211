#!/usr/bin/env python3
"""A solve from Python against the same solve from Rust (issue #16), on this
machine, one after the other: `ofc solve` (release build) and `ofc.Task.solve`
(the installed package, a release build), best of N runs each.

    cargo build --release -p experiments --bin ofc
    v/bin/python tools/bench_python.py [--runs 5] [--ofc target/release/ofc]

It prints, per task, the solve's own time (the `in … ms` that `ofc solve`
prints, and Result.solve_s), Python's wall time around Task.solve() (which
adds the conversion at the boundary), and their ratio.
"""
import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

import ofc

ROOT = Path(__file__).resolve().parents[1]
TASKS = ["wam4_center", "wam7_center", "wam7_right"]


def rust_ms(exe, task):
    out = subprocess.run([exe, "solve", str(task), "--quiet", "-o", "-"], capture_output=True, text=True)
    m = re.search(r"after \d+ iterations in (\d+) ms", out.stderr + out.stdout)
    if not m:
        sys.exit(f"no solve time in the output of {exe} solve {task}:\n{out.stderr}")
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--ofc", default=str(ROOT / "target/release/ofc"))
    args = ap.parse_args()
    if not Path(args.ofc).exists():
        sys.exit(f"{args.ofc} not found: cargo build --release -p experiments --bin ofc")
    print("| task | Rust `ofc solve` [ms] | Python `solve_s` [ms] | Python wall [ms] | Python / Rust |")
    print("|---|---|---|---|---|")
    for name in TASKS:
        path = ROOT / "configs/tasks" / f"{name}.toml"
        task = ofc.Task.from_toml(path)
        rust, py_solve, py_wall = [], [], []
        for _ in range(args.runs):  # alternate, so that a slow moment hits both
            rust.append(rust_ms(args.ofc, path))
            t0 = time.perf_counter()
            r = task.solve()
            py_wall.append(1e3 * (time.perf_counter() - t0))
            py_solve.append(1e3 * r.solve_s)
        best = min(rust)
        print(f"| {name} | {best:.0f} | {min(py_solve):.0f} | {min(py_wall):.0f} | {min(py_wall) / best:.3f} |")


if __name__ == "__main__":
    main()
