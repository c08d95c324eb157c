import os
import shutil
import tempfile

# The suite builds its solvers in memory: no state from an earlier run (or the user's cache folder)
# can change a result, and a fresh clone does not compile every structure first. The tests of the
# disk cache name their own folder; the tests that plan the shipped tasks as a user does (the task
# library, the examples, the commands) share the run's folder (``run_cache``), empty at the start.
os.environ["SRL_CACHE"] = "off"

from dataclasses import dataclass

import numpy as np
import pytest

from srl_planner import Arm

_RUN_CACHE_VARIABLE = "SRL_TEST_RUN_CACHE"  # the run's folder, made by the controlling process, seen by its workers

# [s] the heaviest files' share of a run (`pytest --durations=0`, summed per file, 2 workers). They are
# handed out first and the rest after, in file order: longest first keeps the two workers' loads
# close at the end (xdist's own order, by number of tests, put the viewer and browser files, few
# tests but long ones, last).
_FILE_SECONDS = {
    "test_regression.py": 40, "test_examples.py": 21, "test_viz_browser.py": 19, "test_stage_library.py": 15,
    "test_allocation.py": 14, "test_viz.py": 14, "test_planner_build.py": 14, "test_actuator_cli.py": 13,
    "test_cli_plan.py": 8, "test_planner.py": 7, "test_mpc.py": 7, "test_tracking.py": 6, "test_compiled.py": 6,
    "test_hostile.py": 5, "test_force_control.py": 4,
}  # fmt: skip


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False  # keep the order below
    if not hasattr(config, "workerinput"):  # the controlling process: its workers inherit the variable
        config.srl_run_cache = os.environ[_RUN_CACHE_VARIABLE] = tempfile.mkdtemp(prefix="srl-test-run-cache-")


def pytest_unconfigure(config):
    folder = getattr(config, "srl_run_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """Heaviest files first (:data:`_FILE_SECONDS`), each file's tests in their own order."""
    rank = {id(item): (-_FILE_SECONDS.get(item.path.name, 0), i) for i, item in enumerate(items)}
    items.sort(key=lambda item: rank[id(item)])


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
def run_cache() -> str:
    """``$SRL_CACHE`` for planning the shipped tasks as a user does: one folder for the whole run, shared
    by both workers (the cache is made for processes sharing a folder) and empty at its start, so a
    task's structure, knot roles and tuned gains are built once per run (the user's default path,
    compiled functions); ``off`` without a C compiler (the interpreted solvers' disk form is hundreds of
    MB a structure, for nothing in one run)."""
    from srl_planner.planning import compiled

    return os.environ[_RUN_CACHE_VARIABLE] if compiled.compiler() is not None else "off"


@pytest.fixture
def planned_as_a_user(run_cache, monkeypatch) -> str:
    """``$SRL_CACHE`` on :func:`run_cache` for one test (a test that plans shipped tasks as a user does)."""
    monkeypatch.setenv("SRL_CACHE", run_cache)
    return run_cache


@pytest.fixture(scope="session")
def library(run_cache) -> PlannedLibrary:
    """Every task of ``tasks/`` planned once per test session by one :class:`Pipeline`, as a user's
    ``srl-plan`` plans it: with the disk cache (:func:`run_cache`), so on compiled functions.

    With ``pytest -n 2 --dist loadfile`` each worker is its own session, so the tests that
    use it live in one file (``tests/test_regression.py``, which keeps ``$SRL_CACHE`` on the
    library's folder while it runs) and the library is planned once. It plans as a new process does
    (the built solvers in memory forgotten, then loaded from the folder): a test that planned one of its
    tasks earlier in this process would otherwise warm-start the library's plan of it.
    """
    from srl_planner.pipeline import Pipeline
    from srl_planner.planning import cache
    from srl_planner.tasks import load_task, task_files

    cache.MEMORY.clear()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SRL_CACHE", run_cache)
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
