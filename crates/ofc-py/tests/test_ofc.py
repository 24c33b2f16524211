"""pytest tests of the Python package `ofc` (issue #16): shapes, the policy file
round trip, errors for bad input, the GIL released during solves, and agreement
with the `ofc` command (the policy from Python is byte-identical to
`ofc solve`'s)."""
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ofc

ROOT = Path(__file__).resolve().parents[3]
WAM4 = ROOT / "configs/tasks/wam4_center.toml"
WAM7 = ROOT / "configs/tasks/wam7_center.toml"


@pytest.fixture(scope="module")
def wam4():
    task = ofc.Task.from_toml(WAM4)
    return task, task.solve()


def ofc_binary():
    """The `ofc` command: $OFC_BIN, else the workspace's build."""
    if os.environ.get("OFC_BIN"):
        return os.environ["OFC_BIN"]
    for p in ["target/debug/ofc", "target/release/ofc"]:
        if (ROOT / p).exists():
            return str(ROOT / p)
    return shutil.which("ofc")


def test_shapes_and_status(wam4):
    task, r = wam4
    n, k = task.dof, task.steps
    assert (n, k) == (4, 800)
    assert r.x.shape == (k + 1, 2 * n)
    assert r.u.shape == (k, n)
    assert r.gains.shape == (k, n, 2 * n)
    assert r.status == "Converged" and r.converged
    assert r.iterations == len(r.stats) > 0
    assert r.stats[-1]["cost"] == pytest.approx(r.cost)
    assert np.allclose(r.x[0], task.x0)
    assert r.error_mm < 5.0
    assert r.x.dtype == np.float64 and r.x.flags["C_CONTIGUOUS"]


def test_policy_round_trip(wam4, tmp_path):
    _, r = wam4
    p = r.policy
    path = tmp_path / "policy.json"
    p.write(path)
    q = ofc.Policy.read(path)
    assert path.read_text() == p.to_json() == q.to_json()
    for a in ["x", "u", "gains"]:
        assert np.array_equal(getattr(p, a), getattr(q, a))
    assert np.array_equal(q.x, r.x) and np.array_equal(q.gains, r.gains)
    assert json.loads(path.read_text())["format"] == "ofc-policy/2"
    # Nothing is overwritten without asking.
    path.write_text("mine")
    with pytest.raises(ofc.Error, match="exists; pass force=True"):
        p.write(path)
    assert path.read_text() == "mine"
    p.write(path, force=True)
    assert ofc.Policy.read(path).to_json() == p.to_json()
    assert ofc.Policy.from_json(p.to_json()).steps == 800
    # The feedback law at knot 0 from the nominal state is the nominal torque.
    assert np.allclose(p.control(0, r.x[0]), r.u[0])


def test_bad_input_is_an_ofc_error():
    assert issubclass(ofc.Error, ValueError)
    with pytest.raises(ofc.Error, match="no_such_task.toml"):
        ofc.Task.from_toml("no_such_task.toml")
    config = tomllib.loads(WAM4.read_text())
    config["weights"]["w_typo"] = 1.0
    with pytest.raises(ofc.Error, match="w_typo"):
        ofc.Task(config, base_dir=WAM4.parent)
    config = tomllib.loads(WAM4.read_text())
    config["horizon"]["steps"] = 0
    with pytest.raises(ofc.Error, match="steps"):
        ofc.Task(config, base_dir=WAM4.parent)
    with pytest.raises(ofc.Error, match="not a TOML value"):
        ofc.Task({"robot": object()})
    with pytest.raises(ofc.Error):
        ofc.Policy.from_json('{"format": "ofc-policy/9"}')
    with pytest.raises(ofc.Error, match="trials"):
        ofc.simulate(ofc.Policy.from_json(ofc.Task.from_toml(WAM4).solve().policy.to_json()), trials=0)


def test_a_dict_is_the_task_file(wam4):
    task, r = wam4
    config = tomllib.loads(WAM4.read_text())
    again = ofc.Task(config, base_dir=WAM4.parent).solve()
    assert again.policy.to_json() == r.policy.to_json()


def test_simulate_is_seeded_and_reaches(wam4):
    _, r = wam4
    a = ofc.simulate(r.policy, trials=2, seed=5)
    b = ofc.simulate(r.policy, trials=1, seed=5)
    assert len(a) == 2 and a[0]["seed"] == 5 and a[1]["seed"] == 6
    assert np.array_equal(a[0]["x"], b[0]["x"])
    assert not np.array_equal(a[0]["x"], a[1]["x"])
    ep = a[0]
    s = ep["t"].shape[0]
    assert ep["x"].shape == (s, 8) and ep["u"].shape[1] == 4
    assert ep["reach_end"] - ep["reach_start"] == 800
    assert 0 < ep["error_mm"] < 10.0
    heavy = ofc.simulate(r.policy, plant=str(ROOT / "configs/plants/heavy.toml"))
    assert heavy[0]["error_mm"] > 0
    with pytest.raises(ofc.Error, match="typo"):
        ofc.simulate(r.policy, plant={"typo": 1})


def test_mpc_replans_on_its_grid(wam4):
    task, r = wam4
    mpc = ofc.Mpc(task, r.policy, knot_spacing=5, iterations=1, max_knots=1000)
    x = task.x0
    for k in range(11):
        u = mpc.step(k * task.dt, x)
        assert u.shape == (4,) and np.all(np.isfinite(u))
    assert mpc.replans == 3  # ticks 0, 5, 10
    # The task's defaults: the 2 ms grid for the last 80 knots, 20 ms knots before.
    coarse = ofc.Mpc(task, r.policy)
    for k in range(21):
        coarse.step(k * task.dt, x)
    assert coarse.replans == 3  # ticks 0, 10, 20
    # The receding hold: every tick of the 20 ms after the 800-tick reach.
    held = ofc.Mpc(task, r.policy, hold_s=0.02)
    end = r.policy.x[-1]
    for k in range(800, 810):
        u = held.step(k * task.dt, end)
        assert u.shape == (4,) and np.all(np.isfinite(u))
    assert held.replans == 10
    with pytest.raises(ofc.Error, match="hold_s"):
        ofc.Mpc(task, r.policy, hold_s=-1.0)
    assert mpc.last_solve_s > 0
    with pytest.raises(ofc.Error, match="expected 8 entries, got 3"):
        mpc.step(0.0, np.zeros(3))
    mpc.reset()
    assert mpc.replans == 0
    # A plan of another task (another target) is refused, naming what differs.
    other = task.with_target([0.55, 0.1, 0.25])
    with pytest.raises(ofc.Error, match="target position differs"):
        ofc.Mpc(other, r.policy)


def test_mpc_replans_on_a_worker_thread_while_the_main_thread_steps_a_plant(wam4):
    task, r = wam4
    plan = r.policy
    mpc = ofc.Mpc(task, plan, knot_spacing=5, iterations=1, max_knots=1000)
    latest, stop, errors, seen = {"k": 0, "x": task.x0}, threading.Event(), [], []

    def replanner():
        try:
            last = -1
            while not stop.is_set():
                k, x = latest["k"], latest["x"]
                if k != last and k % 5 == 0:
                    seen.append((k, mpc.replan(k * task.dt, x)))
                    last = k
                time.sleep(0.0001)
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    worker = threading.Thread(target=replanner)
    worker.start()
    # A simple plant: a deviation from the plan decays, and a torque off the
    # plan's ū moves the velocities.
    x = task.x0 + 1e-3
    for k in range(150):
        latest["k"], latest["x"] = k, x
        u = mpc.control(k * task.dt, x)
        assert u.shape == (4,) and np.all(np.isfinite(u))
        dev = 0.9 * (x - plan.x[k])
        dev[4:] += task.dt * (u - plan.u[k])
        x = plan.x[k + 1] + dev
        time.sleep(task.dt)
    stop.set()
    worker.join()
    assert not errors, errors
    assert any(done for _, done in seen) and mpc.replans == sum(done for _, done in seen)
    p = mpc.plan()
    assert p["x"].shape == (801, 8) and p["gains"].shape == (800, 4, 8)
    assert p["from_tick"] > 0  # a re-planned plan is in force


def test_the_gil_is_released_during_a_solve():
    task = ofc.Task.from_toml(WAM7)
    done = []
    worker = threading.Thread(target=lambda: done.append(task.solve()))
    worker.start()
    ticks = 0
    while worker.is_alive():
        ticks += 1
    worker.join()
    assert done[0].converged
    # Python ran alongside the ~1 s solve.
    assert ticks > 10_000, ticks


def test_the_same_policy_as_ofc_solve(tmp_path):
    exe = ofc_binary()
    if exe is None:
        pytest.skip("no `ofc` binary: set OFC_BIN or build the workspace (CI sets it)")
    out = tmp_path / "cli.json"
    subprocess.run([exe, "solve", str(WAM7), "--quiet", "-o", str(out)], check=True, capture_output=True)
    py = ofc.Task.from_toml(WAM7).solve().policy.to_json()
    assert out.read_text() == py


def test_check_model():
    text = ofc.check_model(ROOT / "configs/wam7.urdf", "tool")
    assert "7" in text
    with pytest.raises(ofc.Error, match="no_link"):
        ofc.check_model(ROOT / "configs/wam7.urdf", "no_link")


def test_the_example_runs(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run(
        [sys.executable, str(ROOT / "crates/ofc-py/examples/wam7_center.py"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "mm" in p.stdout


def test_the_beyond_reaching_example_runs():
    p = subprocess.run(
        [sys.executable, str(ROOT / "crates/ofc-py/examples/beyond_reaching.py"), "--steps", "320", "--trials", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "lands" in p.stdout and "keeps" in p.stdout, p.stdout


def test_array_arguments_are_converted_or_named(wam4):
    """Lists, tuples, float32 and non-contiguous arrays are converted; anything
    else is an ofc.Error naming the argument (issue #28)."""
    task, r = wam4
    p = r.policy
    x0 = task.x0
    u = p.control(0, x0)
    wide = np.zeros((len(x0), 2))
    wide[:, 0] = x0
    for x in [list(x0), tuple(x0), x0.astype(np.float32), wide[:, 0]]:
        assert np.allclose(p.control(0, x), u, atol=1e-3)
    with pytest.raises(ofc.Error, match="control: x.*expected 8 entries, got 3"):
        p.control(0, [1.0, 2.0, 3.0])
    with pytest.raises(ofc.Error, match="control: x.*1-D"):
        p.control(0, np.zeros((2, 8)))
    with pytest.raises(ofc.Error, match="control: x.*not an array of numbers"):
        p.control(0, ["a"] * 8)
    with pytest.raises(ofc.Error, match="contains NaN"):
        p.control(0, [float("nan")] * 8)
    mpc = ofc.Mpc(task, p, knot_spacing=5, iterations=1, max_knots=1000)
    assert mpc.step(0.0, list(x0)).shape == (4,)
    with pytest.raises(ofc.Error, match="Mpc.step: x"):
        mpc.step(0.0, [0.0])
    assert repr(task.with_target((0.55, 0.0, 0.25))) == repr(task)
    with pytest.raises(ofc.Error, match="with_target: target: expected 3 entries"):
        task.with_target([0.5, 0.0])
    with pytest.raises(ofc.Error, match=r"targets\[1\]: expected 3 entries"):
        ofc.Library.build(task, [[0.55, 0.0, 0.25], [1.0]], progress=False)
    with pytest.raises(ofc.Error, match="check_model: q0"):
        ofc.check_model("configs/wam4.urdf", q0="abc")


def test_a_hard_limit_solve_reports_its_coarse_stage():
    config = tomllib.loads(WAM4.read_text())
    config["limits"]["mode"] = "hard"
    config["horizon"]["steps"] = 400
    r = ofc.Task(config, base_dir=WAM4.parent).solve()
    assert r.converged and r.coarse is not None
    assert r.coarse["steps"] == 50 and r.coarse["iterations"] > 0
    assert 0.0 < r.coarse["time_s"] <= r.solve_s
    assert r.iterations == len(r.stats)
    config.setdefault("solver", {})["coarse_steps"] = 0
    assert ofc.Task(config, base_dir=WAM4.parent).solve().coarse is None


def test_a_via_pose_from_a_dict_is_passed_in_its_orientation():
    # configs/examples/wam7_via_pose.toml as a dict: its second via point a pose.
    path = ROOT / "configs/examples/wam7_via_pose.toml"
    config = tomllib.loads(path.read_text())
    assert "pose" in config["via"][1] and "position" not in config["via"][1]
    r = ofc.Task(config, base_dir=path.parent).solve()
    assert r.converged and not r.issues
    turned = r.via_orientation_errors_rad
    assert turned[0] is None and turned[2] is None
    assert turned[1] < 0.05
