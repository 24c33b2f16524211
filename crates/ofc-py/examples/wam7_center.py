"""Solve the 7-DoF WAM's centre reach (paper Table III), run the policy on the
simulated plant, and plot the joint angles and feedback gains.

    python crates/ofc-py/examples/wam7_center.py --out DIR

The figure (DIR/wam7_center.png) needs matplotlib; without it the script
prints the figures and skips the plot. An existing figure is kept unless
--force.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

import ofc

ROOT = Path(__file__).resolve().parents[3]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("."), help="where to write wam7_center.png")
    ap.add_argument("--force", action="store_true", help="overwrite an existing figure")
    ap.add_argument("--trials", type=int, default=5)
    args = ap.parse_args()

    task = ofc.Task.from_toml(ROOT / "configs/tasks/wam7_center.toml")
    result = task.solve()
    print(f"{result.status} after {result.iterations} iterations, cost {result.cost:.3f}, "
          f"plan {result.error_mm:.2f} mm from the target")
    trials = ofc.simulate(result.policy, trials=args.trials, seed=1)
    errors = np.array([t["error_mm"] for t in trials])
    print(f"on the plant: {errors.mean():.2f} ± {errors.std(ddof=1) if len(errors) > 1 else 0.0:.2f} mm "
          f"over {len(errors)} trials")

    try:
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure")
        return 0
    figure = args.out / "wam7_center.png"
    if figure.exists() and not args.force:
        print(f"{figure} exists: not overwritten (pass --force)", file=sys.stderr)
        return 1
    n, dt = task.dof, task.dt
    t = np.arange(task.steps + 1) * dt
    fig, (ax_q, ax_l) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for j, name in enumerate(task.joint_names):
        line, = ax_q.plot(t, result.x[:, j], label=name)
        for tr in trials:
            s = slice(tr["reach_start"], tr["reach_end"] + 1)
            ax_q.plot(t, tr["x"][s, j], color=line.get_color(), alpha=0.3, lw=0.8)
        # Position gains L(j, j) over time (eq. 7-8).
        ax_l.plot(t[:-1], result.gains[:, j, j], label=name)
    ax_q.set_ylabel("q [rad] (plan, and trials faint)")
    ax_l.set_ylabel("L(j, j) [N m/rad]")
    ax_l.set_xlabel("t [s]")
    ax_q.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(figure, dpi=100)
    print(f"wrote {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
