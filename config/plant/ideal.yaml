# The dissertation's own simulator (Appendix B, Matlab): ideal brakes (a locked joint stays
# where it is), no friction, no torque or joint limits, no encoder noise. Use it to reproduce
# the tables of chapter 4. Equal to PlantConfig.ideal(); keys not given take the UARM values
# of uarm.yaml (gear, encoder resolution, solver settings).
name: ideal
motor_stall_torque: .inf     # no actuator limit
motor_coulomb: 0.0
motor_viscous: 0.0
motor_armature: 0.0
brake_torque: 10000.0        # N m: holds anything the controllers ask of it
bearing_friction: 0.0
active_limit: none
passive_limit: none
encoder_noise_counts: 0.0
