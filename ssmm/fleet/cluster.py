"""The Dask cluster a fleet job runs on, and its progress bar.

``client(workers=N)`` starts an embedded ``distributed.LocalCluster`` (one process
per worker, one thread each: the identification and the simulator's C loop hold
the GIL, so processes, not threads, use the cores); ``client(scheduler=ADDRESS)``
connects to a running ``dask scheduler`` (docs/fleet.md, "Running 10 000 logs on a
cluster").  An address that does not answer within ``timeout`` seconds is a
``UsageError`` (one line, exit 2).  ``run(client, fn, items, ...)`` maps ``fn``
over ``items`` as one task each and yields ``(index, outcome)`` as tasks finish,
where ``outcome`` is ``("ok", value)`` or ``("error", "Type: message")``: a task
that raises or whose worker dies for good (``KilledWorker``, after the scheduler's
retries) is reported, and the other tasks go on.
"""
from __future__ import annotations

import contextlib
import io
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time

from ..cache import cache_dir
from .. import limits
from ..errors import UsageError

CONNECT_TIMEOUT = 10.0        # s to reach a --scheduler address
MAX_TIMEOUT = 3600.0          # s: the longest --connect-timeout (Dask's timers overflow far beyond)
WORKER_BYTES = 250e6          # a worker process's resident memory, about (docs/fleet.md)
# The workers of a LocalCluster start from a fork server (multiprocessing "forkserver") that
# has imported what the tasks run once: a worker then starts in a fraction of a second instead
# of importing SciPy, SymPy and the identification again (Dask's default "spawn"; the
# start-up of a cluster: bench/bench_fleet.py).
# Unlike "fork" it forks a single-threaded process, so no lock of this one's threads is
# inherited.  The fork server keeps the environment of the first cluster of a process; each
# worker is given the current one (the Nanny's env), as a spawned worker would inherit it.
TASK_MODULES = ("ssmm.fleet.identify_many", "ssmm.fleet.sweep")


def default_workers() -> int:
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 1)


def check_workers(workers) -> int | None:
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"--workers: must be a whole number >= 1, got {workers!r}")
    limits.check("workers", f"--workers: {workers}", workers,
                 f"worker processes on {default_workers()} core(s) (~{limits.nbytes(workers * WORKER_BYTES)} "
                 f"of memory at ~{limits.nbytes(WORKER_BYTES)} each)")
    limits.check("memory", f"--workers: {workers}", workers * WORKER_BYTES,
                 f"of memory for {workers} worker processes", shown=limits.nbytes)
    return workers


def check_timeout(seconds) -> float:
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= MAX_TIMEOUT):
        raise UsageError(f"--connect-timeout: must be a positive number of seconds up to {MAX_TIMEOUT:g}, "
                         f"got {seconds!r}")
    return float(seconds)


@contextlib.contextmanager
def client(workers: int | None = None, scheduler: str | None = None, timeout: float = CONNECT_TIMEOUT):
    """A ``distributed.Client``: on a new LocalCluster, or on the scheduler at ``scheduler``."""
    import dask  # lazy: Dask only for a parallel run
    from distributed import Client, LocalCluster  # lazy: Dask only for a parallel run
    if scheduler is not None and workers is not None:
        raise UsageError("--workers and --scheduler exclude each other (a scheduler has its own workers)")
    if scheduler is not None:
        try:
            c = _connect(Client, scheduler, timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            why = " ".join(str(exc).split()) or type(exc).__name__
            raise UsageError(f"--scheduler: {scheduler}: no Dask scheduler answered within "
                             f"{timeout:g} s ({why[:160]})") from None
        try:
            yield c
        finally:
            c.close()
        return
    n = check_workers(workers) or default_workers()
    for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler"):
        logging.getLogger(name).setLevel(logging.ERROR)
    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        _preload_fork_server()
        interrupted = False         # Ctrl-C or SIGTERM: no graceful close (it may take seconds)
        try:
            # no dashboard; the scheduler's small HTTP server (health routes) on a free local
            # port, not on 8787, which a second fleet running at the same time holds
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                   silence_logs=logging.CRITICAL, env=_environment())
            try:
                c = Client(cluster)
                try:
                    yield c
                except BaseException as exc:
                    interrupted = _interrupt(exc)
                    raise
                finally:
                    if not interrupted:
                        c.close()
            finally:
                if not interrupted:
                    cluster.close()
        except BaseException as exc:  # perhaps half-way through the start or the close
            if interrupted or _interrupt(exc):
                end_processes()
            raise


def _connect(Client, address: str, timeout: float):
    """``Client(address)`` within ``timeout`` seconds in all: Dask bounds the TCP connection
    by it but not the handshake after it (a server that accepts and never answers), so the
    client is made in a thread that is given up at the deadline."""
    box: dict = {}

    def connect():
        try:
            box["client"] = Client(address, timeout=timeout)
        except BaseException as exc:         # handed to the caller
            box["error"] = exc

    t = threading.Thread(target=connect, name="ssmm-connect", daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        raise TimeoutError(f"connected, but no answer to the handshake within {timeout:g} s")
    if "error" in box:
        raise box["error"]
    return box["client"]


def _interrupt(exc: BaseException) -> bool:
    """Ctrl-C, or SIGTERM as ssmm/cli.py raises it (a BaseException that is no error)."""
    return not isinstance(exc, (Exception, GeneratorExit))


ENDED = False       # end_processes ran: the process should exit without its exit handlers (ssmm/entry.py)


def end_processes(grace: float = 0.3) -> None:
    """End every process this one started (the cluster's workers, the fork server) and
    reap them, then stop multiprocessing's resource tracker (it removes what the workers
    left), so that after a Ctrl-C no process is left behind.  Logging is switched off
    first: the cluster's half-started tasks would each print a traceback.  This process
    becomes a child subreaper (Linux), so that a worker whose fork server ends first is
    reaped here, not left to init."""
    global ENDED
    import psutil  # lazy: Dask's dependency, only when a cluster is ended
    from multiprocessing import resource_tracker  # lazy: only when a cluster is ended
    ENDED = True
    logging.disable(logging.CRITICAL)
    _become_subreaper()
    me = psutil.Process()
    tracker = getattr(resource_tracker._resource_tracker, "_pid", None)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline:
        try:
            kids = [k for k in me.children(recursive=True) if k.pid != tracker]
        except psutil.Error:
            kids = []
        if not kids:
            break
        for k in kids:
            with contextlib.suppress(psutil.Error):
                k.kill()
        psutil.wait_procs(kids, timeout=0.05)
        _reap()
    with contextlib.suppress(Exception), contextlib.redirect_stderr(io.StringIO()):
        from multiprocessing import util  # lazy: only when a cluster is ended
        util._run_finalizers(0)             # this process's semaphores, as at a normal exit
    with contextlib.suppress(Exception):
        _stop_tracker(resource_tracker._resource_tracker)
    _reap()


def _stop_tracker(tracker) -> None:
    """Close the resource tracker's pipe (it unlinks what is left and exits) and wait for it.
    Under its lock, the pipe is replaced by /dev/null: a thread of this dying process (Dask's,
    restarting a worker) that makes a lock afterwards would otherwise start a new tracker,
    one that outlives this process."""
    with tracker._lock:
        fd, pid = tracker._fd, tracker._pid
        if fd is None:
            return
        tracker._fd, tracker._pid = os.open(os.devnull, os.O_WRONLY), None
        os.close(fd)
        if pid is not None:
            os.waitpid(pid, 0)


def _start_quiet_tracker() -> None:
    """Start multiprocessing's resource tracker (the process that unlinks the semaphores a
    dead process left) with its standard error on /dev/null, before the cluster's fork server
    would start it.  After a Ctrl-C the workers are killed (``end_processes``) and the tracker
    unlinks what they held: that is its job, but it reports each of them as a leak and, when a
    killed worker was half-way through an unlink, with a traceback of its own bookkeeping.  No
    effect when a tracker runs already."""
    from multiprocessing import resource_tracker  # lazy: only for a cluster
    tracker = resource_tracker._resource_tracker
    if getattr(tracker, "_fd", None) is not None:
        return
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _become_subreaper() -> None:
    with contextlib.suppress(Exception):
        import ctypes  # lazy: only when a cluster is ended
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)      # PR_SET_CHILD_SUBREAPER


def _reap() -> None:
    """Collect every child that has ended (the orphans a subreaper inherits included)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _preload_fork_server() -> None:
    """What the fork server imports when it starts (TASK_MODULES); no effect once it runs."""
    from distributed.utils import get_mp_context  # lazy: Dask only for a parallel run
    get_mp_context()          # Dask sets its own preload list once, here; this one replaces it
    multiprocessing.get_context("forkserver").set_forkserver_preload(["distributed", *TASK_MODULES])
    # started here with SIGINT blocked, a mask that its workers inherit: a Ctrl-C in a terminal
    # reaches the whole process group, and only this process handles it (it ends the workers,
    # end_processes) instead of each worker printing its own KeyboardInterrupt traceback
    from multiprocessing import forkserver  # lazy: Dask only for a parallel run
    _start_quiet_tracker()                  # first: starting it unblocks SIGINT again
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _environment() -> dict:
    """This process's environment for the workers, with its cache folder made absolute."""
    return {**os.environ, "SSMM_CACHE": str(cache_dir())}


def run(client_, fn, items, *args, key_prefix: str = "ssmm"):
    """Yield (index, ("ok", value) | ("error", message)) as the tasks fn(item, *args) finish."""
    from distributed import as_completed  # lazy: Dask only for a parallel run
    if not items:
        return
    futures = client_.map(fn, items, *[[a] * len(items) for a in args],
                          key=[f"{key_prefix}-{i}" for i in range(len(items))], pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    for fut in as_completed(futures):
        i = index[fut.key]
        try:
            outcome = ("ok", fut.result())
        except Exception as exc:          # the task raised, or its worker died on every retry
            outcome = ("error", describe_error(exc))
        fut.release()
        yield i, outcome


def describe_error(exc: BaseException) -> str:
    """One line: the exception's class and message."""
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


class Progress:
    """``label [#####.....] done/total (failed) elapsed`` on stderr: redrawn in place on
    a terminal, one line per 10 % otherwise."""

    def __init__(self, label: str, total: int, already: int = 0, stream=None, width: int = 30):
        self.label, self.total, self.done, self.failed = label, total, already, 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.width, self.t0, self.last = width, time.perf_counter(), -1
        if total:
            self._draw()

    def __call__(self, ok: bool = True):
        self.done += 1
        self.failed += not ok
        self._draw()

    def _draw(self):
        frac = self.done / self.total if self.total else 1.0
        decile = int(frac * 10)
        if not self.tty and decile == self.last and self.done < self.total:
            return
        self.last = decile
        n = int(frac * self.width)
        fail = f", {self.failed} failed" if self.failed else ""
        line = (f"{self.label} [{'#' * n}{'.' * (self.width - n)}] {self.done}/{self.total}{fail}  "
                f"({time.perf_counter() - self.t0:.1f} s)")
        end = "\n" if (not self.tty or self.done >= self.total) else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()
