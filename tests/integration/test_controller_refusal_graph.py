"""A control object only the controller can refuse, on the real graph in lockstep (a graph of
its own: the library's entry points are set before its nodes first read them)."""

from __future__ import annotations

from tests.integration.session import Session, write_config
from uarm_msgs_py.status import State


def test_a_control_object_refused_by_the_controller_fails_the_command_with_its_reason(
        ctx, tmp_path, monkeypatch):
    """A plug-in law that raises in its first update passes the sequencer's check (its name
    and parameters are fine) and only the controller can refuse it: the command fails with
    the controller's reason, the next command does not run, and the chain in force stays."""
    from tests.control import plugins
    from uarm_ros.control import library as library_module

    monkeypatch.setattr(library_module, "installed_entry_points", plugins.entry_points)
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg) as s:
        cid, end = s.run("controller(update_fails); move(1, 10, 1)")
        assert end.state is State.FAILED, end.message
        assert "raised in its first update" in end.message, end.message
        assert not [c for c in s.controller if c.kind == "follow"]     # the move never ran
        assert s.graph["controller"].messages.kind == "vsc"
        cid, end = s.run("controller(vsc); move(1, 10, 1)")           # and the graph goes on
        assert end.state is State.SUCCEEDED, end.message
