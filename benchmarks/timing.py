"""Shared timing helpers for the benchmark scripts."""

from __future__ import annotations

import time

import mujoco

from forcer.experiments.timing import median_us

__all__ = ["bare_steps_per_s", "median_us", "print_table"]


def bare_steps_per_s(model, data, seconds: float) -> float:
    """Bare ``mj_step`` calls per second of wall time on ``model``/``data`` for ``seconds``
    (blocks of 1000): the baseline the plant and loop benchmarks are ratios against."""
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            mujoco.mj_step(model, data)
        steps += 1000
    return steps / (time.perf_counter() - start)


def print_table(cases, repeats: int) -> float:
    """Print us/call and the ratio to the first case (the baseline); return the last time."""
    baseline = None
    us = 0.0
    print(f"{'call':36s} {'us/call':>9s} {'x baseline':>11s}")
    for name, fn in cases:
        us = median_us(fn, repeats)
        baseline = baseline or us
        print(f"{name:36s} {us:9.2f} {us / baseline:11.1f}")
    return us
