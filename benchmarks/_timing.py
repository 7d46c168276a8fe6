"""Timing helper shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import time


def median_times(calls, repeats: int, budget_s: float, warm: list[float] | None = None) -> list[tuple[float, int, float]]:
    """Warm each call up once (unless ``warm``, their warm-up times, is given), then time them in alternation (so
    that a kernel and its baseline share the machine's momentary load) and return ``(median s, calls timed,
    spread)`` for each. Fewer than ``repeats`` rounds are made when they would take more than ``budget_s``; at
    least one."""
    if warm is None:
        warm = []
        for call in calls:
            t0 = time.perf_counter()
            call()
            warm.append(time.perf_counter() - t0)
    per_round = max(sum(warm), 1e-9)
    n = repeats if per_round * repeats <= budget_s else max(1, int(budget_s / per_round))
    times: list[list[float]] = [[] for _ in calls]
    for _ in range(n):
        for call, ts in zip(calls, times):
            t0 = time.perf_counter()
            call()
            ts.append(time.perf_counter() - t0)
    out = []
    for ts in times:
        med = statistics.median(ts)
        out.append((med, n, (max(ts) - min(ts)) / med))
    return out
