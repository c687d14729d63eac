"""Shared timing helper for the benchmark scripts."""

from __future__ import annotations

from forcer.organizer.timing import median_us

__all__ = ["median_us", "print_table"]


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
