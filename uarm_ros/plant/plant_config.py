"""Parameters of the simulated plant (section 4.8.1), and their YAML files (config/plant/*.yaml).

Two presets:

- :meth:`PlantConfig.uarm` (``config/plant/uarm.yaml``): the testbed as built. FB-22 brakes
  (rated static torque 50 lb-in = 5.65 N m), a DC motor through a 60:1 gear with an assumed
  stall torque, dry and viscous friction at the actuated joint, joint 1's power cut outside
  its limits, mechanical limiters on the passive joints, 4096-count encoders.
- :meth:`PlantConfig.ideal` (``config/plant/ideal.yaml``): the dissertation's own simulator
  (Appendix B): no friction, no torque limit, no joint limits, brakes so strong that an engaged
  joint stays where it is (the text's "q_l frozen"), no encoder noise. Use it to reproduce
  the tables of chapter 4.

ASSUMPTION (the dissertation does not give the motor): a 24 V brushed DC servo motor of the
size used on early-1990s laboratory arms, stall torque 0.25 N m at the shaft, through the 60:1
gear of section 4.8.1: 0.25 x 60 = 15 N m at joint 1 (gear efficiency not modelled). The
friction values are assumptions of the same kind (section 5.4 only says the actuator has dry
friction noticeable at 10 deg/s): 0.05 N m Coulomb and 0.05 N m s/rad viscous at the joint,
0.001 N m of bearing drag on a passive joint whose brake is released.

Units: SI and radians throughout; torques at the joint (after the gear) unless the name says
``motor_``-side (``motor_stall_torque``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uarm_ros.yaml_files import read_yaml

FB22_RATED_TORQUE = 50 * 0.1129848290276167
"""Inertia Dynamics FB-22: rated static torque 50 lb-in = 5.649 N m (section 4.8.1)."""

ACTIVE_LIMIT_MODES = ("power_cut", "stop", "none")
PASSIVE_LIMIT_MODES = ("stop", "none")


class PlantConfigError(ValueError):
    """A plant parameter is invalid: the message names it and says what is allowed."""


@dataclass(frozen=True)
class PlantConfig:
    """Everything the simulated plant needs besides the arm (defaults: the UARM, section 4.8.1).

    Integration
      ``dt``: the fixed RK4 step (s).
    Actuator (every active joint)
      ``gear_ratio``: motor-to-joint reduction (60 on the UARM).
      ``motor_stall_torque``: the most the motor can give, N m at its shaft (ASSUMED 0.25);
      the joint sees at most ``torque_limit = gear_ratio * motor_stall_torque``. ``inf``: none.
      ``motor_coulomb`` (N m) and ``motor_viscous`` (N m s/rad): friction at the joint.
      ASSUMED (no data in the text): 0.05 N m and 0.05 N m s/rad. Against the plain VSC the dry
      friction leaves a dead band, |e| <= F eps / (|Mbar| P Gamma): 0.115 deg for a P motion
      of joint 2 with Table 4.11's gains, so the passive joint stalls 1.3 counts short (issue
      9); the gains file's breakaway integral (uarm_ros/control/breakaway.py) copes with
      this value and with more (twice it, and the 0.2 N m first assumed).
      ``motor_armature``: rotor inertia reflected to the joint (kg m^2; J_rotor * gear^2),
      0 by default (unknown; set it to study unmodelled rotor inertia).
    Brakes (every passive joint)
      ``brake_torque``: the friction torque of an engaged brake (N m; FB-22: 5.65).
      ``bearing_friction``: Coulomb friction of the joint with its brake released (N m).
      ASSUMED 0.001 N m. It takes momentum out of the passive joint's row of (3.7), so the
      active joint ends a P motion still turning and drifts (3-10 deg/s here; ten times that
      with the 0.01 N m first assumed): the guard (uarm_ros/control/guard.py) predicts it
      with the friction it is given.
      ``slip_threshold``: an engaged joint that moves farther than this (rad) from where it
      was when the brake engaged is reported as slipping. 0.003 rad (0.17 deg) is about two
      encoder counts: less than that the encoder cannot tell from quantisation, and a brake
      engaged on a joint still turning at ~1 rad/s lets it travel ~1.5e-3 rad while it stops.
    Joint limits (values from ``arm.limits``)
      ``active_limit``: "power_cut" (the motor gives no torque outside the limits, the joint
      coasts: the UARM's joint 1), "stop" (a mechanical limiter), or "none".
      ``passive_limit``: "stop" (the UARM's limiters on joints 2, 3) or "none".
      ``stop_solref`` (time constant s, damping ratio) and ``stop_solimp`` (MuJoCo's
      dmin, dmax, width, midpoint, power) make the limiters stiff; the time constant must be
      >= 2 dt (MuJoCo's stability bound, which it would otherwise impose silently).
    Constraint solver (what makes a brake hold)
      MuJoCo's Coulomb friction is a soft constraint: alone it lets a "held" joint creep
      (2e-3 rad in 3 s with joint 1 driven at 1 N m; tests/plant). ``friction_solref``/``friction_solimp``
      make it nearly hard in the main solver (time constant 2 dt, impedance 0.9999) and the
      no-slip pass (``noslip_iterations``, ``noslip_tolerance``) then solves the friction rows
      without softness. 100 iterations with a tolerance of 1e-30 (MuJoCo's scaled cost
      improvement: "iterate to round-off") hold the UARM's joints 2 and 3 to < 1e-13 rad over
      3 s under gravity; fewer iterations leave a drift (Gauss-Seidel converges slowly on
      the strongly coupled rows of two locked neighbours: 50 gave 2e-10 rad).
      ``solver_iterations``, ``solver_tolerance``: MuJoCo's main (Newton) solver.
    Encoders (the hardware; decoding lives in :mod:`uarm_ros.sensing`)
      ``counts_per_rev``: 4096 (1024 x 4). ``encoder_noise_counts``: standard deviation of a
      Gaussian noise added to the angle before quantisation, in counts (0: none).
      ``encoder_seed``: seed of that noise (None: fresh entropy).
    """

    name: str = "uarm"
    dt: float = 1e-3
    gear_ratio: float = 60.0
    motor_stall_torque: float = 0.25
    motor_coulomb: float = 0.05
    motor_viscous: float = 0.05
    motor_armature: float = 0.0
    brake_torque: float = FB22_RATED_TORQUE
    bearing_friction: float = 0.001
    slip_threshold: float = 0.003
    active_limit: str = "power_cut"
    passive_limit: str = "stop"
    stop_solref: tuple[float, float] = (0.002, 1.0)
    stop_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    friction_solref: tuple[float, float] = (0.002, 1.0)
    friction_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    noslip_iterations: int = 100
    noslip_tolerance: float = 1e-30
    solver_iterations: int = 100
    solver_tolerance: float = 1e-10
    counts_per_rev: int = 4096
    encoder_noise_counts: float = 0.0
    encoder_seed: int | None = None

    # ------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        for f in ("stop_solref", "stop_solimp", "friction_solref", "friction_solimp"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))

        def positive(field: str, allow_inf: bool = False) -> None:
            v = getattr(self, field)
            if not (v > 0 and (allow_inf or math.isfinite(v))):
                allowed = "a number > 0 (or inf)" if allow_inf else "a finite number > 0"
                raise PlantConfigError(f"{field}: {v!r}; must be {allowed}")

        def non_negative(field: str, allow_inf: bool = False) -> None:
            v = getattr(self, field)
            if not (v >= 0 and (allow_inf or math.isfinite(v))):
                allowed = "a number >= 0 (or inf)" if allow_inf else "a finite number >= 0"
                raise PlantConfigError(f"{field}: {v!r}; must be {allowed}")

        for f in ("dt", "gear_ratio", "slip_threshold"):
            positive(f)
        positive("motor_stall_torque", allow_inf=True)
        for f in ("motor_coulomb", "motor_viscous", "motor_armature", "bearing_friction",
                  "noslip_tolerance", "solver_tolerance", "encoder_noise_counts"):
            non_negative(f)
        positive("brake_torque")
        if self.active_limit not in ACTIVE_LIMIT_MODES:
            raise PlantConfigError(
                f"active_limit: {self.active_limit!r}; allowed: {list(ACTIVE_LIMIT_MODES)}")
        if self.passive_limit not in PASSIVE_LIMIT_MODES:
            raise PlantConfigError(
                f"passive_limit: {self.passive_limit!r}; allowed: {list(PASSIVE_LIMIT_MODES)}")
        for f in ("stop_solref", "friction_solref"):
            ref = getattr(self, f)
            if len(ref) != 2 or not all(math.isfinite(v) and v > 0 for v in ref):
                raise PlantConfigError(
                    f"{f}: {list(ref)}; expected [time constant s, damping ratio], both > 0")
            if ref[0] < 2 * self.dt:
                raise PlantConfigError(
                    f"{f}: time constant {ref[0]} s is below 2 dt = {2 * self.dt} s;"
                    " MuJoCo needs >= 2 dt (and would otherwise raise it silently)")
        for f in ("stop_solimp", "friction_solimp"):
            imp = getattr(self, f)
            if len(imp) != 5 or not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0
                                     and 0 < imp[3] < 1 and imp[4] >= 1):
                raise PlantConfigError(
                    f"{f}: {list(imp)}; expected [dmin, dmax, width, midpoint, power] with"
                    " 0 < dmin, dmax, midpoint < 1, width > 0, power >= 1")
        for f in ("noslip_iterations", "solver_iterations", "counts_per_rev"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                why = " (the brakes need MuJoCo's no-slip pass)" if f == "noslip_iterations" else ""
                raise PlantConfigError(f"{f}: {v!r}; must be an integer >= 1{why}")
        if self.encoder_seed is not None and (isinstance(self.encoder_seed, bool)
                                              or not isinstance(self.encoder_seed, int)):
            raise PlantConfigError(f"encoder_seed: {self.encoder_seed!r}; an integer or null")

    # ------------------------------------------------------------ derived
    @property
    def torque_limit(self) -> float:
        """The most torque the actuator can put on its joint (N m): gear x stall torque."""
        return self.gear_ratio * self.motor_stall_torque

    # ------------------------------------------------------------ presets
    @classmethod
    def uarm(cls) -> PlantConfig:
        """The UARM as built (section 4.8.1), with the motor and friction assumptions above."""
        return cls()

    @classmethod
    def ideal(cls) -> PlantConfig:
        """The dissertation's idealised simulator (Appendix B): frictionless, unlimited,
        brakes that hold anything the controllers ask of them (1e4 N m), no noise."""
        return cls(name="ideal", motor_stall_torque=math.inf, motor_coulomb=0.0,
                   motor_viscous=0.0, motor_armature=0.0, brake_torque=1e4,
                   bearing_friction=0.0, active_limit="none", passive_limit="none",
                   encoder_noise_counts=0.0)

    @classmethod
    def preset(cls, name: str) -> PlantConfig:
        """``"uarm"`` or ``"ideal"``."""
        presets = {"uarm": cls.uarm, "ideal": cls.ideal}
        if name not in presets:
            raise PlantConfigError(f"plant preset {name!r}; allowed: {sorted(presets)}")
        return presets[name]()

    def replace(self, **changes: Any) -> PlantConfig:
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------ YAML
    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        for f in ("stop_solref", "stop_solimp", "friction_solref", "friction_solimp"):
            out[f] = list(getattr(self, f))
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> PlantConfig:
        """A config from a mapping of the field names above; missing fields keep the UARM
        defaults, unknown ones are an error."""
        if not isinstance(data, dict):
            raise PlantConfigError(f"{source}: expected a mapping of plant parameters")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise PlantConfigError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(fields)}")
        kw: dict[str, Any] = {}
        for key, value in data.items():
            default = fields[key].default
            if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if isinstance(default, float) and not isinstance(value, float):
                raise PlantConfigError(f"{source}: {key}: {value!r} is not a number")
            if isinstance(default, tuple):
                if not isinstance(value, list) or not all(
                        isinstance(v, int | float) and not isinstance(v, bool) for v in value):
                    raise PlantConfigError(f"{source}: {key}: expected a list of numbers")
                value = tuple(float(v) for v in value)
            kw[key] = value
        try:
            return cls(**kw)
        except PlantConfigError as exc:
            raise PlantConfigError(f"{source}: {exc}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> PlantConfig:
        p = Path(path)
        data = read_yaml(p, PlantConfigError, "plant file")
        return cls.from_dict(data, source=str(p))
