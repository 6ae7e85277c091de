"""Bag completeness, stamp by stamp: what the campaign and the recorder check before a bag
is scored."""
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from adverse_msgs.msg import VehicleControl
from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.recording.completeness import (IncompleteBag, StampLedger, bag_ledger,
                                                check_complete, header_stamp_ns)
from adverse_ros.errors import BagError
from fake_episodes import write_episode


def control(sec, nanosec, steer=0.0) -> bytes:
    msg = VehicleControl(steer=steer)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return serialize_message(msg)


def test_the_stamp_is_read_from_the_cdr_bytes_of_any_stamped_message():
    assert header_stamp_ns(control(12, 300)) == 12_000_000_300
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 7, 5
    assert header_stamp_ns(serialize_message(clock)) == 7_000_000_005
    with pytest.raises(BagError, match="leading stamp"):
        header_stamp_ns(b"\x00\x07\x00\x00")


def test_a_stale_extra_control_does_not_hide_a_lost_one(tmp_path):
    bag = write_episode(tmp_path / "b.mcap", np.zeros(6),
                        drop=frozenset({(ct.APPLIED_CONTROL, 3)}))
    ledger = bag_ledger(read_episode(bag))
    ledger.add(ct.APPLIED_CONTROL, control(100, 0))          # frame 0's stamp, a second time
    counts = read_episode(bag).counts
    assert counts[ct.APPLIED_CONTROL] + 1 == 5                 # as many as stepped frames...
    with pytest.raises(IncompleteBag, match=r"/ego/applied_control 4 of 5"):
        check_complete(ledger, 6, "bag b.mcap")                # ...but frame 3 has none


def test_the_terminal_frame_needs_no_applied_control_and_the_frames_must_match(tmp_path):
    ledger = bag_ledger(read_episode(write_episode(tmp_path / "b.mcap", np.zeros(6))))
    assert ledger.shortfall(6) == {}
    assert ledger.shortfall(7) == {"frames": "6 stamps of 7"}   # a frame lost on every topic
    empty = StampLedger()
    assert set(empty.shortfall(3)) == {"frames", *ct.PER_FRAME_TOPICS, ct.SUMMARY}


def test_a_bag_short_of_a_frames_tf_is_incomplete(tmp_path):
    """/tf is per frame too: a late one must not close the bag early (it then landed in the
    next episode's bag: 93 transforms for 92 frames there, 19 of 20 here, beside a CPU hog)."""
    bag = write_episode(tmp_path / "b.mcap", np.zeros(6), drop=frozenset({(ct.TF, 2)}))
    with pytest.raises(IncompleteBag, match=r"/tf 5 of 6"):
        check_complete(bag_ledger(read_episode(bag)), 6, "bag b.mcap")
