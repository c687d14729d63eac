"""Shared timing helpers for the benchmark scripts."""

from __future__ import annotations

import time

import mujoco

from forcer.experiments.timing import median_us

__all__ = ["bare_steps_per_s", "median_us", "print_table"]


def bare_steps_per_s(model, data, seconds: float, reset=None, block: int = 1000,
                     in_c: bool = False) -> float:
    """Bare ``mj_step`` calls per second of wall time on ``model``/``data`` for ``seconds``
    (blocks of ``block`` steps): the baseline the plant and loop benchmarks are ratios
    against. ``reset``: called before each block, outside the timing (e.g. copying a loop's
    state back in, so that an arm left with its torques held does not drift off the contact
    whose cost is being measured). ``in_c``: each block one ``mj_step(model, data, nstep)``
    call, MuJoCo stepping in C without a Python call per step."""
    steps, stepping = 0, 0.0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if reset is not None:
            reset()
        t = time.perf_counter()
        if in_c:
            mujoco.mj_step(model, data, nstep=block)
        else:
            for _ in range(block):
                mujoco.mj_step(model, data)
        stepping += time.perf_counter() - t
        steps += block
    return steps / stepping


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
