"""What the bag player publishes (experiments.playback): recorded order, topic selection,
remaps, start offset, and the lockstep samples that stand in for simulator and scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.bag import BagError
from experiments.playback import (
    LOCKSTEP_ANSWERS,
    lockstep_samples,
    parse_remaps,
    plan_playback,
    read_bag,
)


@pytest.fixture(scope="module")
def messages(smoke_out: Path):
    return read_bag(smoke_out / "bags" / "smoke__lqr")


def test_read_bag_gives_every_message_in_recorded_order(messages, smoke_out):
    from rosbags.rosbag2 import Reader

    with Reader(smoke_out / "bags" / "smoke__lqr") as reader:
        expected = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    assert [(m.topic, m.log_ns, m.data) for m in messages] == expected
    assert [m.topic for m in messages[:4]] == ["/clock", "/setpoint", "/disturbance",
                                               "/joint_states"]
    with pytest.raises(BagError, match="not a bag directory"):
        read_bag(smoke_out / "nowhere")


def test_selection_remaps_and_start_offset(messages):
    plan = plan_playback(messages, topics=["joint_states", "/setpoint"],
                         remaps=parse_remaps(["joint_states:=replay/js", ""]))
    assert {p.message.topic for p in plan} == {"/joint_states", "/setpoint"}
    assert {p.out_topic for p in plan} == {"replay/js", "setpoint"}
    assert [p.message for p in plan] == [m for m in messages
                                         if m.topic in ("/joint_states", "/setpoint")]
    late = plan_playback(messages, start_offset=1.0)
    assert min(p.message.log_ns for p in late) == 1_000_000_000
    assert len(late) == sum(m.log_ns >= 1_000_000_000 for m in messages)
    assert all(p.message.topic != "/clock" for p in
               plan_playback(messages, skip=frozenset({"/clock"})))


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"topics": ["/nope"]}, "topics: /nope is not in the bag (it has: /clock, /setpoint"),
    ({"remaps": {"/nope": "x"}}, "remap: /nope is not in the bag"),
    ({"start_offset": 3.0}, "start_offset: 3 s is past the bag's end (it covers 2 s)"),
    ({"start_offset": -1.0}, "start_offset: must be >= 0 s"),
])
def test_refusals_name_the_parameter(messages, kwargs, needle):
    with pytest.raises(ValueError, match="^" + needle.replace("(", r"\(").replace(")", r"\)")):
        plan_playback(messages, **kwargs)
    with pytest.raises(ValueError, match=r"remap\[1\]: 'x' is not FROM:=TO"):
        parse_remaps(["a:=b", "x"])


def test_lockstep_samples_hold_setpoint_and_disturbance_at_each_state(messages, smoke_out):
    from experiments.bag import read_run_bag

    plan = plan_playback(messages, skip=LOCKSTEP_ANSWERS | {"/clock"})
    samples = lockstep_samples(plan)
    assert [s.stamp_ns for s in samples] == [m.log_ns for m in messages
                                             if m.topic == "/joint_states"]
    assert all(s.before == [] for s in samples) and samples[-1].after == []
    assert [s.state.message.topic for s in samples] == ["/joint_states"] * len(samples)
    # held as the analysis holds them: the latest value logged at or before t_k
    run = read_run_bag(smoke_out / "bags" / "smoke__lqr")
    assert [s.setpoint for s in samples] == [tuple(r) for r in run.setpoint.tolist()]
    assert [s.disturbance for s in samples] == [tuple(r) for r in run.disturbance.tolist()]
    offset = plan_playback(messages, start_offset=1.5, skip=LOCKSTEP_ANSWERS)
    first = lockstep_samples(offset, [m for m in messages if m.log_ns < 1_500_000_000])[0]
    assert first.stamp_ns == 1_500_000_000
    assert first.setpoint == samples[150].setpoint
    assert first.disturbance == samples[150].disturbance
    with pytest.raises(ValueError, match="lockstep mode needs /joint_states"):
        lockstep_samples(plan_playback(messages, topics=["setpoint"]))
