"""Timing shared by the benchmarks: the best of repeated calls, CPU and wall time."""

from __future__ import annotations

import time


def best(fn, repeat: int) -> tuple[float, float]:
    """Smallest CPU and wall times [s] of ``repeat`` calls (after one warm-up call)."""
    fn()
    cpu, wall = [], []
    for _ in range(repeat):
        t, w = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - t)
        wall.append(time.perf_counter() - w)
    return min(cpu), min(wall)
