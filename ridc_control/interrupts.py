"""Ctrl-C in the batch tools (ridc-tune, ridc-sweep): raised where it is safe, and never lost.

Python raises KeyboardInterrupt wherever the main thread happens to be when SIGINT arrives. Two
places make that wrong for a tool that runs a worker pool and a study database:

* **a callback that cannot raise**: a weakref callback or ``__del__`` (SQLAlchemy's
  ``InstanceState._cleanup`` runs while optuna stores a trial). Python prints "Exception ignored
  in ..." and drops the KeyboardInterrupt: the tool ran on, Ctrl-C lost (seen in a fresh clone
  under load: ridc-tune still running 60 s after it).
* **inside another thread's lock**: ``concurrent.futures`` takes the futures' conditions one by
  one; a KeyboardInterrupt between two leaves them held, and the pool's manager thread, which
  needs them to fail the futures of stopped workers, blocks the interpreter's exit for good.

So a tool's ``main`` runs under :func:`ctrl_c_never_lost`: SIGINT still raises at once, and is
also remembered, so that one that was dropped is raised again at the next :func:`checkpoint`
(the executor has one before every task and after every wait). Code that holds locks another
thread needs runs under :func:`deferred`: there SIGINT is only remembered, and raised at the
next checkpoint. ROS-free (signal, threading).
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["ctrl_c_never_lost", "deferred", "checkpoint"]

# hit: a SIGINT arrived (under this module's handler); deferred: how many deferred() are open
_STATE = {"hit": False, "deferred": 0}


def _on_sigint(signum, frame):
    _STATE["hit"] = True
    if not _STATE["deferred"]:
        raise KeyboardInterrupt


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def checkpoint() -> None:
    """Raise KeyboardInterrupt if a SIGINT arrived under this module's handler (one dropped, or
    one that came while :func:`deferred`). It stays pending: every later checkpoint raises too."""
    if _STATE["hit"]:
        raise KeyboardInterrupt


@contextmanager
def ctrl_c_never_lost():
    """For a tool's ``main`` (a ``with`` block, or ``@ctrl_c_never_lost()`` on it): SIGINT
    raises KeyboardInterrupt as Python's own handler does and is remembered for
    :func:`checkpoint`. Off the main thread (no signal handling there) it changes nothing, and
    so it does where SIGINT is not Python's own handler (ignored, as in a job that a shell
    started in the background, or a handler of the caller's). The previous handler is restored
    on exit."""
    if not _in_main_thread() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    old = signal.signal(signal.SIGINT, _on_sigint)
    _STATE.update(hit=False, deferred=0)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        _STATE.update(hit=False, deferred=0)


@contextmanager
def deferred():
    """Inside, a SIGINT is only remembered; :func:`checkpoint` raises it. Where SIGINT is still
    Python's own handler (the executor used as a library), this module's handler stands in
    while inside, and a SIGINT that came is raised on leaving (unless an exception already is
    on its way). Off the main thread, or under a handler of the caller's own, it changes
    nothing."""
    current = signal.getsignal(signal.SIGINT) if _in_main_thread() else None
    own = current is signal.default_int_handler
    if own:
        _STATE["hit"] = False
        signal.signal(signal.SIGINT, _on_sigint)
    elif current is not _on_sigint:
        yield
        return
    _STATE["deferred"] += 1
    try:
        yield
    finally:
        _STATE["deferred"] -= 1
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            hit, _STATE["hit"] = _STATE["hit"], False
    if own and hit:   # reached only when the block ended without an exception
        raise KeyboardInterrupt
