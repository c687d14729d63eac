"""The progress reporter: its two output forms, the time estimate, the rate limit and a
stream that goes away."""

import io

import pytest

from forcer.organizer.progress import Progress, format_duration


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    """A wall clock that moves only when told."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def _drive(progress, clock, wall_s, total, steps):
    """``steps`` updates spread evenly over ``wall_s`` of wall time and ``total`` of work."""
    for i in range(1, steps + 1):
        clock.now += wall_s / steps
        progress.update(total * i / steps)


@pytest.mark.parametrize("seconds, text", [(0, "0 s"), (44.6, "45 s"), (65, "1 m 05 s"),
                                           (3599, "59 m 59 s"), (7380, "2 h 03 m")])
def test_durations_read_like_a_person_writes_them(seconds, text):
    assert format_duration(seconds) == text


def test_a_terminal_gets_one_line_rewritten_in_place():
    stream, clock = Terminal(), Clock()
    with Progress(600, "linear", stream=stream, clock=clock) as progress:
        clock.now += 10.0
        progress.update(12.3)
        first = stream.getvalue()
        clock.now += 5.0
        progress.update(60.0)
    out = stream.getvalue()
    assert first.startswith("\rlinear [")
    assert "12.3 / 600.0 s simulated, 2 %" in first and "\n" not in first
    assert out.count("\r") == 3 and out.count("\n") == 1 and out.endswith("\n")
    assert "60.0 / 600.0 s simulated, 10 %" in out.split("\r")[2]
    assert "[##------------------]" in out.split("\r")[2]                 # 10 % of 20 cells
    assert "15 s wall time" in out.split("\r")[3]


def test_eta_extrapolates_the_rate_so_far():
    stream, clock = Terminal(), Clock()
    progress = Progress(600, "run", stream=stream, clock=clock)
    clock.now += 13.0                      # 13 s of wall time for 60 of 600 s: 117 s to go
    progress.update(60)
    assert stream.getvalue().rstrip().endswith("ETA 1 m 57 s")
    clock.now += 1.0
    progress.update(0)
    assert stream.getvalue().rstrip().endswith("ETA ?")       # no rate yet, no estimate


def test_a_terminal_is_rewritten_at_most_ten_times_a_second():
    stream, clock = Terminal(), Clock()
    progress = Progress(100, "run", stream=stream, clock=clock)
    clock.now += 2.0
    _drive(progress, clock, wall_s=10.0, total=100, steps=10_000)    # 1000 updates a second
    assert 95 <= stream.getvalue().count("\r") <= 101


def test_a_shorter_line_wipes_the_longer_one_it_replaces():
    stream, clock = Terminal(), Clock()
    progress = Progress(100, "run", stream=stream, clock=clock)
    clock.now += 3.0
    progress.update(1.0)                   # ETA 4 m 57 s
    clock.now += 1.0
    progress.update(80.0)                  # ETA 1 s: shorter, padded with blanks
    first, second = stream.getvalue().split("\r")[1:]
    assert first.endswith("ETA 4 m 57 s") and second.rstrip().endswith("ETA 1 s")
    assert len(second) == len(first) and second.endswith(" ")


def test_a_log_gets_plain_lines_about_every_ten_percent():
    stream, clock = io.StringIO(), Clock()
    with Progress(600, "linear", stream=stream, clock=clock) as progress:
        _drive(progress, clock, wall_s=300.0, total=600, steps=6000)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert 10 <= len(lines) <= 13
    assert lines[0].startswith("linear: ") and "ETA" in lines[0]
    assert lines[-1] == "linear: 600.0 / 600.0 s simulated, 100 %, 5 m 00 s wall time"


def test_a_fast_run_in_a_log_writes_no_more_than_every_five_seconds():
    stream, clock = io.StringIO(), Clock()
    with Progress(600, "quick", stream=stream, clock=clock) as progress:
        _drive(progress, clock, wall_s=20.0, total=600, steps=2000)
    assert len(stream.getvalue().splitlines()) <= 5


def test_a_slow_run_in_a_log_still_writes_once_a_minute():
    stream, clock = io.StringIO(), Clock()
    progress = Progress(600, "slow", stream=stream, clock=clock)
    _drive(progress, clock, wall_s=600.0, total=6, steps=600)    # 1 % in ten minutes
    assert 10 <= len(stream.getvalue().splitlines()) <= 11


@pytest.mark.parametrize("stream", [Terminal(), io.StringIO()], ids=["tty", "log"])
def test_a_run_under_two_seconds_writes_nothing_not_even_its_note(stream):
    clock = Clock()
    progress = Progress(2, "short", stream=stream, clock=clock)
    _drive(progress, clock, wall_s=1.9, total=2, steps=100)
    progress.close()
    other = Progress(2, "short", stream=stream, clock=clock)
    other.update(1.0)
    other.close("stopped: over-force")           # the run's own result lines say it
    assert stream.getvalue() == ""


def test_the_note_ends_the_line_of_a_stopped_run():
    stream, clock = io.StringIO(), Clock()
    progress = Progress(600, "press", stream=stream, clock=clock)
    clock.now += 65.0
    progress.update(150)
    progress.close("stopped: over-force")
    progress.update(300)                                     # after close: ignored
    assert stream.getvalue().splitlines()[-1] == \
        "press: 150.0 / 600.0 s simulated, 25 %, 1 m 05 s wall time; stopped: over-force"


class Broken(io.StringIO):
    def __init__(self, error):
        super().__init__()
        self.error, self.writes = error, 0

    def isatty(self):
        return True

    def write(self, text):
        self.writes += 1
        raise self.error


@pytest.mark.parametrize("error", [BrokenPipeError(32, "Broken pipe"),
                                   ValueError("I/O operation on closed file.")])
def test_a_broken_stream_silences_the_reporter_without_raising(error):
    stream, clock = Broken(error), Clock()
    with Progress(10, "run", stream=stream, clock=clock) as progress:
        for _ in range(5):
            clock.now += 3.0
            progress.update(1.0)
    assert stream.writes == 1                       # tried once, then stopped writing


def test_a_closed_stream_is_not_a_terminal_and_never_raises():
    stream, clock = io.StringIO(), Clock()
    stream.close()                                  # isatty() itself raises ValueError now
    progress = Progress(10, "run", stream=stream, clock=clock)
    clock.now += 3.0
    progress.update(5.0)
    progress.close("done")
    assert not progress.tty


def test_work_done_early_says_so_and_work_done_in_full_reaches_100_percent():
    stream, clock = io.StringIO(), Clock()
    with Progress(104, "refuel", stream=stream, clock=clock) as progress:
        clock.now += 5.0
        progress.update(20.0)
        clock.now += 3.0
        progress.update(38.4)
    assert stream.getvalue().splitlines()[-1] == \
        "refuel: done at 38.4 s simulated of 104.0 allowed, 8 s wall time"
    stream = io.StringIO()
    with Progress(4, "sweep", unit="trials", what="", stream=stream, clock=clock) as progress:
        clock.now += 10.0
        progress.update(4)
        progress.finish(wall_s=9.6)                      # the wall time the results give
    assert stream.getvalue().splitlines()[-1] == "sweep: 4 / 4 trials, 100 %, 10 s wall time"


@pytest.mark.parametrize("error, note", [(KeyboardInterrupt, "interrupted"),
                                         (RuntimeError, "ended by an error")])
def test_leaving_the_block_on_an_interruption_or_an_error_says_so(error, note):
    stream, clock = io.StringIO(), Clock()
    with pytest.raises(error):
        with Progress(600, "run", stream=stream, clock=clock) as progress:
            clock.now += 5.0
            progress.update(60.0)
            raise error
    assert stream.getvalue().splitlines()[-1] == \
        f"run: 60.0 / 600.0 s simulated, 10 %, 5 s wall time; {note}"
