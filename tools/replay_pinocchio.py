#!/usr/bin/env python3
"""Replays an ofc-policy/2 file on an independent rigid-body model of the arm: Pinocchio's
ABA (not wam-model), rotor inertia included (model.armature), links heavier and friction
stronger than planned, integrated by RK4 with fine sub-steps. The feedback law
u_k = clamp(ū_k + L_k (x − x̄_k)) runs at the policy's period, exactly as plant-sim's
OfcController does, between holds under gravity compensation of the planning model.

    ~/.cache/ofc-crocoddyl-venv/bin/python tools/replay_pinocchio.py POLICY.json [...]
        [--mass-factor 1.1] [--friction-factor 1.2] [--substeps 16]

Prints the tool's final error per policy (docs/ofc-costs.md, "Noise and re-planning").
With `--task TASK.toml` (the task the policy was solved for) it also measures what the task
is for besides its target: each `[[via]]` point's distance at its knot and, for a `[throw]`,
where the object lands from the replayed release state (docs/ofc-costs.md, "Throwing"), and
for a hit (`[target] velocity`) the tool's speed and direction at T. With `--solve-json
STATS.json` (what `ofc solve --json` wrote for the policy) it also measures the smallest
clearance between the solve's collision spheres and its obstacles over the replayed reach.
Everything the model needs comes from the policy file (URDF text, friction, armature,
gravity, start, target). Needs pin (pin==4.0.0) and numpy; the project does not need this.
"""
import argparse
import json
import math
import tomllib

import numpy as np
import pinocchio as pin


def load(policy):
    pm = policy["planning_model"]
    full = pin.buildModelFromXML(pm["urdf_xml"])
    names = policy["joint_names"]
    lock = [full.getJointId(full.names[i]) for i in range(1, full.njoints) if full.names[i] not in names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    assert [model.names[i] for i in range(1, model.njoints)] == names, "joint order"
    model.gravity.linear = np.array(pm["gravity"])
    model.armature = np.array(pm["armature"])
    return model


def heavier(model, factor):
    m = model.copy()
    for i in range(1, m.njoints):
        y = m.inertias[i]
        m.inertias[i] = pin.Inertia(y.mass * factor, y.lever, y.inertia * factor)
    return m


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policies", nargs="+")
    p.add_argument("--mass-factor", type=float, default=1.1)
    p.add_argument("--friction-factor", type=float, default=1.2)
    p.add_argument("--substeps", type=int, default=16)
    p.add_argument("--hold-before", type=float, default=0.2)
    p.add_argument("--hold-after", type=float, default=0.4)
    p.add_argument("--task", help="the task file: also measure its via points, hit and throw")
    p.add_argument("--solve-json", help="`ofc solve --json` of the policy: the collision spheres and "
                   "obstacles whose clearance to measure")
    a = p.parse_args()
    task = {}
    if a.task:
        with open(a.task, "rb") as f:
            task = tomllib.load(f)
    spheres, obstacles = [], []
    if a.solve_json:
        with open(a.solve_json) as f:
            stats = json.load(f)
        spheres, obstacles = stats.get("collision_spheres", []), stats.get("obstacles", [])
    for path in a.policies:
        with open(path) as f:
            pol = json.load(f)
        nominal = load(pol)
        truth = heavier(nominal, a.mass_factor)
        dn, dt_ = nominal.createData(), truth.createData()
        n = nominal.nq
        pm = pol["planning_model"]
        fric = pol["friction"]
        bv = np.array(pm["viscous"]) * a.friction_factor
        bc = np.array(pm["coulomb"]) * a.friction_factor
        s = pm["steepness"]
        dt = pol["dt"]
        h = dt / a.substeps
        lo = np.array([-np.inf if v is None else v for v in pol["u_min"]])
        hi = np.array([np.inf if v is None else v for v in pol["u_max"]])
        xbar = np.array(pol["x_nominal"])
        ubar = np.array(pol["u_nominal"])
        gains = np.array(pol["feedback_gains"])
        kk = len(ubar)

        def f(x, u):
            q, v = x[:n], x[n:]
            tau = u.copy()
            if fric:
                tau -= bc * (2.0 / math.pi) * np.arctan(s * v) + bv * v
            return np.concatenate([v, pin.aba(truth, dt_, q, v, tau)])

        def step(x, u):
            for _ in range(a.substeps):
                k1 = f(x, u)
                k2 = f(x + 0.5 * h * k1, u)
                k3 = f(x + 0.5 * h * k2, u)
                k4 = f(x + h * k3, u)
                x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            return x

        q0 = xbar[0][:n]
        x = np.concatenate([q0, np.zeros(n)])
        g0 = pin.computeGeneralizedGravity(nominal, dn, q0)
        for _ in range(round(a.hold_before / dt)):
            x = step(x, g0)
        fid = truth.getFrameId(pol["tip_link"])
        states = [x]
        for k in range(kk):
            u = np.clip(ubar[k] + gains[k] @ (x - xbar[k]), lo, hi)
            x = step(x, u)
            states.append(x)

        def tool(xk):
            pin.forwardKinematics(truth, dt_, xk[:n], xk[n:])
            pin.updateFramePlacements(truth, dt_)
            v = pin.getFrameVelocity(truth, dt_, fid, pin.LOCAL_WORLD_ALIGNED).linear
            return dt_.oMf[fid].translation.copy(), np.array(v)

        def hit_summary(vk, want):
            want = np.array(want, dtype=float)
            speed = np.linalg.norm(vk)
            cos = float(np.dot(vk, want) / max(speed * np.linalg.norm(want), 1e-300))
            angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
            return (f"tool speed {speed:.3f} m/s ({100.0 * (speed / np.linalg.norm(want) - 1.0):+.1f} %), "
                    f"{angle:.2f} deg off the commanded direction")
        for i, via in enumerate(task.get("via", [])):
            k = round(via["t"] / dt)
            pk, vk = tool(states[k])
            d = 1000.0 * np.linalg.norm(pk - np.array(via["position"]))
            at = f", {hit_summary(vk, via['velocity'])}" if "velocity" in via else ""
            print(f"  via point {i + 1} at {via['t']:.3f} s: {d:.3f} mm from it{at}")
        hit = task.get("target", {}).get("velocity")
        if hit is not None:
            _, vk = tool(states[kk])
            print(f"  hit at T: {hit_summary(vk, hit)}")
        if spheres and obstacles:
            frames = [truth.getFrameId(sp["link"]) for sp in spheres]
            smallest = (np.inf, None, None)
            for k, xk in enumerate(states):
                pin.framesForwardKinematics(truth, dt_, xk[:n])
                for j, (sp, fr) in enumerate(zip(spheres, frames)):
                    c = dt_.oMf[fr].act(np.array(sp.get("offset", [0.0, 0.0, 0.0]), dtype=float))
                    for ob in obstacles:
                        d = np.linalg.norm(c - np.array(ob["center"])) - ob["radius"] - sp["radius"]
                        if d < smallest[0]:
                            smallest = (d, j, k)
            d, j, k = smallest
            print(f"  obstacles: smallest clearance {1000.0 * d:.2f} mm (sphere {j} on {spheres[j]['link']}, "
                  f"knot {k}) over the replayed reach")
        if "throw" in task:
            th = task["throw"]
            pk, vk = tool(states[round(th["t_release"] / dt)])
            g = -pm["gravity"][2]
            h_land = th["landing"][2]
            disc = vk[2] ** 2 + 2.0 * g * (pk[2] - h_land)
            if disc < 0.0:
                print("  throw: the object never comes down to the landing plane")
            else:
                t_star = (vk[2] + math.sqrt(disc)) / g
                land = pk[:2] + vk[:2] * t_star
                d = 1000.0 * np.linalg.norm(land - np.array(th["landing"][:2]))
                print(f"  throw: release speed {np.linalg.norm(vk):.3f} m/s, lands {d:.1f} mm from the landing point")
        x = states[-1]
        pin.framesForwardKinematics(truth, dt_, x[:n])
        err = 1000.0 * np.linalg.norm(dt_.oMf[fid].translation - np.array(pol["target_position"]))
        print(f"{path}: {err:.3f} mm at the end of the reach (links x{a.mass_factor}, friction x{a.friction_factor}, "
              f"RK4 x{a.substeps} per {dt * 1e3:g} ms, rotor inertia {'on' if any(pm['armature']) else 'off'})")


if __name__ == "__main__":
    main()
