#!/usr/bin/env python3
"""mim-solvers' CSQP on the random-target suite (tests/fixtures/target_suite.json) with hard
limits, for `ofc suite --crocoddyl`: the problem our `[limits] mode = "hard"` solves, handed
to a constrained SQP (Jordana et al. 2023) built on Crocoddyl.

    python3 -m venv /tmp/croc && /tmp/croc/bin/pip install "pin==4.0.0" "crocoddyl==3.2.1" mim-solvers
    /tmp/croc/bin/python tools/csqp_suite.py --out /tmp/csqp_suite.json
    cargo run --release -p experiments --bin ofc -- suite --variants hard --crocoddyl /tmp/csqp_suite.json

The problem matches `experiments::suite::suite_task` with `mode = "hard"`: the paper's
weights without the barrier terms (w_p = 5e4 on the tool position at T, w_v = 5e3 on the
joint speeds at T, w_e = 1 on the torques, the soft start/stop ramp over K_s = 10 knots),
friction off, rotor inertia from the suite, K = 800 over 1.6 s, the gravity torques at q0 as
the initial guess, and as constraints at every knot k = 1..K: the URDF's angle limits, the
velocity limits min(URDF, 3 rad/s) and the URDF's torque limits (on u_0..u_{K-1}). Crocoddyl's
Euler node is semi-implicit, which is our implicit step without friction.

CSQP stops on its own KKT residual: max(primal, dual) ≤ `--tol` (the dual residual in
Crocoddyl's cost units, the primal one in rad, rad/s and N m). Ours stops on the model's
predicted decrease and the largest violation (docs/ofc-costs.md, "Hard limits"); the two
rules are not the same measure, so the harness runs CSQP at the tolerances `--tol` lists
and reports the cost each reached. The harness is a measuring instrument beside the
project: nothing in the project needs this script.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import pinocchio as pin
import crocoddyl  # noqa: F401  (loads the shared libraries mim_solvers links against)
import mim_solvers

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
VELOCITY_CAP = 3.0
W_P, W_V, W_E, K_S = 5e4, 5e3, 1.0, 10


def soft_weight(k, K, Ks):
    """The soft start/stop ramp w*_v(k) (eq. 15)."""
    if k < Ks:
        return 1.0 - k / Ks
    if k > K - Ks:
        return 1.0 - (K - k) / Ks
    return 0.0


def limits(model):
    n = model.nv
    q_min = np.array(model.lowerPositionLimit, dtype=float)
    q_max = np.array(model.upperPositionLimit, dtype=float)
    qd_max = np.array([min(v if v > 0 else np.inf, VELOCITY_CAP) for v in model.velocityLimit])
    u_max = np.array(model.effortLimit, dtype=float)
    for i in range(n):
        if not (np.isfinite(q_min[i]) and np.isfinite(q_max[i])) or q_max[i] <= q_min[i] or abs(q_max[i]) > 1e10:
            q_min[i], q_max[i] = -1e10, 1e10  # CSQP takes finite bounds
        if not (np.isfinite(u_max[i]) and 0 < u_max[i] < 1e10):
            u_max[i] = 1e10
    return q_min, q_max, qd_max, u_max


def build(model, frame_id, target, x0, K, dt, lim):
    q_min, q_max, qd_max, u_max = lim
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    nu = actuation.nu
    nq = model.nq
    xzero = np.zeros(state.nx)
    vel_sel = np.concatenate([np.zeros(nq), np.ones(model.nv)])
    x_lb, x_ub = np.concatenate([q_min, -qd_max]), np.concatenate([q_max, qd_max])

    def constraints(with_control):
        c = crocoddyl.ConstraintModelManager(state, nu)
        c.addConstraint("state", crocoddyl.ConstraintModelResidual(
            state, crocoddyl.ResidualModelState(state, xzero, nu), x_lb, x_ub))
        if with_control:
            c.addConstraint("torque", crocoddyl.ConstraintModelResidual(
                state, crocoddyl.ResidualModelControl(state, nu), -u_max, u_max))
        return c

    def running(wsoft):
        costs = crocoddyl.CostModelSum(state, nu)
        costs.addCost("effort", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, nu)),
                      2.0 * W_E)
        if wsoft > 0.0:
            costs.addCost("soft_vel", crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(vel_sel),
                crocoddyl.ResidualModelState(state, xzero, nu)), 2.0 * wsoft)
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs, constraints(True))
        return crocoddyl.IntegratedActionModelEuler(dam, dt)

    cache = {}
    nodes = []
    for k in range(K):
        w = soft_weight(k, K, K_S)
        if w not in cache:
            cache[w] = running(w)
        nodes.append(cache[w])
    tcosts = crocoddyl.CostModelSum(state, nu)
    tcosts.addCost("goal", crocoddyl.CostModelResidual(
        state, crocoddyl.ResidualModelFrameTranslation(state, frame_id, target, nu)), 2.0 * W_P)
    tcosts.addCost("final_vel", crocoddyl.CostModelResidual(
        state, crocoddyl.ActivationModelWeightedQuad(vel_sel),
        crocoddyl.ResidualModelState(state, xzero, nu)), 2.0 * W_V)
    tdam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, tcosts, constraints(False))
    terminal = crocoddyl.IntegratedActionModelEuler(tdam, 0.0)
    problem = crocoddyl.ShootingProblem(x0, nodes, terminal)
    problem.nthreads = 1  # one thread, as ours
    return problem


def closed_loop(problem, solver):
    """The plan a user runs: x_0 = x0, u_k = ū_k − K_k (x_k − x̄_k) (Crocoddyl's sign), CSQP's
    controls and gains as they are (not clamped: a violated torque bound shows in the row).
    CSQP is a multiple-shooting method, so its x̄ may keep gaps; the rollout has none."""
    xs_bar, us_bar, gains = solver.xs, solver.us, solver.K
    x = np.array(problem.x0)
    xs, us = [x], []
    for k, (m, d) in enumerate(zip(problem.runningModels, problem.runningDatas)):
        u = np.array(us_bar[k]) - np.array(gains[k]) @ (x - np.array(xs_bar[k]))
        m.calc(d, x, u)
        x = np.array(d.xnext)
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us)


def objective(model, data, frame_id, xs, us, target, dt):
    """The paper's cost without the barrier terms (the suite's J), in numpy."""
    nq = model.nq
    K = us.shape[0]
    pin.framesForwardKinematics(model, data, xs[-1, :nq])
    r = data.oMf[frame_id].translation.copy()
    qd = xs[:, nq:]
    wsoft = np.array([soft_weight(k, K, K_S) for k in range(K)])
    j = (W_P * float(np.sum((r - target) ** 2)) + W_V * float(np.sum(qd[-1] ** 2))
         + dt * W_E * float(np.sum(us ** 2)) + dt * float(np.sum(wsoft * np.sum(qd[:K] ** 2, axis=1))))
    return j, 1000.0 * float(np.linalg.norm(r - target))


def violations(model, xs, us, lim):
    q_min, q_max, qd_max, u_max = lim
    nq = model.nq
    q, qd = xs[1:, :nq], xs[1:, nq:]
    qv = float(np.max(np.maximum(np.maximum(q - q_max, q_min - q), 0.0)))
    vv = float(np.max(np.maximum(np.abs(qd) - qd_max, 0.0)))
    uv = float(np.max(np.maximum(np.abs(us) - u_max, 0.0)))
    return qv, vv, uv


QUALITY = 1e-3
POSITION_TOLERANCE, VELOCITY_TOLERANCE = 1e-4, 1e-3


class Trace(mim_solvers.CallbackAbstract):
    """After each CSQP iteration: the closed-loop rollout of its plan, its J and violations; the
    first iteration at which J is within QUALITY of the reference and inside the limits.
    The callback's own time is kept out of the solve's."""

    def __init__(self, model, data, fid, problem, target, dt, lim, ref):
        mim_solvers.CallbackAbstract.__init__(self)
        self.args = (model, data, fid, problem, target, dt, lim)
        self.ref = ref
        self.t0 = 0.0
        self.overhead = 0.0
        self.reached = None
        self.iterations = 0

    def __call__(self, solver, *_):
        start = time.perf_counter()
        self.iterations += 1
        if self.ref is not None and self.reached is None:
            model, data, fid, problem, target, dt, lim = self.args
            xs, us = closed_loop(problem, solver)
            j, _ = objective(model, data, fid, xs, us, target, dt)
            qv, vv, _ = violations(model, xs, us, lim)
            if j <= self.ref["objective"] * (1 + QUALITY) and qv <= POSITION_TOLERANCE and vv <= VELOCITY_TOLERANCE:
                self.reached = (self.iterations, start - self.t0 - self.overhead)
        self.overhead += time.perf_counter() - start


def summarise(rows, reference):
    """Per arm, ranges and medians (in brackets) of CSQP's rows beside ours (the reference's):
    the table of docs/performance.md, "Against mim-solvers' CSQP"."""
    def inside(r):
        return r["position_violation"] <= POSITION_TOLERANCE and r["velocity_violation"] <= VELOCITY_TOLERANCE

    def spread(v, fmt="{:.2f}"):
        return f"{fmt.format(min(v))}–{fmt.format(max(v))} ({fmt.format(statistics.median(v))})"

    def count(v):
        return f"{min(v)}–{max(v)} ({statistics.median(v):g})"

    print("| arm | CSQP: converged (its KKT rule) | inside the limits | iterations | time [s] | J / ours "
          "| within 0.1 % of ours, inside the limits: targets, iterations, time [s] "
          "| ours: iterations at K + at K/8 | ours: time [s] | CSQP / ours, time (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for arm in dict.fromkeys(r["robot"] for r in rows):
        rs = [r for r in rows if r["robot"] == arm and r["solver"] == "csqp"]
        ours = [reference.get((arm, r["target"])) for r in rs]
        line = (f"| {arm} | {sum(r['converged'] for r in rs)} of {len(rs)} | {sum(map(inside, rs))} of {len(rs)} "
                f"| {count([r['iterations'] for r in rs])} | {spread([r['time_s'] for r in rs])} | ")
        if None in ours:
            print(line + "– | – | – | – | – |")
            continue
        hit = [r for r in rs if r["iterations_to_reference"] is not None]
        line += f"{spread([r['objective'] / o['objective'] for r, o in zip(rs, ours)], '{:.3f}')} | {len(hit)} of {len(rs)}"
        if hit:
            line += (f", {count([r['iterations_to_reference'] for r in hit])}, "
                     f"{spread([r['time_to_reference_s'] for r in hit])}")
        line += (f" | {count([o['iterations'] for o in ours])} + {count([o['coarse_iterations'] for o in ours])} "
                 f"| {spread([o['time_s'] for o in ours])} "
                 f"| {statistics.median([r['time_s'] / o['time_s'] for r, o in zip(rs, ours)]):.1f} |")
        print(line)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="the rows (JSON); with --summary, read them from it")
    p.add_argument("--summary", action="store_true",
                   help="solve nothing: print the table of the rows in --out against --reference")
    p.add_argument("--robots", default="", help="comma-separated names (default: all)")
    p.add_argument("--targets", default="", help="comma-separated indices (default: all)")
    p.add_argument("--K", type=int, default=800)
    p.add_argument("--max-iter", type=int, default=150)
    p.add_argument("--tol", default="1e-3", help="CSQP termination tolerances, comma-separated; "
                   "one row per target and tolerance (solver csqp@TOL, the first also as csqp)")
    p.add_argument("--max-qp-iters", type=int, default=50)
    p.add_argument("--reference", default="", help="`ofc suite --variants hard --json` rows: CSQP's "
                   "iterations and time until its plan is within 0.1 %% of ours, inside the limits")
    p.add_argument("--filter-line-search", action="store_true",
                   help="CSQP's filter line search (its default) instead of the merit function")
    p.add_argument("--verbose", action="store_true", help="print CSQP's iterations")
    p.add_argument("--eps-abs", type=float, default=1e-4, help="the stagewise QP's absolute tolerance")
    a = p.parse_args()
    with open(os.path.join(ROOT, "tests", "fixtures", "target_suite.json")) as f:
        suite = json.load(f)
    only = [r for r in a.robots.split(",") if r]
    idx = [int(i) for i in a.targets.split(",") if i]
    tols = [float(t) for t in a.tol.split(",") if t]
    reference = {}
    if a.reference:
        with open(a.reference) as f:
            for r in json.load(f):
                if r["variant"] == "hard":
                    reference[(r["robot"], r["target"])] = r
    if a.summary:
        with open(a.out) as f:
            summarise(json.load(f), reference)
        return
    T = float(suite["duration"])
    dt = T / a.K
    rows = []
    for robot in suite["robots"]:
        if only and robot["name"] not in only:
            continue
        full = pin.buildModelFromUrdf(os.path.join(ROOT, robot["urdf"]))
        lock = [full.getJointId(j) for j in robot["frozen"]]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        if robot["armature"]:
            model.armature[:] = np.array(robot["armature"], dtype=float)
        data = model.createData()
        fid = model.getFrameId(robot["tip"])
        lim = limits(model)
        q0 = np.array(robot["q0"], dtype=float)
        x0 = np.concatenate([q0, np.zeros(model.nv)])
        g0 = pin.computeGeneralizedGravity(model, data, q0).copy()
        for i, t in enumerate(robot["targets"]):
            if idx and i not in idx:
                continue
            target = np.array(t["position"], dtype=float)
            ref = reference.get((robot["name"], i))
            for n_tol, tol in enumerate(tols):
                problem = build(model, fid, target, x0, a.K, dt, lim)
                us0 = [g0.copy() for _ in range(a.K)]
                xs0 = list(problem.rollout(us0))
                solver = mim_solvers.SolverCSQP(problem)
                solver.termination_tolerance = tol
                solver.max_qp_iters = a.max_qp_iters
                solver.eps_abs = a.eps_abs
                solver.eps_rel = 0.0
                solver.use_filter_line_search = a.filter_line_search
                trace = Trace(model, data, fid, problem, target, dt, lim, ref)
                callbacks = [trace] + ([mim_solvers.CallbackVerbose()] if a.verbose else [])
                solver.setCallbacks(callbacks)
                trace.t0 = time.perf_counter()
                converged = bool(solver.solve(xs0, us0, a.max_iter, False))
                elapsed = time.perf_counter() - trace.t0 - trace.overhead
                xs, us = closed_loop(problem, solver)
                j, err = objective(model, data, fid, xs, us, target, dt)
                qv, vv, uv = violations(model, xs, us, lim)
                base = {
                    "robot": robot["name"], "target": i, "objective": j, "iterations": int(solver.iter),
                    "converged": converged, "position_violation": qv, "velocity_violation": vv,
                    "torque_violation": uv, "time_s": elapsed, "error_mm": err, "tolerance": tol,
                    "kkt": float(solver.KKT), "gap_norm": float(solver.gap_norm),
                    "reference_objective": ref["objective"] if ref else None,
                    "iterations_to_reference": trace.reached[0] if trace.reached else None,
                    "time_to_reference_s": trace.reached[1] if trace.reached else None,
                }
                if n_tol == 0:
                    rows.append(dict(base, solver="csqp"))
                if len(tols) > 1:
                    rows.append(dict(base, solver=f"csqp@{tol:g}"))
                reach = (f", within {100 * QUALITY:g} % of ours inside the limits after {trace.reached[0]} it, "
                         f"{trace.reached[1]:.2f} s" if trace.reached else "")
                print(f"{robot['name']} {i} csqp tol {tol:g}: J {j:.3f} in {solver.iter} it, {elapsed:.2f} s, "
                      f"{'converged' if converged else 'NOT converged'} (KKT {solver.KKT:.3g}), error {err:.2f} mm, "
                      f"excursion {qv:.2g} rad / {vv:.2g} rad/s / {uv:.2g} N m{reach}", file=sys.stderr, flush=True)
    if rows:
        summarise(rows, reference)
    with open(a.out, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
