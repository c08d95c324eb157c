"""Running a design sweep: in-process, on a local process pool or on a Dask cluster.

Each design is judged by :func:`srl_planner.design.sweep.evaluate_design`; the rows come
back in the order of the designs, with a progress bar on stderr.
"""

from __future__ import annotations

import sys
import time

from ..core.errors import InputError
from .sweep import DesignRow, Evaluator, evaluate_design

__all__ = ["run_sweep"]


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, enabled: bool, stream=None):
        self.total, self.done, self.enabled = total, 0, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()

    def step(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        elapsed = time.perf_counter() - self.start
        self.stream.write(
            f"\rexplore [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} designs {elapsed:5.1f} s"
        )
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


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
        workers: local process-pool size (default: the number of CPUs); 1 runs in-process.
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
    if workers == 1:
        for i, d in enumerate(designs):
            rows[i] = evaluate_design(d, paths, evaluator)
            bar.step()
        return rows  # type: ignore[return-value]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures import as_completed as cf_completed

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(evaluate_design, d, paths, evaluator): i for i, d in enumerate(designs)}
        for fut in cf_completed(futures):
            rows[futures[fut]] = fut.result()
            bar.step()
    return rows  # type: ignore[return-value]
