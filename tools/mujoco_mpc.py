#!/usr/bin/env python3
"""Runs a task's MPC (`ofc.Mpc`) and its fixed policy on MuJoCo: an independent simulator of
the arm, with links heavier and friction stronger than planned, the rotor inertia included,
integrated by RK4 with fine sub-steps. The controller runs at the task's period (500 Hz):
each tick it reads MuJoCo's joint state and applies the torques it returns; `ofc.Mpc.step`
re-plans inside the call (no compute delay), and after the reach it keeps re-planning the
receding hold for `--hold` seconds. The fixed policy holds with its last knot's law.

    python tools/mujoco_mpc.py TASK.toml [--hold 2.0] [--mass-factor 1.1]
        [--friction-factor 1.2] [--substeps 8] [--no-coarse-correction]

MuJoCo's model is built from the URDF text the plan's policy file carries, with
`fusestatic="false"` so that the tool link stays a body. Viscous friction becomes
`dof_damping`, Coulomb friction MuJoCo's `frictionloss` (a dry-friction constraint, not the
planner's arctan), both times the friction factor; link masses and inertias are scaled by
the mass factor; the rotor inertia becomes `dof_armature`. Joint limits are not enforced
(they are measured). Prints, for MPC and the fixed policy:
- the tool error and the largest joint speed at T;
- the error and the largest joint speed (20 ms mean) at the end of the hold;
- the largest joint-limit violation during the hold.

Needs mujoco (3.x), numpy and the `ofc` package (crates/ofc-py); the project does not need
this. Serial chains only (every URDF joint planned).
"""
import argparse
import json
import tomllib
from pathlib import Path

import mujoco
import numpy as np

import ofc


def mujoco_model(policy, mass_factor, friction_factor, substeps):
    """MuJoCo's model of the policy's robot, and its joints' qpos / dof addresses."""
    pm = policy["planning_model"]
    urdf = pm["urdf_xml"]
    head = urdf.index(">", urdf.index("<robot")) + 1
    compiler = '<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>'
    m = mujoco.MjModel.from_xml_string(urdf[:head] + compiler + urdf[head:])
    names = policy["joint_names"]
    if m.njnt != len(names):
        raise SystemExit(f"{m.njnt} joints in the URDF, {len(names)} planned: serial chains only")
    qadr = np.array([m.joint(nm).qposadr[0] for nm in names])
    dadr = np.array([m.joint(nm).dofadr[0] for nm in names])
    m.body_mass[:] *= mass_factor
    m.body_inertia[:] *= mass_factor
    m.dof_armature[dadr] = pm["armature"]
    m.dof_damping[dadr] = np.array(pm["viscous"]) * friction_factor
    m.dof_frictionloss[dadr] = np.array(pm["coulomb"]) * friction_factor
    limits = (m.jnt_range[[m.joint(nm).id for nm in names]]).copy()
    m.jnt_limited[:] = 0
    m.opt.gravity[:] = pm["gravity"]
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.timestep = policy["dt"] / substeps
    return m, qadr, dadr, limits


def run(task, control, policy, hold_s, args, tip):
    """One episode: the reach of `task` and a hold of `hold_s`, `control(k, t, x)` each tick."""
    m, qadr, dadr, limits = mujoco_model(policy, args.mass_factor, args.friction_factor, args.substeps)
    d = mujoco.MjData(m)
    n, dt, steps = task.dof, task.dt, task.steps
    d.qpos[qadr] = task.q0
    mujoco.mj_forward(m, d)
    tool = m.body(tip).id
    hold = int(round(hold_s / dt))
    target = np.asarray(task.target)
    speeds, errors, worst = [], [], 0.0
    for k in range(steps + hold):
        x = np.concatenate([d.qpos[qadr], d.qvel[dadr]])
        u = control(k, k * dt, x)
        d.qfrc_applied[dadr] = u
        for _ in range(args.substeps):
            mujoco.mj_step(m, d)
        q = d.qpos[qadr]
        if k >= steps:
            worst = max(worst, float(np.max(np.maximum(limits[:, 0] - q, q - limits[:, 1]).clip(0.0))))
        speeds.append(np.abs(d.qvel[dadr]).copy())
        errors.append(1e3 * np.linalg.norm(d.xpos[tool] - target))
    window = max(1, int(round(0.02 / dt)))
    return {
        "error_at_t_mm": errors[steps - 1],
        "speed_at_t": float(np.max(speeds[steps - 1])),
        "error_after_hold_mm": errors[-1],
        "speed_after_hold": float(np.max(np.mean(speeds[-window:], axis=0))),
        "violation_in_hold_rad": worst,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task")
    p.add_argument("--hold", type=float, default=2.0, help="the hold after the reach (s)")
    p.add_argument("--mass-factor", type=float, default=1.1)
    p.add_argument("--friction-factor", type=float, default=1.2)
    p.add_argument("--substeps", type=int, default=8)
    p.add_argument("--no-coarse-correction", action="store_true", help="[mpc] coarse_correction = false")
    a = p.parse_args()
    path = Path(a.task)
    config = tomllib.loads(path.read_text())
    if a.no_coarse_correction:
        config.setdefault("mpc", {})["coarse_correction"] = False
    task = ofc.Task(config, base_dir=path.parent)
    plan = task.solve().policy
    policy = json.loads(plan.to_json())
    tip = config["robot"].get("tip", "tool")
    mpc = ofc.Mpc(task, plan, hold_s=a.hold)
    last = task.steps - 1
    rows = {
        "MPC": run(task, lambda k, t, x: mpc.step(t, x), policy, a.hold, a, tip),
        "fixed policy": run(task, lambda k, t, x: plan.control(min(k, last), x), policy, a.hold, a, tip),
    }
    print(
        f"{a.task} on MuJoCo (links x{a.mass_factor}, friction x{a.friction_factor}, rotor inertia, "
        f"RK4 x{a.substeps}), a {a.hold} s hold; coarse_correction = {not a.no_coarse_correction}"
    )
    for name, r in rows.items():
        print(
            f"{name:>12}: at T {r['error_at_t_mm']:.2f} mm, {r['speed_at_t']:.3f} rad/s; after the hold "
            f"{r['error_after_hold_mm']:.2f} mm, {r['speed_after_hold']:.3f} rad/s; "
            f"limit violation in the hold {r['violation_in_hold_rad']:.3f} rad"
        )


if __name__ == "__main__":
    main()
