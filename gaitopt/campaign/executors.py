"""Executors: run a list of configs and yield each outcome as soon as it is known.

* :func:`run_local` - K local worker processes (:class:`~gaitopt.campaign.worker.WorkerProcess`)
  watched by the parent: an answer, a dead process or an overrun deadline each end a run; a
  dead or killed worker is replaced and the campaign goes on.
* :func:`run_dask` - Dask distributed: a running scheduler (``scheduler="tcp://host:8786"``) or
  a LocalCluster started here (``local_workers=K``, processes, one thread each). Each Dask
  worker thread runs its tasks in its own killable worker process (see
  :func:`~gaitopt.campaign.worker.dask_task`), so crashes and timeouts behave as locally.

Both yield ``(key, Outcome)`` pairs in completion order; the caller stores them.
"""

from __future__ import annotations

import logging
import select
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import IO, Any

from gaitopt.campaign.worker import Outcome, WorkerProcess, dask_task, timeout_outcome
from gaitopt.errors import InputError

Task = tuple[str, dict[str, Any]]  # (run key, config)


def run_local(
    runner: str,
    tasks: Sequence[Task],
    workers: int = 1,
    timeout_s: float | None = None,
    log: IO[Any] | int | None = None,
    cpu_limit_s: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> Iterator[tuple[str, Outcome]]:
    """Run ``tasks`` on ``workers`` local processes; yield ``(key, outcome)`` as runs end.

    ``runner`` is a ``module:function`` path; ``timeout_s`` the per-run wall-clock limit in
    seconds (None: none; the worker is killed); ``cpu_limit_s`` the per-run CPU budget in
    seconds (None: none; see :mod:`gaitopt.campaign.worker`); ``log`` receives the workers'
    stderr. Once ``stop()`` returns True no further task is started; the runs in flight
    finish and are yielded, the rest are not (the caller reruns them later). Closing the
    generator early (or an exception in the consumer) kills the workers.
    """
    if workers < 1:
        raise InputError("--workers", workers, "need at least one worker")
    pending: deque[Task] = deque(tasks)
    pool: list[WorkerProcess] = []
    busy: dict[WorkerProcess, tuple[str, float]] = {}  # worker -> (key, deadline)
    try:
        pool = [WorkerProcess(log) for _ in range(min(workers, len(pending)))]
        while pending or busy:
            if pending and stop is not None and stop():
                pending.clear()
                if not busy:
                    break
            for w in pool:
                if w in busy or not pending:
                    continue
                key, config = pending.popleft()
                deadline = time.monotonic() + timeout_s if timeout_s else float("inf")
                busy[w] = (key, deadline)
                w.send(runner, config, cpu_limit_s)  # a dead worker shows up as EOF below
            now = time.monotonic()
            wait = min(d for _, d in busy.values()) - now
            ready, _, _ = select.select(list(busy), [], [],
                                        None if wait == float("inf") else max(wait, 0.0))
            finished: list[tuple[WorkerProcess, Outcome]] = []
            for w in ready:
                finished.append((w, w.receive()))
            now = time.monotonic()
            for w, (_key, deadline) in list(busy.items()):
                if w not in ready and now >= deadline:
                    w.kill()
                    finished.append((w, timeout_outcome(timeout_s or 0.0,
                                                        time.perf_counter() - w.t0)))
            for w, out in finished:
                key, _ = busy.pop(w)
                if not w.alive:
                    pool.remove(w)
                    w.kill()
                    if pending:
                        pool.append(WorkerProcess(log))
                yield key, out
    finally:
        for w in pool:
            w.close()


def run_dask(
    runner: str,
    tasks: Sequence[Task],
    timeout_s: float | None = None,
    scheduler: str | None = None,
    local_workers: int | None = None,
    connect_timeout_s: float = 10.0,
    cpu_limit_s: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> Iterator[tuple[str, Outcome]]:
    """Run ``tasks`` on Dask; yield ``(key, outcome)`` as runs end.

    Exactly one of ``scheduler`` (address of a running scheduler, e.g. ``tcp://10.0.0.1:8786``;
    its workers need gaitopt installed) and ``local_workers`` (start a LocalCluster with that
    many single-threaded worker processes) must be given. ``connect_timeout_s``: how long to
    try reaching the scheduler (seconds); ``cpu_limit_s`` the per-run CPU budget (seconds).
    Once ``stop()`` returns True (checked as runs end) the tasks not finished are cancelled
    and not yielded: on a cluster, runs in flight are abandoned and rerun by the next
    invocation.
    """
    if (scheduler is None) == (local_workers is None):
        raise InputError("--scheduler/--dask-local", (scheduler, local_workers),
                         "give exactly one of a scheduler address or a local cluster size")
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise InputError("--scheduler" if scheduler else "--dask-local",
                         scheduler or local_workers,
                         f"Dask is not installed ({exc}); pip install 'gaitopt[dist]'") from None
    cluster = None
    if local_workers is not None:
        if local_workers < 1:
            raise InputError("--dask-local", local_workers, "need at least one worker")
        # quiet logs: the progress bar is the campaign's voice on stderr
        cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise InputError("--scheduler", scheduler,
                             f"cannot connect to the Dask scheduler: {exc}") from None
    try:
        futures = {client.submit(dask_task, runner, config, timeout_s, cpu_limit_s,
                                 pure=False): key
                   for key, config in tasks}
        unfinished = set(futures)
        for fut in as_completed(futures):
            unfinished.discard(fut)
            key = futures[fut]
            t0 = time.perf_counter()
            try:
                d = fut.result()
                cpu = d.get("cpu_s")
                out = Outcome(d["status"], d["result"], d["reason"], float(d["elapsed_s"]),
                              None if cpu is None else float(cpu))
            # The cluster lost the task (KilledWorker, cancelled, ...): a failed run, go on.
            except Exception as exc:  # noqa: BLE001
                out = Outcome("failed", None, f"dask: {type(exc).__name__}: {exc}",
                              time.perf_counter() - t0)
            yield key, out
            if unfinished and stop is not None and stop():
                client.cancel(list(unfinished))
                break
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
