"""The real graph (plant, encoder, actuator, trajectory, controller, sequencer) in lockstep on
one in-process executor, driven as a user drives it: command texts on
/uarm/sequencer/command, statuses back on /uarm/sequencer/status.

- Example 4.1 (uarm2, Table 4.4 gains, 0 -> [90, 90] deg) and Example 4.3 (uarm3, Table 4.11
  gains, 0 -> [90, 90, 90] deg) through ``ptp``, the servo nodes at the simulation's 1 kHz
  (the shipped configuration): succeeded, the true final angles within one encoder count of
  the set-point, the times to set-point within one control cycle of the core simulation
  (:func:`~uarm_ros.simulation.simulate_ptp` on the same "uarm" plant preset, with the
  4096-count encoders and the same half-count lock criterion). Example 4.1 records a bag,
  read back with rosbags.
- The same command twice on two fresh graphs: bit-identical joint states and statuses.
- (test_sequencer_commands.py: parallel lists, rejected commands, a run-time failure.)
- Table 4.5's delta = 0.5 row: settled outside its band, in the controller's and the
  sequencer's statuses, as in the simulation.
- ``abort()`` mid-motion: the motion and the queued command aborted, every brake engaged
  and zero torque at the actuator.
- The encoder node restarted in the middle of a ``ptp``: the motion resumes and ends at its
  set-point. (The watchdog, and a restart with a stand-in controller, are in
  test_lockstep_graph.py.)
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from tests.integration.session import COUNT, TIMEOUT, Session, write_config
from uarm_msgs_py.names import (
    CONTROLLER_ACTUATION,
    CONTROLLER_STATUS,
    COUPLING,
    JOINT_STATES,
    MODE,
    SEQUENCER_STATUS,
)
from uarm_msgs_py.status import State, parse_status
from uarm_ros.control import GainSet, gains_from_dict, load_gains
from uarm_ros.control.gains import DEFAULT_PID
from uarm_ros.control.goals import RestCriterion
from uarm_ros.model import Arm
from uarm_ros.recording.bagfile import typestore
from uarm_ros.simulation import simulate_ptp

UARM2 = "config/arms/uarm2.yaml"
UARM3 = "config/arms/uarm3.yaml"
TABLE_4_4 = "config/gains/table4_4.yaml"
TABLE_4_11 = "config/gains/table4_11.yaml"


def simulated(arm_file: str, roles: str, goal_deg: list[float], gains: str | GainSet, **kw):
    arm = Arm.from_yaml(arm_file)
    kw.setdefault("plant", "uarm")
    return simulate_ptp(arm, roles, np.zeros(arm.n), np.radians(goal_deg),
                        load_gains(gains) if isinstance(gains, str) else gains,
                        sensor="encoder", max_time=15.0, record=False, **kw)


def assert_same_verdict(result, sim, cycle: float = 1e-3):
    """The graph's verdict equals the simulation's: state, reach times within one control
    cycle, the final errors the encoders read (counts) equal, the true ones within 0.001 deg
    (the controller reads the plant's true state of the verdict's tick)."""
    assert result.state == sim.status.value
    assert set(result.reach_times) == set(sim.reach_time)
    for j, t in sim.reach_time.items():
        assert result.reach_times[j] == pytest.approx(t, abs=cycle + 1e-9), j
    assert result.error_counts == sim.error_counts
    assert result.true_errors is not None
    for j, e in sim.steady_state_error.items():
        assert math.degrees(result.true_errors[j]) == pytest.approx(math.degrees(e), abs=1e-3)


def ptp_result(s: Session):
    """The controller's final status of the last ptp goal."""
    done = [c for c in s.controller if c.kind == "ptp" and c.terminal]
    assert done, [c.to_json() for c in s.controller]
    return done[-1]


# ---------------------------------------------------------------- Examples 4.1 and 4.3
def test_example_4_1_through_ptp_matches_the_simulation_and_its_bag_reads_back(ctx, tmp_path):
    """Example 4.1 with the servo nodes at the simulation's 1 kHz, recorded. At the same rate
    the graph is the simulation loop (counts -> encoder -> controller -> actuator -> plant in
    one tick): observed reach times {1: 3.292, 2: 1.403} s and true final errors 0.0425,
    0.0376 deg, the simulation's to the last digit shown. Asserted: within one control cycle
    and 0.001 deg (and within 5 %, the issue's bound)."""
    cfg = write_config(tmp_path / "graph.yaml", arm=UARM2, roles="2AP", servo_hz=1000.0,
                       controller={"gains": TABLE_4_4})
    bag = tmp_path / "bag"
    with Session(ctx, cfg, record=str(bag)) as s:
        cid, end = s.run("ptp(90, 90)")
        assert end.state is State.SUCCEEDED, end.message
        q_final = s.graph.plant_node.state.q.copy()
        result = ptp_result(s)
    sim = simulated(UARM2, "2AP", [90.0, 90.0], TABLE_4_4)
    assert sim.done and sim.sequence_joints == [2, 1]
    assert set(result.reach_times) == {1, 2}
    for j in (1, 2):
        assert result.reach_times[j] == pytest.approx(sim.reach_time[j], rel=0.05)
        assert result.reach_times[j] == pytest.approx(sim.reach_time[j], abs=1.5e-3)
    assert np.all(np.abs(np.radians([90.0, 90.0]) - q_final) <= COUNT)
    assert np.degrees(q_final) == pytest.approx(np.degrees(sim.q_final), abs=1e-3)
    assert_same_verdict(result, sim)
    assert "counts), true {1: " in end.message          # the sequencer's status says them
    # the bag, read with rosbags alone
    store = typestore()
    with Reader(bag) as reader:
        topics = {c.topic for c in reader.connections}
        assert {JOINT_STATES, CONTROLLER_ACTUATION, COUPLING, MODE, SEQUENCER_STATUS,
                CONTROLLER_STATUS} <= topics
        last_js = None
        rho = []
        statuses = []
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == JOINT_STATES:
                last_js = msg
            elif conn.topic == COUPLING:
                rho.append(float(msg.position[0]))
            elif conn.topic == SEQUENCER_STATUS:
                statuses.append(parse_status(msg.data))
    assert last_js is not None and list(last_js.name) == ["joint1", "joint2"]
    assert np.all(np.abs(np.radians([90.0, 90.0]) - np.asarray(last_js.position)) <= COUNT)
    assert [e.state for e in statuses if e.id == cid and e.task is None] == [
        State.ACCEPTED, State.RUNNING, State.SUCCEEDED]
    # the coupling index of the P phase is a number, of the A phase NaN (3.37)
    assert any(math.isfinite(r) and r > 0 for r in rho) and math.isnan(rho[-1])


def test_example_4_3_through_ptp_matches_the_simulation(ctx, tmp_path):
    """Example 4.3 with the shipped configuration: the servo nodes at 1 kHz, input-triggered
    (issue 12), the simulation's controller at 1 ms. In lockstep at the same rate the graph
    is the simulation loop (counts -> encoder -> controller -> actuator -> plant in one
    tick). Asserted: the sequence {3, 2, 1}, each time to set-point within one control
    cycle (1 ms) of simulate_ptp's on the same "uarm" plant with encoders, the true final
    angles within one encoder count and within 0.001 deg of the simulation's."""
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg) as s:
        cid, end = s.run("ptp(90, 90, 90)")
        assert end.state is State.SUCCEEDED, end.message
        q_final = s.graph.plant_node.state.q.copy()
        result = ptp_result(s)
        progress = [e.message for e in s.of(cid) if e.task is not None]
    sim = simulated(UARM3, "3APP", [90.0] * 3, TABLE_4_11)
    assert sim.done and sim.sequence_joints == [3, 2, 1]
    assert any("sequence [3, 2, 1]" in m for m in progress), progress   # after the guard's
    for j in (1, 2, 3):
        assert result.reach_times[j] == pytest.approx(sim.reach_time[j], abs=1e-3 + 1e-9), j
    assert np.all(np.abs(np.radians([90.0] * 3) - q_final) <= COUNT)
    assert np.degrees(q_final) == pytest.approx(np.degrees(sim.q_final), abs=1e-3)
    assert result.slipped == ()
    text = " ".join(progress)
    for phase in ("P motion: controlled [3]", "P motion: controlled [2]",
                  "A motion: controlled [1]", "joint 3 locked", "joint 2 locked",
                  "joint 1 reached"):
        assert phase in text


def test_example_4_3_at_the_simulations_rate_equals_it_within_a_cycle(ctx, tmp_path):
    """The same goal in the two drivers: the graph in lockstep with its servo nodes at the
    simulation's 1 kHz gives the simulation's sequence, reach times (within one control
    cycle), verdict and final errors (counts equal; true within 0.001 deg)."""
    cfg = write_config(tmp_path / "graph.yaml", servo_hz=1000.0)
    with Session(ctx, cfg) as s:
        cid, end = s.run("ptp(90, 90, 90)")
        assert end.state is State.SUCCEEDED, end.message
        result = ptp_result(s)
    sim = simulated(UARM3, "3APP", [90.0] * 3, TABLE_4_11)
    assert sim.done and sim.sequence_joints == [3, 2, 1]
    assert_same_verdict(result, sim)


@pytest.mark.parametrize("kind, counts, left", [("vsc", -7.0, 0.5273), ("pid", 42.0, 3.6035)])
def test_delta_0_5_settles_outside_its_band_through_the_graph(ctx, tmp_path, kind, counts, left):
    """Table 4.5's third row on the graph (the ideal plant, the encoders, du = 0.5 in the
    controller, 1 kHz), with the VSC of Table 4.4 and with the PID (our default gains): joint 1
    crosses its band at speed and is 7 (42) counts off when judged. Judged as the text judges
    (``settle_strict``, at the end of the settle window; by default on encoders the joint has
    until the rest timeout to come back, tests/control/test_goals.py), the controller's status
    says settled_outside, the sequencer's command fails with the same words; the simulation
    of the same loop agrees."""
    cfg = write_config(tmp_path / "graph.yaml", arm=UARM2, roles="2AP", servo_hz=1000.0,
                       controller={"gains": TABLE_4_4, "du": [0.5], "chain": [kind, "torque_limiter"],
                                   "settle_strict": True},
                       plant={"preset": "ideal"})
    with Session(ctx, cfg) as s:
        cid, end = s.run("ptp(90, 90)")
        result = ptp_result(s)
    gains = TABLE_4_4 if kind == "vsc" else gains_from_dict(
        {"gains": {k: dict(DEFAULT_PID) for k in ("P", "AP", "A")}})
    strict = RestCriterion.for_sensor("encoder").replace(strict=True)
    sim = simulated(UARM2, "2AP", [90.0, 90.0], gains, plant="ideal", du=0.5, criterion=strict)
    assert sim.status.value == "settled_outside"
    assert_same_verdict(result, sim)
    assert result.failure is None and result.error_counts[1] == counts
    assert end.state is State.FAILED
    assert end.message.startswith("settled outside its band at the end of the 0.3 s settle "
                                  "window: joint 1 reached at ")
    assert f"then left its band by {left:.4f} deg" in end.message


# ---------------------------------------------------------------- abort
def test_abort_mid_motion_stops_everything_and_holds_the_arm_on_its_brakes(ctx, tmp_path):
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg) as s:
        first = s.send("ptp(90, 90, 90)")
        second = s.send("ptp(0, 0, 0)")
        assert "queued behind 1" in s.of(second)[0].message
        assert s.graph.spin_until(lambda: s.t >= 1.0, timeout=60)     # phase 1 under way
        moving = abs(s.graph.plant_node.state.qd[2])
        abort = s.send("abort()")
        assert s.wait(abort).state is State.SUCCEEDED
        assert s.end(first).state is State.ABORTED
        assert s.end(second).state is State.ABORTED
        assert "before it started" in s.end(second).message
        actuator, plant = s.graph["actuator"], s.graph.plant_node
        # the controller applies the hold at its next cycle, the actuator forwards it
        assert s.graph.spin_until(lambda: plant.command.tau.tolist() == [0.0] * 3, timeout=30)
        assert actuator.last_tau.tolist() == [0.0, 0.0, 0.0]
        assert actuator.last_brakes.tolist() == [False, True, True]
        assert plant.command.brakes[1:].all()
        assert s.graph["controller"].runner.goal.kind == "safe"
        ptp = [c for c in s.controller if c.kind == "ptp" and c.terminal]
        assert ptp[-1].state == "failed" and "cancelled" in ptp[-1].message
    assert moving > 0.1                     # it was aborted mid-motion (rad/s)


# ---------------------------------------------------------------- a node restarted
def test_the_encoder_restarted_mid_ptp_and_the_motion_ends_at_its_set_point(ctx, tmp_path):
    """Example 4.1; the encoder node is destroyed 0.5 s into the P phase (the run waits for
    it) and started again: the controller goes on with the new node's joint states (its
    velocity filter starts from rest) and the motion ends within a count of the set-point."""
    cfg = write_config(tmp_path / "graph.yaml", arm=UARM2, roles="2AP",
                       controller={"gains": TABLE_4_4})
    with Session(ctx, cfg) as s:
        cid = s.send("ptp(90, 90)")
        assert s.graph.spin_until(lambda: s.t >= 0.5, timeout=60)
        s.graph.remove("encoder")
        k = s.graph.plant_node.lockstep_master.k
        s.graph.spin_for(0.2)
        assert s.graph.plant_node.lockstep_master.k <= k + 1    # without its encoder the run waits
        s.graph.add("encoder")
        end = s.wait(cid)
        assert end.state is State.SUCCEEDED, end.message
        q = s.graph.plant_node.state.q
        assert np.all(np.abs(np.radians([90.0, 90.0]) - q) <= COUNT)


# ---------------------------------------------------------------- determinism
def test_the_same_command_gives_the_same_run_twice(ctx, tmp_path):
    """Issue 8: the real controller and sequencer, in lockstep. The sequencer holds the run
    while it is idle, so a command sent from outside lands at the same tick whatever the
    wall-clock timing: two fresh graphs given the same command text on
    /uarm/sequencer/command publish bit-identical joint states (every message from the
    command on: stamps, angles, velocities, torques), the same sequencer statuses at the
    same simulated times, the same controller statuses, and end in the same state."""
    runs = []
    for k in range(2):
        with Session(ctx, write_config(tmp_path / f"graph{k}.yaml"), joint_states=True) as s:
            t_sent = s.t
            cid, end = s.run("ptp(0, 0, 45)")
            assert end.state is State.SUCCEEDED, end.message
            assert s.graph.spin_until(lambda s=s: s.joint_states[-1].t >= s.t - 1e-9, TIMEOUT)
            states = [(js.t, js.q.tolist(), js.qd.tolist(), js.tau.tolist())
                      for js in s.joint_states if t_sent <= js.t <= s.t]
            runs.append((s.graph.plant_node.state.q.tolist(), s.t, states,
                         [(t, e.to_json()) for t, e in s.events],
                         [c.to_json() for c in s.controller]))
    (q1, t1, js1, seq1, c1), (q2, t2, js2, seq2, c2) = runs
    assert q1 == q2 and t1 == t2
    assert len(js1) >= 1000 * (t1 - 0.01 - js1[0][0])            # every 1 kHz sample
    assert js1 == js2                                             # bit for bit
    assert seq1 == seq2 and [json.loads(e)["state"] for _, e in seq1][-1] == "succeeded"
    assert c1 == c2 and len(c1) >= 3


def test_a_ptp_that_stalls_fails_with_the_joint_and_its_error(ctx, tmp_path):
    """ptp(10, 0, 20) on the "uarm" plant with Table 4.11's plain VSC (the file without its
    breakaway section): 20 deg is 227.56 counts, so joint 3 must reach count 228 (0.039 deg
    past) to be within half a count; its P motion stops short, where the VSC's torque no
    longer overcomes the dry friction (the graph at 500 Hz: read 19.951 deg, count 227; the
    core simulation at 1 kHz stalls too, at 19.863 deg, and never reports done). With
    ptp_timeout_s = 3 s the goal fails and says which joints, by how much. Without the
    sequencer's guard: with the plain VSC its rollouts stall as well, and it runs a plan
    instead (which arrives)."""
    plain = tmp_path / "plain.yaml"
    plain.write_text("gains:\n" + "".join(f"  {k}: {{gamma: 10, p: 10, eps: 0.2}}\n"
                                          for k in ("P1", "P2", "A")))
    cfg = write_config(tmp_path / "graph.yaml",
                       controller={"ptp_timeout_s": 3.0, "gains": str(plain)},
                       sequencer={"guard": False})
    with Session(ctx, cfg) as s:
        cid, end = s.run("ptp(10, 0, 20)")
    assert end.state is State.FAILED
    assert end.message.startswith("not every joint reached its set-point within 3 s: joints "
                                  "[1, 3] short by {1: +")
    short3 = float(end.message.split("3: ")[1].split("}")[0])
    assert math.degrees(COUNT) / 2 < short3 < 0.2


@pytest.mark.parametrize("command", ["ptp(10, 0, 20)", "ptp(0, 30, 0)"])
def test_the_shipped_gains_break_the_stall_away(ctx, tmp_path, command):
    """The same motions with the shipped configuration (Table 4.11 with its breakaway
    integral, uarm_ros/control/breakaway.py): they reach every set-point well within the
    3 s (issue 9: ptp(0, 30, 0) failed after 60 s), the true final angles within one count."""
    cfg = write_config(tmp_path / "graph.yaml", controller={"ptp_timeout_s": 3.0})
    goal = np.radians([float(v) for v in command[4:-1].split(",")])
    with Session(ctx, cfg) as s:
        cid, end = s.run(command)
        assert end.state is State.SUCCEEDED, end.message
        q_final = s.graph.plant_node.state.q.copy()
    assert np.all(np.abs(q_final - goal) <= COUNT)
