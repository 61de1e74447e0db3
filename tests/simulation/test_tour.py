"""Example 4.4: tours of Cartesian points, every sequence against the optimiser (issue 14 item 2).

Energies are (4.45) at dt = 1 ms on the ideal plant with Table 4.11's gains, the set-up of
Example 4.3 that Example 4.4 continues; the pinned values are this project's runs (the text's
points are lost), each also checked against an independent recomputation where one exists."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uarm_ros.control import load_gains
from uarm_ros.control.optimal_sequence import optimal_sequence, parse_sequence
from uarm_ros.model import Arm, JointRoles
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.cartesian_tour import (
    MotionRefused,
    Tour,
    TourError,
    load_tour,
    ptp_simulator,
    run_tour,
    tour_configurations,
    tour_table,
)
from uarm_ros.simulation.tour_cli import EXIT_DONE, EXIT_RUNS_FAILED, EXIT_USAGE, main

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES = JointRoles.parse("3APP")
GAINS = load_gains("config/gains/table4_11.yaml")
SET_A = "config/tours/set_a_symmetric.yaml"
SET_B = "config/tours/set_b.yaml"


@pytest.fixture(scope="module")
def shipped():
    sim = ptp_simulator(UARM3, ROLES, GAINS)
    return {name: run_tour(UARM3, ROLES, load_tour(path), sim)
            for name, path in (("A", SET_A), ("B", SET_B))}


def test_shipped_sets_are_what_their_files_say():
    a, b = load_tour(SET_A), load_tour(SET_B)
    assert (a.motions, b.motions) == (20, 17)          # as the text's sets A and B (37 motions)
    mirror = a.points * [1.0, -1.0]
    assert {tuple(np.round(p, 9)) for p in mirror} == {tuple(np.round(p, 9)) for p in a.points}
    assert {tuple(np.round(p, 9)) for p in b.points * [1.0, -1.0]} != \
        {tuple(np.round(p, 9)) for p in b.points}
    assert np.all(np.hypot(*b.points.T) <= 0.68 + 0.01)


def test_shipped_tours_reproduce_the_shape_of_tables_4_15_and_4_16(shipped):
    """Per motion: W of {3,2,1} (S1) and {2,3,1} (S2), the cheapest and the chosen; the count of
    wrong choices recomputed from those columns. Pinned (this project's runs, +-0.5 N m; the
    runs are deterministic): set A motion 1 to 2: 896.2 / 882.3, set B motion 2 to 3: 575.1 /
    788.6; wrong choices 8 of 20 (A) and 2 of 17 (B): 10 of 37 where the text has 1 of 37."""
    a, b = shipped["A"], shipped["B"]
    for res in (a, b):
        assert res.sequences == ("{3,2,1}", "{2,3,1}")
        for m in res.motions:
            assert [r.label for r in m.runs] == ["{3,2,1}", "{2,3,1}"]
            good = [r for r in m.runs if r.ok]
            least = min(r.energy for r in good)
            assert set(m.cheapest) == {r.label for r in good if r.energy <= least * (1 + 1e-9)}
            assert m.wrong == (m.chosen not in m.cheapest)
        assert res.wrong_choices == sum(1 for m in res.motions if m.chosen not in m.cheapest)
    assert [a.motions[0].run(s).energy for s in a.sequences] == pytest.approx([896.2, 882.3],
                                                                              abs=0.5)
    assert [b.motions[1].run(s).energy for s in b.sequences] == pytest.approx([575.1, 788.6],
                                                                              abs=0.5)
    assert (a.wrong_choices, a.compared, b.wrong_choices, b.compared) == (8, 20, 2, 17)
    table = tour_table(b)
    assert "    points       W {3,2,1}       W {2,3,1}  cheapest  chosen" in table
    assert "wrong choices: 2 of 17 motions compared (2 to 3, 10 to 11)" in table


def test_a_diverging_run_is_reported_and_left_out_of_the_comparison(shipped):
    """Set A's motion 11 to 12 with {2,3,1}: the P motion's torque grows past 1e10 N m and the
    plant stops the run (a controller limit the guard of issue 9 is to catch before the
    motion). It is reported, {3,2,1} alone is the cheapest, and the totals skip the motion.
    Which of the plant's two checks trips first depends on the CPU's floating point: the
    torque limit on one machine, MuJoCo's own divergence check (it resets the state) at
    t = 1.613 s on another; both stop the run."""
    a = shipped["A"]
    failed = [(m.index, r.label) for m in a.motions for r in m.runs if not r.ok]
    assert failed == [(10, "{2,3,1}")]
    m = a.motions[10]
    error = m.run("{2,3,1}").error
    assert error.startswith("the plant stopped at t = "), error
    assert "beyond 1e+10 N m" in error or "the simulation diverged" in error, error
    assert m.cheapest == ("{3,2,1}",)
    assert "  * motion 11 to 12, {2,3,1}: failed (the plant stopped" in tour_table(a)
    assert a.to_json_dict()["totals_over_motions"] == 19


def test_the_long_run_totals(shipped):
    """Section 4.6 expects the optimiser to save energy 'in the long run'. Here (motions every
    sequence completed): set A chosen 17024 against always {3,2,1} 17413 and always {2,3,1}
    17027, the cheapest each time 16509 N m; set B 14714 against 14709 and 15153, cheapest
    14464. The choices are as good as the better fixed sequence (within 0.04 %) and 1.7-3.1 %
    above the cheapest each time."""
    for res, chosen, s1, s2, best in ((shipped["A"], 17024.3, 17413.0, 17027.3, 16509.1),
                                      (shipped["B"], 14714.1, 14708.9, 15152.6, 14464.4)):
        t = res.totals()
        assert [t["chosen"], t["{3,2,1}"], t["{2,3,1}"], t["cheapest"]] == \
            pytest.approx([chosen, s1, s2, best], abs=1.0)
        full = [m for m in res.motions if all(r.ok for r in m.runs)]
        assert t["cheapest"] == pytest.approx(sum(min(r.energy for r in m.runs) for m in full))


def test_each_run_is_the_simulation_of_that_sequence_and_the_choice_is_the_runners_auto():
    """A motion's W is simulate_ptp's energy with that sequence from exactly the IK
    configurations, equal to the sum of |tau_1| over the recorded steps (4.45); the chosen
    label is optimal_sequence's best, and simulate_ptp with sequence="auto" runs it with the
    same energy: the optimiser's choice is executed, not only named."""
    tour = Tour(load_tour(SET_B).points[:3], name="head of B")
    res = run_tour(UARM3, ROLES, tour, ptp_simulator(UARM3, ROLES, GAINS))
    Q = np.array([s.q for s in tour_configurations(UARM3, ROLES, tour)])
    for m in res.motions:
        np.testing.assert_array_equal(m.q_from, Q[m.index])
        for r in m.runs:
            again = simulate_ptp(UARM3, ROLES, Q[m.index], Q[m.index + 1], GAINS,
                                 sequence=parse_sequence(ROLES, r.label.strip("{}")))
            assert r.energy == again.energy
            assert again.energy == pytest.approx(float(np.abs(again.trace.tau[:, 0]).sum()),
                                                 rel=1e-12)
        best = optimal_sequence(UARM3, ROLES, Q[m.index], Q[m.index + 1]).best
        assert m.chosen == best.label()
        auto = simulate_ptp(UARM3, ROLES, Q[m.index], Q[m.index + 1], GAINS, record=False)
        assert auto.sequence.label() == m.chosen and auto.energy == m.run(m.chosen).energy


def test_mirror_tour_mirrors_configurations_energies_and_choices():
    """The law the symmetric set rests on: a horizontal arm with symmetric limits is its own
    mirror image (q -> -q, y -> -y), and IK's nearest rule from the mirrored start picks the
    mirrored configurations; so the mirror tour spends the same energy and chooses the same
    sequences (to round-off)."""
    pts = load_tour(SET_A).points[1:4]
    sim = ptp_simulator(UARM3, ROLES, GAINS)
    up = run_tour(UARM3, ROLES, Tour(pts, name="up"), sim)
    down = run_tour(UARM3, ROLES, Tour(pts * [1.0, -1.0], name="down"), sim)
    np.testing.assert_allclose(down.configurations, -up.configurations, atol=1e-9)
    for mu, md in zip(up.motions, down.motions, strict=True):
        assert md.chosen == mu.chosen and md.cheapest == mu.cheapest
        for ru, rd in zip(mu.runs, md.runs, strict=True):
            assert rd.energy == pytest.approx(ru.energy, rel=1e-6)


def test_a_guard_wraps_the_simulator_and_its_refusals_are_failed_runs():
    """The hook for issue 9's guard: every run is one simulator call with the motion's exact
    configurations and the sequence; a MotionRefused is recorded as a failed run."""
    calls = []
    inner = ptp_simulator(UARM3, ROLES, GAINS)

    def guarded(q_from, q_to, sequence):
        calls.append((q_from.copy(), q_to.copy(), sequence.label()))
        if sequence.label() == "{2,3,1}":
            raise MotionRefused("the guard predicts joint 1 leaving its range")
        return inner(q_from, q_to, sequence)

    tour = Tour(load_tour(SET_B).points[:3], name="guarded")
    res = run_tour(UARM3, ROLES, tour, guarded)
    assert [c[2] for c in calls] == ["{3,2,1}", "{2,3,1}"] * 2
    for m in res.motions:
        refused = m.run("{2,3,1}")
        assert not refused.ok and refused.status == "refused" and math.isnan(refused.energy)
        assert refused.error == "the guard predicts joint 1 leaving its range"
        assert m.cheapest == ("{3,2,1}",)
    assert res.to_json_dict()["motions"][0]["energy"]["{2,3,1}"] is None     # JSON has no NaN
    assert "              -*" in tour_table(res)


def test_bad_tour_files_name_the_file_and_the_field(tmp_path):
    cases = {
        "points: [[0.3, 0.4]]\n": r"points: expected a list of at least 2",
        "points: [[0.3, 0.4], [0.3]]\n": r"points\[2\]: \[0\.3\]; expected \[x, y\] in metres",
        "points: [[0.3, 0.4], [0.3, 0.2]]\ncolour: red\n": r"unknown key\(s\) \['colour'\]",
        "points: [[0.3, 0.4], [0.3, 0.2]]\nstart_deg: fast\n": r"start_deg: expected a list",
        "- 1\n": r"the file must hold a mapping",
    }
    for text, match in cases.items():
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(TourError, match=rf"{path}: {match}"):
            load_tour(path)
    with pytest.raises(TourError, match=r"cannot read the tour file"):
        load_tour(tmp_path / "missing.yaml")
    far = Tour(np.array([[0.3, 0.4], [0.9, 0.0]]), name="far")
    with pytest.raises(TourError, match=r"tour 'far', point 2: point \(0\.9, 0\) m is out of "
                                        r"reach"):
        run_tour(UARM3, ROLES, far, ptp_simulator(UARM3, ROLES, GAINS))


def test_cli_json_table_plot_progress_and_exit_codes(tmp_path, capsys):
    path = tmp_path / "two.yaml"
    path.write_text("name: two\npoints: [[0.46, 0.36], [0.24, -0.41], [0.6, -0.3]]\n")
    base = [str(path), "--arm", "config/arms/uarm3.yaml", "--active", "1", "--gains",
            "config/gains/table4_11.yaml"]
    assert main(base + ["--json"]) == EXIT_DONE
    data = json.loads(capsys.readouterr().out)
    assert data["sequences"] == {"S1": "{3,2,1}", "S2": "{2,3,1}"} and data["dt_s"] == 0.001
    assert [m["from"] for m in data["motions"]] == [1, 2]
    assert data["motions"][1]["energy"] == pytest.approx({"{3,2,1}": 575.1, "{2,3,1}": 788.6},
                                                         abs=0.05)
    assert data["motions"][1]["chosen"] == "{2,3,1}" and data["motions"][1]["wrong"] is True
    assert data["wrong_choices"] == 1 and data["ik_rule"] == ["nearest"]
    plot = tmp_path / "tour.png"
    assert main(base + ["--plot", str(plot), "--progress"]) == EXIT_DONE
    out = capsys.readouterr()
    assert "wrong choices: 1 of 2 motions compared (2 to 3)" in out.out
    assert "run 4/4: done" in out.err and plot.stat().st_size > 10_000
    path.write_text("points: [[0.46, 0.36], [0.9, 0.0]]\n")
    assert main(base) == EXIT_USAGE
    assert "tour: tour 'two', point 2: point (0.9, 0) m is out of reach" in capsys.readouterr().err
    assert main(base[:1] + ["--arm", "config/arms/uarm3.yaml", "--active", "9"]) == EXIT_USAGE
    # set A's diverging run makes the exit status 1 (its motion 11 to 12 alone, to keep it short)
    set_a = load_tour(SET_A)
    start = np.degrees(tour_configurations(UARM3, ROLES, set_a)[10].q)
    path.write_text(f"points: {set_a.points[10:12].tolist()}\nstart_deg: {start.tolist()}\n")
    assert main(base) == EXIT_RUNS_FAILED
    assert "1 run(s) did not reach every set-point: motion 1 to 2 {2,3,1}" in \
        capsys.readouterr().err
