"""The code generator's command line (python -m uarm_ros.new): what it writes, and what it
refuses (the install, the generated test and the graph selecting it by name are
tests/integration/test_new_control_object.py)."""

from __future__ import annotations

import tomllib

import pytest

from uarm_ros.new import GeneratorError, generate, main


def test_a_control_law_package_holds_the_entry_point_lines_and_its_parameters(tmp_path):
    files = generate("control-law", "pd_sat", tmp_path)
    root = tmp_path / "pd_sat"
    assert sorted(str(f.relative_to(root)) for f in files) == [
        "README.md", "pd_sat/__init__.py", "pd_sat/object.py", "pyproject.toml",
        "tests/test_pd_sat.py"]
    project = tomllib.loads((root / "pyproject.toml").read_text())
    assert project["project"]["entry-points"] == {
        "uarm_ros.control_laws": {"pd_sat": "pd_sat.object:PdSat"}}
    source = (root / "pd_sat" / "object.py").read_text()
    assert 'Param("kp", 100.0, "1/s^2", lo=0.0, hi=1e4' in source
    assert "def update(self, t: float, q_c: Array, qd_c: Array, ref: Reference) -> Array:" in source
    compile(source, "object.py", "exec")
    compile((root / "tests" / "test_pd_sat.py").read_text(), "test.py", "exec")


@pytest.mark.parametrize("kind, group", [("chain-element", "uarm_ros.chain"),
                                         ("trajectory", "uarm_ros.trajectories")])
def test_the_other_kinds_name_their_groups(tmp_path, kind, group):
    generate(kind, "thing", tmp_path)
    project = tomllib.loads((tmp_path / "thing" / "pyproject.toml").read_text())
    assert project["project"]["entry-points"] == {group: {"thing": "thing.object:Thing"}}
    compile((tmp_path / "thing" / "thing" / "object.py").read_text(), "object.py", "exec")


@pytest.mark.parametrize("kind, name, why", [
    ("control-law", "PD", r"name 'PD': use lowercase letters, digits and _"),
    ("control-law", "class", r"name 'class': use lowercase"),
    ("control-law", "pid", r"name 'pid' is a built-in control-law \(vsc, pid\)"),
    ("chain-element", "torque_limiter", r"is a built-in chain-element"),
    ("filter", "x", r"kind 'filter'; allowed: control-law, chain-element, trajectory"),
])
def test_bad_names_and_kinds_are_refused(tmp_path, kind, name, why):
    with pytest.raises(GeneratorError, match=why):
        generate(kind, name, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_folder_is_not_overwritten(tmp_path, capsys):
    (tmp_path / "mine").mkdir()
    assert main(["control-law", "mine", "--dir", str(tmp_path)]) == 2
    assert f"error: {tmp_path / 'mine'} exists; the generator writes a new folder only" in \
        capsys.readouterr().err
    assert main(["trajectory", "blend", "--dir", str(tmp_path)]) == 0
    assert "pip install -e" in capsys.readouterr().out
