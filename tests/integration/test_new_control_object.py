"""Issue 11's done-when: a control law created with the generator in a temporary folder,
installed (pip install -e, no build isolation, no network), its generated test passing, then
selected by name on a running lockstep graph through a controller(...) command; the arm
reaches a set-point under it. The package is uninstalled afterwards. The graph starts after
the install, in this process: the new package's .pth is read (site.addsitedir) and the
import caches refreshed, so the library's entry-point lookup and the import both see it."""

from __future__ import annotations

import importlib
import math
import site
import subprocess
import sys
import sysconfig

import pytest

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.status import State
from uarm_ros.new import generate

NAME = "generated_pd_law"
KINDS = {"control-law": NAME, "chain-element": "generated_filter",
         "trajectory": "generated_blend"}
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def packages(tmp_path_factory):
    """One package of each kind generated and installed (uninstalled afterwards)."""
    root = tmp_path_factory.mktemp("new")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    pkgs = {}
    try:
        for kind, name in KINDS.items():
            generate(kind, name, root)
            pkgs[kind] = root / name
            done = subprocess.run([*pip, "install", "--no-deps", "--no-build-isolation", "-e",
                                   str(root / name)], capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, done.stderr[-3000:]
        site.addsitedir(sysconfig.get_paths()["purelib"])      # the editable installs' .pth
        importlib.invalidate_caches()
        yield pkgs
    finally:
        subprocess.run([*pip, "uninstall", "-y", *("uarm-" + n.replace("_", "-")
                                                   for n in KINDS.values())],
                       capture_output=True, timeout=300)


@pytest.fixture(scope="module")
def installed(packages):
    return packages["control-law"]


@pytest.mark.parametrize("kind", list(KINDS))
def test_the_generated_test_passes(packages, kind):
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "tests"], cwd=packages[kind], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "2 passed" in done.stdout


def test_the_graph_selects_it_by_name_and_reaches_a_set_point(ctx, tmp_path, installed):
    module = importlib.import_module(f"{NAME}.object")
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg) as s:
        ctl = s.graph["controller"]
        cid, end = s.run(f"controller({NAME}(kp=[100], u_max=20), torque_limiter(limit=15)); "
                         "move(1, 30, 1)")
        assert end.state is State.SUCCEEDED, end.message
        assert ctl.messages.kind == NAME
        assert isinstance(ctl.ctx.ctl.law, module.GeneratedPdLaw)    # holding joint 1 now
        [mode] = [c for c in s.controller if c.kind == "mode"][-1:]
        assert mode.state == "succeeded"
        [verdict] = [c for c in s.controller if c.kind == "follow" and c.terminal][-1:]
        assert verdict.state == "succeeded", verdict.message
        assert abs(s.graph.plant_node.state.q[0] - math.radians(30.0)) <= 2 * COUNT
        # a name the library does not know fails the command, with the names it knows,
        # before any request goes to the controller; the law in force stays
        modes = len([c for c in s.controller if c.kind == "mode"])
        cid, end = s.run("controller(no_such_law)")
        assert end.state is State.FAILED
        assert "controller: no_such_law: no control law of that name; known: vsc, pid, " \
            in end.message and NAME in end.message
        assert len([c for c in s.controller if c.kind == "mode"]) == modes
        assert ctl.messages.kind == NAME
        cid, end = s.run("controller(pid, torque_limiter(limit=-1))")     # out of its range
        assert end.state is State.FAILED and "limit" in end.message, end.message
        assert ctl.messages.kind == NAME
        # the generated trajectory object, selected with a parameter of its own
        blend = KINDS["trajectory"]
        cid, end = s.run(f"controller(vsc); trajectory({blend}(dwell=0.3)); move(1, 0, 2)")
        assert end.state is State.SUCCEEDED, end.message
        assert s.graph["trajectory"].profile == f"{blend}(dwell=0.3)"
        assert abs(s.graph.plant_node.state.q[0]) <= 2 * COUNT
        cid, end = s.run(f"trajectory({blend}(dwell=-1))")                # out of its range
        assert end.state is State.FAILED and "dwell" in end.message, end.message


def test_the_robustness_study_runs_the_plug_in_law_by_name(installed):
    """Issue 11 item 5 asks the study for any set of laws, built-in or plug-in: the generated
    law runs by its text beside the VSC on Example 4.1 (4 samples, seed 7, du in [0.8, 1.25]),
    built in each worker process, and the results do not depend on the number of processes."""
    from uarm_ros.simulation.robustness import Variation, example, parse_laws, run_study

    ex = example("4.1")
    laws = parse_laws(f"vsc, {NAME}(kp=[100], u_max=20)", ex)
    assert list(laws) == ["vsc", f"{NAME}(kp=[100], u_max=20)"]
    variation = Variation({"m": (0.8, 1.25), "I": (0.8, 1.25)})
    one = run_study(ex, laws, variation, 4, seed=7, jobs=1)
    two = run_study(ex, laws, variation, 4, seed=7, jobs=2)
    def rows(study):
        return {law: [s.to_json_dict() for s in ss] for law, ss in study.samples.items()}

    assert rows(one) == rows(two)
    plug = one.samples[f"{NAME}(kp=[100], u_max=20)"]
    assert len(plug) == 4 and all(s.status != "error" for s in plug), [s.message for s in plug]
