"""Child processes that end with their launcher: the parent-death signal, the launcher-pid watch,
stop signals, and one supervised node process (started, logged, stopped by escalating signals).

Shared by ``ridc-experiment`` (which starts the nodes), the nodes
(``nodes/lifecycle.watch_launcher`` reads :data:`LAUNCHER_ENV`) and ``ridc-bench`` (its background
load). ROS-free.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
from functools import partial
from pathlib import Path

__all__ = ["LAUNCHER_ENV", "STOP_SIGNALS", "set_parent_death_signal", "die_with_parent",
           "StopSignals", "NodeProcess"]

# the pid of the launcher that started this process; lifecycle.watch_launcher ends a node when
# it is gone (a node a user starts from a shell never has it)
LAUNCHER_ENV = "RIDC_LAUNCHER_PID"
# what a terminal, a shell or a service manager sends to stop a program: each stops the suite
STOP_SIGNALS = (signal.SIGHUP, signal.SIGINT, signal.SIGTERM, signal.SIGQUIT)
_PR_SET_PDEATHSIG = 1   # prctl(2), linux/prctl.h


def set_parent_death_signal(sig=signal.SIGTERM) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent dies, even by SIGKILL
    (``PR_SET_PDEATHSIG``). Returns False where that is not available (not Linux)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def die_with_parent(sig=signal.SIGTERM):
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child gets ``sig`` when this process
    (its parent) dies, from before its program starts."""
    return partial(set_parent_death_signal, sig)


def _node_child_setup():
    """NodeProcess's ``preexec_fn``: SIGINT back to its default action (a shell starts a
    background job with SIGINT ignored, and its children inherit that: the stop's first,
    gentlest signal would be lost on them), and SIGTERM when the launcher dies."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    set_parent_death_signal(signal.SIGTERM)


class StopSignals:
    """A ``with`` block in which :data:`STOP_SIGNALS` only set a flag (the caller's loops look
    at :attr:`signum` and stop in order); the previous handlers come back on exit."""

    def __init__(self):
        self.signum = None
        self._old = {}

    def _on_signal(self, signum, frame):
        self.signum = self.signum or signum

    def __enter__(self):
        for sig in STOP_SIGNALS:
            self._old[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old = {}
        return False


class NodeProcess:
    """One node started by a launcher: its own session (a stop reaches ``ros2 run`` and the node
    under it), output to ``log_path``, SIGTERM when the launcher dies.

    ``node``: the name it is known by (e.g. "plant"); ``exe``: its executable's name; ``cmd``: the
    command line; ``env``: its environment."""

    def __init__(self, node, exe, cmd, env, log_path):
        self.node, self.exe = node, exe
        self.log_path = log_path
        self.log = open(log_path, "wb")
        self.popen = subprocess.Popen(cmd, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True,
                                      preexec_fn=_node_child_setup)

    def tail(self, lines=15):
        """The last ``lines`` lines of its log, indented, for an error message."""
        try:
            text = Path(self.log_path).read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])

    def stop(self, timeout=5.0):
        """SIGINT (its ordinary stop), then SIGTERM, then SIGKILL to its whole session, each
        after the previous had its time; returns the exit status."""
        p = self.popen
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if p.poll() is not None:
                break
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                break
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        self.log.close()
        return p.returncode
