"""List, get and set parameters of a running node through its parameter services.

There is no ``ros2 param`` here; this does the same with rclpy's parameter client::

    cnc param list /axis_x
    cnc param get /axis_x kp controller
    cnc param set /axis_x kp 5.0 controller p
    cnc param --timeout 30 get /axis_x kp

``--timeout`` bounds the wait for the node's parameter services and for each answer (default
15 s: a new process must first discover the graph, which took over 5 s on a loaded 2-core
machine running a real-time graph). Values are parsed as YAML (``5.0`` is a double,
``[1, 2]`` a list, ``p`` a string). A rejected change prints the node's reason and makes the
command exit with status 1.
"""

from __future__ import annotations

import math
import sys
import time
import weakref
from collections.abc import Sequence
from typing import Any

import rclpy
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.utilities import try_shutdown

__all__ = ["ParamToolError", "get_parameters", "list_parameters", "set_parameters"]


class ParamToolError(RuntimeError):
    """The node cannot be reached or the request is malformed."""


# One client per (calling node, target), created once and proven to get answers: a fresh
# service client can have its request seen before the server has matched its reply reader,
# and that first reply is then lost. Re-sending a set_parameters request is not harmless (a
# switch would be applied twice), so the round trip is proven with a read-only call first.
_CLIENTS: weakref.WeakKeyDictionary[Node, dict[str, AsyncParameterClient]] = (
    weakref.WeakKeyDictionary())
_PROBE_S = 1.0
CLI_TIMEOUT_S = 15.0


def _client(node: Node, target: str, timeout: float) -> AsyncParameterClient:
    clients = _CLIENTS.setdefault(node, {})
    if target in clients:
        return clients[target]
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=timeout):
        raise ParamToolError(f"node {target} has no parameter services (not running?) "
                             f"after waiting {timeout} s")
    deadline = time.monotonic() + timeout
    while True:  # read-only probe until a reply comes back
        future = client.list_parameters(depth=1)
        _executor_of(node).spin_until_future_complete(future, timeout_sec=_PROBE_S)
        if future.done():
            break
        if time.monotonic() > deadline:
            raise ParamToolError(f"node {target} does not answer on its parameter services "
                                 f"within {timeout} s")
    clients[target] = client
    return client


def _executor_of(node: Node) -> Executor:
    """Return the executor spinning ``node``, adding it to a new one if it has none."""
    if node.executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    return node.executor  # type: ignore[return-value]


def _wait(node: Node, future: Any, what: str, timeout: float) -> Any:
    _executor_of(node).spin_until_future_complete(future, timeout_sec=timeout)
    if not future.done():
        raise ParamToolError(f"{what}: no answer within {timeout} s")
    return future.result()


def list_parameters(node: Node, target: str, *, timeout: float = 5.0) -> list[tuple[str, str]]:
    """Return (name, description) of every parameter of ``target``, sorted by name."""
    client = _client(node, target, timeout)
    names = sorted(_wait(node, client.list_parameters(), "list", timeout).result.names)
    descriptors = _wait(node, client.describe_parameters(names), "describe", timeout).descriptors
    return [(n, d.description) for n, d in zip(names, descriptors, strict=True)]


def get_parameters(node: Node, target: str, names: Sequence[str], *,
                   timeout: float = 5.0) -> dict[str, Any]:
    """Return the values of ``names`` on ``target``.

    Raises:
        ParamToolError: a name is not a parameter of the node.
    """
    client = _client(node, target, timeout)
    values = _wait(node, client.get_parameters(list(names)), "get", timeout).values
    result = {}
    for name, value in zip(names, values, strict=True):
        if value.type == ParameterType.PARAMETER_NOT_SET:
            raise ParamToolError(f"{target} has no parameter {name!r}")
        result[name] = parameter_value_to_python(value)
    return result


def set_parameters(node: Node, target: str, assignments: Sequence[tuple[str, Any]], *,
                   timeout: float = 5.0) -> list[tuple[str, bool, str]]:
    """Set each (name, value) on ``target`` one by one; return (name, accepted, reason)."""
    client = _client(node, target, timeout)
    outcome = []
    for name, value in assignments:
        future = client.set_parameters([Parameter(name, value=value)])
        result = _wait(node, future, f"set {name}", timeout).results[0]
        outcome.append((name, bool(result.successful), str(result.reason)))
    return outcome


def parse_assignments(words: Sequence[str]) -> list[tuple[str, Any]]:
    """Parse ``name value name value ...``; values are YAML scalars or lists.

    Raises:
        ParamToolError: an odd number of words or a value of an unsupported type.
    """
    if len(words) % 2:
        raise ParamToolError(f"set needs name/value pairs, got {len(words)} words")
    pairs = []
    for name, text in zip(words[::2], words[1::2], strict=True):
        value = yaml.safe_load(text)
        if isinstance(value, list) and value and all(isinstance(v, int | float) for v in value):
            value = [float(v) for v in value]
        if value is None or isinstance(value, dict):
            raise ParamToolError(f"value {text!r} of {name} is not a number, string or list")
        pairs.append((name, value))
    return pairs


def main(argv: Sequence[str], *, timeout: float = CLI_TIMEOUT_S) -> int:
    """``list NODE`` | ``get NODE NAME...`` | ``set NODE NAME VALUE...``; return exit code.

    ``timeout`` (s) bounds the wait for the services and for each answer.
    """
    if not math.isfinite(timeout) or timeout <= 0.0:
        print(f"error: --timeout={timeout} s must be positive and finite", file=sys.stderr)
        return 2
    if len(argv) < 2 or argv[0] not in ("list", "get", "set"):
        print(__doc__, file=sys.stderr)
        return 2
    verb, target, rest = argv[0], argv[1], list(argv[2:])
    rclpy.init(args=[])
    node = rclpy.create_node("cnc_param_tool")
    try:
        if verb == "list":
            for name, description in list_parameters(node, target, timeout=timeout):
                print(f"{name:<28}{description}")
            return 0
        if verb == "get":
            for name, value in get_parameters(node, target, rest, timeout=timeout).items():
                print(f"{name}: {value!r}")
            return 0
        code = 0
        pairs = parse_assignments(rest)
        for name, ok, reason in set_parameters(node, target, pairs, timeout=timeout):
            print(f"{name}: {'set' if ok else 'rejected: ' + reason}")
            code = code if ok else 1
        return code
    except ParamToolError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        try_shutdown()
