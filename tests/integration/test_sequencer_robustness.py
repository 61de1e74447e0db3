"""The real sequencer node against what users and attackers send (issue 13): a burst of 1000
commands all accounted for, and a seeded fuzz of 3000 generated commands (grammar-aware,
mutated and random) every one of which is answered, with the p99 time of a rejection in the
sequencer stated. The node runs alone in real time (no controller: accepted motions fail on
their answer timeout, and ``abort()`` clears the queue now and then); a user's node beside
it publishes and collects the statuses. Waits are on conditions with timeouts."""

from __future__ import annotations

import itertools
import random
import string
import time
from typing import Any

import pytest
from rclpy.node import Node
from std_msgs.msg import String

from uarm_msgs_py.names import SEQUENCER_COMMAND, SEQUENCER_STATUS
from uarm_msgs_py.qos import COMMAND_QOS, STATUS_QOS
from uarm_msgs_py.status import State, StatusEvent, client_id, parse_status, tag_command
from uarm_ros.nodes.bringup import Graph
from uarm_ros.sequencing.validate import BUILDERS

_ids = itertools.count(1)


class User:
    """A node beside the sequencer: publishes tagged commands, keeps every status by tag."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self.node = Node(f"fuzz_user_{next(_ids)}", context=graph.context)
        self.by_client: dict[str, list[StatusEvent]] = {}
        self.first_at: dict[str, float] = {}
        self.node.create_subscription(String, SEQUENCER_STATUS, self._on_status, STATUS_QOS)
        self.pub = self.node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
        graph.executor.add_node(self.node)
        assert graph.spin_until(lambda: self.pub.get_subscription_count() > 0, timeout=30)

    def _on_status(self, msg: String) -> None:
        event = parse_status(msg.data)
        c = client_id(event.command)
        if c is not None:
            self.by_client.setdefault(c, []).append(event)
            self.first_at.setdefault(c, time.perf_counter())

    def publish(self, text: str, client: str) -> str:
        self.pub.publish(String(data=tag_command(text, client)))
        return client

    def end(self, client: str) -> StatusEvent | None:
        return next((e for e in self.by_client.get(client, ()) if e.terminal), None)


@pytest.fixture
def alone(ctx):
    graph = Graph(["sequencer"], context=ctx, overrides={"sequencer": {"rate_hz": 200.0}})
    user = User(graph)
    try:
        yield graph, user
    finally:
        graph.close()
        user.node.destroy_node()


def test_a_burst_of_1000_commands_is_all_accounted_for(alone):
    """Issue 13, reproduction 5: 500 commands published in 0.03 s reached the sequencer as
    467 (a keep-last 100 queue). 1000 now, half valid, half not, published in one loop: every
    one answered and ended, the valid ones succeeded in order, the others rejected."""
    graph, user = alone
    sent = []
    t0 = time.perf_counter()
    for k in range(1000):
        text = "wait(1ms)" if k % 2 == 0 else f"ptp({k}, 0)"
        sent.append((user.publish(text, f"burst{k}"), k % 2 == 0))
    publish_s = time.perf_counter() - t0
    assert graph.spin_until(lambda: all(user.end(c) is not None for c, _ in sent), timeout=120), \
        f"{sum(user.end(c) is None for c, _ in sent)} of 1000 without an end"
    for c, valid in sent:
        assert user.end(c).state is (State.SUCCEEDED if valid else State.REJECTED), c
    ids = [user.end(c).id for c, valid in sent if valid]
    assert ids == sorted(ids) and len(set(ids)) == 500
    print(f"\nburst: 1000 commands published in {publish_s * 1e3:.0f} ms, all answered")


# ---------------------------------------------------------------- the fuzz
_NAMES = sorted(BUILDERS) + ["ptpp", "x", "abort_", "Seq", "_"]
_WORDS = ["vsc", "pid", "cubic", "quintic", "x", "y", "A", "P", "AP", "P1", "nan", "inf"]
_UNITS = ["", "", "", "deg", "rad", "s", "ms", "m", "cm", "mm", "kg", "e"]
_KEYS = ["sequence", "gamma", "p", "eps", "kp", "period", "amplitude", "center", "duration",
         "joint", "profile", "zzz"]


def _number(rng: random.Random) -> str:
    value = rng.choice([rng.uniform(-200, 200), rng.randint(-5, 5), 1e308, 1e-300, 0.0, 2e6,
                        rng.uniform(0, 1e-3), 4096])
    text = rng.choice([f"{value:g}", f"{value}", f"{value:.3e}"])
    return text + rng.choice(_UNITS)


def _value(rng: random.Random, depth: int) -> str:
    kind = rng.random()
    if depth < 6 and kind < 0.25:
        return _call(rng, depth + 1)
    if depth < 6 and kind < 0.4:
        return "[" + ", ".join(_value(rng, depth + 1) for _ in range(rng.randint(0, 4))) + "]"
    if kind < 0.55:
        return rng.choice(_WORDS)
    return _number(rng)


def _call(rng: random.Random, depth: int = 0) -> str:
    name = rng.choice(_NAMES)
    args = [_value(rng, depth) for _ in range(rng.randint(0, 5))]
    if rng.random() < 0.3:
        args.append(f"{rng.choice(_KEYS)}={_value(rng, depth)}")
    return f"{name}({', '.join(args)})"


def _valid(rng: random.Random, depth: int = 0) -> str:
    """A command of the language valid on the UARM (3APP, +-120 deg)."""
    def angle() -> str:
        return f"{rng.uniform(-110, 110):.1f}"

    kind = rng.randrange(9 if depth < 3 else 7)
    if kind == 0:
        return f"ptp({angle()}, {angle()}, {angle()})"
    if kind == 1:
        return f"move({rng.randint(1, 3)}, {angle()}, {rng.uniform(0.1, 3):.2f}s)"
    if kind == 2:
        return f"{rng.choice(['lock', 'unlock'])}({rng.choice(['2', '3', '2, 3'])})"
    if kind == 3:
        return f"wait({rng.randint(1, 50)}ms)"
    if kind == 4:
        return f"controller({rng.choice(['vsc', 'pid'])})"
    if kind == 5:
        return f"gains(P, gamma={rng.uniform(1, 20):.2f}, eps={rng.uniform(0.01, 1):.2f})"
    if kind == 6:
        return f"trajectory({rng.choice(['cubic', 'quintic', 'linear', 'setpoint'])})"
    if kind == 7:
        return "seq(" + ", ".join(_valid(rng, depth + 1) for _ in range(rng.randint(1, 4))) + ")"
    return f"par(wait({rng.randint(1, 9)}ms), {_valid(rng, depth + 1)})"


def _mutate(rng: random.Random, text: str) -> str:
    chars = list(text)
    alphabet = string.printable.replace("\x0b", "").replace("\x0c", "") + "\uff19\u00e9\u202e\x1b\x7f"
    for _ in range(rng.randint(1, 4)):
        op = rng.random()
        i = rng.randint(0, len(chars))
        if op < 0.4:
            chars.insert(i, rng.choice(alphabet))
        elif op < 0.7 and chars:
            del chars[min(i, len(chars) - 1)]
        elif chars:
            chars[min(i, len(chars) - 1)] = rng.choice(alphabet)
    return "".join(chars)


def fuzz_texts(seed: int, n: int) -> list[str]:
    """``n`` command texts: valid ones, grammar-aware random ones, mutations of either,
    random characters, huge lists and deep nestings. No
    NUL (rclpy cuts a text there, with its client id: ``send`` refuses it, tested apart)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.3:
            text = "; ".join(_valid(rng) for _ in range(rng.randint(1, 2)))
        elif r < 0.5:
            text = "; ".join(_call(rng) for _ in range(rng.randint(1, 3)))
        elif r < 0.7:
            text = _mutate(rng, rng.choice([_call, _valid])(rng))
        elif r < 0.9:
            text = "".join(chr(rng.choice([rng.randint(1, 127), rng.randint(1, 0x2FFF)]))
                           for _ in range(rng.randint(0, 200)))
        elif r < 0.95:
            text = "lock(" + "2," * rng.randint(100, 6000) + "2)"
        else:
            d = rng.randint(20, 500)
            text = "seq(" * d + "wait(0.05)" + ")" * d
        out.append(text.replace("\x00", ""))
    return out


def _percentile(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


def test_a_seeded_fuzz_of_3000_commands_gets_every_one_answered(alone):
    graph, user = alone
    seq: Any = graph["sequencer"]
    handling: dict[str, float] = {}
    submit = seq.commands.submit

    def timed(text: str) -> int:
        t0 = time.perf_counter()
        try:
            return submit(text)
        finally:
            c = client_id(text)
            if c is not None:
                handling[c] = time.perf_counter() - t0

    seq.commands.submit = timed
    texts = fuzz_texts(seed=2026, n=3000)
    sent: dict[str, float] = {}
    for k, text in enumerate(texts):
        c = f"fz{k}"
        sent[c] = time.perf_counter()
        user.publish(text, c)
        assert graph.spin_until(lambda c=c: c in user.first_at, timeout=30), \
            f"no answer to fuzz text {k}: {text[:200]!r}"
        if k % 50 == 49:                               # the queue's accepted motions go
            user.publish("abort()", f"abort{k}")
            assert graph.spin_until(lambda k=k: user.end(f"abort{k}") is not None, timeout=30)
    first = {c: user.by_client[c][0] for c in sent}
    rejected = [c for c, e in first.items() if e.state is State.REJECTED]
    accepted = [c for c, e in first.items() if e.state is State.ACCEPTED]
    assert len(rejected) + len(accepted) == len(texts)          # nothing else comes first
    reject_us = [1e6 * handling[c] for c in rejected]
    latency_ms = [1e3 * (user.first_at[c] - sent[c]) for c in rejected]
    p50, p99, worst = (_percentile(reject_us, q) for q in (0.5, 0.99, 1.0))
    slowest = max(rejected, key=lambda c: handling[c])
    print(f"\nfuzz (seed 2026): {len(texts)} commands, {len(rejected)} rejected, "
          f"{len(accepted)} accepted; rejection in the sequencer p50 {p50:.0f} us, "
          f"p99 {p99:.0f} us, max {worst:.0f} us; publish to status p99 "
          f"{_percentile(latency_ms, 0.99):.1f} ms; slowest: "
          f"{texts[int(slowest[2:])][:60]!r} ({len(texts[int(slowest[2:])])} characters)")
    assert len(rejected) > 1000 and len(accepted) > 100
    # a rejection costs milliseconds (before the limits: up to 23 s for one text); measured
    # p99 1-3 ms on a quiet machine and 10 ms at load 5-10 on the 2 cores, so the bound is
    # a wide one that only a rejection whose work grows with the input can break (the max is
    # the scheduler's: a preempted call)
    assert p99 < 50_000
    # the node still serves: a valid command runs to its end
    c = user.publish("wait(0.01)", "after")
    assert graph.spin_until(lambda: user.end(c) is not None, timeout=30)
    assert user.end(c).state is State.SUCCEEDED
    assert seq.refused_messages == 0
