#!/usr/bin/env python3
"""Crocoddyl on the random-target suite (tests/fixtures/target_suite.json), for
`ofc suite --crocoddyl`: the same problems, solved by the harness in ../shared/bench/
(FDDP and BoxFDDP on the paper's soft barriers; Crocoddyl has no hard state limits).

    ~/.cache/ofc-crocoddyl-venv/bin/python tools/crocoddyl_suite.py --out /tmp/croc_suite.json
    cargo run --release -p experiments --bin ofc -- suite --crocoddyl /tmp/croc_suite.json

The problem matches `experiments::suite::suite_task`: the paper's weights, friction off,
K = 800 over 1.6 s, q0 and armature from the suite, velocity limits min(URDF, 3 rad/s)
(our default velocity cap), torque limits from the URDF. Crocoddyl's Euler node is
semi-implicit, which is our implicit step without friction. The harness is a measuring
instrument beside the project: nothing in the project needs this script.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
VELOCITY_CAP = 3.0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--harness", default=os.path.join(ROOT, "..", "shared", "bench", "croc_reach.py"))
    p.add_argument("--out", required=True)
    p.add_argument("--solvers", default="fddp,boxfddp")
    p.add_argument("--robots", default="")
    p.add_argument("--targets", default="", help="comma-separated indices (default: all)")
    p.add_argument("--K", type=int, default=800)
    p.add_argument("--max-iter", type=int, default=300)
    a = p.parse_args()
    with open(os.path.join(ROOT, "tests", "fixtures", "target_suite.json")) as f:
        suite = json.load(f)
    only = [r for r in a.robots.split(",") if r]
    idx = [int(i) for i in a.targets.split(",") if i]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for robot in suite["robots"]:
            if only and robot["name"] not in only:
                continue
            urdf = os.path.join(ROOT, robot["urdf"])
            full = pin.buildModelFromUrdf(urdf)
            lock = [full.getJointId(j) for j in robot["frozen"]]
            model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
            qd_max = [float(min(v if v > 0 else float("inf"), VELOCITY_CAP)) for v in model.velocityLimit]
            n = model.nq
            cfg = os.path.join(tmp, robot["name"] + ".toml")
            with open(cfg, "w") as f:
                f.write(f"nq = {n}\n[horizon]\nT = {suite['duration']}\nK = {a.K}\n")
                f.write("[cost]\nw_p = 50000.0\nw_v = 5000.0\nw_e = 1.0\nw_pb = 50.0\nw_vb = 100.0\nK_s = 10\n")
                f.write(f"[start]\nq0 = {robot['q0']}\n[limits]\nqd_max = {qd_max}\n")
                f.write(f"[dynamics]\nfriction = false\narmature = {robot['armature']}\n")
                f.write(f"[solver]\nmax_iter = {a.max_iter}\n")
            for i, t in enumerate(robot["targets"]):
                if idx and i not in idx:
                    continue
                for solver in a.solvers.split(","):
                    out = os.path.join(tmp, f"{robot['name']}_{i}_{solver}.json")
                    cmd = [sys.executable, a.harness, "--urdf", urdf, "--frame", robot["tip"], "--config", cfg,
                           "--target=" + ",".join(str(v) for v in t["position"]), "--solver", solver,
                           "--threads", "1", "--json", out, "--quiet", "--no-history"]
                    if robot["frozen"]:
                        cmd += ["--lock", ",".join(robot["frozen"])]
                    env = dict(os.environ, OMP_NUM_THREADS="1")
                    subprocess.run(cmd, check=True, env=env)
                    with open(out) as f:
                        r = json.load(f)
                    terms = r["paper_cost_terms"]
                    rows.append({
                        "robot": robot["name"],
                        "target": i,
                        "solver": solver,
                        "objective": r["paper_cost_numpy"] - terms["position_barrier"] - terms["velocity_barrier"],
                        "iterations": r["iterations"],
                        "converged": bool(r["converged"]),
                        "position_violation": r["max_position_limit_violation_rad"],
                        "velocity_violation": r["max_velocity_limit_violation_rad_s"],
                        "time_s": r["solve_time_s"],
                    })
                    print(f"{robot['name']} {i} {solver}: J {rows[-1]['objective']:.3f} in {r['iterations']} it, "
                          f"excursion {rows[-1]['position_violation']:.3g} rad / {rows[-1]['velocity_violation']:.3g} rad/s",
                          file=sys.stderr)
    with open(a.out, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
