"""The nodes' and bringup's command lines (issue 15 item 1): every ``--help`` shows how to
set a parameter the ROS way, ROS arguments written before ``--ros-args`` fail saying how to
write them, and ``--ros-args --params-file`` / ``-p`` reach the nodes over ``--config``."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.msgs.ros_env import ros_env
from uarm_ros.nodes import bringup
from uarm_ros.nodes.param_file import ROOT, ConfigError
from uarm_ros.nodes.registry import node_class
from uarm_ros.nodes.run import build_node, parse_node_args, ros_arg_parameters, run_node

NODE_NAMES = ("plant", "encoder", "actuator", "trajectory", "controller", "sequencer")


def help_text(main, capsys) -> str:
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", NODE_NAMES)
def test_every_node_help_shows_the_ros_way_with_an_example(name, capsys):
    text = help_text(lambda argv: run_node(name, argv), capsys)
    assert "--ros-args" in text and "-p [NODE:]NAME:=VALUE" in text
    assert "--params-file FILE" in text
    example = f"python -m uarm_ros.{name} --ros-args -p rate_hz:=250 --params-file my_params.yaml"
    assert example in text
    assert "python -m uarm_ros.bringup --list-parameters" in text
    assert "rate_hz" in {s.name for s in node_class(name).PARAMS}   # the example's parameter


def test_bringup_help_shows_the_ros_way_with_a_node_prefix(capsys):
    text = help_text(bringup.main, capsys)
    assert ("python -m uarm_ros.bringup --lockstep --ros-args -p controller:rate_hz:=250 "
            "--params-file my_params.yaml") in text
    assert "--params-file FILE" in text and "bringup --list-parameters" in text


def test_the_help_example_gives_the_values_it_says(tmp_path):
    """The example of the help, with a file: the file's value, then -p's (later wins)."""
    f = tmp_path / "my_params.yaml"
    f.write_text("controller:\n  ros__parameters:\n    rate_hz: 100.0\n    settle_s: 0.5\n")
    specs = {"controller": node_class("controller").PARAMS}
    got = ros_arg_parameters(["--ros-args", "-p", "rate_hz:=250", "--params-file", str(f)], specs)
    assert got == {"controller": {"rate_hz": 100.0, "settle_s": 0.5}}     # the file came last
    got = ros_arg_parameters(["--ros-args", "--params-file", str(f), "-p", "rate_hz:=250"], specs)
    assert got == {"controller": {"rate_hz": 250.0, "settle_s": 0.5}}


@pytest.mark.parametrize("argv", [["-p", "rate_hz:=300"], ["--params-file", "my.yaml"],
                                  ["--lockstep", "rate_hz:=300"]])
def test_ros_arguments_before_ros_args_say_how_to_write_them(argv, capsys):
    with pytest.raises(SystemExit) as done:
        run_node("controller", argv)
    assert done.value.code == 2
    err = capsys.readouterr().err
    ros = [a for a in argv if a != "--lockstep"]
    assert (f"unrecognized arguments: {' '.join(ros)}; ROS 2 arguments go after --ros-args: "
            f"python -m uarm_ros.controller [options] --ros-args {' '.join(ros)}") in err


def test_the_entry_point_fails_the_same_way():
    """``python -m uarm_ros.controller -p rate_hz:=300`` as a user types it."""
    done = subprocess.run([sys.executable, "-m", "uarm_ros.controller", "-p", "rate_hz:=300"],
                          cwd=ROOT, env=ros_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "ROS 2 arguments go after --ros-args: python -m uarm_ros.controller [options] " \
           "--ros-args -p rate_hz:=300" in done.stderr


def test_other_unknown_arguments_are_refused_without_a_ros_hint(capsys):
    with pytest.raises(SystemExit):
        parse_node_args(bringup._parser(), ["--nodez", "plant"])
    err = capsys.readouterr().err
    assert "unrecognized arguments: --nodez plant" in err and "--ros-args" not in err


def test_parse_node_args_splits_at_ros_args():
    args, ros = parse_node_args(bringup._parser(), ["--lockstep", "--ros-args", "-p", "a:=1"])
    assert args.lockstep and ros == ["--ros-args", "-p", "a:=1"]


def test_params_file_and_p_override_config_in_the_node(ctx, tmp_path):
    """The values reach the node over config/uarm.yaml's (which sets encoder rate_hz 500,
    cutoff_hz 20): before, rclpy let the config's explicit overrides win over the file."""
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    rate_hz: 250.0\n"
                 "encoder:\n  ros__parameters:\n    cutoff_hz: 7.0\n")
    cli = ros_arg_parameters(["--ros-args", "--params-file", str(f), "-p", "encoder:cutoff_hz:=9"],
                             {"encoder": node_class("encoder").PARAMS})["encoder"]
    node = build_node("encoder", context=ctx, overrides=cli)
    try:
        assert node.p.rate_hz == 250.0 and node.p.cutoff_hz == 9.0
    finally:
        node.destroy_node()


def test_p_without_a_prefix_reaches_every_node_that_declares_it():
    specs = {n: node_class(n).PARAMS for n in ("encoder", "actuator")}
    got = ros_arg_parameters(["-p", "watchdog_cycles:=20", "-p", "encoder:rate_hz:=250"],
                             specs)
    assert got == {"encoder": {"rate_hz": 250.0}, "actuator": {"watchdog_cycles": 20}}


@pytest.mark.parametrize("rule, message", [
    ("rate_h:=250", r"-p rate_h:=250: no node here declares 'rate_h'; encoder declares \["),
    ("contrler:rate_hz:=1", r"no node 'contrler' here; here: encoder"),
    ("cutoff_hz:=-3", r"-p cutoff_hz:=-3: encoder: cutoff_hz: -3.0 Hz; must be > 0"),
    ("cutoff_hz", r"expected name:=value or node:name:=value"),
    ("cutoff_hz:=[1", r"not a YAML value"),
])
def test_bad_p_rules_are_refused_naming_the_argument(rule, message):
    with pytest.raises(ConfigError, match=message):
        ros_arg_parameters(["--ros-args", "-p", rule], {"encoder": node_class("encoder").PARAMS})


def test_a_bad_params_file_is_refused_naming_the_file(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("encoder:\n  ros__parameters:\n    cutof_hz: 7.0\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: encoder: unknown parameter\(s\) \['cutof_hz'\]"):
        ros_arg_parameters(["--params-file", str(f)], {"encoder": node_class("encoder").PARAMS})


def test_bringup_hands_the_ros_args_to_its_graph(monkeypatch):
    seen = {}

    def graph(names, **kw):
        seen.update(names=names, overrides=kw["overrides"])
        raise ConfigError("stop here")

    monkeypatch.setattr(bringup, "Graph", graph)
    assert bringup.main(["--nodes", "encoder,actuator", "--ros-args", "-p",
                         "encoder:rate_hz:=250", "-p", "watchdog_cycles:=20"]) == 2
    assert seen == {"names": ["encoder", "actuator"],
                    "overrides": {"encoder": {"rate_hz": 250.0},
                                  "actuator": {"watchdog_cycles": 20}}}


def test_bringup_processes_pass_the_ros_args_to_every_child(monkeypatch):
    commands = []

    class Child:
        pid, returncode = 12345, 0

        def __init__(self, cmd, **kw):
            commands.append(cmd)

        def poll(self):
            return 0

        def wait(self, timeout=None):
            return 0

    monkeypatch.setattr(bringup.subprocess, "Popen", Child)
    ros = ["--ros-args", "-p", "encoder:rate_hz:=250"]
    assert bringup.main(["--processes", "--nodes", "plant,encoder", *ros]) == 1  # "exited"
    assert [c[c.index("--only") + 1] for c in commands] == ["plant", "encoder"]
    assert all(c[-len(ros):] == ros for c in commands)


def test_a_bringup_child_takes_its_own_values_and_accepts_the_others(monkeypatch):
    """``--processes`` starts ``bringup --only NAME --nodes ...`` with the same --ros-args:
    a rule for another node of the graph is not an error in a child."""
    seen = {}

    def graph(names, **kw):
        seen.update(names=names, overrides=kw["overrides"])
        raise ConfigError("stop here")

    monkeypatch.setattr(bringup, "Graph", graph)
    assert bringup.main(["--nodes", "encoder,actuator", "--only", "actuator", "--ros-args",
                         "-p", "encoder:rate_hz:=250", "-p", "actuator:rate_hz:=250"]) == 2
    assert seen["names"] == ["actuator"]
    assert seen["overrides"]["actuator"] == {"rate_hz": 250.0}


def test_bringup_refuses_a_bad_ros_arg_before_starting_anything(capsys):
    assert bringup.main(["--nodes", "encoder", "--ros-args", "-p", "plant:rate_hz:=1"]) == 2
    assert "no node 'plant' here; here: encoder" in capsys.readouterr().err


def test_bringup_refuses_a_duration_that_is_not_positive(capsys):
    assert bringup.main(["--duration", "-1e-3"]) == 2
    assert "bringup: --duration -0.001: must be > 0 s" in capsys.readouterr().err


def test_a_child_that_does_not_stop_prints_its_stacks_before_it_is_killed(monkeypatch, capfd):
    """bringup --processes: a child still running CHILD_STOP_TIMEOUT_S after SIGTERM (CI once
    saw the encoder hang so, somewhere in its teardown) is sent SIGUSR1 first, which every
    child registers with faulthandler: its threads' stacks say where it hung; then SIGKILL."""
    import subprocess
    import sys

    from uarm_ros.nodes import bringup

    monkeypatch.setattr(bringup, "CHILD_STOP_TIMEOUT_S", 0.5)
    hang = ("import faulthandler, signal, time\n"
            "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
            "print('ready', flush=True)\n"
            "def stuck_in_teardown():\n"
            "    time.sleep(60)\n"
            "stuck_in_teardown()\n")
    child = subprocess.Popen([sys.executable, "-c", hang], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, start_new_session=True)
    assert child.stdout is not None and child.stdout.readline() == b"ready\n"
    codes = bringup._stop_children({"encoder": child})
    assert codes == {"encoder": -9}
    err = child.stderr.read().decode() if child.stderr else ""
    assert "stuck_in_teardown" in err and "most recent call first" in err, err
    said = capfd.readouterr().err
    assert "bringup: encoder (pid" in said and "did not stop within 0.5 s of SIGTERM" in said
