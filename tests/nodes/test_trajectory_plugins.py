"""The trajectory node builds its trajectory objects through the library: a plug-in named by
the mode or by a goal's profile is followed; an unknown name is refused with the names known
(a goal is rejected; a mode request keeps the profile in force)."""

from __future__ import annotations

import pytest
from std_msgs.msg import String

from tests.control import plugins
from tests.nodes.test_nodes import goal, joints
from uarm_msgs_py.convert import msg_to_reference
from uarm_msgs_py.trajectory_goal import parse_goal_status
from uarm_ros.control import library as library_module
from uarm_ros.nodes.trajectory_node import TrajectoryNode


@pytest.fixture
def traj(make, monkeypatch):
    monkeypatch.setattr(library_module, "installed_entry_points", plugins.entry_points)
    node = make(TrajectoryNode)
    node.statuses = []
    node.status.publish = lambda m: node.statuses.append(parse_goal_status(m.data))
    return node


def test_a_plug_in_trajectory_is_followed_by_name(traj):
    traj.joints.receive(joints([0.2, 0.0, 0.0], 1.0))
    traj.mode_in.receive(String(data='{"trajectory": "offset"}'))
    traj.goal_in.receive(goal(id=1, joints=[1], target=[1.0], duration=1.0))
    traj.run_cycle(1.0)
    assert traj.profile == "offset" and traj.statuses[-1].state == "running"
    traj.run_cycle(1.5)
    assert msg_to_reference(traj.reference.last).q.tolist() == pytest.approx([0.3], abs=1e-12)
    traj.run_cycle(2.0)
    assert msg_to_reference(traj.reference.last).q.tolist() == [1.0]
    assert traj.statuses[-1].state == "finished"


def test_an_unknown_trajectory_object_is_refused_with_the_names_known(traj):
    traj.joints.receive(joints([0.0, 0.0, 0.0], 1.0))
    traj.mode_in.receive(String(data='{"trajectory": "spline9"}'))
    traj.goal_in.receive(goal(id=2, joints=[1], target=[0.5], duration=1.0, profile="spline9"))
    traj.run_cycle(1.0)
    assert traj.profile == "quintic"                           # the mode request: kept
    assert traj.statuses[-1].state == "rejected"
    assert traj.statuses[-1].message == (
        "spline9: no trajectory object of that name; known: setpoint, linear, cubic, quintic, "
        "offset (plug-ins: entry points of group 'uarm_ros.trajectories')")


def test_a_plug_in_trajectory_takes_its_parameters_from_the_mode_and_from_a_goal(traj):
    """trajectory(offset(offset=0.3)) sends the object's text: the node builds it with that
    parameter; a goal's profile may carry parameters too; one out of range is refused with its
    range (a goal rejected, a mode request keeping the profile in force)."""
    traj.joints.receive(joints([0.2, 0.0, 0.0], 1.0))
    traj.mode_in.receive(String(data='{"trajectory": "offset(offset=0.3)"}'))
    traj.goal_in.receive(goal(id=1, joints=[1], target=[1.0], duration=1.0))
    traj.run_cycle(1.0)
    assert traj.profile == "offset(offset=0.3)" and traj.statuses[-1].state == "running"
    traj.run_cycle(1.5)
    assert msg_to_reference(traj.reference.last).q.tolist() == pytest.approx([0.5], abs=1e-12)
    traj.goal_in.receive(goal(id=2, joints=[1], target=[1.0], duration=1.0,
                              profile="offset(offset=-0.2)"))
    traj.run_cycle(2.0)
    traj.run_cycle(2.5)
    assert msg_to_reference(traj.reference.last).q.tolist() == pytest.approx([0.8], abs=1e-12)
    traj.mode_in.receive(String(data='{"trajectory": "offset(offset=5)"}'))
    traj.goal_in.receive(goal(id=3, joints=[1], target=[1.0], duration=1.0,
                              profile="offset(offset=5)"))
    traj.run_cycle(3.0)
    assert traj.profile == "offset(offset=0.3)"
    [st] = [s for s in traj.statuses if s.id == 3]
    assert st.state == "rejected"
    assert st.message == "offset: offset: 5 rad is out of range; allowed [-1, 1] rad", st.message
