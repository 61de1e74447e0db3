"""``python -m uarm_ros.topic`` and ``python -m uarm_ros.param`` against a running graph
(plant, encoder, actuator, markers in real time, in this process)."""

from __future__ import annotations

import re

import pytest
import yaml

from tests.introspection.conftest import run_tool
from uarm_ros.nodes.bringup import Graph


@pytest.fixture(scope="module")
def graph(ctx):
    with Graph(["plant", "encoder", "actuator", "markers"], context=ctx) as g:
        assert g.spin_until(lambda: g["markers"].published > 0, timeout=30)
        yield g


def test_topic_list_and_info(graph):
    rc, out, err = run_tool(graph, "uarm_ros.topic", "list", "-t")
    assert rc == 0, err
    assert "/uarm/joint_states [sensor_msgs/msg/JointState]" in out.splitlines()
    assert "/uarm/markers [visualization_msgs/msg/MarkerArray]" in out.splitlines()
    rc, out, err = run_tool(graph, "uarm_ros.topic", "info", "/uarm/joint_states", "-v")
    assert rc == 0, err
    assert "Type: sensor_msgs/msg/JointState" in out and "Publisher count: 1" in out
    assert re.search(r"Publisher: /encoder  QoS: reliable, volatile", out), out
    assert "UARM graph: state topic of encoder" in out


def test_topic_echo_once_a_field_and_a_latched_topic(graph):
    rc, out, err = run_tool(graph, "uarm_ros.topic", "echo", "/uarm/joint_states", "--once",
                            "--field", "position")
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[-1] == "---" and len(lines) == 4
    assert all(abs(float(v.removeprefix("- "))) < 0.01 for v in lines[:3])   # at rest at 0
    rc, out, err = run_tool(graph, "uarm_ros.topic", "echo", "/uarm/markers", "--once")
    assert rc == 0, err
    doc = yaml.safe_load(out.split("\n---")[0])
    assert {m["ns"] for m in doc["markers"]} >= {"links", "joints", "ghost", "caption"}
    rc, out, err = run_tool(graph, "uarm_ros.topic", "echo", "/uarm/joint_states", "--once",
                            "--field", "nope")
    assert rc == 1 and "--field nope: no field 'nope'; the message has ['header', 'name'" in err


def test_topic_hz_measures_the_encoder(graph):
    rc, out, err = run_tool(graph, "uarm_ros.topic", "hz", "/uarm/joint_states", "--duration",
                            "3")
    assert rc == 0, err
    rates = [float(r) for r in re.findall(r"average rate: ([\d.]+)", out)]
    # the encoder's 1 kHz (config/uarm.yaml), less what a loaded 2-core machine loses
    assert rates and 400 < rates[-1] < 1050, out


def test_a_topic_without_publisher_says_so(graph):
    rc, _, err = run_tool(graph, "uarm_ros.topic", "echo", "/nope", "--wait", "0.5")
    assert rc == 1 and "/nope: no publisher within 0.5 s; topics now: [" in err


def test_param_list_get_set_dump(graph):
    encoder = graph["encoder"]
    rc, out, err = run_tool(graph, "uarm_ros.param", "list", "encoder")
    assert rc == 0, err
    assert {"rate_hz", "cutoff_hz", "counts_per_rev"} <= set(out.split())
    rc, out, err = run_tool(graph, "uarm_ros.param", "get", "encoder", "rate_hz")
    assert (rc, out.strip()) == (0, "1000.0"), err
    rc, out, err = run_tool(graph, "uarm_ros.param", "set", "encoder", "rate_hz", "400")
    assert rc == 0 and out.strip() == "set /encoder rate_hz = 400", err
    assert encoder.p.rate_hz == 400.0                     # an integer given for a double
    rc, out, err = run_tool(graph, "uarm_ros.param", "dump", "/encoder")
    assert rc == 0, err
    dumped = yaml.safe_load(out)["/encoder"]["ros__parameters"]
    assert dumped["rate_hz"] == 400.0 and dumped["counts_per_rev"] == 4096


def test_param_refusals_print_the_nodes_reason(graph):
    rc, _, err = run_tool(graph, "uarm_ros.param", "set", "encoder", "rate_hz", "-1")
    assert rc == 1 and "refused rate_hz = -1: rate_hz: -1.0 Hz; must be > 0" in err
    rc, _, err = run_tool(graph, "uarm_ros.param", "set", "markers", "obstacles", "nope.yaml")
    assert rc == 1 and "refused obstacles = nope.yaml: obstacles: nope.yaml: no such file" in err
    rc, _, err = run_tool(graph, "uarm_ros.param", "get", "encoder", "nope")
    assert rc == 1 and "/encoder has no parameter 'nope'; it has: " in err
    rc, _, err = run_tool(graph, "uarm_ros.param", "get", "nosuch", "x", "--timeout", "1")
    assert rc == 1 and "no node /nosuch with parameter services within 1 s" in err


@pytest.mark.parametrize("argv", [("uarm_ros.topic", "--help"), ("uarm_ros.topic", "echo", "-h"),
                                  ("uarm_ros.param", "--help"), ("uarm_ros.param", "set", "-h"),
                                  ("uarm_ros.bag", "play", "-h"), ("uarm_ros.bag", "animate", "-h")])
def test_every_help_gives_an_example(argv):
    rc, out, _ = run_tool(None, *argv)
    assert rc == 0 and "xample" in out and "python -m uarm_ros." in out
