"""The install a new user makes: ``python3 -m pip install -e .`` in a fresh clone and a fresh
virtual environment (it compiles the servo core, cpp/), then ``pip install -e ".[test]"``
after it (the test extras: it must reuse the module built by the first install). Prints each
install's wall time, the peak memory of its whole process tree (pip, CMake, every compiler
at once: the sum of their proportional set sizes, sampled every 50 ms) and the number of C++
files it compiled. Goals: the first install at most 120 s and 1.5 GB on a quiet 2-core machine; the
second compiles nothing.

    python3 benchmarks/install.py [--source DIR] [--no-cache] [--keep DIR]

The clone is of ``--source``'s HEAD commit (default: this checkout). pip's download cache is
used as it is (a first run on a machine downloads the wheels; the figures to compare are those
of a run with the cache warm); ``--no-cache`` downloads everything again. The same run's
baseline is the third install: what pip costs with nothing to compile (the ratio of the first
to it is the compile's share).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

GOAL_S, GOAL_MB = 120.0, 1500.0


def _children() -> dict[int, list[int]]:
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            tree.setdefault(ppid, []).append(int(entry))
    return tree


def _tree_memory_mb(root: int) -> float:
    """The memory of ``root`` and all its descendants, MB: the sum of their proportional set
    sizes (Pss: a page shared by n processes counts 1/n in each, so the sum is the memory the
    tree holds)."""
    tree, total, todo = _children(), 0, [root]
    while todo:
        pid = todo.pop()
        todo += tree.get(pid, [])
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1])
        except OSError:
            pass
    return total / 1024.0


def timed_install(python: str, target: str, env: dict, log: Path) -> tuple[float, float, int]:
    """(wall s, peak process-tree MB, C++ files compiled) of ``pip install -e target``."""
    start = time.perf_counter()
    with log.open("w") as handle:
        child = subprocess.Popen([python, "-m", "pip", "install", "-v", "-e", target],
                                 stdout=handle, stderr=subprocess.STDOUT, env=env)
        peak, done = [0.0], threading.Event()

        def sample() -> None:
            while not done.wait(0.05):
                peak[0] = max(peak[0], _tree_memory_mb(child.pid))
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        code = child.wait()
        done.set()
        sampler.join()
    wall = time.perf_counter() - start
    if code != 0:
        sys.exit(f"pip install -e {target} failed (exit {code}); its output is in {log}")
    compiled = sum("Building CXX object" in line for line in log.read_text().splitlines())
    return wall, peak[0], compiled


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default=str(Path(__file__).resolve().parent.parent),
                        help="the repository to clone (its HEAD commit; default this one)")
    parser.add_argument("--no-cache", action="store_true",
                        help="download every wheel again (PIP_NO_CACHE_DIR=1)")
    parser.add_argument("--keep", default=None, help="make the clone and venv here, and keep them")
    args = parser.parse_args()
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if args.no_cache:
        env["PIP_NO_CACHE_DIR"] = "1"
    with tempfile.TemporaryDirectory(prefix="forcer-install-") as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        clone, venv = root / "forcer", root / "venv"
        subprocess.run(["git", "clone", "-q", args.source, str(clone)], check=True)
        head = subprocess.run(["git", "-C", str(clone), "log", "-1", "--format=%h %s"],
                              capture_output=True, text=True, check=True).stdout.strip()
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        python = str(venv / "bin" / "python3")
        print(f"fresh clone of {head[:70]}\nfresh venv {venv} ({os.cpu_count()} cores)",
              flush=True)
        wall, peak, compiled = timed_install(python, str(clone), env, root / "install.log")
        print(f"pip install -e .          {wall:6.1f} s   peak {peak:6.0f} MB   "
              f"{compiled} C++ files compiled   (goal: {GOAL_S:.0f} s, {GOAL_MB:.0f} MB)",
              flush=True)
        wall2, peak2, compiled2 = timed_install(python, f"{clone}[test]", env,
                                                root / "install-test.log")
        print(f"pip install -e \".[test]\"  {wall2:6.1f} s   peak {peak2:6.0f} MB   "
              f"{compiled2} C++ files compiled   (goal: none compiled)")
        wall3, _, _ = timed_install(python, str(clone), env, root / "install-again.log")
        print(f"pip install -e . again    {wall3:6.1f} s   (the baseline: the same install "
              f"with nothing to compile; the compile's share of the first is "
              f"{wall - wall3:.1f} s, {wall / wall3:.2f}x)")
        verdict = wall <= GOAL_S and peak <= GOAL_MB and compiled2 == 0
        print("goals met" if verdict else "goals NOT met")


if __name__ == "__main__":
    main()
