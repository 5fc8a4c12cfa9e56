"""ridc_control.collectors: the lockstep plant's pace set by the nodes that collect its run
(the node-level hold, release and timeout: test_nodes; a stopped collector losing nothing:
test_nodes' stalled-collector tests; what the recorder and the launcher's node acknowledge:
test_collector_acks)."""
from __future__ import annotations

import pytest

from ridc_control.collectors import CollectorWatermarks, TakenStamps, parse_collectors

DT_NS = 1_000_000


def test_names_are_parsed_from_the_parameter_string():
    assert parse_collectors("") == ()
    assert parse_collectors(" , ") == ()
    assert parse_collectors("recorder") == ("recorder",)
    assert parse_collectors(" recorder,ridc_experiment ,") == ("recorder", "ridc_experiment")


def test_without_collectors_nothing_is_ever_held():
    marks = CollectorWatermarks((), 10, DT_NS)
    assert marks.may_publish(10**9) and marks.have_taken(10**9)
    assert not marks.acknowledge("recorder", 5 * DT_NS)   # not waited for: ignored


@pytest.mark.parametrize("window", [1, 7, 500])
def test_step_k_waits_until_every_collector_has_taken_k_minus_window(window):
    marks = CollectorWatermarks(("a", "b"), window, DT_NS)
    # nothing taken yet (-1): steps 0 .. window-1 may go out
    assert marks.may_publish(window - 1) and not marks.may_publish(window)
    assert marks.behind(window) == ["a", "b"]
    marks.acknowledge("a", 40 * DT_NS)
    assert marks.behind(window) == ["b"]   # b alone holds it
    marks.acknowledge("b", 30 * DT_NS)
    # the slowest (b, step 30) sets the limit
    assert marks.may_publish(30 + window) and not marks.may_publish(31 + window)
    assert marks.behind(41 + window) == ["b", "a"]   # slowest first


def test_a_watermark_never_moves_back_and_stamps_map_to_steps():
    marks = CollectorWatermarks(("a",), 5, 2_000_000)   # 2 ms period
    marks.acknowledge("a", 20_000_000)                  # step 10
    marks.acknowledge("a", 4_000_000)                   # a late, older acknowledgement
    assert marks.taken == {"a": 10}
    assert marks.may_publish(15) and not marks.may_publish(16)


def test_the_end_of_a_run_waits_for_its_last_step():
    marks = CollectorWatermarks(("a", "b"), 100, DT_NS)
    marks.acknowledge("a", 1000 * DT_NS)
    marks.acknowledge("b", 999 * DT_NS)
    assert not marks.have_taken(1000) and marks.have_taken(999)
    marks.acknowledge("b", 1000 * DT_NS)
    assert marks.have_taken(1000)
    assert marks.describe() == "a at step 1000, b at step 1000"
    assert CollectorWatermarks(("c",), 1, DT_NS).describe() == "c (nothing yet)"


def test_a_step_is_taken_when_every_stream_seen_has_reached_it():
    taken = TakenStamps()
    assert taken.taken() is None
    taken.note("joint_states", 5 * DT_NS)
    assert taken.taken() == 5 * DT_NS        # the only stream seen so far
    taken.note("desired", 4 * DT_NS)          # the trajectory node's sample of step 4 came late
    assert taken.taken() == 4 * DT_NS
    taken.note("desired", 6 * DT_NS)          # it runs a step ahead of the plant
    assert taken.taken() == 5 * DT_NS
    taken.note("joint_states", 3 * DT_NS)     # a republished older state moves nothing back
    assert taken.taken() == 5 * DT_NS
    taken.note("true_state", 2 * DT_NS)       # a stream that starts late counts from then on
    assert taken.taken() == 2 * DT_NS
