"""Arm YAML files: the shipped ones load, bad ones fail naming file, field and what is allowed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uarm_ros.model import Arm, ArmConfigError

ARMS = sorted(Path("config/arms").glob("*.yaml"))


def test_every_shipped_arm_file_loads():
    assert len(ARMS) >= 4
    for path in ARMS:
        arm = Arm.from_yaml(path)
        assert arm.n >= 2


def test_uarm_file_holds_table_4_17_and_the_limits_of_4_8_1():
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    table = [(0.994, 0.0270, 0.262, 0.108), (0.564, 0.0167, 0.208, 0.150),
             (0.368, 0.0155, 0.256, 0.161)]
    assert [(k.mass, k.inertia, k.length, k.com) for k in arm.links] == table
    np.testing.assert_allclose(arm.joint_limits(), np.deg2rad([[-120, 120]] * 3))


def test_to_dict_round_trips(tmp_path):
    import yaml

    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    path = tmp_path / "again.yaml"
    path.write_text(yaml.safe_dump(arm.to_dict()))
    again = Arm.from_yaml(path)
    assert again.links == arm.links
    np.testing.assert_allclose(again.joint_limits(), arm.joint_limits())


GOOD = "links:\n  - {mass: 1, inertia: 0.1, length: 0.3, com: 0.15}\n" \
       "  - {mass: 1, inertia: 0.1, length: 0.3, com: 0.15}\n"


@pytest.mark.parametrize("text, match", [
    (GOOD.replace("mass: 1,", "mass: -1,", 1), r"links\[0\]\.mass: -1.0 kg; a link's mass must be > 0"),
    (GOOD.replace("com: 0.15", "com: 0.5", 1), r"links\[0\]\.com: 0.5 m is outside the link"),
    (GOOD + "limits_deg: [[-120, 120]]\n", r"limits_deg: expected a list of 2"),
    (GOOD + "limits_deg: [[120, -120], null]\n", r"limits_deg\[0\]: lower 120.0 must be < upper"),
    (GOOD + "friction: {viscous: [0.1, 0.2, 0.3]}\n", r"friction\.viscous: expected one number or a list"),
    (GOOD + "friction: {coulomb: -1}\n", r"friction\.coulomb\[joint 1\]: -1.0; must be >= 0"),
    (GOOD + "colour: red\n", r"unknown key\(s\) \['colour'\]; allowed"),
    (GOOD.replace("com: 0.15}", "com: 0.15, length2: 1}", 1), r"links\[0\]: unknown key\(s\) \['length2'\]"),
    (GOOD.replace(", com: 0.15", "", 1), r"links\[0\]: missing \['com'\]"),
    ("links:\n  - {mass: 1, inertia: 0.1, length: 0.3, com: 0.15}\n", r"at least 2 links"),
    (GOOD + "gravity: strong\n", r"gravity: 'strong' is not a number"),
    ("[1, 2]\n", r"must hold a mapping"),
    ("links: [\n", r"not valid YAML"),
])
def test_bad_arm_files_fail_naming_the_file_and_the_field(tmp_path, text, match):
    path = tmp_path / "bad_arm.yaml"
    path.write_text(text)
    with pytest.raises(ArmConfigError, match=match) as info:
        Arm.from_yaml(path)
    assert str(path) in str(info.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ArmConfigError, match="nope.yaml: cannot read"):
        Arm.from_yaml(tmp_path / "nope.yaml")


def test_a_file_that_is_not_utf8_or_not_yaml_fails_in_one_line(tmp_path):
    """Issue 13: a non-UTF-8 arm file gave a 37-line UnicodeDecodeError traceback."""
    path = tmp_path / "latin1.yaml"
    path.write_bytes(GOOD.encode() + b"name: \xe9paule\n")       # latin-1 e-acute
    with pytest.raises(ArmConfigError) as info:
        Arm.from_yaml(path)
    offset = len(GOOD) + len("name: ")
    assert str(info.value) == (f"{path}: the arm file is not UTF-8 text (byte 0xe9 at offset "
                               f"{offset}); save it as UTF-8")
    path.write_text("links: [\n  {mass: 1\n")
    with pytest.raises(ArmConfigError) as info:
        Arm.from_yaml(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: not valid YAML at line 3, column 1: ")
