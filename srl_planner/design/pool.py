"""Running a design sweep: in-process, on a local process pool or on a Dask cluster.

Each design is judged by :func:`srl_planner.design.sweep.evaluate_design`; the rows come
back in the order of the designs, with a progress bar on stderr.
"""

from __future__ import annotations

import sys

from ..core.errors import InputError
from .sweep import DesignRow, Evaluator, evaluate_design

__all__ = ["run_sweep"]


class _Progress:
    """A tqdm progress bar with ETA on stderr, from 0/N designs."""

    def __init__(self, total: int, enabled: bool, stream=None):
        from tqdm import tqdm

        self.bar = tqdm(
            total=total,
            file=stream or sys.stderr,
            disable=not enabled,
            desc="explore",
            bar_format="{desc}: {percentage:3.0f}%|{bar:30}| {n_fmt}/{total_fmt} designs [{elapsed}<{remaining}]",
        )
        self.bar.refresh()  # 0/N at once, before the first design is done

    def step(self) -> None:
        self.bar.update(1)
        if self.bar.n >= self.bar.total:
            self.bar.close()


def _one_process_each(parent: int) -> None:
    """A pool worker's set-up: one of the sweep's processes, stopped by its parent only, never outliving it.

    It forks no more of its own (:mod:`srl_planner.core.forked`); it ignores Ctrl-C (the parent
    stops the pool) and unwinds on SIGTERM (its compilers are stopped, its temporary folders
    removed: :func:`srl_planner.core.interrupt.stop_unwinds`); the kernel sends it SIGTERM when
    the parent dies (``PR_SET_PDEATHSIG``), so a sweep killed outright leaves no worker behind.
    """
    import os
    import signal

    from ..core.forked import WORKERS_ENV, die_with
    from ..core.interrupt import stop_unwinds

    os.environ[WORKERS_ENV] = "1"
    stop_unwinds()
    die_with(parent, signal.SIGTERM)


def _evaluate(job: tuple) -> tuple[int, DesignRow]:
    index, design, paths, evaluator = job
    return index, evaluate_design(design, paths, evaluator)


def run_sweep(
    designs: list[dict],
    task_paths,
    *,
    evaluator: Evaluator = Evaluator.PIPELINE,
    scheduler: str | None = None,
    client=None,
    workers: int | None = None,
    progress: bool = True,
    stream=None,
) -> list[DesignRow]:
    """Evaluate ``designs`` on ``task_paths``; rows in the order of ``designs``.

    Args:
        designs: parameter overrides, one dict per design.
        task_paths: task files.
        evaluator: :class:`Evaluator`.
        scheduler: address of a running Dask scheduler (``"tcp://host:8786"``); the work
            goes to its workers.
        client: a ``distributed.Client`` to use instead of ``scheduler``.
        workers: local process-pool size (default: the number of CPUs), never more than the
            designs; a pool of one runs in-process.
        progress: draw the progress bar.
        stream: where the progress bar goes (default: stderr).

    """
    if not designs:
        raise InputError("run_sweep needs at least one design")
    paths = [str(p) for p in task_paths]
    if not paths:
        raise InputError("run_sweep needs at least one task file")
    evaluator = Evaluator(evaluator)
    bar = _Progress(len(designs), progress, stream)
    rows: list[DesignRow | None] = [None] * len(designs)
    if scheduler is not None or client is not None:
        from distributed import Client, as_completed

        own = client is None
        if own:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
        try:
            futures = [client.submit(evaluate_design, d, paths, evaluator, pure=False) for d in designs]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                rows[index[fut.key]] = fut.result()
                bar.step()
        finally:
            if own:
                client.close()
        return rows  # type: ignore[return-value]
    from ..core.forked import cpu_count

    workers = min(cpu_count() if workers is None else workers, len(designs))
    if workers <= 1:
        for i, d in enumerate(designs):
            rows[i] = evaluate_design(d, paths, evaluator)
            bar.step()
        return rows  # type: ignore[return-value]
    import multiprocessing
    import os

    # spawned workers (a fork would copy this process's CasADi state); on any exception here
    # (Ctrl-C, SIGTERM in the CLI, a design that raised) the queued designs are dropped and the
    # workers stopped (SIGTERM: they unwind), instead of the sweep running to its end first
    pool = multiprocessing.get_context("spawn").Pool(workers, initializer=_one_process_each, initargs=(os.getpid(),))
    try:
        jobs = [(i, d, paths, evaluator) for i, d in enumerate(designs)]
        for i, row in pool.imap_unordered(_evaluate, jobs):
            rows[i] = row
            bar.step()
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return rows  # type: ignore[return-value]
