"""Ctrl-C in the batch tools (ridc_control.interrupts): one that Python drops (raised inside a
finaliser, as SQLAlchemy's weakref callbacks are while optuna stores a trial) is raised again at
the next checkpoint; a deferred one is raised where the code says, not inside it."""
import signal
import sys

import pytest

from ridc_control import interrupts
from ridc_control.executor import Executor


class _CtrlCWhenCollected:
    def __del__(self):
        signal.raise_signal(signal.SIGINT)   # its handler runs here, inside the finaliser


def _drop_a_ctrl_c(monkeypatch):
    """SIGINT handled inside a finaliser; returns the exception types Python reported as
    unraisable (and did not raise)."""
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))
    obj = _CtrlCWhenCollected()
    del obj
    return seen


def test_python_itself_drops_a_ctrl_c_raised_in_a_finaliser(monkeypatch):
    # the failure mode the module exists for: nothing is raised here, the interrupt is gone
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert _drop_a_ctrl_c(monkeypatch) == [KeyboardInterrupt]


def test_a_dropped_ctrl_c_is_raised_at_the_next_checkpoint(monkeypatch):
    with interrupts.ctrl_c_never_lost():
        interrupts.checkpoint()   # nothing pending: nothing raised
        assert _drop_a_ctrl_c(monkeypatch) == [KeyboardInterrupt]
        with pytest.raises(KeyboardInterrupt):
            interrupts.checkpoint()
        with pytest.raises(KeyboardInterrupt):   # still pending: the tool is stopping
            interrupts.checkpoint()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    interrupts.checkpoint()   # left behind with the tool


def test_a_ctrl_c_outside_a_finaliser_still_raises_at_once():
    with interrupts.ctrl_c_never_lost():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_dropped_ctrl_c_stops_the_next_map_before_a_task(monkeypatch, tmp_path, workers):
    marker = tmp_path / "ran"
    with interrupts.ctrl_c_never_lost(), Executor(workers=workers) as ex:
        _drop_a_ctrl_c(monkeypatch)
        with pytest.raises(KeyboardInterrupt):
            ex.map(marker.write_text, [("x",)])
    assert not marker.exists()


def test_deferred_holds_a_ctrl_c_to_its_end_under_pythons_own_handler():
    reached = False
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            signal.raise_signal(signal.SIGINT)   # not raised here
            reached = True
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with interrupts.deferred():   # the one that came is not raised again
        pass


def test_deferred_under_a_tool_leaves_the_ctrl_c_to_the_checkpoint():
    with interrupts.ctrl_c_never_lost():
        with interrupts.deferred():
            signal.raise_signal(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            interrupts.checkpoint()


def test_deferred_changes_nothing_under_a_callers_own_handler():
    seen = []
    old = signal.signal(signal.SIGINT, lambda *a: seen.append(a[0]))
    try:
        with interrupts.deferred():
            signal.raise_signal(signal.SIGINT)
        interrupts.checkpoint()
    finally:
        signal.signal(signal.SIGINT, old)
    assert seen == [signal.SIGINT]


def test_an_ignored_ctrl_c_stays_ignored():
    # a job started in the background by a shell inherits SIGINT ignored; a tool keeps that
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupts.ctrl_c_never_lost():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            signal.raise_signal(signal.SIGINT)
            interrupts.checkpoint()
    finally:
        signal.signal(signal.SIGINT, old)
