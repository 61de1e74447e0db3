"""The ROS 2 nodes of the graph: one thin rclpy Node per Chimera module (section 4.8.2).

- :mod:`uarm_ros.nodes.base`: :class:`UarmNode` (parameters from specs, state and event
  inputs, outputs, contained callbacks), :class:`Tick`.
- :mod:`uarm_ros.nodes.drivers`: what runs a node's cycle: a timer, its trigger input, or
  the lockstep protocol (:mod:`uarm_ros.lockstep`, as member or as the plant's master).
- :mod:`uarm_ros.nodes.params`: :class:`ParamSpec` and validators (pure Python).
- :mod:`uarm_ros.nodes.param_file`: the ROS 2 parameter file loader (``config/uarm.yaml``).
- :mod:`uarm_ros.nodes.registry`: nodes by name (``register``, ``node_class``).
- :mod:`uarm_ros.nodes.run`: ``run_node`` (``python -m uarm_ros.<node>``), executors.
- :mod:`uarm_ros.nodes.bringup`: :class:`Graph` (the graph in one process) and the
  ``bringup`` command line.
- Nodes: ``plant``, ``encoder``, ``actuator``, ``trajectory``, ``controller``,
  ``sequencer`` (modules ``<name>_node``).
- :mod:`uarm_ros.nodes.local_bus`: in-process delivery of state messages (one process).

Importing this package imports no rclpy; its modules do.

Parameters of the hardware-side nodes (the defaults are config/uarm.yaml's values; every
one is validated on set, a bad value refused with the reason; ``python -m uarm_ros.bringup
--list-parameters`` prints this table for every node, including the controller and the
sequencer)::

    | node | parameter | type | default | unit | meaning | allowed |
    |---|---|---|---|---|---|---|
    | plant | `rate_hz` | float | `1000.0` | Hz | simulation step rate (dt = 1 / rate_hz) | <= 100000; > 0; read-only (at start) |
    | plant | `arm` | str | `'config/arms/uarm3.yaml'` |  | arm file (links, joint limits; config/arms/*.yaml) | read-only (at start) |
    | plant | `roles` | str | `'3APP'` |  | joint roles as an Appendix B configuration: one letter per joint, A = motor, P = brake (the UARM: 3APP) | like 3APP; read-only (at start) |
    | plant | `preset` | str | `'uarm'` |  | simulated hardware: a preset (uarm, ideal) or a plant file (config/plant/*.yaml); the sequencer's guard assumes its friction and limits (on the real arm: a plant file with the measured friction) | read-only (at start) |
    | plant | `q0_deg` | float[] | `[0.0]` | deg | initial joint angles: one for every joint or one per joint | read-only (at start) |
    | plant | `encoder_seed` | int | `-1` |  | seed of the encoder noise (-1: the preset's) | >= -1; read-only (at start) |
    | plant | `publish_true_state` | bool | `True` |  | publish /uarm/plant/true_state (diagnostics) |  |
    | plant | `max_catchup_steps` | int | `10` |  | real time: most steps one late callback takes to catch up with the wall clock | >= 1 |
    | plant | `actuation_timeout_cycles` | int | `100` |  | real time: steps (periods of rate_hz) without a fresh actuation after which the plant, as a motor driver's own watchdog, cuts every torque and engages every brake (twice the actuator's 50-cycle watchdog: a living actuator sends its safe command first) | >= 2 |
    | plant | `lockstep_expect` | str | `''` |  | lockstep: the nodes to wait for before tick 0, comma-separated | comma-separated node names; read-only (at start) |
    | plant | `lockstep_resend_s` | float | `1.0` | s | lockstep: wall time without progress after which the tick is published again | > 0 |
    | encoder | `rate_hz` | float | `1000.0` | Hz | cycle rate of the node | <= 2000; > 0 |
    | encoder | `trigger` | str | `'input'` |  | what runs the cycle: a timer at rate_hz, or each arrival of the node's trigger input (rate_hz then sets how long a silent input may be before a cycle runs anyway) | one of timer, input; read-only (at start) |
    | encoder | `cutoff_hz` | float | `20.0` | Hz | -3 dB frequency of the low-pass filter on the differentiated angles | > 0; read-only (at start) |
    | encoder | `counts_per_rev` | int | `4096` |  | encoder counts per joint revolution (HEDS 5540 x4 = 4096) | >= 1; read-only (at start) |
    | actuator | `rate_hz` | float | `1000.0` | Hz | cycle rate of the node | <= 2000; > 0 |
    | actuator | `trigger` | str | `'input'` |  | what runs the cycle: a timer at rate_hz, or each arrival of the node's trigger input (rate_hz then sets how long a silent input may be before a cycle runs anyway) | one of timer, input; read-only (at start) |
    | actuator | `arm` | str | `'config/arms/uarm3.yaml'` |  | arm file (links, joint limits; config/arms/*.yaml) | read-only (at start) |
    | actuator | `roles` | str | `'3APP'` |  | joint roles as an Appendix B configuration: one letter per joint, A = motor, P = brake (the UARM: 3APP) | like 3APP; read-only (at start) |
    | actuator | `torque_limit` | float[] | `[15.0]` | N m | most torque sent to an active joint: one for every active joint or one per active joint (UARM: 0.25 N m stall x 60:1 gear) | > 0 |
    | actuator | `watchdog_cycles` | int | `50` |  | commands missed in a row (periods of rate_hz) at which every brake is engaged and the torque cut: the watchdog's timeout is watchdog_cycles / rate_hz | >= 2 |
    | trajectory | `rate_hz` | float | `100.0` | Hz | cycle rate of the node | <= 2000; > 0 |
    | trajectory | `arm` | str | `'config/arms/uarm3.yaml'` |  | arm file (links, joint limits; config/arms/*.yaml) | read-only (at start) |
    | trajectory | `profile` | str | `'quintic'` |  | trajectory object of goals that name none: setpoint, linear, cubic, quintic or a plug-in (uarm_ros.trajectories entry points) |  |
    | trajectory | `controlled` | int[] | `[1]` |  | joints (1-based) held where they are from the start | distinct joint numbers >= 1 |
"""  # noqa: E501

from uarm_ros.nodes.params import ParamError, ParamSpec
from uarm_ros.nodes.registry import NODES, NodeEntry, RegistryError, node_class, register

__all__ = ["NODES", "NodeEntry", "ParamError", "ParamSpec", "RegistryError", "node_class",
           "register"]
