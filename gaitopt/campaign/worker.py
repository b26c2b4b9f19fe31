"""Worker processes: one run at a time, killable, one pybullet DIRECT client per process.

A worker is a child Python process (running :func:`main`) speaking JSON lines:
the parent writes ``{"runner": "module:function", "config": {...}, "cpu_limit_s": float |
null}`` to its stdin, the worker answers on its (original) stdout with ``{"ok": bool, "result":
{...} | null, "reason": str | null, "elapsed_s": float, "cpu_s": float}`` (wall and CPU
seconds of the run). The worker moves its file descriptor 1 onto stderr before running
anything, so that text printed by C code (pybullet prints at import) cannot corrupt the
protocol. A runner that raises is answered with ``ok = false`` and the exception as reason; a
runner that kills its process (segfault, ``os._exit``, SIGKILL) or overruns its time limit is
seen by the parent as a dead or killed worker (:class:`WorkerProcess`), recorded as failed and
the worker is replaced.

**CPU limit** (the campaign's ``cpu_limit_s``): a soft, per-run budget of process CPU
seconds (``setitimer(ITIMER_PROF)``; CPU rather than wall time so that the budget does not
shrink when other processes load the machine). When it runs out, :class:`CpuLimitExceeded` is
raised inside the run (again every :data:`CPU_LIMIT_REPEAT_S` CPU seconds until the run
returns). The gait executor catches project errors and returns its record so far, so the run
keeps what it achieved (``net_rotation_deg``, ``grasp_switches``...): whatever the runner made
of the exception, such a run is answered as failed (it did not finish) with the reason
``CpuLimitExceeded: ... (result kept)`` and its result, marked ``cpu_limit_hit = True`` and
``cpu_limit_s``; ``--retry-failed`` reruns it (with a larger budget, say). A runner that lets
the exception escape is recorded as failed with the exception as the reason and no result. The hard
wall-clock limit (``timeout_s``, the worker is killed) stays the backstop. What a runner
declares it ``requires`` (a ``module:function``) is imported once per process before the
budget starts, so the first run of a worker is not charged for importing the simulator.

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

from gaitopt.errors import GaitoptError

#: environment defaults for worker processes: one BLAS thread each, parallelism comes from
#: running several workers (K workers on K cores, not K x BLAS threads)
WORKER_ENV_DEFAULTS = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "PYTHONUNBUFFERED": "1",
}

_MAX_REASON = 500

#: after a run's CPU limit, the limit exception is raised again every this many CPU seconds
#: (in case the run's code caught it and went on)
CPU_LIMIT_REPEAT_S = 2.0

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
    ``"failed"`` (exception, crash, timeout or CPU limit; ``reason`` says which; ``result`` is
    None but for a run stopped by its CPU limit, which keeps what it achieved); ``elapsed_s``
    wall-clock
    seconds measured by whoever ran it; ``cpu_s`` the worker process's CPU seconds for the run
    (None when the process died before answering)."""

    status: str
    result: dict[str, Any] | None
    reason: str | None
    elapsed_s: float
    cpu_s: float | None = None


class CpuLimitExceeded(GaitoptError):
    """A run used up its CPU budget (``cpu_limit_s`` process CPU seconds); raised inside the
    run by the worker's profiling timer."""

    def __init__(self, limit_s: float) -> None:
        self.limit_s = limit_s
        super().__init__(f"cpu_limit_s={limit_s:g}: run used more than {limit_s:g} CPU s")


class _CpuBudget:
    """Context manager arming a profiling timer (process CPU time) of ``limit_s`` seconds that
    raises :class:`CpuLimitExceeded` in the main thread; ``fired`` tells whether it did.
    ``limit_s`` None (or a platform without ``ITIMER_PROF``): no limit."""

    def __init__(self, limit_s: float | None) -> None:
        self.limit_s = limit_s
        self.fired = False
        self._active = limit_s is not None and hasattr(signal, "setitimer")

    def _handler(self, signum: int, frame: object) -> None:
        self.fired = True
        raise CpuLimitExceeded(float(self.limit_s or 0.0))

    def __enter__(self) -> _CpuBudget:
        if self._active:
            self._old = signal.signal(signal.SIGPROF, self._handler)
            signal.setitimer(signal.ITIMER_PROF, float(self.limit_s or 0.0), CPU_LIMIT_REPEAT_S)
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._active:
            return
        # a SIGPROF arriving here (the run is over its budget as it returns) raises from this
        # method: disarm and restore in ``finally`` so that neither the timer nor the raising
        # handler outlives the run (it would fire in the protocol code and kill the worker)
        try:
            signal.setitimer(signal.ITIMER_PROF, 0.0, 0.0)
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0.0, 0.0)
            signal.signal(signal.SIGPROF, self._old)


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
        limit = msg.get("cpu_limit_s")
        t0, c0 = time.perf_counter(), time.process_time()
        reply: dict[str, Any]
        budget = _CpuBudget(None if limit is None else float(limit))
        try:
            fn = cache.get(path)
            if fn is None:
                fn = cache[path] = import_runner(path)
                req = getattr(fn, "requires", None)
                if isinstance(req, str):  # import what the runner needs outside its budget
                    import_runner(req)
            with budget:
                result = fn(dict(config))
            if not isinstance(result, dict):
                reply = {"ok": False, "result": None,
                         "reason": f"runner returned {type(result).__name__}, not a dict"}
            elif budget.fired:  # whatever the runner made of the exception: failed, result kept
                reply = {"ok": False,
                         "reason": f"CpuLimitExceeded: {CpuLimitExceeded(float(limit))} "
                                   "(result kept)",
                         "result": {**result, "cpu_limit_hit": True,
                                    "cpu_limit_s": float(limit)}}
            else:
                reply = {"ok": True, "result": result, "reason": None}
        # A runner's failure, whatever its class, is a result of the campaign: record and go on.
        except (Exception, SystemExit) as exc:  # noqa: BLE001
            reply = {"ok": False, "result": None,
                     "reason": _one_line(f"{type(exc).__name__}: {exc}")}
        reply["elapsed_s"] = time.perf_counter() - t0
        reply["cpu_s"] = time.process_time() - c0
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

    def send(self, runner: str, config: dict[str, Any],
             cpu_limit_s: float | None = None) -> bool:
        """Start ``runner(config)`` with a CPU budget of ``cpu_limit_s`` seconds (None: no
        budget); False if the process is already dead."""
        self.t0 = time.perf_counter()
        line = json.dumps({"runner": runner, "config": config,
                           "cpu_limit_s": cpu_limit_s}) + "\n"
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
                cpu = reply.get("cpu_s")
                res = reply.get("result")
                return Outcome("ok" if ok else "failed", res if isinstance(res, dict) else None,
                               None if ok else str(reply.get("reason")),
                               float(reply.get("elapsed_s", time.perf_counter() - self.t0)),
                               None if cpu is None else float(cpu))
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

    def run(self, runner: str, config: dict[str, Any], timeout_s: float | None,
            cpu_limit_s: float | None = None) -> Outcome:
        """Run one config synchronously (CPU budget ``cpu_limit_s`` s); on timeout (wall
        clock, ``timeout_s`` s) kill the process. The caller replaces a worker whose
        :attr:`alive` is False afterwards."""
        if not self.send(runner, config, cpu_limit_s):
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


def dask_task(runner: str, config: dict[str, Any], timeout_s: float | None,
              cpu_limit_s: float | None = None) -> dict[str, Any]:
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
    out = w.run(runner, config, timeout_s, cpu_limit_s)
    if not w.alive:
        with _dask_lock:
            _dask_workers.pop(tid, None)
    return {"status": out.status, "result": out.result, "reason": out.reason,
            "elapsed_s": out.elapsed_s, "cpu_s": out.cpu_s}


if __name__ == "__main__":
    main()
