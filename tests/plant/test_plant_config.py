"""Plant parameters: the presets, their YAML files, and every refusal."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from uarm_ros.plant import FB22_RATED_TORQUE, PlantConfig, PlantConfigError


def test_fb22_rating_is_50_lb_in() -> None:
    """Section 4.8.1: rated static torque 50 lb-in; 1 lb-in = 0.112985 N m."""
    assert FB22_RATED_TORQUE == pytest.approx(5.65, abs=5e-3)
    assert PlantConfig.uarm().brake_torque == FB22_RATED_TORQUE


def test_uarm_preset_is_the_testbed() -> None:
    cfg = PlantConfig.uarm()
    assert (cfg.gear_ratio, cfg.counts_per_rev, cfg.dt) == (60.0, 4096, 1e-3)
    assert cfg.torque_limit == pytest.approx(15.0)
    assert (cfg.active_limit, cfg.passive_limit) == ("power_cut", "stop")


def test_ideal_preset_is_the_text_s_simulator() -> None:
    cfg = PlantConfig.ideal()
    assert math.isinf(cfg.torque_limit)
    assert cfg.motor_coulomb == cfg.motor_viscous == cfg.bearing_friction == 0.0
    assert (cfg.active_limit, cfg.passive_limit) == ("none", "none")
    assert cfg.brake_torque >= 1e4 and cfg.encoder_noise_counts == 0.0


@pytest.mark.parametrize("name", ["uarm", "ideal"])
def test_yaml_files_equal_the_presets(name: str) -> None:
    assert PlantConfig.from_yaml(f"config/plant/{name}.yaml") == PlantConfig.preset(name)


def test_round_trip_through_a_dict() -> None:
    cfg = PlantConfig.uarm().replace(encoder_seed=3, dt=5e-4)
    assert PlantConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize("changes, message", [
    ({"dt": 0.0}, "dt: 0.0; must be a finite number > 0"),
    ({"motor_stall_torque": -1.0}, r"motor_stall_torque: -1.0; must be a number > 0 \(or inf\)"),
    ({"motor_coulomb": -0.1}, "motor_coulomb: -0.1; must be a finite number >= 0"),
    ({"brake_torque": 0.0}, "brake_torque: 0.0; must be a finite number > 0"),
    ({"slip_threshold": math.nan}, "slip_threshold: nan; must be a finite number > 0"),
    ({"active_limit": "clamp"}, r"active_limit: 'clamp'; allowed: \['power_cut', 'stop', 'none'\]"),
    ({"passive_limit": "power_cut"}, r"passive_limit: 'power_cut'; allowed: \['stop', 'none'\]"),
    ({"stop_solref": (0.001, 1.0)}, "stop_solref: time constant 0.001 s is below 2 dt"),
    ({"friction_solref": (0.01,)}, "friction_solref: .* expected \\[time constant s, damping"),
    ({"stop_solimp": (0.9, 1.0, 0.001, 0.5, 2)}, "stop_solimp: .* 0 < dmin, dmax, midpoint < 1"),
    ({"noslip_iterations": 0}, "noslip_iterations: 0; must be an integer >= 1 .*no-slip"),
    ({"counts_per_rev": 4096.0}, "counts_per_rev: 4096.0; must be an integer >= 1"),
    ({"encoder_seed": 1.5}, "encoder_seed: 1.5; an integer or null"),
])
def test_invalid_parameters_are_refused(changes: dict, message: str) -> None:
    with pytest.raises(PlantConfigError, match=message):
        PlantConfig.uarm().replace(**changes)


def test_unknown_preset_and_keys_are_refused(tmp_path: Path) -> None:
    with pytest.raises(PlantConfigError, match=r"plant preset 'real'; allowed: \['ideal', 'uarm'\]"):
        PlantConfig.preset("real")
    with pytest.raises(PlantConfigError, match=r"<dict>: unknown key\(s\) \['brake'\]"):
        PlantConfig.from_dict({"brake": 5.0})
    with pytest.raises(PlantConfigError, match="brake_torque: 'strong' is not a number"):
        PlantConfig.from_dict({"brake_torque": "strong"})
    with pytest.raises(PlantConfigError, match="stop_solref: expected a list of numbers"):
        PlantConfig.from_dict({"stop_solref": 0.002})
    with pytest.raises(PlantConfigError, match="expected a mapping"):
        PlantConfig.from_dict([1, 2])
    bad = tmp_path / "bad.yaml"
    bad.write_text("dt: [")
    with pytest.raises(PlantConfigError, match="bad.yaml: not valid YAML"):
        PlantConfig.from_yaml(bad)
    with pytest.raises(PlantConfigError, match="missing.yaml: cannot read the plant file"):
        PlantConfig.from_yaml(tmp_path / "missing.yaml")
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("dt: -1\n")
    with pytest.raises(PlantConfigError, match="wrong.yaml: dt: -1.0; must be"):
        PlantConfig.from_yaml(wrong)
