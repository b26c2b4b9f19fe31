"""Worker processes: one run at a time, killable, one pybullet DIRECT client per process.

A worker is a child Python process (running :func:`main`) speaking JSON lines:
the parent writes ``{"runner": "module:function", "config": {...}}`` to its stdin, the worker
answers on its (original) stdout with ``{"ok": bool, "result": {...} | null, "reason": str |
null, "elapsed_s": float}``. The worker moves its file descriptor 1 onto stderr before running
anything, so that text printed by C code (pybullet prints at import) cannot corrupt the
protocol. A runner that raises is answered with ``ok = false`` and the exception as reason; a
runner that kills its process (segfault, ``os._exit``, SIGKILL) or overruns its time limit is
seen by the parent as a dead or killed worker (:class:`WorkerProcess`), recorded as failed and
the worker is replaced.

Processes rather than threads because a run must be killable and a crashing simulator must not
take the campaign down; long-lived processes rather than one per run so that pybullet is
imported and connected once per process (:func:`pybullet_client`).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import IO, Any

#: environment defaults for worker processes: one BLAS thread each, parallelism comes from
#: running several workers (K workers on K cores, not K x BLAS threads)
WORKER_ENV_DEFAULTS = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "PYTHONUNBUFFERED": "1",
}

_MAX_REASON = 500

_client: int | None = None


def pybullet_client() -> int:
    """This process's pybullet DIRECT client id, connected on first use (pybullet is imported
    lazily: the parent process and non-pybullet runs never load it)."""
    global _client
    if _client is None:
        import pybullet

        _client = int(pybullet.connect(pybullet.DIRECT))
    return _client


@dataclass(frozen=True)
class Outcome:
    """What became of one run: ``status`` ``"ok"`` (the runner returned ``result``) or
    ``"failed"`` (exception, crash or timeout; ``reason`` says which); ``elapsed_s`` wall-clock
    seconds measured by whoever ran it."""

    status: str
    result: dict[str, Any] | None
    reason: str | None
    elapsed_s: float


def _one_line(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= _MAX_REASON else text[: _MAX_REASON - 3] + "..."


# ----------------------------------------------------------------------------- child side


def _serve(proto_in: IO[bytes], proto_out: IO[str]) -> None:
    from gaitopt.campaign.runners import import_runner

    cache: dict[str, Any] = {}
    for line in proto_in:
        msg = json.loads(line)
        path, config = msg["runner"], msg["config"]
        t0 = time.perf_counter()
        reply: dict[str, Any]
        try:
            fn = cache.get(path)
            if fn is None:
                fn = cache[path] = import_runner(path)
            result = fn(dict(config))
            if not isinstance(result, dict):
                reply = {"ok": False, "result": None,
                         "reason": f"runner returned {type(result).__name__}, not a dict"}
            else:
                reply = {"ok": True, "result": result, "reason": None}
        # A runner's failure, whatever its class, is a result of the campaign: record and go on.
        except (Exception, SystemExit) as exc:  # noqa: BLE001
            reply = {"ok": False, "result": None,
                     "reason": _one_line(f"{type(exc).__name__}: {exc}")}
        reply["elapsed_s"] = time.perf_counter() - t0
        try:
            text = json.dumps(reply)
        except (TypeError, ValueError) as exc:
            text = json.dumps({"ok": False, "result": None, "elapsed_s": reply["elapsed_s"],
                               "reason": _one_line(f"result is not JSON-serializable: {exc}")})
        proto_out.write(text + "\n")
        proto_out.flush()


def _die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this worker when its parent dies (a SIGKILLed campaign
    leaves no orphan finishing a long run nobody will store). Elsewhere the worker still stops
    at the next EOF on its stdin."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    parent = os.environ.get("GAITOPT_WORKER_PARENT")
    if parent and os.getppid() != int(parent):  # the parent died before prctl took effect
        os._exit(0)


def main() -> None:
    """Entry point of a worker process: serve runs from stdin until EOF."""
    _die_with_parent()
    proto_out = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)  # stray prints (Python or C) go to stderr, never into the protocol
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    try:
        _serve(sys.stdin.buffer, proto_out)
    except BrokenPipeError:
        pass  # parent gone: nothing left to report to


# ----------------------------------------------------------------------------- parent side


def worker_env() -> dict[str, str]:
    """Environment of a worker: this one, BLAS pinned to one thread, and this process's import
    path (so a worker imports every runner module its parent can)."""
    env = dict(os.environ)
    for k, v in WORKER_ENV_DEFAULTS.items():
        env.setdefault(k, v)
    paths = [p for p in sys.path if p and os.path.isdir(p)]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    env["GAITOPT_WORKER_PARENT"] = str(os.getpid())
    return env


def _death_reason(rc: int | None) -> str:
    if rc is None:
        return "worker process stopped answering"
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        return f"worker process died ({name})"
    return f"worker process died (exit code {rc})"


class WorkerProcess:
    """Parent-side handle of one worker process.

    ``send`` starts a run; ``fileno`` can be waited on with ``select``; ``receive`` returns the
    run's :class:`Outcome` (a failed one if the process died); ``kill`` ends it. ``log`` is
    where the worker's stderr goes (``None``: inherit).
    """

    def __init__(self, log: IO[Any] | int | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from gaitopt.campaign.worker import main; main()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, env=worker_env(),
        )
        self.t0 = 0.0

    def fileno(self) -> int:
        """File descriptor that becomes readable when the run's answer (or EOF) arrives."""
        if self.proc.stdout is None:  # pragma: no cover - Popen with stdout=PIPE
            raise RuntimeError("worker has no stdout pipe")
        return self.proc.stdout.fileno()

    def send(self, runner: str, config: dict[str, Any]) -> bool:
        """Start ``runner(config)``; False if the process is already dead."""
        self.t0 = time.perf_counter()
        line = json.dumps({"runner": runner, "config": config}) + "\n"
        if self.proc.stdin is None:  # pragma: no cover
            return False
        try:
            self.proc.stdin.write(line.encode())
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            return False
        return True

    def receive(self) -> Outcome:
        """Read the answer of the current run (blocks until it or EOF arrives)."""
        line = self.proc.stdout.readline() if self.proc.stdout is not None else b""
        if line.endswith(b"\n"):
            try:
                reply = json.loads(line)
            except ValueError:
                reply = None
            if isinstance(reply, dict):
                ok = bool(reply.get("ok"))
                return Outcome("ok" if ok else "failed", reply.get("result") if ok else None,
                               None if ok else str(reply.get("reason")),
                               float(reply.get("elapsed_s", time.perf_counter() - self.t0)))
        # EOF or a torn line: the process died during the run
        try:
            rc = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.kill()
            rc = None
        return Outcome("failed", None, _death_reason(rc), time.perf_counter() - self.t0)

    def kill(self) -> None:
        """Kill the process (SIGKILL) and reap it."""
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL cannot be ignored
            pass
        for f in (self.proc.stdin, self.proc.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass

    def close(self) -> None:
        """Ask the worker to stop (EOF on its stdin), kill it if it does not within 2 s."""
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        try:
            self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            pass
        self.kill()

    def run(self, runner: str, config: dict[str, Any], timeout_s: float | None) -> Outcome:
        """Run one config synchronously; on timeout kill the process. The caller replaces a
        worker whose :attr:`alive` is False afterwards."""
        if not self.send(runner, config):
            return self.receive()
        ready, _, _ = select.select([self], [], [], timeout_s)
        if not ready:
            self.kill()
            return timeout_outcome(timeout_s or 0.0, time.perf_counter() - self.t0)
        return self.receive()

    @property
    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None


def timeout_outcome(timeout_s: float, elapsed_s: float) -> Outcome:
    """The failed outcome of a run killed for exceeding ``timeout_s`` seconds."""
    return Outcome("failed", None, f"timeout: run exceeded {timeout_s:g} s (worker killed)",
                   elapsed_s)


# ----------------------------------------------------------------------------- Dask side

_dask_workers: dict[int, WorkerProcess] = {}
_dask_lock = threading.Lock()


def dask_task(runner: str, config: dict[str, Any], timeout_s: float | None) -> dict[str, Any]:
    """A Dask task: run one config in this Dask worker thread's own worker process.

    Each Dask worker thread keeps one long-lived :class:`WorkerProcess` (so one pybullet client
    per process, and a run that crashes or overruns kills only that process, which is replaced
    for the next task). Returns the :class:`Outcome` as a dict.
    """
    tid = threading.get_ident()
    with _dask_lock:
        w = _dask_workers.get(tid)
        if w is None or not w.alive:
            w = _dask_workers[tid] = WorkerProcess()
    out = w.run(runner, config, timeout_s)
    if not w.alive:
        with _dask_lock:
            _dask_workers.pop(tid, None)
    return {"status": out.status, "result": out.result, "reason": out.reason,
            "elapsed_s": out.elapsed_s}


if __name__ == "__main__":
    main()
