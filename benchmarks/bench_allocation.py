"""Allocation latency per tick and batch throughput; prints one JSON line.

``tick``: per-tick latency of :meth:`Allocator.allocate` (exact backend, rate
limit, motor budget, preload all on; warm: the allocator has run the
trajectory before), median and 99th percentile over all ticks of several
repeats. ``tick_osqp``: the same through the OSQP backend. ``batch``: ticks/s
of :func:`allocate_batch` on a 10 s trajectory at 1.5 kHz (vectorised closed
form); ``batch_coupled``: the same with a motor budget that binds (causal path).

Run: ``python benchmarks/bench_allocation.py``
"""

from __future__ import annotations

import json
import time

import numpy as np

from srl_planner.actuation.allocation import Allocator, Backend, allocate_batch
from srl_planner.core.params import SrlParams

RATE_HZ = 1500.0


def _trajectory(duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(duration_s * RATE_HZ)) / RATE_HZ  # [s]
    tau = np.c_[35.0 * np.sin(2 * np.pi * 0.8 * t), 22.0 * np.cos(2 * np.pi * 1.1 * t)]  # [N·m]
    return t, tau


def _tick_latency(params: SrlParams, tau: np.ndarray, backend: Backend, repeats: int) -> dict:
    allocator = Allocator(params, backend=backend)
    for x in tau:  # warm-up pass
        allocator.allocate(x)
    samples = []
    clock = time.perf_counter
    for _ in range(repeats):
        for x in tau:
            start = clock()
            allocator.allocate(x)
            samples.append(clock() - start)
    samples = np.asarray(samples)
    return {
        "median_s": float(np.median(samples)),
        "p99_s": float(np.percentile(samples, 99)),
        "ticks": int(samples.size),
    }


def _batch_rate(params: SrlParams, t: np.ndarray, tau: np.ndarray, repeats: int) -> dict:
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        allocate_batch(params, tau, t)
        rates.append(len(t) / (time.perf_counter() - start))
    return {"ticks_per_s": float(np.median(rates)), "ticks": int(len(t))}


def main() -> None:
    params = SrlParams.default()
    _, tau = _trajectory(1.0)
    t_long, tau_long = _trajectory(10.0)
    coupled = params.with_overrides({"hydraulics.motor_torque_max_Nm": 22.0})
    t_c, tau_c = _trajectory(2.0)
    result = {
        "tick": _tick_latency(params, tau, Backend.EXACT, repeats=5),
        "batch": _batch_rate(params, t_long, tau_long, repeats=5),
        "tick_osqp": _tick_latency(params, tau[:600], Backend.OSQP, repeats=1),
        "batch_coupled": _batch_rate(coupled, t_c, 1.2 * tau_c, repeats=3),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
