"""Arm YAML files: the shipped ones load, bad ones fail naming file, field and what is allowed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uarm_ros.model import Arm, ArmConfigError

ARMS = sorted(Path("config/arms").glob("*.yaml"))

TABLE_4_17 = [(0.994, 0.0270, 0.262, 0.108), (0.564, 0.0167, 0.208, 0.150),
              (0.368, 0.0155, 0.256, 0.161)]
TABLE_4_18 = [(0.994, 0.0270, 0.262, 0.108), (0.932, 0.0322, 0.464, 0.237)]
FIELDS = ("mass", "inertia", "length", "com")
# Each shipped file and the values the text prints for it: link -> field -> value (m_i, I_i,
# l_i, l_ci). Example 3.3 gives m2, I2, l1 only (and the optimum lc2); the rest are placeholders.
TEXT = {
    "table3_1.yaml": [dict(zip(FIELDS, (1.0, 0.1, 0.3, 0.15), strict=True))] * 3,   # Table 3.1
    "uarm3.yaml": [dict(zip(FIELDS, row, strict=True)) for row in TABLE_4_17],
    "uarm2.yaml": [dict(zip(FIELDS, row, strict=True)) for row in TABLE_4_18],   # = 4.3, 5.1
    "example3_3.yaml": [{"length": 1.0}, {"mass": 1.0, "inertia": 0.1, "com": 0.316}],
}


@pytest.mark.parametrize("name", sorted(TEXT))
def test_every_shipped_arm_file_holds_the_texts_parameters(name):
    """Table 3.1, Table 4.17 (printed also as "Table 4.5" and "Table 4.8"), Table 4.18 (=
    Tables 4.3 and 5.1) and Example 3.3, to the printed digits (exactly)."""
    arm = Arm.from_yaml(Path("config/arms") / name)
    assert arm.n == len(TEXT[name])
    for link, values in zip(arm.links, TEXT[name], strict=True):
        assert {f: getattr(link, f) for f in values} == values


DERIVED = {"uarm2_locked.yaml": ("uarm3.yaml", 2, 0.0)}
"""Files derived from a text file by :meth:`Arm.locked` (file, 0-based joint, angle)."""


def test_no_arm_file_is_shipped_without_its_source_in_the_text():
    assert sorted(p.name for p in ARMS) == sorted([*TEXT, *DERIVED])


@pytest.mark.parametrize("name", sorted(DERIVED))
def test_every_derived_arm_file_is_its_source_with_the_joint_locked(name):
    source, joint, angle = DERIVED[name]
    want = Arm.from_yaml(Path("config/arms") / source).locked(joint, angle)
    got = Arm.from_yaml(Path("config/arms") / name)
    assert got.n == want.n
    for a, b in zip(got.links, want.links, strict=True):
        for f in FIELDS:
            assert getattr(a, f) == pytest.approx(getattr(b, f), abs=1e-12)


def test_table_4_18_is_table_4_17_with_joint_3_locked_except_its_inertia():
    """Table 4.18 merges links 2 and 3 of Table 4.17 (joint 3 locked at 0): m, l and l_c match
    (0.932 kg, 0.464 m; 0.2365 m printed as 0.237), but I_2 = 0.0322 is I_2 + I_3 of Table 4.17
    without the parallel-axis terms; about the merged centre of mass it is 0.0429 kg m^2, so
    M_22 of uarm2.yaml is 11 % below that of uarm3.yaml with joint 3 locked. uarm2.yaml keeps
    the printed value: Examples 4.1, 4.5 and 5.1-5.3 were computed with it."""
    (m2, I2, l2, c2), (m3, I3, l3, c3) = TABLE_4_17[1], TABLE_4_17[2]
    m, l = m2 + m3, l2 + l3
    lc = (m2 * c2 + m3 * (l2 + c3)) / m
    assert (m, l) == pytest.approx((0.932, 0.464), abs=1e-12)
    assert lc == pytest.approx(0.237, abs=1e-3)             # 0.23647
    consistent = I2 + m2 * (lc - c2) ** 2 + I3 + m3 * (l2 + c3 - lc) ** 2
    assert I2 + I3 == pytest.approx(TABLE_4_18[1][1], abs=1e-12)
    assert consistent == pytest.approx(0.0429, abs=5e-5)
    two = Arm.from_yaml("config/arms/uarm2.yaml").inertia([0.0, 0.3])
    three = Arm.from_yaml("config/arms/uarm3.yaml").inertia([0.0, 0.3, 0.0])[:2, :2]
    assert three[1, 1] == pytest.approx(m * lc**2 + consistent, abs=1e-12)   # M_22 = m lc^2 + I
    assert two[1, 1] == pytest.approx(0.932 * 0.237**2 + 0.0322, abs=1e-12)
    assert 1 - two[1, 1] / three[1, 1] == pytest.approx(0.11, abs=0.005)


def test_uarm_file_has_the_limits_of_4_8_1():
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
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
