"""Type stubs of `ofc`, the Python package of ofc-rs (optimal feedback control,
iLQG, for robot arms). Arrays are float64 NumPy arrays; n joints, K steps."""
from os import PathLike
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

Array = npt.NDArray[np.float64]
StrPath = Union[str, PathLike[str]]

class Error(ValueError):
    """A bad task, model, policy or plant; the message is the `ofc` command's."""

class Task:
    """A reaching task, validated as `ofc solve` validates a task file."""
    def __init__(self, config: dict[str, Any], base_dir: Optional[StrPath] = None) -> None:
        """The task file's contents as a dict; relative paths resolve against
        `base_dir` (default: the current directory)."""
    @staticmethod
    def from_toml(path: StrPath) -> "Task":
        """Reads and validates a task file (paths inside relative to it)."""
    @property
    def dof(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def q0(self) -> Array: ...
    @property
    def x0(self) -> Array: ...
    @property
    def target(self) -> Array: ...
    @property
    def joint_names(self) -> list[str]: ...
    def solve(
        self, verbose: bool = False, library: Optional["Library"] = None, candidates: int = 8
    ) -> "Result":
        """Solves the task with the GIL released; `verbose` prints the
        iteration table to standard error. `library` warm-starts it from the
        entry of its `candidates` nearest whose rollout costs least here (an
        `Error` if the library was built for another arm, horizon or dt)."""
    def with_target(self, target: npt.ArrayLike) -> "Task":
        """This task with its target moved (m), validated again."""

class Result:
    """The plan: x̄ (K+1 × 2n), ū (K × n), gains L (K × n × 2n) of
    u = ū + L (x − x̄), and how the solve ended."""
    @property
    def x(self) -> Array: ...
    @property
    def u(self) -> Array: ...
    @property
    def gains(self) -> Array: ...
    @property
    def cost(self) -> float: ...
    @property
    def status(self) -> str: ...
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    @property
    def solve_s(self) -> float:
        """The solve's own wall time (s), as `ofc solve` reports it."""
    @property
    def error_mm(self) -> float: ...
    @property
    def via_errors_mm(self) -> list[float]: ...
    @property
    def via_orientation_errors_rad(self) -> list[float | None]: ...
    @property
    def landing_error_mm(self) -> float | None: ...
    @property
    def clearance_mm(self) -> float | None: ...
    @property
    def coarse(self) -> dict[str, float | int | bool] | None: ...
    @property
    def limit_violation(self) -> tuple[float, float]: ...
    @property
    def issues(self) -> list[str]: ...
    @property
    def stats(self) -> list[dict[str, Any]]:
        """Per iteration: iteration, cost, expected_reduction, actual_reduction,
        step, line_search_trials, mu, feedforward_norm, accepted, linearize_s,
        backward_s, forward_s."""
    @property
    def policy(self) -> "Policy": ...
    @property
    def warm_start(self) -> Optional[int]:
        """The library entry the solve started from, or None."""

class Failure:
    """A task of `solve_many` that gave no Result (invalid, or its worker
    raised or died)."""
    def __init__(self, index: int, message: str) -> None: ...
    index: int
    message: str
    @property
    def status(self) -> str:
        """Always "Error"."""
    @property
    def converged(self) -> bool:
        """Always False."""

def solve_many(
    tasks: "list[Union[Task, dict[str, Any]]]", executor: Any = None, progress: bool = True
) -> "list[Union[Result, Failure]]":
    """Solves the tasks on `executor` (any `concurrent.futures.Executor`; by
    default a process pool over the local cores; a Dask client's
    `get_executor()`), results in input order; a failed task is a `Failure`."""

class Library:
    """An initialisation library (paper Sec. IV-C), `ofc-library/1`."""
    @staticmethod
    def build(
        task: Task, targets: npt.ArrayLike, executor: Any = None, progress: bool = True
    ) -> "Library":
        """Solves `task` at every target (N × 3, m) and keeps the plans that
        reach theirs; on every local core, or through `solve_many` on `executor`."""
    @staticmethod
    def load(path: StrPath) -> "Library": ...
    def save(self, path: StrPath, force: bool = False) -> None: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Library": ...
    def merge(self, other: "Library") -> "Library":
        """This library with `other`'s entries after its own (same arm, K, dt)."""
    @property
    def targets(self) -> Array: ...
    @property
    def iterations(self) -> list[int]: ...
    @property
    def skipped(self) -> list[tuple[tuple[float, float, float], str]]: ...
    def __len__(self) -> int: ...

class Policy:
    """A feedback policy in the `ofc-policy/2` format (self-contained)."""
    @staticmethod
    def read(path: StrPath) -> "Policy": ...
    @staticmethod
    def from_json(text: str) -> "Policy": ...
    def write(self, path: StrPath, force: bool = False) -> None:
        """Writes the JSON; an existing file is kept unless `force`."""
    def to_json(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def target(self) -> Array: ...
    @property
    def x(self) -> Array: ...
    @property
    def u(self) -> Array: ...
    @property
    def gains(self) -> Array: ...
    def control(self, k: int, x: npt.ArrayLike) -> Array:
        """u = clamp(ū_k + L_k (x − x̄_k))."""

class Mpc:
    """Model-predictive OFC for a control loop of your own (the library's
    `MpcController`): `step(t, x)` re-plans on every `knot_spacing`-th tick
    (inside the call, GIL released; on the coarse grid while more than
    `max_knots` knots remain) and returns the torques of the plan in force; a
    new plan applies from the next tick. Beside the loop: `replan(t, x)` on a
    worker thread, `control(t, x)` on the loop (never waits for a re-plan).
    None: the task's `[mpc]` (defaults 1, 1, 80). With `hold_s` > 0 it also
    re-plans every tick of that long a hold after the reach (the receding hold
    of `[mpc] hold_knots`)."""
    def __init__(
        self,
        task: Task,
        plan: Policy,
        knot_spacing: int | None = None,
        iterations: int | None = None,
        max_knots: int | None = None,
        hold_s: float = 0.0,
    ) -> None: ...
    def step(self, t: float, x: npt.ArrayLike) -> Array: ...
    def replan(self, t: float, x: npt.ArrayLike) -> bool: ...
    def control(self, t: float, x: npt.ArrayLike) -> Array: ...
    def plan(self) -> dict[str, Any]:
        """The plan in force: x, u, gains (control grid), from_tick, and
        pending_from (the tick a newer plan waits for, or None)."""
    def reset(self) -> None: ...
    @property
    def last_solve_s(self) -> float: ...
    @property
    def replans(self) -> int: ...

def simulate(
    policy: Policy,
    plant: Union[None, StrPath, dict[str, Any]] = None,
    trials: int = 1,
    seed: int = 1,
) -> list[dict[str, Any]]:
    """Runs the policy on the simulated plant, one dict per trial: seed,
    error_mm, energy, reach_start, reach_end, t (S), x (S × 2n), u (S × n)."""

def check_model(urdf: StrPath, tip: str = "tool", q0: Optional[npt.ArrayLike] = None) -> str:
    """The model check of `ofc check-model`, as text."""
