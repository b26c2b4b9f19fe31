"""Running a campaign: expand, skip what the store holds, execute the rest, store each run.

::

    spec = load_campaign("sims/table2.toml")
    summary = run_campaign(spec, "table2.db", workers=2)
    summary.rows   # one flat row per run, in expansion order
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from gaitopt.campaign.executors import run_dask, run_local
from gaitopt.campaign.expand import RunSpec, expand
from gaitopt.campaign.runners import check_runner, runner_path
from gaitopt.campaign.spec import CampaignSpec
from gaitopt.campaign.store import Store
from gaitopt.campaign.worker import Outcome
from gaitopt.errors import InputError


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


def _progress(total: int, enabled: bool, desc: str) -> Any:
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
    retry_failed: bool = False,
    progress: bool | None = None,
    log: IO[Any] | int | None = None,
) -> CampaignSummary:
    """Run every run of ``spec`` not yet in the store ``db`` and return the summary.

    ``workers`` local processes (default), or Dask via ``scheduler`` (address) or
    ``dask_local`` (LocalCluster size). ``timeout_s`` (seconds) overrides the file's
    ``timeout_s``. ``retry_failed`` reruns runs stored as failed. ``progress``: a tqdm bar on
    stderr (None: only if stderr is a terminal). ``log`` receives local workers' stderr.
    """
    if scheduler is not None and dask_local is not None:
        raise InputError("--scheduler", scheduler, "give --scheduler or --dask-local, not both")
    if timeout_s is not None and not timeout_s > 0:
        raise InputError("--timeout", timeout_s, "must be > 0 seconds")
    path = runner_path(spec.runner, f"{spec.file}: [campaign] runner")
    check_runner(path, f"{spec.file}: [campaign] runner")  # fail here, not in every run
    runs = expand(spec)
    limit = timeout_s if timeout_s is not None else spec.timeout_s
    by_key = {r.key: r for r in runs}
    with Store(db) as store:
        store.register_campaign(spec.name, spec.as_dict(), len(runs))
        done = store.done_keys(by_key, include_failed=not retry_failed)
        todo: list[RunSpec] = [r for r in runs if r.key not in done]
        summary = CampaignSummary(spec.name, str(db), len(runs), len(runs) - len(todo))
        tasks = [(r.key, dict(r.params)) for r in todo]
        stream: Iterator[tuple[str, Outcome]]
        if scheduler is not None or dask_local is not None:
            stream = run_dask(path, tasks, limit, scheduler=scheduler, local_workers=dask_local)
        else:
            stream = run_local(path, tasks, workers=workers, timeout_s=limit, log=log)
        show = sys.stderr.isatty() if progress is None else progress
        bar = _progress(len(todo), show and bool(todo), spec.name)
        try:
            for key, out in stream:
                store.put(spec.name, by_key[key], out)
                summary.n_ran += 1
                if out.status != "ok":
                    summary.n_failed += 1
                    bar.set_postfix(failed=summary.n_failed, refresh=False)
                bar.update(1)
        finally:
            bar.close()
            close = getattr(stream, "close", None)
            if close is not None:
                close()
        summary.rows = store.rows(runs)
    return summary
