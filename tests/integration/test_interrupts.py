"""Ctrl-C at a random moment of every registered experiment: one stop path for every kind of
run (a closed-loop scenario, an experiment of many runs, the refuelling task, a table of
trials). Each exits 130 with what ran saved and listed, and no traceback."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from forcer.organizer.registry import DEFAULT_REGISTRY
from forcer.organizer.results import load_run

# long enough that a signal within 1.5 s of the start lands inside the run
LONG = {"sample-time": ["--set", "duration_s=60"], "velocity-term": ["--set", "duration_s=60"],
        "refuel-elevation": ["--set", "trials=1"]}
FAST = {"force-accuracy"}          # done in a fraction of a second: it may finish first


def _overrides(experiment) -> list[str]:
    if experiment.scenario is not None:
        return ["--set", "duration_s=600"]
    return LONG.get(experiment.name, [])


@pytest.mark.slow
@pytest.mark.parametrize("name", DEFAULT_REGISTRY.names())
def test_ctrl_c_at_a_random_moment_saves_what_ran_and_exits_130(tmp_path, name):
    experiment = DEFAULT_REGISTRY.get(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    out = tmp_path / "run"
    child = subprocess.Popen([sys.executable, "-m", "forcer", "run", name, "--out", str(out),
                              *_overrides(experiment)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not (out / ".forcer-output").exists():          # the run has begun
        assert time.monotonic() < deadline and child.poll() is None, child.stderr.read()
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, 1.5))
    if child.poll() is None:
        os.killpg(child.pid, signal.SIGINT)                # a terminal's Ctrl-C
    stdout, stderr = child.communicate(timeout=120)
    assert "Traceback" not in stderr, stderr[-3000:]
    saved = load_run(out)
    if child.returncode == 0:
        assert name in FAST and saved.stop is None, (child.returncode, stdout[-500:])
        return
    assert child.returncode == 130, (stdout[-1000:], stderr[-1000:])
    assert saved.stop["kind"] == "interrupted" and saved.stop["signal"] == signal.SIGINT
    last = stdout.strip().splitlines()[-1]
    assert f"what ran is saved in {out}: " in last and "summary.json" in last
