"""The one executor of sweeps and tuning (ridc_control.executor): results in task order, the
``done`` callback, errors raised or captured, and a scheduler that is not there refused at once."""
import socket
import time

import pytest
import yaml

from ridc_control.executor import Executor, ExecutorError


def _square_after(x, wait):
    time.sleep(wait)
    return x * x


def _fails(x):
    if x == 2:
        raise ArithmeticError(f"task {x} fails")
    return x


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_in_task_order_and_done_hears_each(workers):
    waits = [0.3, 0.0, 0.2, 0.0]   # with 2 processes the later tasks finish first
    seen = []
    with Executor(workers=workers) as ex:
        out = ex.map(_square_after, list(enumerate(waits)), lambda i, r: seen.append((i, r)))
        assert ex.where == ("1 local process" if workers == 1 else "2 local processes")
    assert out == [0, 1, 4, 9]
    assert sorted(seen) == [(0, 0), (1, 1), (2, 4), (3, 9)]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failed_task_is_raised_or_is_its_result(workers):
    with Executor(workers=workers) as ex:
        with pytest.raises(ArithmeticError, match="task 2 fails"):
            ex.map(_fails, [(i,) for i in range(4)])
        out = ex.map(_fails, [(i,) for i in range(4)], capture=True)
    assert out[:2] == [0, 1] and out[3] == 3
    assert isinstance(out[2], ArithmeticError) and str(out[2]) == "task 2 fails"


def test_ctrl_c_while_workers_run_is_raised_by_map_and_the_handler_is_back():
    """SIGINT while map waits on the pool: KeyboardInterrupt out of map (raised between waits,
    not inside concurrent.futures' locks), Python's own SIGINT handler restored, and the same
    executor still maps."""
    import os
    import signal
    import threading
    with Executor(workers=2) as ex:
        ex.map(_square_after, [(1, 0.0), (2, 0.0)])   # both workers up before the clock starts
        timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
        t0 = time.monotonic()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            ex.map(_square_after, [(i, 30.0) for i in range(2)])
        assert time.monotonic() - t0 < 20.0   # not the tasks' 30 s
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with Executor(workers=2) as ex:
        assert ex.map(_square_after, [(3, 0.0), (4, 0.0)]) == [9, 16]


def test_a_failed_task_leaves_ctrl_c_as_it_was():
    import signal
    with Executor(workers=2) as ex:
        with pytest.raises(ArithmeticError):
            ex.map(_fails, [(i,) for i in range(4)])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_scatter_is_the_value_itself_locally():
    base = {"plant": {"dt": 1e-3}}
    with Executor(workers=1) as ex:
        assert ex.scatter(base) is base


@pytest.fixture
def refused_address():
    """A loopback port that refuses connections: bound, never listening (the issue's case is
    tcp://127.0.0.1:1; a port of our own cannot be taken by another process meanwhile)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"
    sock.close()


def test_a_refused_scheduler_fails_at_once(refused_address):
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    refused = "cannot reach the Dask scheduler .*: Connection refused"
    with pytest.raises(ExecutorError, match=refused):
        Executor(scheduler=refused_address, connect_timeout=60.0)
    # Dask's Client alone retries a refused connect until its timeout (60 s here)
    assert time.monotonic() - t0 < 5.0


def _sweep_spec(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump({
        "scenario": "study", "laws": ["ffc"], "samples": 2, "seed": 1, "duration": 0.2,
        "parameters": {"plant.arm.m1": {"dist": "uniform", "low": 0.9, "high": 1.1,
                                        "relative": True}}}))
    return path


def test_sweep_cli_refuses_an_unreachable_scheduler_in_one_line(refused_address, tmp_path, capsys):
    pytest.importorskip("distributed")
    from ridc_control.tools import sweep
    out = tmp_path / "out"
    args = [str(_sweep_spec(tmp_path)), "--out", str(out), "--scheduler", refused_address]
    assert sweep.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ridc-sweep: cannot reach the Dask scheduler {refused_address}: "
                   "Connection refused"]
    assert not out.exists()


def test_tune_cli_refuses_an_unreachable_scheduler_in_one_line(refused_address, tmp_path, capsys):
    pytest.importorskip("distributed")
    pytest.importorskip("optuna")
    from ridc_control.tools import tune
    spec = tmp_path / "tune.yaml"
    spec.write_text(yaml.safe_dump({
        "scenario": "study", "laws": ["idc"], "trials": 1, "samples": 1, "seed": 1, "duration": 0.2,
        "uncertainty": str(_sweep_spec(tmp_path)),
        "search_space": {"controller.kp": {"low": 50.0, "high": 200.0}}}))
    out = tmp_path / "out"
    assert tune.main([str(spec), "--out", str(out), "--scheduler", refused_address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ridc-tune: cannot reach the Dask scheduler {refused_address}: "
                   "Connection refused"]
    assert not out.exists()
