"""Two processes under one node name (uarm_ros.nodes.instances): duplicates when both keep
sending heartbeats after the other appeared; a restart (the old one silent after the new
one's first heartbeat, one late delivery included) is none."""

from __future__ import annotations

import os
import re

import pytest

from uarm_ros.nodes.instances import Instances, instance_id


def beat(inst: Instances, name: str, who: str, times) -> None:
    for t in times:
        inst.heard(name, who, t)


def test_two_live_instances_are_duplicates_once_each_beat_twice_after_the_other():
    inst = Instances(window=3.0)
    beat(inst, "controller", "a:1:1", [0.0, 1.0, 2.0, 3.0])
    inst.heard("controller", "b:2:1", 3.5)
    assert inst.duplicates("controller", 3.5) == []          # b is new: one beat each
    beat(inst, "controller", "a:1:1", [4.0])
    beat(inst, "controller", "b:2:1", [4.5])
    assert inst.duplicates("controller", 4.5) == []          # a: 1 after b's first
    beat(inst, "controller", "a:1:1", [5.0])
    assert inst.duplicates("controller", 5.0) == ["a:1:1", "b:2:1"]
    assert inst.duplicates("encoder", 5.0) == []
    # one of them stops: once its last beat is older than the window, one instance again
    beat(inst, "controller", "b:2:1", [5.5, 6.5, 7.5])
    assert inst.duplicates("controller", 7.9) == ["a:1:1", "b:2:1"]     # a: 2.9 s ago
    beat(inst, "controller", "b:2:1", [8.5])
    assert inst.duplicates("controller", 8.5) == []


def test_a_restart_is_no_duplicate_even_with_the_old_ones_last_beat_delivered_late():
    inst = Instances(window=3.0)
    beat(inst, "controller", "a:1:1", [0.0, 1.0, 2.0])
    inst.heard("controller", "b:2:1", 2.4)                   # the new one's first ...
    inst.heard("controller", "a:1:1", 2.5)                   # ... then the old one's last
    beat(inst, "controller", "b:2:1", [3.4, 4.4, 5.4])
    assert all(inst.duplicates("controller", t) == [] for t in (2.5, 3.4, 4.4, 5.4))


def test_an_empty_instance_is_not_counted_and_the_window_must_be_positive():
    inst = Instances(window=3.0)
    beat(inst, "plant", "", [0.0, 1.0, 2.0])
    beat(inst, "plant", "x:1:1", [0.5, 1.5, 2.5])
    assert inst.duplicates("plant", 2.5) == []
    with pytest.raises(ValueError, match=r"window: 0 s; must be > 0"):
        Instances(window=0)


def test_instance_ids_name_the_host_and_process_and_differ_per_node():
    a, b = instance_id(), instance_id()
    assert a != b and re.fullmatch(rf"[^:]+:{os.getpid()}:\d+", a)
