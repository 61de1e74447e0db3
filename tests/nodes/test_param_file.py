"""The ROS 2 parameter file loader and config/uarm.yaml (pure Python apart from importing
the node classes, which import rclpy but start nothing)."""

from __future__ import annotations

from pathlib import Path

import pytest

from uarm_ros.nodes.bringup import bringup_section, parameter_table
from uarm_ros.nodes.param_file import (
    DEFAULT_CONFIG,
    ROOT,
    ConfigError,
    load_parameter_file,
    node_overrides,
    resolve_path,
)
from uarm_ros.nodes.registry import NODES, RegistryError, node_class, register


def write(tmp_path, text):
    p = tmp_path / "params.yaml"
    p.write_text(text)
    return p


def test_uarm_yaml_gives_every_node_valid_parameters():
    sections = load_parameter_file(DEFAULT_CONFIG)
    names, classes = bringup_section(sections, str(DEFAULT_CONFIG))
    # every registered node but markers, which a user adds (README: its cost in one process)
    assert names == [n for n in NODES if n != "markers"] and classes == {}
    for name in names:
        values = node_overrides(sections, name, node_class(name).PARAMS, str(DEFAULT_CONFIG))
        assert values["rate_hz"] > 0


def test_uarm_yaml_rates_are_the_issues():
    """Issue 4: plant 1 kHz; encoder and controller >= 500 Hz; trajectory, sequencer slower."""
    s = load_parameter_file(DEFAULT_CONFIG)
    rate = {n: s[n]["rate_hz"] for n in ("plant", "encoder", "controller", "actuator",
                                         "trajectory", "sequencer")}
    assert rate["plant"] == 1000.0
    assert rate["encoder"] >= 500.0 and rate["controller"] >= 500.0
    assert rate["actuator"] == rate["controller"]       # each command written once
    assert rate["trajectory"] < rate["controller"] and rate["sequencer"] < rate["trajectory"]
    for r in rate.values():                               # every rate divides the plant's
        assert (1000.0 / r).is_integer()


def test_wildcard_values_reach_only_the_nodes_that_declare_them(tmp_path):
    p = write(tmp_path, "/**:\n  ros__parameters:\n    arm: config/arms/uarm2.yaml\n"
                        "    roles: 2AP\nencoder:\n  ros__parameters:\n    rate_hz: 500\n")
    sections = load_parameter_file(p)
    enc = node_overrides(sections, "encoder", node_class("encoder").PARAMS, str(p))
    act = node_overrides(sections, "actuator", node_class("actuator").PARAMS, str(p))
    assert enc == {"rate_hz": 500.0}                    # no arm parameter: not given one
    assert act == {"arm": "config/arms/uarm2.yaml", "roles": "2AP"}


def test_own_section_keys_are_checked_against_the_node(tmp_path):
    p = write(tmp_path, "/plant:\n  ros__parameters:\n    rate: 1000.0\n")
    with pytest.raises(ConfigError, match=r"params.yaml: plant: unknown parameter\(s\) \['rate'\]; "
                                          r"plant declares \[.*'rate_hz'"):
        node_overrides(load_parameter_file(p), "plant", node_class("plant").PARAMS, str(p))


def test_bad_values_are_refused_with_file_node_and_reason(tmp_path):
    p = write(tmp_path, "actuator:\n  ros__parameters:\n    watchdog_cycles: 1\n")
    with pytest.raises(ConfigError, match=r"params.yaml: actuator: watchdog_cycles: 1; "
                                          r"must be >= 2"):
        node_overrides(load_parameter_file(p), "actuator", node_class("actuator").PARAMS, str(p))


@pytest.mark.parametrize(("text", "reason"), [
    ("plant:\n  rate_hz: 1\n", r"section 'plant' must hold exactly one key 'ros__parameters'"),
    ("plant:\n  ros__parameters: [1]\n", r"plant.ros__parameters must be a mapping"),
    ("plant:\n  ros__parameters:\n    sub: {a: 1}\n", r"plant.sub: nested parameters"),
    ("/a/b:\n  ros__parameters: {}\n", r"section '/a/b'; use '/\*\*' or a node name"),
    ("- 1\n", r"expected sections"),
    ("a: [\n", r"not valid YAML"),
])
def test_malformed_files_are_refused(tmp_path, text, reason):
    with pytest.raises(ConfigError, match=reason):
        load_parameter_file(write(tmp_path, text))


def test_missing_file_and_relative_paths(tmp_path, monkeypatch):
    """A relative path is taken from the working directory when it is there, else from the
    project's root; an absolute one as given; a file in neither place is refused."""
    with pytest.raises(ConfigError, match=r"nope.yaml: cannot read the parameter file"):
        load_parameter_file("/nope.yaml")
    monkeypatch.chdir(ROOT)
    assert resolve_path("config/arms/uarm3.yaml") == Path("config/arms/uarm3.yaml")
    monkeypatch.chdir(tmp_path)                            # not here: the project's root
    assert resolve_path("config/arms/uarm3.yaml") == ROOT / "config/arms/uarm3.yaml"
    (tmp_path / "config/arms").mkdir(parents=True)
    (tmp_path / "config/arms/uarm3.yaml").write_text("links: []\n")
    assert resolve_path("config/arms/uarm3.yaml") == Path("config/arms/uarm3.yaml")  # cwd first
    absolute = ROOT / "config/arms/uarm2.yaml"
    assert resolve_path(absolute) == absolute
    with pytest.raises(ConfigError, match=r"nothere.yaml: no such file \(looked in "):
        resolve_path("config/arms/nothere.yaml")


def test_a_replacement_class_takes_only_the_keys_it_declares(tmp_path):
    p = write(tmp_path, "encoder:\n  ros__parameters:\n    rate_hz: 250.0\n    gains: x\n")
    sections = load_parameter_file(p)
    specs = node_class("encoder").PARAMS
    assert node_overrides(sections, "encoder", specs, str(p), strict=False) == {"rate_hz": 250.0}
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['gains'\]"):
        node_overrides(sections, "encoder", specs, str(p))


def test_bringup_section_names_nodes_and_replacement_classes(tmp_path):
    p = write(tmp_path, "bringup:\n  ros__parameters:\n    nodes: [plant, controller]\n"
                        "    node_classes: ['controller=tests.nodes.standin:StandInController']\n")
    names, classes = bringup_section(load_parameter_file(p), str(p))
    assert names == ["plant", "controller"]
    assert classes == {"controller": "tests.nodes.standin:StandInController"}
    bad = write(tmp_path, "bringup:\n  ros__parameters:\n    node_classes: [controller]\n")
    with pytest.raises(ConfigError, match=r"node_classes: 'controller'; expected 'name=module:Class'"):
        bringup_section(load_parameter_file(bad), str(bad))
    bad = write(tmp_path, "bringup:\n  ros__parameters:\n    node: [plant]\n")
    with pytest.raises(ConfigError, match=r"bringup: unknown key\(s\) \['node'\]"):
        bringup_section(load_parameter_file(bad), str(bad))


def test_registry_lists_the_nodes_by_name_and_loads_lazily():
    assert list(NODES) == ["plant", "encoder", "actuator", "trajectory", "controller",
                           "sequencer", "markers"]
    entry = register("standin_test", "tests.nodes.standin:StandInController")
    try:
        assert entry.load().NAME == "controller" and node_class("standin_test") is entry.load()
    finally:
        del NODES["standin_test"]
    with pytest.raises(RegistryError, match=r"no node 'nope'; registered: \['plant'"):
        node_class("nope")
    with pytest.raises(RegistryError, match=r"node name 'a-b'; must be a Python identifier"):
        register("a-b", "x:Y")
    missing = register("missing_test", "uarm_ros.nodes.nothing:Nope")
    try:
        with pytest.raises(RegistryError, match=r"missing_test: module uarm_ros.nodes.nothing "
                                                r"not found"):
            missing.load()
    finally:
        del NODES["missing_test"]


def test_parameter_table_documents_every_node():
    table = parameter_table()
    for name in ("plant", "encoder", "actuator", "trajectory"):
        for spec in node_class(name).PARAMS:
            assert f"| {name} | `{spec.name}` |" in table


HARDWARE_SIDE = ["plant", "encoder", "actuator", "trajectory"]


def test_the_documented_table_is_the_specs_table():
    import uarm_ros.nodes as pkg

    table = parameter_table(HARDWARE_SIDE)
    assert "\n".join("    " + line for line in table.splitlines()) in (pkg.__doc__ or "")


def test_uarm_yaml_values_are_the_hardware_side_nodes_defaults():
    """One place for a default: what config/uarm.yaml sets equals the spec's default, so the
    documented table and a node built without the file agree."""
    sections = load_parameter_file(DEFAULT_CONFIG)
    for name in HARDWARE_SIDE:
        values = node_overrides(sections, name, node_class(name).PARAMS, str(DEFAULT_CONFIG))
        defaults = {s.name: s.default for s in node_class(name).PARAMS}
        assert {k: defaults[k] for k in values} == values, name
