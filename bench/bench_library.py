"""Cost of switching the controller's chain (section 4.8.2's run-time selection).

Run: .venv/bin/python bench/bench_library.py   (figures quoted in README.md)
Prints microseconds per call, best of several repeats: the scan of the installed entry
points (what finding a plug-in's name costs once: the controller node does it when the
mode request arrives, not in a cycle), and what the controller does at the start of the
cycle that applies a switch (MessageDriver.select: the law source, the elements built, the
probe of one update each), for a built-in chain and for a plug-in law with a plug-in element
(the test plug-ins of tests/control/plugins.py, their classes already loaded).
"""

from __future__ import annotations

import sys
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.control import plugins  # noqa: E402
from uarm_msgs_py.mode import ObjectItem, parse_object  # noqa: E402
from uarm_ros.control.gains import GainsTable  # noqa: E402
from uarm_ros.control.library import Library, PluginLaws, installed_entry_points, probe  # noqa: E402
from uarm_ros.model import JointRoles  # noqa: E402


def best(stmt, number: int, repeat: int = 7) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def main() -> None:
    gains = GainsTable.from_files(str(ROOT / "config" / "gains" / "table4_11.yaml"))
    roles = JointRoles.parse("3APP", n=3)
    motion = roles.motion(controlled=roles.active)
    q = np.zeros(3)
    lib = Library(plugins.entry_points)
    for name in ("zero",):
        lib.spec("control_laws", name)
    lib.spec("chain", "scale")

    def switch(law: ObjectItem, items: tuple[ObjectItem, ...]) -> None:
        laws = lib.law_source(law, gains)
        built = lib.elements(items, roles.n_a)
        probe(laws if isinstance(laws, PluginLaws) else None, built, motion, 0.0, q, q)

    limiter = (parse_object("torque_limiter(limit=15)"),)
    plug = (parse_object("scale(factor=0.5)"), *limiter)
    rows = [
        ("scan of the installed entry points (one group)",
         best(lambda: list(installed_entry_points("uarm_ros.control_laws")), 20)),
        ("switch to pid, torque_limiter (built-ins)",
         best(lambda: switch(ObjectItem("pid"), limiter), 2000)),
        ("switch to a plug-in law, plug-in element, torque_limiter",
         best(lambda: switch(ObjectItem("zero", (("kp", 7.0),)), plug), 2000)),
    ]
    for what, s in rows:
        print(f"{what:60s} {s * 1e6:9.1f} us")


if __name__ == "__main__":
    main()
