import os

# The suite builds its solvers in memory: no state from an earlier run (or the user's cache folder)
# can change a result, and a fresh clone does not compile every structure first. The tests of the
# disk cache name their own folder.
os.environ["SRL_CACHE"] = "off"

from dataclasses import dataclass

import numpy as np
import pytest

from srl_planner import Arm


@pytest.fixture(scope="session")
def arm() -> Arm:
    return Arm.default()


@pytest.fixture(scope="session")
def wearer(arm):
    from srl_planner.model.wearer import Wearer

    return Wearer(arm)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


def random_in_range(arm: Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """n configurations drawn uniformly inside the joint ranges [rad]."""
    return rng.uniform(np.asarray(arm.lower), np.asarray(arm.upper), size=(n, 2))


@dataclass(frozen=True)
class PlannedLibrary:
    """The shipped task library planned once: the pipeline (its solvers cached), and each task's result."""

    pipeline: object
    files: dict
    results: dict


@pytest.fixture(scope="session")
def library() -> PlannedLibrary:
    """Every task of ``tasks/`` planned once per test session by one :class:`Pipeline`.

    With ``pytest -n 2 --dist loadfile`` each worker is its own session, so the tests that
    use it live in one file (``tests/test_regression.py``) and the library is planned once.
    """
    from srl_planner.pipeline import Pipeline
    from srl_planner.tasks import load_task, task_files

    pipeline = Pipeline()
    files, results = {}, {}
    for path in task_files():
        task = load_task(path)
        files[task.name] = path
        results[task.name] = pipeline.plan(task)
    return PlannedLibrary(pipeline=pipeline, files=files, results=results)


def still_hold(arm: Arm, q, force_N: float, duration_s: float, dt: float = 0.01):
    """A still hold at ``q`` [rad] pushing ``force_N`` [N] for ``duration_s`` [s]: static torques, no sway."""
    from srl_planner.planning.trajectory import Trajectory

    t = np.arange(0.0, duration_s + 0.5 * dt, dt)
    n = t.size
    f = np.array([force_N, 0.0])
    return Trajectory(
        t=t,
        q=np.tile(q, (n, 1)),
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=np.tile(arm.static_torques(q, f), (n, 1)),
        force_on_env=np.tile(f, (n, 1)),
        phase=np.array(["hold"] * n, dtype=object),
        mount_offset=np.zeros((n, 2)),
        mount_acceleration=np.zeros((n, 2)),
    )
