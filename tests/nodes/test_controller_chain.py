"""The controller's chain switched at run time by mode requests (what ``controller(...)``
sends), cycle by cycle without spinning: a plug-in law and a chain element take effect in the
cycle the request is applied (the next control cycle); every refusal (a bad name, a bad
parameter, an object raising when built or in its first update) says why, and the running
chain stays in force, its torque unchanged."""

from __future__ import annotations

import re

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String

from tests.control import plugins
from tests.nodes.test_controller_sequencer_nodes import actuation, controller, joint_state, statuses
from uarm_msgs_py.mode import Mode, ObjectItem, parse_mode
from uarm_ros.control import VariableStructureController
from uarm_ros.control import library as library_module

Q = [0.01, 0.0, 0.0]


@pytest.fixture
def c(make, monkeypatch):
    monkeypatch.setattr(library_module, "installed_entry_points", plugins.entry_points)
    node = controller(make)
    node.joints.receive(joint_state([0.0, 0.0, 0.0], 0.0))
    node.run_cycle(0.0)                      # at rest: the A motion holds joint 1 at 0
    return node


def request(c, t: float, mode: Mode) -> float:
    """The mode request received, then one cycle at ``t`` with joint 1 at 0.01 rad: joint 1's
    torque of that cycle."""
    c.mode_in.receive(String(data=mode.to_json()))
    c.joints.receive(joint_state(Q, t))
    c.run_cycle(t)
    return float(actuation(c).tau[0])


def m00(c) -> float:
    return float(c.ctx.arm.inertia(np.array(Q))[0, 0])


def test_a_plug_in_law_takes_effect_in_the_next_cycle(c):
    tau = request(c, 0.001, Mode(id=4, controller="zero", params=(("kp", 7.0),)))
    assert tau == pytest.approx(m00(c) * 7.0 * (0.0 - 0.01), rel=1e-9)   # u = kp (q_d - q)
    assert isinstance(c.ctx.ctl.law, plugins.ZeroLaw) and c.ctx.ctl.law.updates == 1
    [st] = [s for s in statuses(c) if s.kind == "mode"]
    assert (st.id, st.state) == (4, "succeeded")
    mode = parse_mode(c.mode_out.pub.msgs[-1].data)
    assert (mode.controller, mode.params) == ("zero", (("kp", 7.0),))
    assert mode.elements == (ObjectItem("torque_limiter"),)            # the elements kept


def test_a_chain_element_takes_effect_in_the_next_cycle(c):
    request(c, 0.001, Mode(controller="zero", params=(("kp", 7.0),)))
    tau = request(c, 0.002, Mode(id=5, elements=(ObjectItem("scale", (("factor", 0.25),)),)))
    assert tau == pytest.approx(0.25 * m00(c) * 7.0 * -0.01, rel=1e-9)
    tau = request(c, 0.003, Mode(id=6, elements=(ObjectItem("torque_limiter", (("limit", 1e-4),)),)))
    assert tau == pytest.approx(-1e-4, rel=1e-12)                        # limited, reported
    assert c.diagnostics()["limited_cycles"] == 1


REFUSED = [
    (Mode(id=9, controller="lqr"), r"lqr: no control law of that name; known: vsc, pid, "),
    (Mode(id=9, controller="zero", params=(("kp", -1.0),)),
     r"zero: kp: -1 1/s\^2 is out of range; allowed \[0, 10000\] 1/s\^2"),
    (Mode(id=9, controller="zero", params=(("ki", 1.0),)),
     r"zero: unknown parameter\(s\) \['ki'\]; it takes kp"),
    (Mode(id=9, controller="build_fails"), r"refused when built: RuntimeError: no hardware"),
    (Mode(id=9, controller="update_fails"),
     r"raised in its first update: ZeroDivisionError: division by zero in the law"),
    (Mode(id=9, elements=(ObjectItem("element_fails"),)),
     r"raised in its first update: ValueError: filter state corrupt"),
    (Mode(id=9, elements=(ObjectItem("torque_limiter", (("limit", (1.0, 2.0)),)),)),
     r"torque_limiter: limit: 2 values; give one value or 1"),
]


@pytest.mark.parametrize("mode, why", REFUSED, ids=[r[1][:30] for r in REFUSED])
def test_a_refused_chain_says_why_and_the_running_one_stays(c, mode, why):
    law = c.ctx.ctl.law
    assert isinstance(law, VariableStructureController)
    tau = request(c, 0.001, mode)
    [st] = [s for s in statuses(c) if s.kind == "mode"]
    assert (st.id, st.state) == (9, "failed")
    assert st.message.startswith("controller ") and " refused: " in st.message
    assert re.search(why, st.message), st.message
    assert c.ctx.ctl.law is law and c.messages.kind == "vsc"
    assert [i.text() for i in c.messages.chain.items] == ["torque_limiter"]
    # this cycle's torque is the VSC's (4.38) holding joint 1 at 0: s = gamma (0 - 0.01)
    s = law.gamma[0] * -0.01
    u = law.gamma[0] * 0.0 + law.p[0] * max(-1.0, min(1.0, s / law.eps[0]))
    assert tau == pytest.approx(m00(c) * u, rel=1e-9)


def test_a_chain_parameter_set_at_run_time_applies_at_the_next_cycle(c):
    [r] = c.set_parameters([Parameter("chain", value=["zero(kp=3)", "scale(factor=0.5)"])])
    assert r.successful, r.reason
    tau = request(c, 0.001, Mode())                                   # a request of nothing
    assert tau == pytest.approx(0.5 * m00(c) * 3.0 * -0.01, rel=1e-9)
    assert [i.text() for i in c.messages.chain.items] == ["scale(factor=0.5)"]
    [r] = c.set_parameters([Parameter("chain", value=["zero(kp=-3)"])])
    assert not r.successful and r.reason.startswith("chain: zero: kp: -3 1/s^2 is out of range")
