#!/usr/bin/env python3
"""Batch solves and the initialisation library on this machine (issue #27,
docs/scaling.md), with the installed package (a release build):

    v/bin/pip install ./crates/ofc-py "distributed>=2024"
    target/release/ofc library build configs/tasks/wam7_center.toml \\
        --grid 0.40:0.65:10,-0.25:0.25:10,0.10:0.40:10 --out wam7.ofclib
    v/bin/python tools/bench_batch.py [--library wam7.ofclib [--task TASK.toml]] [--tasks 40]
        [--held-out 50] [--no-dask]

It prints:
- `ofc.solve_many` of N WAM7 tasks (seeded targets inside the grid's box) over a Dask
  LocalCluster with 1 and with 2 worker processes: wall time, throughput, their ratio,
  and whether every result equals the serial solve's bit for bit;
- the Dask path's overhead per task against a direct `task.solve()`, measured on 200
  one-iteration solves of the 4-DoF arm at K = 160, so that it is not lost in the solve's
  own time;
- with --library: held-out targets inside the grid solved cold and warm-started from the
  library (`task.solve(library=lib)`): iterations, cost against the cold solve's, and the
  largest limit violation.
"""
import argparse
import pickle
import random
import statistics
import time
import tomllib
from pathlib import Path

import numpy as np

import ofc

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "configs/tasks"
BOX = [(0.40, 0.65), (-0.25, 0.25), (0.10, 0.40)]


def targets(n, seed):
    rng = random.Random(seed)
    return [[rng.uniform(a, b) for a, b in BOX] for _ in range(n)]


def same(a, b):
    return (
        a.cost == b.cost
        and a.iterations == b.iterations
        and np.array_equal(a.u, b.u)
        and np.array_equal(a.gains, b.gains)
    )


def on_cluster(tasks, workers):
    import distributed

    with distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        ex = client.get_executor()
        ofc.solve_many(tasks[:workers], executor=ex, progress=False)  # warm the workers
        t0 = time.perf_counter()
        out = ofc.solve_many(tasks, executor=ex, progress=False)
        return out, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", type=int, default=40)
    ap.add_argument("--library")
    ap.add_argument("--held-out", type=int, default=50)
    ap.add_argument("--task", default=str(TASKS / "wam7_center.toml"),
                    help="the task the library was built for (default: the paper's WAM7 centre task)")
    ap.add_argument("--no-dask", action="store_true", help="only the library's held-out targets")
    args = ap.parse_args()

    base = ofc.Task.from_toml(args.task)
    if not args.no_dask:
        dask_part(args, base)
    if args.library:
        library_part(args, base)


def dask_part(args, base):
    tasks = [base.with_target(t) for t in targets(args.tasks, 1)]
    t0 = time.perf_counter()
    serial = [t.solve() for t in tasks]
    serial_s = time.perf_counter() - t0
    print(f"{len(tasks)} WAM7 tasks, serial task.solve(): {serial_s:.1f} s "
          f"({sum(r.iterations for r in serial)} iterations)")
    walls = {}
    for workers in (1, 2):
        out, wall = on_cluster(tasks, workers)
        walls[workers] = wall
        identical = all(same(a, b) for a, b in zip(out, serial))
        print(f"solve_many on a Dask LocalCluster, {workers} worker(s): {wall:.1f} s wall, "
              f"{len(tasks) / wall:.2f} tasks/s, bit-identical to serial: {identical}")
    print(f"throughput 2 workers / 1 worker: {walls[1] / walls[2]:.2f}x")

    d = tomllib.loads((TASKS / "wam4_center.toml").read_text())
    d["horizon"]["steps"] = 160
    d.setdefault("solver", {}).setdefault("settings", {})["max_iterations"] = 1
    small = ofc.Task(d, base_dir=TASKS)
    few = [small.with_target([0.5 + 0.0002 * i, 0.0, 0.25]) for i in range(200)]
    t0 = time.perf_counter()
    direct = [t.solve() for t in few]
    direct_s = time.perf_counter() - t0
    _, dask_s = on_cluster(few, 1)
    print(f"overhead per task, Dask (1 worker) against task.solve(), 4-DoF K = 160, one iteration "
          f"({1e3 * direct_s / len(few):.1f} ms per solve): "
          f"{1e3 * (dask_s - direct_s) / len(few):.1f} ms")
    print(f"pickled sizes: WAM7 task {len(pickle.dumps(base)) / 1e3:.1f} kB, "
          f"result {len(pickle.dumps(serial[0])) / 1e3:.0f} kB "
          f"(its policy file as JSON {len(serial[0].policy.to_json()) / 1e3:.0f} kB)")


def library_part(args, base):
    lib = ofc.Library.load(args.library)
    held = targets(args.held_out, 2)
    rows = []
    for t in held:
        task = base.with_target(t)
        cold = task.solve()
        warm = task.solve(library=lib)
        rows.append((cold, warm))
    ok = [(c, w) for c, w in rows if c.converged and w.converged]
    cold_its = statistics.median(c.iterations for c, _ in ok)
    warm_its = statistics.median(w.iterations for _, w in ok)
    rel = [(w.cost - c.cost) / c.cost for c, w in ok]
    within = sum(r <= 0.005 for r in rel)
    viol = max(max(w.limit_violation) for _, w in ok)
    outside = lambda r: r.limit_violation[0] > 1e-4 or r.limit_violation[1] > 1e-3
    cold_out = sum(outside(c) for c, _ in ok)
    warm_out = sum(outside(w) for _, w in ok)
    cold_ms = statistics.median(1e3 * c.solve_s for c, _ in ok)
    warm_ms = statistics.median(1e3 * w.solve_s for _, w in ok)
    print(f"library {args.library}: {len(lib)} entries; {len(held)} held-out targets, "
          f"{len(ok)} converged both ways")
    print(f"  median iterations cold {cold_its}, warm {warm_its} "
          f"(ratio {warm_its / cold_its:.2f}); median solve cold {cold_ms:.0f} ms, warm {warm_ms:.0f} ms")
    print(f"  warm cost - cold cost: median {100 * statistics.median(rel):+.3f} %, "
          f"worst {100 * max(rel):+.2f} %, best {100 * min(rel):+.2f} %; "
          f"{within}/{len(ok)} within +0.5 %")
    print(f"  largest limit violation of a warm plan: {viol:.4f} (rad or rad/s); plans outside "
          f"the limits (1e-4 rad, 1e-3 rad/s): cold {cold_out}, warm {warm_out}")
    worse = sorted(((r, c.cost, w.cost) for r, (c, w) in zip(rel, ok) if r > 0.005), reverse=True)
    for r, c, w in worse:
        print(f"  warm {100 * r:+.2f} %: cost {w:.3f} against the cold solve's {c:.3f}")


if __name__ == "__main__":
    main()
