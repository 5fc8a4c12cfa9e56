"""Where the batches of a study run: this process, local worker processes, or a Dask cluster.

One :class:`Executor` serves sweeps (:mod:`ridc_control.sweep`) and tuning
(:mod:`ridc_control.tune`): it maps a picklable function over argument tuples and returns the
results in task order, telling a ``done`` callback as each task finishes. The executor never
starts a Dask cluster: it connects to a running scheduler (``tcp://HOST:PORT``) or uses a given
``distributed.Client``; a cluster started for a test or a local run binds 127.0.0.1 with its
dashboard off (README, "Running on a Dask cluster").
"""
from __future__ import annotations

import os
import signal
import socket
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing.connection import wait as mp_wait

from . import interrupts
from .errors import RidcError

__all__ = ["Executor", "ExecutorError", "CONNECT_TIMEOUT_S"]

# Seconds to reach a scheduler. A scheduler that is up answers a TCP connect in milliseconds;
# Dask's own Client retries a refused connect until its timeout, hence the probe below.
CONNECT_TIMEOUT_S = 10.0


class ExecutorError(RidcError):
    """The executor cannot start: the Dask package is missing or the scheduler is unreachable."""


def _probe(address: str, timeout: float) -> None:
    """Connect to a ``tcp://HOST:PORT`` (or ``HOST:PORT``) address once and close it, before Dask
    is even imported: an OSError (refused, no route, no answer within ``timeout`` s) comes at
    once instead of after Dask's retries. Other addresses are left to Dask."""
    scheme, sep, loc = address.rpartition("://")
    host, colon, port = loc.rpartition(":")
    if (sep and scheme != "tcp") or not colon or not host or not port.isdigit():
        return
    with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
        pass


class Executor:
    """Runs tasks in this process (``workers=1``), in ``workers`` local processes (default: one
    per core), or on a Dask scheduler (``scheduler``: ``tcp://HOST:PORT`` or a
    ``distributed.Client``, which the caller keeps and closes). ``where`` says which, for the
    run's summary. Use it as a context manager, or call :meth:`close`."""

    def __init__(self, workers=None, scheduler=None, connect_timeout=CONNECT_TIMEOUT_S):
        self.client = self.pool = None
        self._own = False
        if scheduler is not None:
            self.client, self._own = _client(scheduler, connect_timeout)
            n = len(self.client.scheduler_info().get("workers", {}))
            self.where = f"Dask scheduler {self.client.scheduler.address} ({n} workers)"
        else:
            self.workers = workers or os.cpu_count() or 1
            self.where = f"{self.workers} local process{'es' if self.workers > 1 else ''}"
            if self.workers > 1:
                # Ctrl-C reaches the whole process group: the workers leave it to this process
                # (which stops them, close(abort=True)) instead of each printing a traceback
                self.pool = ProcessPoolExecutor(max_workers=self.workers,
                                                initializer=_ignore_sigint)

    def scatter(self, value):
        """``value`` as a task argument: on Dask, sent to every worker once (a future that the
        tasks resolve there); locally, ``value`` itself."""
        if self.client is None:
            return value
        return self.client.scatter(value, broadcast=True)

    def map(self, fn, tasks, done=None, capture=False) -> list:
        """Run ``fn(*args)`` for every args tuple of ``tasks``; returns the results in task
        order. ``done(i, result)`` is called as task ``i`` finishes (in the order they finish).

        ``capture=False``: the first exception of a task is raised here and the tasks not yet
        finished are cancelled. ``capture=True``: a task's exception is its result (one failed
        candidate fails its own trial only), and ``done`` is told it too.
        """
        out = [None] * len(tasks)
        interrupts.checkpoint()   # a Ctrl-C that Python dropped since the last map
        if self.client is None and self.pool is None:
            for i, args in enumerate(tasks):
                interrupts.checkpoint()
                try:
                    out[i] = fn(*args)
                except Exception as exc:
                    if not capture:
                        raise
                    out[i] = exc
                if done is not None:
                    done(i, out[i])
            return out
        if self.client is not None:
            from distributed import as_completed
            futures = {self.client.submit(fn, *args, pure=False): i for i, args in enumerate(tasks)}
            finished = ((futures[f], f) for f in as_completed(list(futures)))
        else:
            futures, finished = {}, _pool_finished(self.pool, fn, tasks)   # it cancels its own
        try:
            for i, f in finished:
                interrupts.checkpoint()
                exc = f.exception()
                if exc is not None and not capture:
                    raise exc
                out[i] = exc if exc is not None else f.result()
                if done is not None:
                    done(i, out[i])
        except BaseException:   # an error, or Ctrl-C: nothing of this map keeps running
            for f in futures:
                if not f.done():
                    f.cancel()
            raise
        finally:
            finished.close()   # now, not when collected: the pool's SIGINT handler goes with it
        return out

    def close(self, abort=False):
        """Shut the local workers down (``abort``: at once, the tasks running killed, as after
        Ctrl-C; else once their tasks are done) and a Dask client this executor connected."""
        if self.pool is not None:
            if abort:
                _stop(list((getattr(self.pool, "_processes", None) or {}).values()))
            self.pool.shutdown(wait=not abort, cancel_futures=True)
            self.pool = None
        if self.client is not None and self._own:
            self.client.close()
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(abort=exc_type is not None and issubclass(exc_type, KeyboardInterrupt))


def _pool_finished(pool, fn, tasks):
    """``(i, future)`` of ``fn(*tasks[i])`` submitted to the local ``pool``, as they finish
    (those finishing together in task order); Ctrl-C is raised between waits, never inside one,
    and closing or leaving this generator cancels the tasks not started.

    Submitting and waiting take the futures' locks, which the pool's own thread needs: SIGINT
    is deferred there (:mod:`.interrupts`) and raised between timed waits (PEP 475 resumes a
    wait the signal interrupted)."""
    with interrupts.deferred():
        futures = {pool.submit(fn, *args): i for i, args in enumerate(tasks)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=_SIGINT_POLL_S, return_when=FIRST_COMPLETED)
                interrupts.checkpoint()
                for f in sorted(done, key=futures.__getitem__):
                    yield futures[f], f
        finally:
            for f in pending:
                f.cancel()


# Seconds a stopped worker has to end on SIGTERM before SIGKILL.
_STOP_GRACE_S = 2.0
# Seconds between looks at a deferred Ctrl-C: the latency of an interrupt while tasks run.
_SIGINT_POLL_S = 0.2


def _stop(processes, grace=_STOP_GRACE_S):
    """SIGTERM to the worker ``processes``, then SIGKILL to any not gone within ``grace`` s: a
    worker left alive would hold the caller's stdout and stderr open after it exits. Their
    sentinels say who has ended (the pool's own thread may reap them first)."""
    for process in processes:
        process.terminate()
    ended, deadline = set(), time.monotonic() + grace
    while len(ended) < len(processes) and (left := deadline - time.monotonic()) > 0:
        ended.update(mp_wait([p.sentinel for p in processes if p.sentinel not in ended], left))
    for process in processes:
        if process.sentinel not in ended:
            process.kill()


def _ignore_sigint():
    """A worker's initializer: SIGINT ignored (the parent handles Ctrl-C)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _client(scheduler, timeout):
    """``(client, owned)``: a ``distributed.Client`` connected to ``scheduler`` (an address,
    connected here and owned, or a Client, used as it is)."""
    try:
        if isinstance(scheduler, str):
            _probe(scheduler, timeout)
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - distributed is pinned in requirements.txt
            raise ExecutorError(f"--scheduler needs the 'distributed' package: {exc}") from None
        if isinstance(scheduler, Client):
            return scheduler, False
        return Client(scheduler, timeout=timeout), True
    except (OSError, TimeoutError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ExecutorError(f"cannot reach the Dask scheduler {scheduler}: {reason}") from None
