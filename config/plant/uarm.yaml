# The simulated UARM testbed (section 4.8.1), read by PlantConfig.from_yaml; equal to
# PlantConfig.uarm() (tests/plant/test_config.py keeps them in step). SI units, radians;
# torques at the joint (after the gear) unless named motor_. Missing keys take these values.
name: uarm
dt: 0.001                    # s, fixed RK4 step

# Actuator (every active joint; on the UARM joint 1). DC motor + 60:1 gear (4.8.1).
gear_ratio: 60.0
# ASSUMPTION (the text gives no motor data): a 24 V brushed DC servo motor, stall torque
# 0.25 N m at the shaft -> torque limit 0.25 x 60 = 15 N m at the joint (gear efficiency
# not modelled). Asking for more is reported as saturation; the joint receives the limit.
motor_stall_torque: 0.25     # N m at the motor shaft (.inf: no limit)
# ASSUMPTION: friction of motor + gear seen at the joint (section 5.4: "dry friction in
# the actuator" noticeable at 10 deg/s).
motor_coulomb: 0.05          # N m, ASSUMPTION (a dead band for the plain VSC: see breakaway.py)
motor_viscous: 0.05          # N m s/rad
motor_armature: 0.0          # kg m^2, rotor inertia x gear^2 (unknown: not modelled)

# Brakes (every passive joint; on the UARM joints 2 and 3): Inertia Dynamics FB-22,
# rated static torque 50 lb-in = 5.65 N m (4.8.1). Engaged = Coulomb friction of that size.
brake_torque: 5.649241451380835
bearing_friction: 0.001      # N m, ASSUMPTION: drag of a released joint (the active joint drifts)
slip_threshold: 0.003        # rad (~2 encoder counts) of travel of an engaged joint = slip

# Joint limits come from the arm file (uarm3.yaml: +-120 deg on every joint).
active_limit: power_cut      # joint 1: power cut outside the limits, no limiter (4.8.1)
passive_limit: stop          # joints 2, 3: mechanical limiters (4.8.1)
stop_solref: [0.002, 1.0]    # limiter: time constant (s, >= 2 dt), damping ratio
stop_solimp: [0.95, 0.99, 0.001, 0.5, 2.0]

# MuJoCo constraint solver: what makes an engaged brake hold (see PlantConfig's docstring).
friction_solref: [0.002, 1.0]
friction_solimp: [0.9999, 0.9999, 0.001, 0.5, 2.0]
noslip_iterations: 100
noslip_tolerance: 1.0e-30
solver_iterations: 100
solver_tolerance: 1.0e-10

# Encoders: HEDS 5540, 1024 counts/rev x 4 = 4096 (4.8.1).
counts_per_rev: 4096
encoder_noise_counts: 0.0    # std of Gaussian noise on the angle, in counts (0: quantisation only)
encoder_seed: null
