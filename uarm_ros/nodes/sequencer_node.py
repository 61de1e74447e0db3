"""The ``sequencer`` node: the high-level system of section 4.8.2 -- "a text-based
command-parser and a separate thread which executes these commands and checks their status
at a fixed cycle rate".

- Reads ``/uarm/sequencer/command`` (one command text per message, reliable, keep-all) and
  hands every text to the sequencing :class:`~uarm_ros.sequencing.Executor` (the limits,
  parse, validate against the arm, queue, run as task trees; ``abort()`` at once; a
  duplicate of a client id already seen is not run again), which reports every status
  event on ``/uarm/sequencer/status`` (:mod:`uarm_msgs_py.status`): rejected with line and
  column, accepted, running, progress (``running`` with ``task``), succeeded, failed with
  the reason, aborted. Every command gets its answer: nothing a message holds raises out
  of the handlers.
- ``definitions``: files of composite commands (:mod:`uarm_ros.sequencing.definitions`),
  checked together at start and whenever the parameter is set (a refused set leaves the
  definitions in force), expanded into the language's commands before validation.
- Ticks the executor every cycle (``rate_hz``, 50 Hz) at the node's clock.
- The robot the executor drives is :class:`~uarm_ros.sequencing.graph_robot.GraphRobot`: goals
  to the controller (``/uarm/controller/goal``) and the trajectory node
  (``/uarm/trajectory/goal``), mode requests (``/uarm/controller/mode_request``), the
  controller's statuses (``/uarm/controller/status``) back; the measured configuration
  from ``/uarm/joint_states``; the controller's latched mode and gains as mirrors.
- ``plan(q1, ..., qn)``: planned in a worker process (:mod:`uarm_ros.planning.worker`:
  ``plan_memory_mb`` beyond its footprint, ``plan_timeout_s``, nice 10) from the measured
  configuration among the obstacles of the ``obstacles`` file (chapter 5), so neither the
  executor nor the interpreter of the graph's process ever waits on it; its progress comes
  as ``running`` statuses. In lockstep the run is held while the planner works
  (simulated time stands still, the result lands at the same tick every run).
- The guard (``guard``, on by default): before a ``ptp``/``ptp_xy``, a ``move`` of a passive
  joint or a plan's steps, :mod:`uarm_ros.control.guard` predicts the motion in the same
  worker process (a :class:`~uarm_ros.control.guard.GuardRequest`, polled; in lockstep the
  run is held meanwhile) with the controller's latched gains, the encoders' lock criterion
  and the friction and limits of the graph's plant (``preset``, the ``/**`` value the plant
  node simulates); the status says the sequence chosen, the plan fallen back to, or the
  refusal before anything moved.
- ``reset(q1, ..., qn)`` (simulation only): the controller holds, the plant
  (``/uarm/plant/reset``) puts the simulated arm at q; in lockstep the run is held while
  the plant answers. Refused when no simulated plant listens.
- The controller's heartbeat: every node publishes ``/uarm/diagnostics`` once a second;
  when none has come from ``controller_node`` for ``controller_timeout_s`` (wall time),
  the running command fails with the reason, and commands that need the controller are
  refused with it until its heartbeat returns (a restarted controller). The same for each
  of ``servo_nodes`` (plant, encoder, actuator) once seen, the reason naming it and the
  controller told to hold the arm on its brakes; a controller
  restarted within the timeout is told by its new status publisher (a new DDS endpoint),
  and the running command fails all the same (its goal is lost). In lockstep the run
  stops with the controller (the plant waits for it): the check runs on the wall clock, and
  commands arriving meanwhile are answered from it.
- Lockstep: with ``hold_when_idle`` the node holds the run while it has nothing to do (no
  command queued or running, no plan being made); a command arriving releases it, so the
  command lands at the node's next tick whatever the wall-clock timing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py import qos as Q
from uarm_msgs_py.controller_msgs import (
    parse_controller_status,
    parse_gains_breakaway,
    parse_gains_du,
    parse_gains_table,
    parse_gains_torque_limit,
)
from uarm_msgs_py.convert import JointStateArrays, msg_to_joint_state
from uarm_msgs_py.mode import parse_mode
from uarm_msgs_py.names import (
    CONTROLLER_GAINS,
    CONTROLLER_GOAL,
    CONTROLLER_STATUS,
    DIAGNOSTICS,
    JOINT_STATES,
    MODE,
    MODE_REQUEST,
    PLANT_RESET,
    PLANT_STATUS,
    SEQUENCER_COMMAND,
    SEQUENCER_STATUS,
    TRAJECTORY_GOAL,
)
from uarm_msgs_py.plant_msgs import parse_reset_status
from uarm_msgs_py.status import StatusEvent
from uarm_ros.control.goals import RestCriterion
from uarm_ros.control.guard import GuardRequest
from uarm_ros.nodes.base import EventInput, Tick, UarmNode
from uarm_ros.nodes.common import (
    arm_spec,
    definitions_problem,
    load_arm,
    load_definitions_files,
    load_obstacles_file,
    load_plant_config,
    load_roles,
    obstacles_problem,
    plant_spec,
    roles_spec,
)
from uarm_ros.nodes.instances import Instances
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec
from uarm_ros.planning.worker import PlanJob, PlannerProcess, PlanRequest, WorkerRequest
from uarm_ros.sequencing import ArmSpec, Executor
from uarm_ros.sequencing.graph_robot import GraphGuard, GraphRobot
from uarm_ros.simulation.guarded import guarded_limits, plant_brake_torque, plant_friction

PLAN_POLL_S = 0.01
"""Wall-clock period at which a held lockstep run checks whether the planner is done."""
HEARTBEAT_CHECK_S = 0.25
RESTART_GRACE_S = 10.0
"""s: after a controller taken for dead beats again, a new publisher of its status within
this time is that controller (discovered endpoint by endpoint, its status publisher can show
after its heartbeat and after a goal it already answered), not a second restart."""
"""Wall-clock period of the check of the controller's heartbeat."""


class _CommandInput(EventInput):
    """The command input; an arrival releases an idle hold of the lockstep run."""

    def receive(self, msg: Any) -> None:
        super().receive(msg)
        node = self.node
        if isinstance(node, SequencerNode):
            node.update_hold()


class SequencerNode(UarmNode):
    """Command texts in, goals out, statuses back."""

    NAME = "sequencer"
    PARAMS = (
        rate_spec(50.0),
        arm_spec(),
        roles_spec(),
        plant_spec(),
        ParamSpec("guard", True, "guard ptp, move of a passive joint and plan steps before they "
                  "start (control/guard.py, in the planning worker process): the prediction "
                  "on the model with the plant's friction must stay inside the joint limits "
                  "the plant enforces", read_only=True),
        ParamSpec("obstacles", "", "obstacle file for plan(...) (config/obstacles/*.yaml; "
                  "'' = none)"),
        ParamSpec("plan_resolution_deg", 1.0, "planner's configuration-space cell", "deg",
                  check=positive),
        ParamSpec("plan_margin_m", 0.01, "planner: links thickened by this beyond the obstacle "
                  "file's link_radius (executed paths stray from the planned surfaces by "
                  "degrees on the testbed)", "m", lo=0.0),
        ParamSpec("plan_step_deg", 10.0, "plan execution: largest step of a P/AP segment",
                  "deg", check=positive),
        ParamSpec("plan_threshold", 1e-3, "plan execution: a P/AP step is slow enough to keep "
                  "the sensitivity |S| below this (Figure 5.1)", "N m", check=positive),
        ParamSpec("plan_a_speed_deg_s", 20.0, "plan execution: speed of A steps", "deg/s",
                  check=positive),
        ParamSpec("plan_goal_tol_deg", 0.5, "plan(...) succeeds when every joint ends this close "
                  "to the goal; else it plans again from where the arm is", "deg",
                  check=positive),
        ParamSpec("plan_replans", 2, "plan(...): most re-plans after the first execution",
                  lo=0),
        ParamSpec("plan_timeout_s", 120.0, "plan(...): planning stops and fails after this long "
                  "(wall time)", "s", check=positive),
        ParamSpec("plan_memory_mb", 4096.0, "plan(...): the planner process's memory bound "
                  "beyond its footprint", "MB", check=positive),
        ParamSpec("ack_timeout_s", 1.0, "a motion fails when the controller (a reset: the "
                  "plant) does not answer within this time", "s", check=positive),
        ParamSpec("controller_node", "controller", "the node whose /uarm/diagnostics heartbeat "
                  "says the controller is alive", read_only=True),
        ParamSpec("controller_timeout_s", 3.0, "the running command fails, and commands that "
                  "need the controller are refused, when its heartbeat (1 Hz) has not come "
                  "for this long (wall time); the same for each of servo_nodes", "s",
                  check=positive),
        ParamSpec("servo_nodes", ("plant", "encoder", "actuator"), "the nodes between the "
                  "controller and the arm: once seen, a heartbeat of one missing for "
                  "controller_timeout_s fails the running command naming it (the controller "
                  "is told to hold) until it returns", read_only=True),
        ParamSpec("hold_when_idle", True, "lockstep: hold the run while there is nothing to do"),
        ParamSpec("definitions", ("config/commands/examples.def",), "files of composite "
                  "commands (define name(params) = command), checked together and expanded "
                  "before validation; setting it reloads them ('' = none)", kind="str[]"),
    )

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        self.obstacles = load_obstacles_file(self.p.obstacles)
        definitions = load_definitions_files(self.p.definitions)
        self._planner: PlannerProcess | None = None
        self._plan_timer: Any = None
        self._heartbeats: dict[str, float] = {}   # wall time of each watched node's last one
        self._down: dict[str, str] = {}            # watched nodes taken for dead: the reason
        self._instances = Instances(self.p.controller_timeout_s)
        self._twins: set[str] = set()              # names two live processes use (in _down)
        self._controller_gids: set[bytes] = set()  # its status publishers seen
        self._absorb_until = -math.inf            # see RESTART_GRACE_S
        self.refused_messages = 0
        self._held = False
        self._quiet = True
        self._sent_before = 0
        self.now = 0.0
        self.events_out = 0
        self.joints = self.state_input(JOINT_STATES, JointState, self._convert, delay=0)
        self.goal_out = self.output(CONTROLLER_GOAL, String, event=True)
        self.mode_out = self.output(MODE_REQUEST, String, event=True)
        self.traj_out = self.output(TRAJECTORY_GOAL, String, event=True)
        self.status_out = self.output(SEQUENCER_STATUS, String, event=True, lockstep=False)
        self.reset_out = self.output(PLANT_RESET, String, event=True, lockstep=False)
        self.robot = GraphRobot(
            self.arm, self.roles,
            send_goal=lambda text: self.goal_out.publish(String(data=text)),
            send_mode=lambda text: self.mode_out.publish(String(data=text)),
            send_trajectory=lambda text: self.traj_out.publish(String(data=text)),
            joint_state=self._q, clock=lambda: self.now, planner=self._plan,
            ack_timeout=self.p.ack_timeout_s, plan_tol=math.radians(self.p.plan_goal_tol_deg),
            plan_replans=self.p.plan_replans, log=self._warn,
            send_reset=lambda text: self.reset_out.publish(String(data=text)),
            reset_listeners=self.reset_out.matched, goal_listeners=self.goal_out.matched,
            velocity=self._qd,
            guard=self._graph_guard() if self.p.guard else None)
        self.commands = Executor(self.robot, ArmSpec.from_arm(self.arm, self.roles),
                                 self._on_status, definitions=definitions)
        self.controller_in = self.event_input(CONTROLLER_STATUS, String, self._on_controller)
        self.command_in = _CommandInput(self, SEQUENCER_COMMAND, String, self._on_command, None)
        self.events.append(self.command_in)
        self.create_subscription(String, MODE, self._on_mode, Q.LATCHED_QOS)
        self.create_subscription(String, CONTROLLER_GAINS, self._on_gains, Q.LATCHED_QOS)
        self.create_subscription(String, PLANT_STATUS, self._on_plant, Q.STATUS_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 Q.STATE_LOG_QOS)
        self.create_timer(HEARTBEAT_CHECK_S, self._check_controller,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _graph_guard(self) -> GraphGuard:
        """The guard's assumptions: the limits, the friction and the brakes of the graph's
        plant (``preset``), the controller's default lock criterion on the encoders."""
        cfg = load_plant_config(self.p.preset)
        return GraphGuard(self._submit, guarded_limits(self.arm, self.roles, cfg),
                          plant_friction(self.arm, self.roles, cfg),
                          RestCriterion.for_sensor("encoder", counts_per_rev=cfg.counts_per_rev),
                          obstacles=self.obstacles if len(self.obstacles) else None,
                          brake_torque=plant_brake_torque(cfg))

    def _warn(self, line: str) -> None:
        self.get_logger().warning(line)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        return obstacles_problem(values["obstacles"]) or definitions_problem(
            values["definitions"])

    def on_parameters(self, changed: dict[str, Any]) -> None:
        if "obstacles" in changed:
            self.obstacles = load_obstacles_file(self.p.obstacles)
            if self.robot.guard is not None:
                self.robot.guard = self._graph_guard()
        if "definitions" in changed:          # the whole set at once, between two commands
            self.commands.definitions = load_definitions_files(self.p.definitions)
        self.robot.ack_timeout = self.p.ack_timeout_s
        self.robot.plan_tol = math.radians(self.p.plan_goal_tol_deg)
        self.robot.plan_replans = self.p.plan_replans
        if self._planner is not None and {"plan_timeout_s", "plan_memory_mb"} & set(changed):
            self._planner.timeout_s = self.p.plan_timeout_s
            if "plan_memory_mb" in changed:       # the bound is set at the worker's start
                self._planner.close()
                self._planner = None

    def _convert(self, msg: JointState) -> JointStateArrays:
        return msg_to_joint_state(msg, self.n)

    def _q(self) -> np.ndarray | None:
        js = self.joints.value
        return None if js is None else js.q

    def _qd(self) -> np.ndarray | None:
        js = self.joints.value
        return None if js is None else js.qd

    # ------------------------------------------------------------ events
    def _contained(self, topic: str, handle: Callable[[], object]) -> None:
        """Run one message's handling; a failure is counted and reported (once per kind)
        and the message dropped: nothing a message holds raises out of a handler."""
        try:
            handle()
        except Exception as exc:  # MessageError, or a message the robot cannot use
            self.refused_messages += 1
            self.warn_once(f"handler:{topic}:{type(exc).__name__}",
                           f"{topic}: message dropped: {type(exc).__name__}: {exc}")

    def _on_command(self, msg: String) -> None:
        # the executor answers every text and never raises; this guards its own guard
        self._contained(SEQUENCER_COMMAND, lambda: self.commands.submit(msg.data))

    def _on_status(self, event: StatusEvent) -> None:
        self.status_out.publish(String(data=event.to_json()))
        self.events_out += 1

    def _on_controller(self, msg: String) -> None:
        self._contained(CONTROLLER_STATUS,
                        lambda: self.robot.on_status(parse_controller_status(msg.data)))

    def _on_mode(self, msg: String) -> None:
        self._contained(MODE, lambda: self.robot.on_mode(parse_mode(msg.data)))

    def _on_gains(self, msg: String) -> None:
        self._contained(CONTROLLER_GAINS,
                        lambda: self.robot.on_gains(*parse_gains_table(msg.data),
                                                    parse_gains_breakaway(msg.data),
                                                    parse_gains_du(msg.data),
                                                    parse_gains_torque_limit(msg.data)))

    def _on_plant(self, msg: String) -> None:
        self._contained(PLANT_STATUS,
                        lambda: self.robot.on_plant_status(parse_reset_status(msg.data)))
        self.update_hold()

    # ------------------------------------------------------------ the controller's heartbeat
    @property
    def _watched(self) -> tuple[str, ...]:
        return (self.p.controller_node, *self.p.servo_nodes)

    @property
    def _heartbeat(self) -> float | None:
        """Wall time of the controller's last heartbeat (None: not seen yet)."""
        return self._heartbeats.get(self.p.controller_node)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        watched = self._watched
        for st in msg.status:
            if st.name == self.get_name() or st.name in watched:
                self._instances.heard(st.name, st.hardware_id, time.monotonic())
            if st.name not in watched:
                continue
            self._heartbeats[st.name] = time.monotonic()
            if st.name in self._twins:
                continue                            # down until one of them is gone
            if st.name == self.p.controller_node and st.name in self._down and not any(
                    kv.key == "joint_state" and kv.value == "fresh" for kv in st.values):
                # back, but not ready: a goal now would wait for its first joint state (its
                # subscriptions are matched one by one) and miss the ack timeout
                self._down[st.name] = (f"the controller is back but has no fresh "
                                       f"{JOINT_STATES} yet (is the encoder running?); send "
                                       "the command again in a moment")
                self.robot.controller_down = self._down[st.name]
                continue
            if self._down.pop(st.name, None) is not None:
                if st.name == self.p.controller_node:   # its endpoints come in one by one
                    self._absorb_until = time.monotonic() + RESTART_GRACE_S
                self._cleared(f"node '{st.name}' is back")

    def _check_twins(self) -> None:
        """Two live processes under one watched name (or this sequencer's): the running
        command fails and the controller is told to hold (:meth:`GraphRobot.controller_lost`),
        commands that move the arm are refused naming them, until one is gone."""
        now = time.monotonic()
        self._instances.window = self.p.controller_timeout_s
        for name in (self.get_name(), *self._watched):
            twins = self._instances.duplicates(name, now)
            if twins and name not in self._twins:
                self._twins.add(name)
                who = " and ".join(twins)
                mine = " (this one among them)" if self.instance in twins else ""
                reason = (f"two nodes named '{name}' are running: heartbeats on {DIAGNOSTICS} "
                          f"come from {who} (host:pid:k){mine}; each would act on the arm: "
                          "stop one, then send the command again")
                self._down[name] = reason
                self.get_logger().error(reason)
                self.robot.controller_lost(reason, hold=True)
                self._step()
            elif not twins and name in self._twins:
                self._twins.discard(name)
                self._down.pop(name, None)
                self._cleared(f"one node named '{name}' again")

    def _cleared(self, what: str) -> None:
        """One reason of ``_down`` went away (logged as ``what``): the robot is refused with
        the next one, or takes commands again."""
        self.get_logger().info(what + ("" if self._down else ": commands are accepted again"))
        if self._down:
            self.robot.controller_down = next(iter(self._down.values()))
        else:
            self.robot.controller_back()

    def _controller_restarted(self) -> bool:
        """A new controller: a publisher of ``/uarm/controller/status`` (the controller's
        alone) not seen before (a restart faster than the heartbeat timeout loses the goal
        it ran). By endpoint, not node name: a node made again in the same process is not
        always named in the graph at once."""
        gids = {bytes(i.endpoint_gid)
                for i in self.get_publishers_info_by_topic(CONTROLLER_STATUS)}
        new = gids - self._controller_gids
        self._controller_gids |= gids
        if time.monotonic() < self._absorb_until:
            return False                # the controller that came back after it was down
        return bool(new) and len(self._controller_gids) > len(new)

    def _check_controller(self) -> None:
        if self._stopped:
            return
        if self._heartbeat is not None and self._controller_restarted():
            reason = (f"the controller restarted (a new publisher of {CONTROLLER_STATUS}): the "
                      "goal it was running is lost; send the command again")
            self.get_logger().error(reason)
            self.robot.controller_lost(reason)
            self.robot.controller_back()
            self._step()
        self._check_twins()
        now = time.monotonic()
        for name in self._watched:
            last = self._heartbeats.get(name)
            if last is None or name in self._down or now - last <= self.p.controller_timeout_s:
                continue
            what = "controller" if name == self.p.controller_node else name
            reason = (f"the {what} stopped: no heartbeat from node '{name}' on {DIAGNOSTICS} "
                      f"for {now - last:.1f} s (controller_timeout_s = "
                      f"{self.p.controller_timeout_s:g} s); start it again, then send the "
                      "command again")
            self._down[name] = reason
            self.get_logger().error(reason)
            controller_alive = self.p.controller_node not in self._down
            self.robot.controller_lost(reason, hold=controller_alive)
            self._step()                # in lockstep the run may be stalled on it: no cycle
        if self.robot.controller_down and self.lockstep and self.command_in.pending:
            # the run waits for the dead node: no cycle applies the commands, so they are
            # answered here (refused while it is down; only in this fault)
            self.command_in.apply()
            self._step()

    # ------------------------------------------------------------ planning
    def _plan(self, q0: np.ndarray, goal: np.ndarray) -> PlanJob:
        p = self.p
        return self._submit(PlanRequest(
            self.arm, self.roles, self.obstacles, np.array(q0, dtype=float),
            np.array(goal, dtype=float), resolution=math.radians(p.plan_resolution_deg),
            margin=p.plan_margin_m, step=math.radians(p.plan_step_deg),
            threshold=p.plan_threshold, a_speed=math.radians(p.plan_a_speed_deg_s)))

    def _submit(self, request: WorkerRequest | GuardRequest) -> PlanJob:
        """A plan or a guard job in the worker process (never on this node's thread)."""
        if self._planner is None:
            self._planner = PlannerProcess(self.p.plan_memory_mb, self.p.plan_timeout_s)
        return self._planner.submit(request)

    def _on_plan_poll(self) -> None:
        """Lockstep, while the run is held for the planner: its progress, and the release."""
        if self.robot.planning:
            self._step()
        if not self.robot.planning:
            if self._plan_timer is not None:
                self.destroy_timer(self._plan_timer)
                self._plan_timer = None
            self.update_hold(planning_done=True)

    # ------------------------------------------------------------ the cycle
    def _sent(self) -> int:
        return self.goal_out.count + self.mode_out.count + self.traj_out.count

    def _step(self) -> None:
        """The executor's work of a cycle at the node's time (also run from the wall-clock
        timers while a lockstep run waits: a plan's progress, a lost controller)."""
        self.robot.update()
        self.commands.tick(self.now)
        self.robot.update()          # a motion the tick started may end at once (a refusal)

    def cycle(self, tick: Tick) -> None:
        self.now = tick.t
        self._step()
        sent = self._sent()          # since the last cycle: the event handlers' too (abort)
        self._quiet, self._sent_before = sent == self._sent_before, sent
        self.update_hold()

    def update_hold(self, planning_done: bool = False) -> None:
        """Lockstep: hold the run while planning or while a reset waits for the plant, or
        while idle (``hold_when_idle``) after a cycle that sent nothing (what an ``abort()``
        sent is applied before the run stops)."""
        if not self.lockstep or self._stopped:
            return
        planning = self.robot.planning and not planning_done
        idle = self.commands.idle and self.command_in.pending == 0 and self._quiet
        hold = planning or self.robot.awaiting_plant or (self.p.hold_when_idle and idle)
        if planning and self._plan_timer is None:      # polled on the wall clock meanwhile
            self._plan_timer = self.create_timer(PLAN_POLL_S, self._on_plan_poll,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        if hold != self._held:
            self._held = hold
            self.lockstep_hold(hold)

    def on_stop(self) -> None:
        """Stop what runs: the arm is held on its brakes."""
        if not hasattr(self, "commands"):        # stopped before its setup ended
            return
        if not self.commands.idle:
            self.commands.abort("the sequencer node stopped")
        if self._held and self.lockstep:
            self._held = False
            self.lockstep_hold(False)
        if self._planner is not None:
            self._planner.close()

    def diagnostics(self) -> dict[str, Any]:
        return {"running": self.commands.running if self.commands.running is not None
                else "none", "queued": len(self.commands.queued),
                "status_events": self.events_out, "held": self._held,
                "controller": "down" if self.p.controller_node in self._down else (
                    "alive" if self._heartbeat is not None else "not seen yet"),
                "down": ",".join(self._down) or "none",
                "joint_state": "yes" if self._q() is not None else "none yet",
                "refused_messages": self.refused_messages}
