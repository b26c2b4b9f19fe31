"""Progress on stderr for long commands: lines that keep coming while the work is busy.

A long command says what it is doing as each part starts; a part can still spend many seconds
inside one library call (sampling a limit state, a Dask scheduler starting), where no loop of
the command's own gets a turn. :class:`Heartbeat` calls a function every few seconds from a
daemon thread, and :class:`StatusLines` repeats the last status line with its elapsed time when
nothing else was written for a while, so a pipe or a log never goes long without a line and
never gets more than one line per interval from the heartbeat.

::

    status = StatusLines(sys.stderr, every_s=5.0)
    with Heartbeat(status.refresh):
        status.say("  part 1: drawing states")
        ...
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import IO


class Heartbeat:
    """Calls ``beat()`` every ``every_s`` seconds from a daemon thread until :meth:`close`
    (or the end of a ``with`` block). ``beat`` runs in that thread: it must be thread-safe.
    Do not fork (``multiprocessing``'s ``fork`` context) while one runs: the child could
    inherit a lock the thread held; ``subprocess`` is safe."""

    def __init__(self, beat: Callable[[], None], every_s: float = 1.0) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(beat, every_s), daemon=True,
                                        name="gaitopt-heartbeat")
        self._thread.start()

    def _run(self, beat: Callable[[], None], every_s: float) -> None:
        while not self._stop.wait(every_s):
            beat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()

    def __enter__(self) -> Heartbeat:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class StatusLines:
    """Status lines on ``stream``: :meth:`say` writes one at once; :meth:`refresh` (the
    heartbeat's call) writes the last one again with the seconds since it was said, when
    ``every_s`` seconds passed with no line. Thread-safe."""

    def __init__(self, stream: IO[str], every_s: float = 5.0) -> None:
        self.stream, self.every_s = stream, every_s
        self._lock = threading.Lock()
        self._text = ""
        self._said = self._last = time.monotonic()

    def say(self, text: str) -> None:
        with self._lock:
            self._text = text
            self._said = self._write(text)

    def refresh(self) -> None:
        with self._lock:
            now = time.monotonic()
            if self._text and now - self._last >= self.every_s:
                self._write(f"{self._text} ... still at it, {now - self._said:.0f} s")

    def _write(self, text: str) -> float:
        self.stream.write(text + "\n")
        self.stream.flush()
        self._last = time.monotonic()
        return self._last
