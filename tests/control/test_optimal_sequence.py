"""Section 4.6: the transition tree, its counts (4.43)/(4.44), the costs (4.42), Example 4.3."""

from __future__ import annotations

import math
from itertools import permutations

import numpy as np
import pytest

from tests.control.ideal_plant import rk4_step
from uarm_ros.analysis.coupling import coupling_stats, rho_tau
from uarm_ros.control import JointController, SetPoint, load_gains
from uarm_ros.control.errors import SequenceError
from uarm_ros.control.optimal_sequence import (
    averaged_torque_coupling,
    optimal_sequence,
    parse_sequence,
    phase_motions,
    transition_tree,
    tree_counts,
)
from uarm_ros.model import Arm, JointRoles, Strategy

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES = JointRoles.parse("3APP")          # Example 4.3: I_a = {1}, I_p = {2, 3}
Q0 = np.zeros(3)
QD = np.deg2rad([90.0, 90.0, 90.0])


def brute_force(n_a, n_p):
    """Every ordering of the passive joints, cut into groups of n_a (the last one smaller):
    distinct sequences of groups (r), distinct configurations reached (c), phases (f)."""
    sequences, configurations = set(), set()
    for perm in permutations(range(n_p)):
        groups = tuple(frozenset(perm[k:k + n_a]) for k in range(0, n_p, n_a))
        sequences.add(groups)
        done = frozenset()
        configurations.add(done)
        for g in groups:
            done = done | g
            configurations.add(done)
    phases = math.ceil(n_p / n_a) + 1
    return phases, len(configurations) + 1, len(sequences)      # + 1: q^d after the A motion


CASES = [(n_a, n_p) for n_a in (1, 2, 3) for n_p in range(0, 7) if n_a + n_p >= 2]


@pytest.mark.parametrize("n_a, n_p", CASES)
def test_counts_against_brute_force_and_the_tree(n_a, n_p):
    """f, c, r of (4.43)/(4.44) (as corrected in optimal_sequence's docstring) equal the
    brute-force enumeration and the tree that the search walks."""
    f, c, r = brute_force(n_a, n_p)
    counts = tree_counts(n_a, n_p)
    assert (counts.phases, counts.configurations, counts.ways) == (f, c, r)
    tree = transition_tree(JointRoles(n_a + n_p, tuple(range(n_a))))
    assert tree.counts() == counts
    assert len(tree.paths()) == r


def test_the_4_link_example_of_figure_4_10():
    """n_a = 1, n = 4: 'f = 4 phases ... nine different configurations, and six possible
    ways'. The sentence that follows ('2^n + 1 ... n!') is wrong: 2^4 + 1 = 17 and 4! = 24;
    the right counts are 2^(n-1) + 1 = 2^n_p + 1 and (n-1)! = n_p!, as stated after (4.43)."""
    counts = tree_counts(1, 3)
    assert (counts.phases, counts.configurations, counts.ways) == (4, 9, 6)
    assert counts.configurations != 2**4 + 1 and counts.ways != math.factorial(4)
    for n in range(2, 8):
        k = tree_counts(1, n - 1)
        assert (k.phases, k.configurations, k.ways) == (n, 2 ** (n - 1) + 1, math.factorial(n - 1))


def test_printed_4_44_r_is_a_product_not_a_difference():
    """(4.44) prints r as the difference of two products which are equal when
    n_p = k1 n_a + k2 (it would give r = 0); r is either product."""
    for n_a, n_p in ((2, 5), (3, 7), (2, 7)):
        k1, k2 = divmod(n_p, n_a)
        first = math.prod(math.comb(n_p - j * n_a, n_a) for j in range(k1))
        second = math.prod(math.comb((k1 - j) * n_a + k2, n_a) for j in range(k1))
        assert first == second == tree_counts(n_a, n_p).ways > 0


def test_tree_structure_p_then_ap_then_a():
    """Figure 4.9: P...P-(AP)-A; with n_a = 2, n_p = 3: one P of 2 joints, one AP of 1."""
    tree = transition_tree(JointRoles(5, (0, 1)))
    path = tree.paths()[0]
    assert [tr.strategy for tr in path] == [Strategy.P, Strategy.AP, Strategy.A]
    assert [len(tr.group) for tr in path] == [2, 1, 2]


def test_example_4_3_costs_of_both_sequences():
    """Example 4.3, [0,0,0] -> [90,90,90] deg. Active joint 1 only, and M does not depend on
    q1, so (4.42)'s average is rho_tau^2 itself: each cost is computed here independently
    from rho_tau (3.37) of uarm_ros.analysis at the four configurations. The A transition
    costs 0 (section 4.6).

    Result: {3,2,1} costs 0.0816 and {2,3,1} 0.1537, so the cost favours {3,2,1}; the text
    says {2,3,1} is optimal for this pair (its Figure 4.12 numbers are lost), but its
    Table 4.12 are the timings of executing {2,3,1} (see the energy test below)."""
    d = np.deg2rad

    def inv(q, joint):
        return 1.0 / rho_tau(UARM3, d(q), (0,), (joint - 1,)) ** 2

    c231 = [inv([0, 0, 0], 2) + inv([0, 90, 0], 2), inv([0, 90, 0], 3) + inv([0, 90, 90], 3), 0.0]
    c321 = [inv([0, 0, 0], 3) + inv([0, 0, 90], 3), inv([0, 0, 90], 2) + inv([0, 90, 90], 2), 0.0]
    res = optimal_sequence(UARM3, ROLES, Q0, QD)
    by_label = {s.label(): s for s in res.alternatives}
    assert set(by_label) == {"{3,2,1}", "{2,3,1}"} and res.complete
    np.testing.assert_allclose(by_label["{2,3,1}"].costs, c231, rtol=1e-12)
    np.testing.assert_allclose(by_label["{3,2,1}"].costs, c321, rtol=1e-12)
    assert by_label["{3,2,1}"].cost == pytest.approx(0.08157, abs=1e-5)
    assert by_label["{2,3,1}"].cost == pytest.approx(0.15366, abs=1e-5)
    assert res.best.label() == "{3,2,1}" and res.best.joints == [[3], [2], [1]]
    assert res.alternatives[0] == res.best
    assert res.cost_of([(1,), (2,), (0,)]) == pytest.approx(sum(c231), rel=1e-12)
    # (4.42) read with rho_tau instead of rho_tau^2: 0.503 vs 0.603, the same choice
    one = {label: sum(1.0 / rho_tau(UARM3, d(q), (0,), (j - 1,)) for q, j in pairs)
           for label, pairs in (("{3,2,1}", [([0, 0, 0], 3), ([0, 0, 90], 3), ([0, 0, 90], 2),
                                              ([0, 90, 90], 2)]),
                                ("{2,3,1}", [([0, 0, 0], 2), ([0, 90, 0], 2), ([0, 90, 0], 3),
                                              ([0, 90, 90], 3)]))}
    assert one["{3,2,1}"] == pytest.approx(0.5031, abs=1e-4)
    assert one["{2,3,1}"] == pytest.approx(0.6034, abs=1e-4)


def _run_sequence(sequence, gains, q_goal, duration=9.0, dt=1e-3, lock_deg=0.02):
    """P-P-A on the ideal plant: lock each passive joint within lock_deg, then the next phase
    from the state left; energy (4.45) = sum over steps of |tau_1|."""
    motions = phase_motions(ROLES, parse_sequence(ROLES, sequence))
    ctl = JointController(UARM3, motions[0], gains.law(motions[0], phase=1), q=Q0)
    q, qd = Q0.copy(), np.zeros(3)
    phase, energy, reach = 0, 0.0, {}
    for k in range(int(round(duration / dt))):
        m = ctl.motion
        out = ctl.compute(k * dt, q, qd, SetPoint(q_goal[list(m.controlled)]).sample(k * dt))
        energy += abs(out.tau[0])
        free = sorted(set(m.roles.active) | set(m.unlocked))
        q, qd = rk4_step(UARM3, q, qd, out.tau, free, dt)
        if m.strategy is Strategy.P and abs(np.rad2deg(q[m.unlocked[0]] - q_goal[m.unlocked[0]])) \
                < lock_deg:
            reach[m.unlocked[0] + 1] = (k + 1) * dt
            qd[m.unlocked[0]] = 0.0
            phase += 1
            nxt = motions[phase]
            ctl.switch(nxt, gains.law(nxt, phase=phase + 1), q=q)
        elif m.strategy is Strategy.A and 1 not in reach and abs(np.rad2deg(q[0] - q_goal[0])) \
                < lock_deg:
            reach[1] = (k + 1) * dt
    return energy, reach, np.rad2deg(q - q_goal)


@pytest.mark.slow
def test_example_4_3_energy_favours_the_same_sequence_as_the_cost():
    """(4.45) at 1 ms on the ideal plant, Table 4.11 gains, 9 s: {3,2,1} spends less than
    {2,3,1} (753.5 vs 981.4 N m here, to 0.5 %), in line with the cost of (4.42) and against
    the text's choice. Executing {2,3,1} reproduces Table 4.12 (joint 2 at 2.15 s, joint 3 at
    4.30 s, joint 1 at 8.70 s; errors 0.0014, 0.0200, 0.0202 deg): 0.05 s, 0.1 s for joint 1
    (the criterion for the active joint is not given), errors within 0.02 deg."""
    gains = load_gains("config/gains/table4_11.yaml")
    w321, _, _ = _run_sequence("3,2,1", gains, QD)
    w231, reach, err = _run_sequence("2,3,1", gains, QD)
    assert w321 < w231
    assert w321 == pytest.approx(753.5, rel=5e-3) and w231 == pytest.approx(981.4, rel=5e-3)
    assert reach[2] == pytest.approx(2.15, abs=0.05) and reach[3] == pytest.approx(4.30, abs=0.05)
    assert reach[1] == pytest.approx(8.70, abs=0.1)
    assert np.all(np.abs(err) <= 0.0201)


def test_average_over_an_active_joint_that_is_not_joint_1():
    """(4.42) over q_a: for a 2-link arm with joint 2 active and joint 1 passive, the
    average over q2 at any q1 is the global torque index (3.38) of uarm_ros.analysis
    (same trapezoid rule over the joint's limits)."""
    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    stats = coupling_stats(arm, (1,), (0,), kind="torque", grid=73)
    value = averaged_torque_coupling(arm, np.deg2rad([30.0, 0.0]), (1,), (0,), grid=73)
    assert value == pytest.approx(stats.global_index, rel=1e-12)


def test_more_active_joints_search_and_phase_motions():
    """A 5-link arm with joints 1, 2 active: three ways (P of 2 joints, AP of 1, A); the
    best is the cheapest of all alternatives, and every phase becomes a valid Motion."""
    arm = Arm.uniform(5)
    roles = JointRoles.parse("5AAPPP")
    res = optimal_sequence(arm, roles, np.zeros(5), np.deg2rad([10, 20, 30, 40, 50]), grid=12)
    assert len(res.alternatives) == 3 and res.counts.ways == 3
    assert res.best.cost == min(s.cost for s in res.alternatives)
    motions = phase_motions(roles, res.best)
    assert [m.strategy for m in motions] == [Strategy.P, Strategy.AP, Strategy.A]
    assert motions[1].controlled == (0,) + res.best.groups[1]     # lowest active joint added


def test_parse_sequence_of_the_cli():
    seq = parse_sequence(ROLES, "2,3,1")
    assert seq.groups == ((1,), (2,), (0,)) and seq.label() == "{2,3,1}"
    assert [m.controlled for m in phase_motions(ROLES, seq)] == [(1,), (2,), (0,)]
    ap = parse_sequence(JointRoles.parse("3APA"), [2, 1, 3])      # Example 4.2: AP then A
    assert ap.strategies == (Strategy.AP, Strategy.A) and ap.label() == "{(2),(1,3)}"


@pytest.mark.parametrize("spec, match", [
    ("2,3", r"sequence \[2, 3\]: expected every joint 1..3 once"),
    ("1,2,3", r"sequence \[1, 2, 3\]: expected every joint 1..3 once: passive joints \[2, 3\]"),
    ("2,2,1", r"expected every joint"),
    ("2;3;1", r"sequence '2;3;1': expected comma-separated joint numbers"),
])
def test_bad_sequences(spec, match):
    with pytest.raises(SequenceError, match=match):
        parse_sequence(ROLES, spec)


def test_bad_ap_active_and_bad_inputs():
    roles = JointRoles.parse("3APA")
    with pytest.raises(SequenceError, match=r"ap_active \[2\]: the AP motion of passive joints "
                                            r"\[2\] needs 1 of the active joints \[1, 3\]"):
        phase_motions(roles, parse_sequence(roles, "2,1,3"), ap_active=(1,))
    with pytest.raises(SequenceError, match=r"q0: expected 3 finite joint angles"):
        optimal_sequence(UARM3, ROLES, [0, 0], QD)
    with pytest.raises(SequenceError, match=r"roles 2AP are for 2 joints, the arm has 3"):
        optimal_sequence(UARM3, JointRoles.parse("2AP"), Q0, QD)
    with pytest.raises(SequenceError, match=r"grid: 1; need an integer number of points >= 2"):
        averaged_torque_coupling(UARM3, Q0, (1,), (0,), grid=1)
    with pytest.raises(SequenceError, match=r"n_a = 0, n_p = 1"):
        tree_counts(0, 1)
    res = optimal_sequence(UARM3, ROLES, Q0, QD)
    with pytest.raises(SequenceError, match=r"not a path of the transition tree"):
        res.cost_of([(0,)])
