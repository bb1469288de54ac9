"""The scenario node's schedule (docs/graph.md): lookahead in lockstep, the stop before a
scheduled change, real time, the end."""

from __future__ import annotations

import pytest

from experiments.scenario_pacing import ScenarioPacer


def test_lockstep_publishes_lookahead_samples_ahead_of_the_clock():
    pacer = ScenarioPacer(n_steps=20, changes=(), lookahead=3)
    assert pacer.to_publish() == [0, 1, 2, 3]       # before the first clock: 0..lookahead
    assert pacer.to_publish() == []
    pacer.on_clock(0)
    assert pacer.to_publish() == []
    pacer.on_clock(2)
    assert pacer.to_publish() == [4, 5]
    pacer.on_clock(1)                               # an older clock changes nothing
    assert pacer.to_publish() == [] and pacer.clock_k == 2
    pacer.on_clock(19)
    assert pacer.to_publish() == list(range(6, 21))  # never beyond N
    assert not pacer.finished                       # the clock has not reached t_N
    pacer.on_clock(20)
    assert pacer.finished


def test_lockstep_stops_before_a_change_until_the_answer_and_the_reply():
    pacer = ScenarioPacer(n_steps=30, changes=(10,), lookahead=4)
    pacer.on_clock(8)
    assert pacer.to_publish() == list(range(0, 10))  # stops at k-1 = 9, not at 12
    assert pacer.change_due() is None
    assert pacer.waiting_for_answer() == 9
    pacer.on_answer(8)
    assert pacer.change_due() is None
    pacer.on_answer(9)
    assert pacer.waiting_for_answer() is None
    assert pacer.change_due() == 10
    pacer.requested(10)
    assert pacer.change_due() is None and pacer.in_flight == 10
    assert pacer.to_publish() == []                 # still waiting for the reply
    pacer.applied_change(10)
    assert pacer.applied == (10,)
    assert pacer.to_publish() == [10, 11, 12]
    pacer.on_clock(30)
    assert pacer.to_publish() == list(range(13, 31))
    assert pacer.finished


def test_a_change_at_the_first_sample_comes_before_anything_is_published():
    pacer = ScenarioPacer(n_steps=5, changes=(0,), lookahead=2)
    assert pacer.to_publish() == []
    assert pacer.change_due() == 0                  # no answer to wait for
    pacer.requested(0)
    pacer.applied_change(0)
    assert pacer.to_publish() == [0, 1, 2]


def test_two_changes_in_a_row():
    pacer = ScenarioPacer(n_steps=10, changes=(3, 4), lookahead=5)
    assert pacer.to_publish() == [0, 1, 2]
    pacer.on_answer(2)
    pacer.requested(pacer.change_due())
    pacer.applied_change(3)
    assert pacer.to_publish() == [3]
    assert pacer.change_due() is None               # 3 not answered yet
    pacer.on_answer(3)
    assert pacer.change_due() == 4


def test_real_time_publishes_at_the_clock_and_changes_do_not_stop_it():
    pacer = ScenarioPacer(n_steps=10, changes=(4,), lookahead=3, mode="realtime")
    assert pacer.to_publish() == []                 # nothing before the clock
    pacer.on_clock(2)
    assert pacer.change_due() is None
    assert pacer.to_publish() == [0, 1, 2]
    pacer.on_clock(5)
    assert pacer.change_due() == 4                  # its time has come
    pacer.requested(4)
    assert pacer.to_publish() == [3, 4, 5]          # publishing goes on meanwhile
    assert pacer.waiting_for_answer() is None
    assert pacer.resend_window() == range(0)
    pacer.on_clock(10)
    assert pacer.to_publish() == list(range(6, 11))
    assert not pacer.finished                       # the reply is still awaited
    pacer.applied_change(4)
    assert pacer.finished


def test_resend_window_is_what_a_new_subscriber_still_needs():
    pacer = ScenarioPacer(n_steps=50, changes=(), lookahead=4)
    assert pacer.resend_window() == range(0)
    pacer.to_publish()
    assert pacer.resend_window() == range(0, 5)
    pacer.on_clock(7)
    pacer.to_publish()
    assert pacer.resend_window() == range(7, 12)


def test_refusals_name_the_argument():
    with pytest.raises(ValueError, match="mode: must be one of lockstep, realtime"):
        ScenarioPacer(10, (), 3, mode="fast")
    with pytest.raises(ValueError, match="lookahead: must be an integer >= 0"):
        ScenarioPacer(10, (), -1)
    pacer = ScenarioPacer(10, (5,), 3)
    with pytest.raises(ValueError, match="k: the change of sample 4 is not the one due"):
        pacer.requested(4)
    with pytest.raises(ValueError, match="k: the change of sample 5 is not in flight"):
        pacer.applied_change(5)
