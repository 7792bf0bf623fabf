"""List, get and set parameters of a running node through its parameter services.

There is no ``ros2 param`` here; this does the same with rclpy's parameter client::

    cnc param list /axis_x
    cnc param get /axis_x kp controller
    cnc param set /axis_x kp 5.0 controller p
    cnc param --timeout 30 get /axis_x kp

``--timeout`` bounds the wait for the node's parameter services and for each answer (default
15 s: a new process must first discover the graph, which took over 5 s on a loaded 2-core
machine running a real-time graph). ``list`` shows every parameter's type, range (or allowed
strings), unit and read-only flag. ``set`` converts each value to the parameter's declared type
where that is lossless (``kp 50`` sets the double 50.0; values are read as YAML, except for string
parameters, which take the word as it is) and names unknown parameters, with close matches,
before anything is sent. A rejected change prints the node's reason and makes the command exit
with status 1.
"""

from __future__ import annotations

import math
import sys
import time
import weakref
from typing import TYPE_CHECKING, Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.utilities import try_shutdown

from cnc_tools.params.values import ParamValueError, coerce, describe, unknown_names, value_for

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rclpy.node import Node

__all__ = ["ParamToolError", "get_parameters", "list_parameters", "parameter_client",
           "parse_assignments", "set_from_words", "set_parameters", "wait_for"]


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


def parameter_client(node: Node, target: str, timeout: float) -> AsyncParameterClient:
    """Return ``node``'s parameter client of ``target``, proven to get answers (cached).

    Raises:
        ParamToolError: the target's services do not answer within ``timeout`` s.
    """
    return _client(node, target, timeout)


def wait_for(node: Node, future: Any, what: str, timeout: float) -> Any:
    """Spin ``node`` until ``future`` is done and return its result.

    Raises:
        ParamToolError: no answer within ``timeout`` s (the message starts with ``what``).
    """
    return _wait(node, future, what, timeout)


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


def _declared_types(node: Node, client: AsyncParameterClient, target: str,
                    names: Sequence[str], timeout: float) -> dict[str, int]:
    """Return the declared type code of each of ``names`` on ``target``.

    Raises:
        ParamToolError: a name is not a parameter of the node (every such name is named).
    """
    known = _wait(node, client.list_parameters(), "list", timeout).result.names
    problem = unknown_names(target, names, known)
    if problem is not None:
        raise ParamToolError(problem)
    unique = list(dict.fromkeys(names))
    descriptors = _wait(node, client.describe_parameters(unique), "describe", timeout).descriptors
    return {n: int(d.type) for n, d in zip(unique, descriptors, strict=True)}


def list_parameters(node: Node, target: str, *,
                    timeout: float = 5.0) -> list[tuple[str, ParameterDescriptor]]:
    """Return (name, descriptor) of every parameter of ``target``, sorted by name."""
    client = _client(node, target, timeout)
    names = sorted(_wait(node, client.list_parameters(), "list", timeout).result.names)
    descriptors = _wait(node, client.describe_parameters(names), "describe", timeout).descriptors
    return list(zip(names, descriptors, strict=True))


def get_parameters(node: Node, target: str, names: Sequence[str], *,
                   timeout: float = 5.0) -> dict[str, Any]:
    """Return the values of ``names`` on ``target``.

    Raises:
        ParamToolError: a name is not a parameter of the node.
    """
    client = _client(node, target, timeout)
    values = _wait(node, client.get_parameters(list(names)), "get", timeout).values
    result = {}
    missing = [n for n, v in zip(names, values, strict=True)
               if v.type == ParameterType.PARAMETER_NOT_SET]
    if missing:
        known = _wait(node, client.list_parameters(), "list", timeout).result.names
        raise ParamToolError(unknown_names(target, missing, known)
                             or f"{target}: {missing} are not set")
    for name, value in zip(names, values, strict=True):
        result[name] = parameter_value_to_python(value)
    return result


def _send(node: Node, client: AsyncParameterClient, assignments: Sequence[tuple[str, Any]],
          timeout: float) -> list[tuple[str, bool, str]]:
    outcome = []
    for name, value in assignments:
        future = client.set_parameters([Parameter(name, value=value)])
        result = _wait(node, future, f"set {name}", timeout).results[0]
        outcome.append((name, bool(result.successful), str(result.reason)))
    return outcome


def set_parameters(node: Node, target: str, assignments: Sequence[tuple[str, Any]], *,
                   timeout: float = 5.0) -> list[tuple[str, bool, str]]:
    """Set each (name, value) on ``target`` one by one; return (name, accepted, reason).

    Each value is first converted to the parameter's declared type where that is lossless
    (``50`` for a double is sent as ``50.0``); nothing is sent when a name is unknown or a
    value cannot be converted.

    Raises:
        ParamToolError: an unknown name or an unconvertible value (the message names it).
    """
    client = _client(node, target, timeout)
    types = _declared_types(node, client, target, [n for n, _ in assignments], timeout)
    try:
        typed = [(n, coerce(n, v, types[n])) for n, v in assignments]
    except ParamValueError as error:
        raise ParamToolError(f"{target}: {error}") from error
    return _send(node, client, typed, timeout)


def set_from_words(node: Node, target: str, words: Sequence[str], *,
                   timeout: float = 5.0) -> list[tuple[str, bool, str]]:
    """Set ``name value name value ...`` (command-line words) on ``target``.

    A string parameter takes its word as it is; any other reads it as YAML and converts it to
    the declared type where that is lossless (see :func:`cnc_tools.params.values.value_for`).

    Raises:
        ParamToolError: an odd number of words, an unknown name or an unconvertible value.
    """
    pairs = parse_assignments(words)
    client = _client(node, target, timeout)
    types = _declared_types(node, client, target, [n for n, _ in pairs], timeout)
    try:
        typed = [(n, value_for(n, text, types[n])) for n, text in pairs]
    except ParamValueError as error:
        raise ParamToolError(f"{target}: {error}") from error
    return _send(node, client, typed, timeout)


def parse_assignments(words: Sequence[str]) -> list[tuple[str, str]]:
    """Split ``name value name value ...`` into (name, value word) pairs.

    Raises:
        ParamToolError: an odd number of words.
    """
    if len(words) % 2:
        raise ParamToolError(f"set needs name/value pairs, got {len(words)} words")
    return list(zip(words[::2], words[1::2], strict=True))


LIST_HEADER = (f"{'name':<28} {'type':<13} {'range / choices':<22} {'unit':<10} "
               f"{'ro':<3}description")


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
            print(LIST_HEADER)
            for name, descriptor in list_parameters(node, target, timeout=timeout):
                print(describe(name, descriptor))
            return 0
        if verb == "get":
            for name, value in get_parameters(node, target, rest, timeout=timeout).items():
                print(f"{name}: {value!r}")
            return 0
        code = 0
        for name, ok, reason in set_from_words(node, target, rest, timeout=timeout):
            print(f"{name}: {'set' if ok else 'rejected: ' + reason}")
            code = code if ok else 1
        return code
    except ParamToolError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        try_shutdown()
