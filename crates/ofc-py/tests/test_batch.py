"""Batch solves and the initialisation library (issue #27): tasks, results and
libraries pickle exactly; `ofc.solve_many` gives the serial results bit for bit on
a local process pool and on a real Dask `LocalCluster` (two worker processes); a
failing task is reported as an `ofc.Failure` and the others complete; a library
built on the cluster equals the one built locally, and refuses a task it does not
fit."""
import json
import pickle
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import ofc

ROOT = Path(__file__).resolve().parents[3]
TASKS = ROOT / "configs/tasks"


def short_task(steps=160, **target):
    """The shipped 4-DoF centre task at K = `steps` (fast in any build)."""
    d = tomllib.loads((TASKS / "wam4_center.toml").read_text())
    d["horizon"]["steps"] = steps
    return ofc.Task(d, base_dir=TASKS)


TARGETS = [[0.5 + 0.05 * (i % 3), -0.1 + 0.05 * i, 0.25 + 0.02 * (i % 2)] for i in range(8)]


def same(a, b):
    return (
        a.status == b.status
        and a.cost == b.cost
        and a.iterations == b.iterations
        and np.array_equal(a.x, b.x)
        and np.array_equal(a.u, b.u)
        and np.array_equal(a.gains, b.gains)
    )


@pytest.fixture(scope="module")
def batch():
    base = short_task()
    tasks = [base.with_target(t) for t in TARGETS]
    return base, tasks, [t.solve() for t in tasks]


def test_tasks_results_and_failures_pickle_exactly(batch):
    base, tasks, serial = batch
    t = pickle.loads(pickle.dumps(tasks[0]))
    assert repr(t) == repr(tasks[0])
    assert same(t.solve(), serial[0])
    r = pickle.loads(pickle.dumps(serial[0]))
    assert same(r, serial[0]) and r.stats == serial[0].stats
    assert r.policy.to_json() == serial[0].policy.to_json()
    # Compact: the arrays as float64, not as JSON text.
    as_json = len(serial[0].policy.to_json()) + len(json.dumps(serial[0].stats))
    assert len(pickle.dumps(serial[0])) < 0.75 * as_json
    f = pickle.loads(pickle.dumps(ofc.Failure(2, "why")))
    assert (f.index, f.message, f.status, f.converged) == (2, "why", "Error", False)


def test_solve_many_on_a_process_pool_is_the_serial_solve(batch):
    _, tasks, serial = batch
    bad = {"robot": {"urdf": "no-such.urdf"}}
    out = ofc.solve_many(tasks[:3] + [bad] + tasks[3:], progress=False)
    assert len(out) == 9
    assert isinstance(out[3], ofc.Failure) and out[3].index == 3
    assert "ofc.Error" in out[3].message
    results = out[:3] + out[4:]
    assert all(same(a, b) for a, b in zip(results, serial))
    assert ofc.solve_many([]) == []
    with pytest.raises(TypeError):
        ofc.solve_many(3)


def test_a_library_warm_starts_and_refuses_another_horizon(batch, tmp_path):
    base, _, _ = batch
    lib = ofc.Library.build(base, TARGETS, executor=ThreadPoolExecutor(2), progress=False)
    assert lib == ofc.Library.build(base, np.array(TARGETS), progress=False)
    assert len(lib) == 8 and lib.targets.shape == (8, 3) and lib.skipped == []
    path = tmp_path / "lib.ofclib"
    lib.save(path)
    with pytest.raises(ofc.Error, match="force=True"):
        lib.save(path)
    back = ofc.Library.load(path)
    assert back == lib and pickle.loads(pickle.dumps(lib)) == lib
    assert len(lib.merge(back)) == 16
    query = base.with_target([0.53, -0.02, 0.26])
    warm = query.solve(library=lib)
    assert warm.warm_start is not None and warm.converged
    with pytest.raises(ofc.Error, match="K = 160 in the library, 200 in the task"):
        short_task(steps=200).solve(library=lib)
    with pytest.raises(ofc.Error, match="K = 160 in the library, 200 in the task"):
        lib.merge(ofc.Library.build(short_task(steps=200), TARGETS[:1], progress=False))
    with pytest.raises(ofc.Error, match="checksum"):
        ofc.Library.from_bytes(path.read_bytes()[:-3])
    # An unreachable target is skipped, and said why.
    far = ofc.Library.build(base, [[0.55, 0.0, 0.25], [0.55, 0.0, 3.0]], progress=False)
    assert len(far) == 1 and list(far.skipped[0][0]) == [0.55, 0.0, 3.0]


def test_on_a_dask_cluster_results_and_library_are_the_local_ones(batch):
    distributed = pytest.importorskip("distributed")
    base, tasks, serial = batch
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        executor = client.get_executor()
        bad = {"robot": {"urdf": "no-such.urdf"}}
        out = ofc.solve_many(tasks + [bad], executor=executor, progress=False)
        assert isinstance(out[-1], ofc.Failure)
        assert all(same(a, b) for a, b in zip(out[:-1], serial))
        on_cluster = ofc.Library.build(base, TARGETS, executor=executor, progress=False)
    assert on_cluster == ofc.Library.build(base, TARGETS, progress=False)
    assert on_cluster.to_bytes() == ofc.Library.build(base, TARGETS, progress=False).to_bytes()
