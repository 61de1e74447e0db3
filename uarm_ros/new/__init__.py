"""The code-generation tool of section 4.8.2: a new control object's package skeleton from a
template, ``python -m uarm_ros.new control-law NAME [--dir D]`` (also ``chain-element`` and
``trajectory``). It writes ``D/NAME/``::

    pyproject.toml        # the package, and the two lines that put the object in the library:
                          #   [project.entry-points."uarm_ros.control_laws"]
                          #   NAME = "NAME.object:Class"
    README.md             # what to fill in, how to install and select it
    NAME/__init__.py
    NAME/object.py        # the class: documented methods, PARAMS with units and ranges
    tests/test_NAME.py    # found through the library, run in the simulation loop

Then ``pip install -e D/NAME`` and select it by name: ``controller(NAME)`` (a law),
``controller(vsc, torque_limiter, NAME)`` (an element), or the trajectory objects' entry.
NAME: lowercase letters, digits and _ (a Python package and the object's name), not a
built-in's name. Imports no rclpy.
"""

from __future__ import annotations

import argparse
import keyword
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from uarm_ros.control.library import GROUPS, Library
from uarm_ros.new import templates

NAME = re.compile(r"[a-z][a-z0-9_]*")


class GeneratorError(ValueError):
    """The generator cannot write the package: the message says why and what is allowed."""


@dataclass(frozen=True)
class Kind:
    """One kind of control object the generator writes."""

    library: str          # the library's kind (GROUPS key)
    source: str           # the class template
    test: str             # the test template
    select: str           # how a user selects it, for the README


KINDS = {
    "control-law": Kind("control_laws", templates.LAW, templates.LAW_TEST,
                        "controller($name)  // in a command; or chain: [$name, torque_limiter] "
                        "in the controller's section of config/uarm.yaml"),
    "chain-element": Kind("chain", templates.ELEMENT, templates.ELEMENT_TEST,
                          "controller(vsc, torque_limiter, $name)  // after the law, in order"),
    "trajectory": Kind("trajectories", templates.TRAJECTORY, templates.TRAJECTORY_TEST,
                       "trajectory($name) or trajectory($name(dwell=0.5))  // in a command; "
                       "move(1, 30, 2, $name) for one motion; or profile: $name in the "
                       "trajectory node's section of config/uarm.yaml"),
}


def class_name(name: str) -> str:
    """``my_law`` -> ``MyLaw``."""
    return "".join(part.capitalize() for part in name.split("_") if part) or "Object"


def generate(kind: str, name: str, directory: str | Path = ".") -> list[Path]:
    """Write the package of a new ``kind`` object ``name`` into ``directory/name``; the
    files written. GeneratorError for a bad kind or name, or an existing folder."""
    spec = KINDS.get(kind)
    if spec is None:
        raise GeneratorError(f"kind {kind!r}; allowed: {', '.join(KINDS)}")
    if not NAME.fullmatch(name) or keyword.iskeyword(name):
        raise GeneratorError(f"name {name!r}: use lowercase letters, digits and _, starting with "
                             "a letter (it names the Python package and the object)")
    builtins = Library(lambda group: []).names(spec.library)
    if name in builtins:
        raise GeneratorError(f"name {name!r} is a built-in {kind} ({', '.join(builtins)}); "
                             "choose another")
    root = Path(directory) / name
    if root.exists():
        raise GeneratorError(f"{root} exists; the generator writes a new folder only")
    subs = {"name": name, "Class": class_name(name), "dist": "uarm-" + name.replace("_", "-"),
            "group": GROUPS[spec.library], "kind": kind}
    subs["select"] = templates.fill(spec.select, subs)
    files = {
        root / "pyproject.toml": templates.PYPROJECT,
        root / "README.md": templates.README,
        root / name / "__init__.py": templates.INIT,
        root / name / "object.py": spec.source,
        root / "tests" / f"test_{name}.py": spec.test,
    }
    for path, text in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(templates.fill(text, subs))
    return list(files)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uarm_ros.new",
        description="Write the package skeleton of a new control object (section 4.8.2).")
    parser.add_argument("kind", choices=list(KINDS), help="what to create")
    parser.add_argument("name", help="its name (lowercase letters, digits, _)")
    parser.add_argument("--dir", default=".", help="the folder to write NAME/ into (default .)")
    args = parser.parse_args(argv)
    try:
        files = generate(args.kind, args.name, args.dir)
    except GeneratorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    root = files[0].parent
    print(f"wrote {len(files)} files into {root}:")
    for f in files:
        print(f"  {f.relative_to(root)}")
    print(f"next: fill in {args.name}/object.py, then\n  pip install -e {root}\n"
          f"  python -m pytest {root / 'tests'}")
    return 0
