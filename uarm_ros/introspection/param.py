"""``python -m uarm_ros.param``: ``ros2 param`` over the standard parameter services.

::

    python -m uarm_ros.param list controller            # names (-v: type, description)
    python -m uarm_ros.param get controller rate_hz     # the value, as YAML
    python -m uarm_ros.param set controller rate_hz 400 # accepted, or the node's reason
    python -m uarm_ros.param dump controller > controller.yaml   # a parameter file

NODE is a node name (``controller`` or ``/controller``). ``set`` reads VALUE as YAML, as
``ros2 param set`` does, and gives it the parameter's declared type where that is exact
(an integer for a double: ``400`` -> 400.0; a list of integers for a double array); a value
the node refuses prints the node's own reason. ``dump`` prints the ROS 2 parameter-file
format that ``--ros-args --params-file`` and ``config/uarm.yaml`` use. Exit status: 0; 1
when the node is not there, has no such parameter or refuses the value; 2 for bad
arguments.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

from uarm_ros.command_line import CommandLineParser
from uarm_ros.introspection.session import Session, ToolError, dump_yaml, session

EXAMPLES = """examples:
  python -m uarm_ros.param list controller -v
  python -m uarm_ros.param get controller rate_hz
  python -m uarm_ros.param set controller rate_hz 400
  python -m uarm_ros.param dump controller > controller.yaml"""

_TYPE_NAMES = {0: "not set", 1: "bool", 2: "integer", 3: "double", 4: "string",
               5: "byte array", 6: "bool array", 7: "integer array", 8: "double array",
               9: "string array"}


def build_parser() -> argparse.ArgumentParser:
    p = CommandLineParser(prog="python -m uarm_ros.param", epilog=EXAMPLES,
                          description="List, get, set and dump a node's parameters (the "
                                      "ros2 param verbs, over the parameter services).")
    common = CommandLineParser(add_help=False)
    common.add_argument("--timeout", type=float, default=5.0, metavar="S",
                        help="wait S seconds for the node's services and answers (default 5)")
    sub = p.add_subparsers(dest="verb", required=True)
    ls = sub.add_parser("list", help="a node's parameter names", parents=[common],
                        epilog="example: python -m uarm_ros.param list controller -v")
    ls.add_argument("node")
    ls.add_argument("-v", "--describe", action="store_true",
                    help="each parameter's type, description and constraints too")
    get = sub.add_parser("get", help="a parameter's value", parents=[common],
                         epilog="example: python -m uarm_ros.param get controller rate_hz")
    get.add_argument("node")
    get.add_argument("name")
    st = sub.add_parser("set", help="set a parameter (the node may refuse, with its reason)",
                        parents=[common],
                        epilog="example: python -m uarm_ros.param set controller rate_hz 400")
    st.add_argument("node")
    st.add_argument("name")
    st.add_argument("value", help="a YAML value: 400, 0.5, true, vsc, '[1.0, 2.0]'")
    dump = sub.add_parser("dump", help="every parameter as a ROS 2 parameter file",
                          parents=[common],
                          epilog="example: python -m uarm_ros.param dump controller")
    dump.add_argument("node")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        print(f"param: --timeout {args.timeout}: must be > 0 s", file=sys.stderr)
        return 2
    try:
        with session("param") as s:
            client = ParamClient(s, args.node, args.timeout)
            return {"list": _list, "get": _get, "set": _set, "dump": _dump}[args.verb](
                client, args)
    except ToolError as exc:
        print(f"param: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:                  # | head
        return 0


# ------------------------------------------------------------------ values
def from_parameter_value(v: Any) -> Any:
    """An rcl_interfaces ParameterValue as a Python value."""
    kind = v.type
    fields = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
              5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
              8: "double_array_value", 9: "string_array_value"}
    if kind == 0:
        return None
    value = getattr(v, fields[kind])
    return list(value) if kind >= 5 else value


def to_parameter_value(value: Any, declared: int) -> Any:
    """A Python value as a ParameterValue of the ``declared`` type where that is exact
    (module docstring); its own type otherwise (the node then says what it expects)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    def is_int(x: Any) -> bool:
        return isinstance(x, int) and not isinstance(x, bool)

    if declared == 3 and is_int(value):
        value = float(value)
    if declared == 8 and isinstance(value, list) and all(is_int(x) or isinstance(x, float)
                                                         for x in value):
        value = [float(x) for x in value]
    if isinstance(value, bool):
        kind = "bool"
    elif is_int(value):
        kind = "int"
    elif isinstance(value, float):
        kind = "float"
    elif isinstance(value, str):
        kind = "str"
    elif isinstance(value, list) and value:
        first = value[0]
        base = "bool" if isinstance(first, bool) else "int" if is_int(first) else \
            "float" if isinstance(first, float) else "str" if isinstance(first, str) else ""
        if not base or not all(type(x) is type(first) for x in value):
            raise ToolError(f"value {value!r}: a list parameter holds one type (all bool, "
                            "all integers, all numbers or all strings)")
        kind = base + "[]"
    else:
        raise ToolError(f"value {value!r}: expected a bool, number, string or a non-empty list "
                        "of one of them")
    ptype, field = {
        "bool": (ParameterType.PARAMETER_BOOL, "bool_value"),
        "int": (ParameterType.PARAMETER_INTEGER, "integer_value"),
        "float": (ParameterType.PARAMETER_DOUBLE, "double_value"),
        "str": (ParameterType.PARAMETER_STRING, "string_value"),
        "bool[]": (ParameterType.PARAMETER_BOOL_ARRAY, "bool_array_value"),
        "int[]": (ParameterType.PARAMETER_INTEGER_ARRAY, "integer_array_value"),
        "float[]": (ParameterType.PARAMETER_DOUBLE_ARRAY, "double_array_value"),
        "str[]": (ParameterType.PARAMETER_STRING_ARRAY, "string_array_value")}[kind]
    pv = ParameterValue(type=ptype)
    setattr(pv, field, value)
    return pv


# ------------------------------------------------------------------ the client
class ParamClient:
    """The parameter services of one node."""

    def __init__(self, s: Session, node: str, timeout: float) -> None:
        from rcl_interfaces.srv import (
            DescribeParameters,
            GetParameters,
            ListParameters,
            SetParameters,
        )

        self.s, self.timeout = s, timeout
        self.fqn = node if node.startswith("/") else f"/{node}"
        self.clients = {name: s.node.create_client(srv, f"{self.fqn}/{name}")
                        for name, srv in (("list_parameters", ListParameters),
                                          ("get_parameters", GetParameters),
                                          ("set_parameters", SetParameters),
                                          ("describe_parameters", DescribeParameters))}
        if not s.spin_until(lambda: all(c.service_is_ready() for c in self.clients.values()),
                            timeout):
            names = sorted(f"{ns.rstrip('/')}/{n}"
                           for n, ns in s.node.get_node_names_and_namespaces()
                           if not n.startswith("_"))
            raise ToolError(f"no node {self.fqn} with parameter services within {timeout:g} s; "
                            f"nodes now: {names}")

    def call(self, service: str, request: Any) -> Any:
        future = self.clients[service].call_async(request)
        if not self.s.spin_until(future.done, self.timeout):
            raise ToolError(f"{self.fqn}/{service}: no answer within {self.timeout:g} s")
        return future.result()

    def names(self) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        return sorted(self.call("list_parameters", ListParameters.Request()).result.names)

    def describe(self, names: Sequence[str]) -> list[Any]:
        from rcl_interfaces.srv import DescribeParameters

        return list(self.call("describe_parameters",
                              DescribeParameters.Request(names=list(names))).descriptors)

    def get(self, names: Sequence[str]) -> list[Any]:
        from rcl_interfaces.srv import GetParameters

        values = self.call("get_parameters", GetParameters.Request(names=list(names))).values
        return [from_parameter_value(v) for v in values]

    def require(self, name: str) -> Any:
        """The descriptor of ``name``; ToolError listing the parameters when there is none."""
        names = self.names()
        if name not in names:
            raise ToolError(f"{self.fqn} has no parameter {name!r}; it has: {', '.join(names)}")
        return self.describe([name])[0]

    def set(self, name: str, value: Any) -> tuple[bool, str]:
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        declared = self.require(name).type
        param = Parameter(name=name, value=to_parameter_value(value, declared))
        result = self.call("set_parameters",
                           SetParameters.Request(parameters=[param])).results[0]
        return bool(result.successful), str(result.reason)


# ------------------------------------------------------------------ verbs
def _list(c: ParamClient, args: argparse.Namespace) -> int:
    names = c.names()
    if not args.describe:
        for name in names:
            print(name)
        return 0
    for d in c.describe(names):
        extra = []
        if d.read_only and "read-only" not in d.additional_constraints:
            extra.append("read-only")
        if d.additional_constraints:
            extra.append(d.additional_constraints)
        for r in list(d.floating_point_range) + list(d.integer_range):
            extra.append(f"range [{r.from_value:g}, {r.to_value:g}]")
        tail = f" ({'; '.join(extra)})" if extra else ""
        print(f"{d.name} [{_TYPE_NAMES.get(d.type, d.type)}]: {d.description}{tail}")
    return 0


def _get(c: ParamClient, args: argparse.Namespace) -> int:
    c.require(args.name)
    (value,) = c.get([args.name])
    print(dump_yaml(value, flow=True).removesuffix("\n...") if not isinstance(value, str)
          else value)
    return 0


def _set(c: ParamClient, args: argparse.Namespace) -> int:
    import yaml

    try:
        value = yaml.safe_load(args.value)
    except yaml.YAMLError as exc:
        raise ToolError(f"value {args.value!r}: not YAML ({exc})") from None
    ok, reason = c.set(args.name, value)
    if not ok:
        raise ToolError(f"{c.fqn} refused {args.name} = {args.value}: {reason or 'no reason given'}")
    print(f"set {c.fqn} {args.name} = {dump_yaml(value, flow=True).removesuffix(chr(10) + '...')}")
    return 0


def _dump(c: ParamClient, args: argparse.Namespace) -> int:
    names = c.names()
    values = dict(zip(names, c.get(names), strict=True))
    print(dump_yaml({c.fqn: {"ros__parameters": values}}))
    return 0
