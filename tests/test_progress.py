"""gaitopt.progress: status lines that keep coming while one call holds the caller, and no
more than one per interval from the heartbeat."""

from __future__ import annotations

import io
import time

from gaitopt.progress import Heartbeat, StatusLines


def test_the_last_status_is_repeated_while_nothing_is_said() -> None:
    buf = io.StringIO()
    status = StatusLines(buf, every_s=0.2)
    with Heartbeat(status.refresh, every_s=0.02):
        status.say("  part 1")
        time.sleep(1.0)  # one long call: nothing said
        status.say("  part 2")
    lines = buf.getvalue().splitlines()
    assert lines[0] == "  part 1" and lines[-1] == "  part 2"
    repeats = lines[1:-1]
    assert all(ln.startswith("  part 1 ... still at it, ") and ln.endswith(" s")
               for ln in repeats), lines
    assert 2 <= len(repeats) <= 5  # every 0.2 s over 1 s: kept coming, never flooding


def test_a_line_said_resets_the_interval_and_nothing_comes_before_a_first_status() -> None:
    buf = io.StringIO()
    status = StatusLines(buf, every_s=1.0)
    with Heartbeat(status.refresh, every_s=0.02):
        time.sleep(1.2)  # nothing said yet: nothing to repeat
        assert buf.getvalue() == ""
        for k in range(5):  # a line every 0.1 s: no repeats needed
            status.say(f"step {k}")
            time.sleep(0.1)
    assert buf.getvalue().splitlines() == [f"step {k}" for k in range(5)]
