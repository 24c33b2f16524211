"""Beyond point-to-point reaching (the paper's outlook, Sec. V), from Python:
a throw and a reach around an obstacle on the 4-DoF WAM, each written as a
dict (the task file's sections), solved, and run on the simulated plant.

    python crates/ofc-py/examples/beyond_reaching.py [--steps 400] [--trials 3]

It prints where the planned throw lands and the smallest obstacle clearance
of the plan. Nothing is written.
"""
import argparse
from pathlib import Path

import ofc

ROOT = Path(__file__).resolve().parents[3]

WAM4 = {
    "robot": {
        "urdf": str(ROOT / "configs/wam4.urdf"),
        "armature": [0.205190, 0.094428, 0.094428, 0.034628],
    },
    "start": {"q0": [0.0, -0.89, 0.0, 2.0]},
    "limits": {"mode": "hard"},
}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=400, help="knots over the 1.6 s horizon")
    ap.add_argument("--trials", type=int, default=3, help="plant trials of each plan")
    args = ap.parse_args()
    horizon = {"duration": 1.6, "steps": args.steps}

    # Let go at t = 1.0 s so that the object lands 1.5 m in front of the base, on
    # the base's plane; then brake to rest at the target.
    throw = ofc.Task(dict(
        WAM4,
        horizon=horizon,
        target={"position": [0.55, 0.0, 0.55]},
        throw={"t_release": 1.0, "landing": [1.5, 0.0, 0.0]},
    ))
    r = throw.solve()
    print(f"throw: {r.status} after {r.iterations} iterations; the planned flight lands "
          f"{r.landing_error_mm:.1f} mm from its point; the arm rests {r.error_mm:.1f} mm from the target")

    # The centre reach around a sphere of 8 cm on its straight line; the arm's
    # collision spheres come from the URDF's link frames.
    around = ofc.Task(dict(
        WAM4,
        horizon=horizon,
        target={"position": [0.55, 0.0, 0.25]},
        obstacle=[{"center": [0.227, 0.03, 0.416], "radius": 0.08}],
        collision={"margin": 0.02},
    ))
    r = around.solve()
    trials = ofc.simulate(r.policy, trials=args.trials, seed=1)
    errors = [t["error_mm"] for t in trials]
    print(f"obstacle: {r.status} after {r.iterations} iterations; the plan keeps {r.clearance_mm:.1f} mm "
          f"from the sphere and ends {r.error_mm:.1f} mm from the target; on the plant "
          f"{sum(errors) / len(errors):.1f} mm over {len(errors)} trials")


if __name__ == "__main__":
    main()
