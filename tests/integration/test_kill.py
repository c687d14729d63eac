"""A run killed without warning (SIGKILL: nothing can be caught) leaves its history readable up
to the last flush, and the reader says it is truncated."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from forcer.coordinator.servo import HISTORY_CHANNELS
from forcer.organizer.results import load_run

WIDTH = sum(c.width for c in HISTORY_CHANNELS)
FLUSH_ROWS = 1000         # 1 s of servo time at the plate press's 1 ms servo


def _wait_stopped(pid: int) -> None:
    """Until the process is stopped (state T in /proc/PID/stat): SIGSTOP takes effect when
    the process next returns from the kernel."""
    deadline = time.monotonic() + 10
    while Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "T":
        assert time.monotonic() < deadline
        time.sleep(0.001)


@pytest.mark.slow
def test_sigkill_at_random_moments_leaves_the_history_up_to_the_last_flush(tmp_path):
    rng = np.random.default_rng(2026)
    for trial in range(10):
        out = tmp_path / f"run{trial}"
        child = subprocess.Popen([sys.executable, "-m", "forcer", "run", "plate-press", "--out",
                                  str(out), "--set", "duration_s=300"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        stream = out / "history.f64"
        deadline = time.monotonic() + 60
        while not (stream.exists() and stream.stat().st_size > 0):
            assert time.monotonic() < deadline and child.poll() is None
            time.sleep(0.005)
        # watch the stream grow for a random time, then freeze the process and kill it
        end = time.monotonic() + rng.uniform(0.05, 1.5)
        size, grew_at = stream.stat().st_size, time.monotonic()
        while time.monotonic() < end:
            now_size = stream.stat().st_size
            if now_size != size:
                size, grew_at = now_size, time.monotonic()
            time.sleep(0.002)
        child.send_signal(signal.SIGSTOP)
        frozen_at = time.monotonic()
        _wait_stopped(child.pid)       # a write in progress at SIGSTOP completes first
        on_disk = stream.stat().st_size // (8 * WIDTH)
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)

        saved = load_run(out)
        assert saved.truncated and saved.stop["kind"] == "killed"
        rows = saved.history.rows
        assert rows == on_disk and rows % FLUSH_ROWS == 0       # whole flushes, all of them
        t = saved.history.array("t")
        np.testing.assert_allclose(t, np.arange(rows) * 1e-3, atol=1e-12)
        for channel in ("q", "F_int", "current", "tip"):
            assert np.isfinite(saved.history.array(channel)).all()
        # the stream kept growing until the kill: what was lost is at most the one flush
        # interval being filled (1 s of servo time, about 15-30 ms of wall time here)
        assert frozen_at - grew_at < 0.5, (trial, frozen_at - grew_at)


@pytest.mark.slow
def test_ctrl_c_in_a_parallel_table_keeps_what_finished(tmp_path):
    """A terminal's Ctrl-C reaches the whole process group, pool workers included: each
    trial in flight stops its arm at the next servo cycle and saves its run with the
    interruption as its stop; the parent hands out no more trials, writes the table of what
    finished with the interruption as its stop, and exits 130 (no traceback)."""
    out = tmp_path / "elevation"
    child = subprocess.Popen([sys.executable, "-m", "forcer", "run", "refuel-elevation",
                              "--set", "trials=1", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while len(list(out.glob("*/summary.json"))) < 2:       # two trials done: mid-table
        assert time.monotonic() < deadline and child.poll() is None
        time.sleep(0.1)
    os.killpg(child.pid, signal.SIGINT)
    printed, err = child.communicate(timeout=120)
    assert child.returncode == 130
    assert "Traceback" not in err and "interrupted (Ctrl-C) after" in err
    assert f"what ran is saved in {out}: " in printed.strip().splitlines()[-1]
    saved = load_run(out)
    done = len(list(out.glob("*/summary.json")))
    assert 2 <= done < 10
    assert saved.stop == {"kind": "interrupted", "signal": 2,
                          "reason": f"interrupted (Ctrl-C) after {done} of 10 runs"}
    assert any(saved.stop["reason"] in note for note in saved.tables[0]["notes"])
    stops = [load_run(folder.parent).stop for folder in out.glob("*/summary.json")]
    assert any(s is not None and s["kind"] == "interrupted" for s in stops)  # in flight


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_demo_stops_its_workers_and_reports_what_ran(tmp_path, signum, code):
    """Ctrl-C reaches the demo and its pool workers (a terminal signals the whole group);
    SIGTERM reaches the demo alone, which passes it on to its workers. Either way the runs in
    flight stop at their next servo cycle or step, nothing more starts, and the report of
    what ran is written: exit 128 + the signal, no traceback, within seconds."""
    out = tmp_path / "demo"
    child = subprocess.Popen([sys.executable, "-m", "forcer", "demo", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not (out / "friction-id" / "identified.toml").exists() and \
            not list(out.glob("refuel-elevation/*/summary.json")):
        assert time.monotonic() < deadline and child.poll() is None
        time.sleep(0.1)
    if signum == signal.SIGINT:
        os.killpg(child.pid, signum)
    else:
        child.send_signal(signum)
    sent = time.monotonic()
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == code, stderr[-2000:]
    assert time.monotonic() - sent < 30
    assert "Traceback" not in stderr
    assert "jobs did not run; the report shows what ran" in stdout
    page = (out / "report.html").read_text()
    assert "interrupted" in page
    ran = [line for line in stdout.splitlines() if line.startswith("[")]
    assert 1 <= len(ran) < 33
