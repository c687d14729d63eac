"""The Parallel processor as a separate OS process: the same torques as in-process, and a
killed process stops the arm."""

import numpy as np
import pytest

from forcer.hardware.interface import ArmWrapper
from forcer.organizer.results import load_run
from forcer.organizer.runner import build, execute, run
from forcer.organizer.scenario import load_run_config

# the stationary test's gains on the plate-press set-up, 14 ms servo, 10 s
OVERRIDES = ["duration_s=10.0", "controller.interrupt_us=7000", "controller.servo_period_us=14000",
             "sensor.cycle_us=10000", "controller.M_kg=20.0"]


@pytest.mark.slow
def test_process_and_in_process_give_identical_torques():
    # the in-process processor called cycle by cycle (the arm behind a pass-through wrapper):
    # in the compiled backend's C++ loop its coefficients are C++'s, equal to rounding only
    # (tests/integration/test_chunk_loop.py)
    config = load_run_config("plate-press", OVERRIDES)
    built = build(config)
    built.servo.hw = ArmWrapper(built.servo.hw)
    a = execute(config, built)
    b = run(load_run_config("plate-press", OVERRIDES + ["controller.parallel_mode='process'"]))
    assert a.stop_reason is None and b.stop_reason is None
    tau_a, tau_b = a.history.array("tau"), b.history.array("tau")
    assert len(tau_a) == round(10.0 / 0.014)
    np.testing.assert_array_equal(tau_a, tau_b)


def _process_run(tmp_path, at_tick: int, fault):
    """A plate press with the coefficient process; ``fault(parallel)`` is done right after
    the servo posts q at ``at_tick``. Returns the result and the wall time of the fault."""
    import time

    config = load_run_config("plate-press", OVERRIDES + ["controller.parallel_mode='process'"])
    built = build(config, tmp_path)
    parallel = built.servo.parallel
    post, state = parallel.post, {}

    def post_then_fault(servo_index, q23):
        post(servo_index, q23)
        if servo_index == at_tick:
            fault(parallel)
            state["at"] = time.monotonic()
    parallel.post = post_then_fault
    return execute(config, built, tmp_path), state, parallel


def test_free_running_mode_uses_the_newest_answer_and_says_how_old():
    import time

    from forcer import Puma560
    from forcer.control.impedance import ImpedanceGains
    from forcer.coordinator.parallel import ProcessParallel

    arm = Puma560.from_preset("thesis")
    parallel = ProcessParallel(arm, ImpedanceGains.from_design(7.0, 1.0, 300.0), lockstep=False)
    try:
        q = np.deg2rad([-115.0, 0.0])
        parallel.prime(0, q)
        parallel.post(0, q + 0.01)
        _, age_now = parallel.coefficients(1)         # asked at once: not there yet, or just
        assert age_now in (1, 2)
        time.sleep(0.2)
        coefficients, age = parallel.coefficients(5)  # arrived meanwhile: the new one
        np.testing.assert_allclose(coefficients.q23, q + 0.01)
        assert age == 5
    finally:
        parallel.close()


CHILD = """
import sys, time
import numpy as np
from forcer import Puma560
from forcer.control.impedance import ImpedanceGains
from forcer.coordinator.parallel import ProcessParallel
parallel = ProcessParallel(Puma560.from_preset("thesis"), ImpedanceGains.from_design(7.0, 1.0, 300.0))
parallel.prime(0, np.deg2rad([-115.0, 0.0]))
print(parallel._shm.name, parallel.process.pid, flush=True)
time.sleep(600)
"""


@pytest.mark.slow
def test_the_worker_exits_and_frees_its_memory_when_the_servo_process_is_killed():
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    name, worker = child.stdout.readline().split()
    worker = int(worker)
    assert Path("/dev/shm", name).exists()
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=10)
    killed_at = time.monotonic()
    while time.monotonic() - killed_at < 5:
        try:                                 # gone, or a zombie nobody reaps (exited)
            if Path(f"/proc/{worker}/stat").read_text().split(")")[-1].split()[0] == "Z":
                break
        except FileNotFoundError:
            break
        time.sleep(0.02)
    gone_after = time.monotonic() - killed_at
    assert gone_after < 1.0, f"the orphaned worker ran {gone_after:.2f} s after its parent died"
    assert not Path("/dev/shm", name).exists(), "the shared memory segment leaked"


@pytest.mark.slow
def test_a_stopped_worker_stops_the_arm_without_long_waits(tmp_path):
    import os
    import signal
    import time

    result, state, parallel = _process_run(
        tmp_path, 200, lambda parallel: os.kill(parallel.process.pid, signal.SIGSTOP))
    if parallel.process.is_alive():
        os.kill(parallel.process.pid, signal.SIGCONT)
    assert "stale coefficients" in result.stop_reason
    assert time.monotonic() - state["at"] < 1.5          # one 0.5 s wait, a 0.5 s close
