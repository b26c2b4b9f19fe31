"""Running a campaign: expand, skip what the store holds, execute the rest, store each run.

::

    spec = load_campaign("sims/table2.toml")
    summary = run_campaign(spec, "table2.db", workers=2)
    summary.rows   # one flat row per run, in expansion order
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from gaitopt.campaign.executors import run_dask, run_local
from gaitopt.campaign.expand import RunSpec, execution_order, expand
from gaitopt.campaign.runners import check_runner, runner_path
from gaitopt.campaign.spec import CampaignSpec
from gaitopt.campaign.store import Store
from gaitopt.campaign.worker import Outcome
from gaitopt.errors import InputError
from gaitopt.progress import Heartbeat


@dataclass
class CampaignSummary:
    """What a campaign invocation did: ``n_runs`` in the campaign, ``n_skipped`` already in the
    store, ``n_ran`` run now, ``n_failed`` of those failed; ``rows`` every run of the campaign
    found in the store (all of them unless interrupted), in expansion order."""

    name: str
    db: str
    n_runs: int
    n_skipped: int
    n_ran: int = 0
    n_failed: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def n_missing(self) -> int:
        """Runs of the campaign not in the store (left by ``max_runs``, ``stop_after_s`` or
        an interruption): rerunning the campaign runs them."""
        return self.n_runs - len(self.rows)


#: seconds between two progress lines when stderr is not a terminal (a batch job's log): while
#: a campaign runs it writes a line at most and at least this often, so a log gets at most 450
#: lines an hour whatever the run rate and never goes 10 s without one
PROGRESS_LINE_S = 8.0

#: seconds between two heartbeats of the progress display (:class:`gaitopt.progress.Heartbeat`)
HEARTBEAT_S = 1.0


class _ProgressLines:
    """The progress bar's figures as plain lines on stderr: a first line at once, then one
    every :data:`PROGRESS_LINE_S` seconds (written by :meth:`update` as runs end, or by
    :meth:`refresh`, the heartbeat, while none ends), and a last one. A log file of ``nohup``
    or a cluster job gets readable lines instead of a bar's carriage returns. Same calls as
    tqdm's; thread-safe, since the heartbeat calls :meth:`refresh` from its own thread."""

    def __init__(self, total: int, desc: str, stream: IO[str],
                 every_s: float | None = None) -> None:
        self.total, self.desc, self.stream = total, desc, stream
        self.every_s = PROGRESS_LINE_S if every_s is None else every_s
        self.n = self.failed = 0
        self.t0 = self.last = time.monotonic()
        self._lock = threading.Lock()
        self._write(f"{desc}: {total} runs to run")

    def _write(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def set_postfix(self, failed: int, refresh: bool = False) -> None:
        self.failed = failed

    def update(self, k: int) -> None:
        with self._lock:
            self.n += k
            self._due()

    def refresh(self) -> None:
        """A line if :attr:`every_s` passed since the last one (runs in flight, none ended)."""
        with self._lock:
            self._due()

    def _due(self) -> None:
        now = time.monotonic()
        if now - self.last >= self.every_s:
            self._line(now)

    def _line(self, now: float) -> None:
        self.last = now
        elapsed = now - self.t0
        rate = self.n / max(elapsed, 1e-9)
        left = (self.total - self.n) / rate if rate > 0 else math.inf
        eta = "unknown" if not math.isfinite(left) else f"{left / 60.0:.1f} min"
        self._write(f"{self.desc}: {self.n}/{self.total} runs done ({self.failed} failed) in "
                    f"{elapsed:.0f} s, {rate:.3g} runs/s, time left {eta}")

    def close(self) -> None:
        with self._lock:
            if self.n:
                self._line(time.monotonic())


def _progress(total: int, enabled: bool | None, desc: str) -> Any:
    """A tqdm bar (``enabled`` True), nothing (False), or by stderr: a bar on a terminal,
    :class:`_ProgressLines` otherwise (None)."""
    if enabled is None and not sys.stderr.isatty():
        return _ProgressLines(total, desc, sys.stderr)
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, smoothing=0.1)


def run_campaign(
    spec: CampaignSpec,
    db: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    timeout_s: float | None = None,
    cpu_limit_s: float | None = None,
    max_runs: int | None = None,
    stop_after_s: float | None = None,
    retry_failed: bool = False,
    progress: bool | None = None,
    log: IO[Any] | int | None = None,
) -> CampaignSummary:
    """Run every run of ``spec`` not yet in the store ``db`` and return the summary.

    ``workers`` local processes (default), or Dask via ``scheduler`` (address) or
    ``dask_local`` (LocalCluster size). ``timeout_s`` and ``cpu_limit_s`` (seconds) override
    the file's per-run wall-clock limit and CPU budget. Runs execute in the file's ``order``
    (``file`` or ``shuffled``); ``max_runs`` runs at most that many of the missing runs (the
    first ones in that order), ``stop_after_s`` starts no run after that many seconds of wall
    time (runs in flight finish; on Dask they are abandoned). ``retry_failed`` reruns runs
    stored as failed. ``progress``: a tqdm bar on stderr (True), none (False), or (None) a bar
    when stderr is a terminal and else a plain line every :data:`PROGRESS_LINE_S` seconds;
    either display is refreshed every :data:`HEARTBEAT_S` while no run ends.
    ``log`` receives local workers' stderr.
    """
    if scheduler is not None and dask_local is not None:
        raise InputError("--scheduler", scheduler, "give --scheduler or --dask-local, not both")
    if timeout_s is not None and not timeout_s > 0:
        raise InputError("--timeout", timeout_s, "must be > 0 seconds")
    if cpu_limit_s is not None and not cpu_limit_s > 0:
        raise InputError("--cpu-limit", cpu_limit_s, "must be > 0 seconds")
    if max_runs is not None and (isinstance(max_runs, bool) or not isinstance(max_runs, int)
                                 or max_runs < 1):
        raise InputError("--max-runs", max_runs, "must be an integer >= 1")
    if stop_after_s is not None and not stop_after_s > 0:
        raise InputError("--stop-after", stop_after_s, "must be > 0 seconds")
    deadline = None if stop_after_s is None else time.monotonic() + stop_after_s

    def stop() -> bool:
        return deadline is not None and time.monotonic() >= deadline

    path = runner_path(spec.runner, f"{spec.file}: [campaign] runner")
    check_runner(path, f"{spec.file}: [campaign] runner")  # fail here, not in every run
    runs = expand(spec)
    limit = timeout_s if timeout_s is not None else spec.timeout_s
    budget = cpu_limit_s if cpu_limit_s is not None else spec.cpu_limit_s
    by_key = {r.key: r for r in runs}
    with Store(db) as store:
        store.register_campaign(spec.name, spec.as_dict(), len(runs))
        done = store.done_keys(by_key, include_failed=not retry_failed)
        todo: list[RunSpec] = [r for r in execution_order(spec, runs) if r.key not in done]
        summary = CampaignSummary(spec.name, str(db), len(runs), len(runs) - len(todo))
        if max_runs is not None:
            todo = todo[:max_runs]
        tasks = [(r.key, dict(r.params)) for r in todo]
        stream: Iterator[tuple[str, Outcome]]
        bar = _progress(len(todo), progress if todo else False, spec.name)
        # while runs are in flight and none ends (a pybullet run of minutes, workers or a Dask
        # cluster starting) this thread waits on the executor: the heartbeat keeps a bar's
        # elapsed time moving and a log's lines coming, for both executors
        beat = None if getattr(bar, "disable", False) else Heartbeat(bar.refresh, HEARTBEAT_S)
        if scheduler is not None or dask_local is not None:
            stream = run_dask(path, tasks, limit, scheduler=scheduler, local_workers=dask_local,
                              cpu_limit_s=budget, stop=stop)
        else:
            stream = run_local(path, tasks, workers=workers, timeout_s=limit, log=log,
                               cpu_limit_s=budget, stop=stop)
        try:
            for key, out in stream:
                store.put(spec.name, by_key[key], out)
                summary.n_ran += 1
                if out.status != "ok":
                    summary.n_failed += 1
                    bar.set_postfix(failed=summary.n_failed, refresh=False)
                bar.update(1)
        finally:
            if beat is not None:
                beat.close()
            bar.close()
            close = getattr(stream, "close", None)
            if close is not None:
                close()
        summary.rows = store.rows(runs)
    return summary
