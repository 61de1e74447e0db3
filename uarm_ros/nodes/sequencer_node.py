"""The ``sequencer`` node: the high-level system of section 4.8.2 -- "a text-based
command-parser and a separate thread which executes these commands and checks their status
at a fixed cycle rate".

- Reads ``/uarm/sequencer/command`` (one command text per message, reliable, none lost) and
  hands every text to the sequencing :class:`~uarm_ros.sequencing.Executor` (parse,
  validate against the arm, queue, run as task trees; ``abort()`` at once), which reports
  every status event on ``/uarm/sequencer/status`` (:mod:`uarm_msgs_py.status`): rejected
  with line and column, accepted, running, progress (``running`` with ``task``),
  succeeded, failed with the reason, aborted.
- Ticks the executor every cycle (``rate_hz``, 50 Hz) at the node's clock.
- The robot the executor drives is :class:`~uarm_ros.sequencing.graph_robot.GraphRobot`: goals
  to the controller (``/uarm/controller/goal``) and the trajectory node
  (``/uarm/trajectory/goal``), mode requests (``/uarm/controller/mode_request``), the
  controller's statuses (``/uarm/controller/status``) back; the measured configuration
  from ``/uarm/joint_states``; the controller's latched mode and gains as mirrors.
- ``plan(q1, ..., qn)``: planned in a worker thread from the measured configuration among
  the obstacles of the ``obstacles`` file (chapter 5), so the executor never blocks; in
  lockstep the run is held while the planner works (simulated time stands still, the
  result lands at the same tick every run).
- Lockstep: with ``hold_when_idle`` the node holds the run while it has nothing to do (no
  command queued or running, no plan being made); a command arriving releases it, so the
  command lands at the node's next tick whatever the wall-clock timing.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py import qos as Q
from uarm_msgs_py.controller_msgs import parse_controller_status, parse_gains_table
from uarm_msgs_py.convert import JointStateArrays, msg_to_joint_state
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import parse_mode
from uarm_msgs_py.names import (
    CONTROLLER_GAINS,
    CONTROLLER_GOAL,
    CONTROLLER_STATUS,
    JOINT_STATES,
    MODE,
    MODE_REQUEST,
    SEQUENCER_COMMAND,
    SEQUENCER_STATUS,
    TRAJECTORY_GOAL,
)
from uarm_msgs_py.status import StatusEvent
from uarm_ros.nodes.base import EventInput, Tick, UarmNode
from uarm_ros.nodes.common import (
    arm_spec,
    load_arm,
    load_obstacles_file,
    load_roles,
    obstacles_problem,
    roles_spec,
)
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec
from uarm_ros.planning import execution_steps, plan_path
from uarm_ros.sequencing import ArmSpec, Executor
from uarm_ros.sequencing.graph_robot import GraphRobot, PlanResult

PLAN_POLL_S = 0.01
"""Wall-clock period at which a held lockstep run checks whether the planner is done."""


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
        ParamSpec("ack_timeout_s", 1.0, "a motion fails when the controller does not answer "
                  "its goal within this time", "s", check=positive),
        ParamSpec("hold_when_idle", True, "lockstep: hold the run while there is nothing to do"),
    )

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        self.obstacles = load_obstacles_file(self.p.obstacles)
        self._planner_pool: ThreadPoolExecutor | None = None
        self._plan_timer: Any = None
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
        self.robot = GraphRobot(
            self.arm, self.roles,
            send_goal=lambda text: self.goal_out.publish(String(data=text)),
            send_mode=lambda text: self.mode_out.publish(String(data=text)),
            send_trajectory=lambda text: self.traj_out.publish(String(data=text)),
            joint_state=self._q, clock=lambda: self.now, planner=self._plan,
            ack_timeout=self.p.ack_timeout_s, plan_tol=math.radians(self.p.plan_goal_tol_deg),
            plan_replans=self.p.plan_replans, log=self._warn)
        self.commands = Executor(self.robot, ArmSpec.from_arm(self.arm, self.roles),
                                 self._on_status)
        self.controller_in = self.event_input(CONTROLLER_STATUS, String, self._on_controller)
        self.command_in = _CommandInput(self, SEQUENCER_COMMAND, String, self._on_command, None)
        self.events.append(self.command_in)
        self.create_subscription(String, MODE, self._on_mode, Q.LATCHED_QOS)
        self.create_subscription(String, CONTROLLER_GAINS, self._on_gains, Q.LATCHED_QOS)

    def _warn(self, line: str) -> None:
        self.get_logger().warning(line)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        return obstacles_problem(values["obstacles"])

    def on_parameters(self, changed: dict[str, Any]) -> None:
        if "obstacles" in changed:
            self.obstacles = load_obstacles_file(self.p.obstacles)
        self.robot.ack_timeout = self.p.ack_timeout_s
        self.robot.plan_tol = math.radians(self.p.plan_goal_tol_deg)
        self.robot.plan_replans = self.p.plan_replans

    def _convert(self, msg: JointState) -> JointStateArrays:
        return msg_to_joint_state(msg, self.n)

    def _q(self) -> np.ndarray | None:
        js = self.joints.value
        return None if js is None else js.q

    # ------------------------------------------------------------ events
    def _on_command(self, msg: String) -> None:
        self.commands.submit(msg.data)

    def _on_status(self, event: StatusEvent) -> None:
        self.status_out.publish(String(data=event.to_json()))
        self.events_out += 1

    def _on_controller(self, msg: String) -> None:
        self.robot.on_status(parse_controller_status(msg.data))   # MessageError: dropped

    def _on_mode(self, msg: String) -> None:
        try:
            self.robot.on_mode(parse_mode(msg.data))
        except MessageError as exc:
            self.warn_once("mode", f"{MODE}: {exc}")

    def _on_gains(self, msg: String) -> None:
        try:
            self.robot.on_gains(*parse_gains_table(msg.data))
        except MessageError as exc:
            self.warn_once("gains", f"{CONTROLLER_GAINS}: {exc}")

    # ------------------------------------------------------------ planning
    def _plan(self, q0: np.ndarray, goal: np.ndarray) -> Future[PlanResult]:
        if self._planner_pool is None:
            self._planner_pool = ThreadPoolExecutor(max_workers=1,
                                                    thread_name_prefix="uarm_planner")
        arm, roles, obstacles = self.arm, self.roles, self.obstacles
        p = self.p

        def work() -> PlanResult:
            plan = plan_path(arm, roles, q0, goal, obstacles,
                             resolution=math.radians(p.plan_resolution_deg),
                             margin=p.plan_margin_m, progress=False)
            steps = execution_steps(plan, step=math.radians(p.plan_step_deg),
                                    threshold=p.plan_threshold,
                                    a_speed=math.radians(p.plan_a_speed_deg_s))
            return plan, steps

        fut = self._planner_pool.submit(work)
        if self.lockstep and self._plan_timer is None:
            self._plan_timer = self.create_timer(PLAN_POLL_S, self._on_plan_poll,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        return fut

    def _on_plan_poll(self) -> None:
        if not self.robot.planning or all(r.future is None or r.future.done()
                                          for r in self.robot.records.values()):
            if self._plan_timer is not None:
                self.destroy_timer(self._plan_timer)
                self._plan_timer = None
            self.update_hold(planning_done=True)

    # ------------------------------------------------------------ the cycle
    def _sent(self) -> int:
        return self.goal_out.count + self.mode_out.count + self.traj_out.count

    def cycle(self, tick: Tick) -> None:
        self.now = tick.t
        self.robot.update()
        self.commands.tick(tick.t)
        self.robot.update()          # a motion the tick started may end at once (a refusal)
        sent = self._sent()          # since the last cycle: the event handlers' too (abort)
        self._quiet, self._sent_before = sent == self._sent_before, sent
        self.update_hold()

    def update_hold(self, planning_done: bool = False) -> None:
        """Lockstep: hold the run while planning, or while idle (``hold_when_idle``) after a
        cycle that sent nothing (what an ``abort()`` sent is applied before the run stops)."""
        if not self.lockstep or self._stopped:
            return
        planning = self.robot.planning and not planning_done
        idle = self.commands.idle and self.command_in.pending == 0 and self._quiet
        hold = planning or (self.p.hold_when_idle and idle)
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
        if self._planner_pool is not None:
            self._planner_pool.shutdown(wait=False, cancel_futures=True)

    def diagnostics(self) -> dict[str, Any]:
        return {"running": self.commands.running if self.commands.running is not None
                else "none", "queued": len(self.commands.queued),
                "status_events": self.events_out, "held": self._held}
