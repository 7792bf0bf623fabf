"""Switches scheduled for a common future sample: the axis side of atomic multi-axis switching.

One switch request (``cnc switch``) must change every axis at the same sample k. Two parameter
calls that take effect "from the next sample" land 10 to 2,000 samples apart (the second waits
for discovery, or for a loaded machine), and while the axes run different laws their following
errors differ by up to v/K (84 µm of contour error in lockstep, 135 µm in real time).

So the request carries the sample: ``switch.at_sample = k_s`` set together with ``controller``
and any law parameters in one ``set_parameters_atomically`` call per axis node. Each node
validates the whole change at once (the law is built then), keeps it pending and hands over at
sample k_s, before it computes u(k_s); the running law is untouched until then. (In real time
an axis answers only the newest sample; one that gets k_s late computes no u(k_s) and starts
the new law at the next sample it answers. Either way every command for a sample >= k_s is
the new law's, on every axis.) The requester
picks k_s = newest measured sample + a margin (see :mod:`cnc_tools.params.switch`), so that
the request reaches every axis before k_s; a node refuses a k_s it has already answered. If any
axis refuses, the requester cancels the others before k_s (``switch.at_sample = -1`` with the
old values), so either all axes switch at k_s or none does.

The rules of one parameter call, given the node's pending switch (pure, tested without ROS):

* without ``switch.at_sample``: as before (effective from the next sample), but refused while a
  switch is pending, so the pending switch cannot be overtaken half-way;
* ``switch.at_sample = -1``: effective from the next sample; cancels a pending switch;
* ``switch.at_sample = k_s >= 0``: scheduled; refused unless k_s is after the newest sample the
  axis has answered; replaces a pending switch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["AT_SAMPLE", "NOW", "ScheduledSwitch", "due", "request_problem"]

AT_SAMPLE = "switch.at_sample"
"""The parameter that schedules a change of the axis node for a sample."""
NOW = -1
"""``switch.at_sample`` of a change effective from the next sample (and of a cancel)."""

T = TypeVar("T")


@dataclass(frozen=True)
class ScheduledSwitch(Generic[T]):
    """A validated change waiting for its sample.

    Attributes:
        at_sample: The sample k_s whose command the new law computes first.
        change: What is applied then (the node's settings and law).
    """

    at_sample: int
    change: T


LATE = "which the axis"
"""Words of the refusal of a switch sample that came too late (``cnc switch`` retries then)."""


def request_problem(axis: str, *, requested: int | None, pending: int | None,
                    newest: int) -> str | None:
    """Return why a parameter call cannot be taken now, or None when it can.

    Args:
        axis: The axis, for the message.
        requested: ``switch.at_sample`` of the call, or None when the call does not set it.
        pending: The sample of the pending switch, or None.
        newest: The newest sample the axis has answered (-1 before the first).
    """
    if requested is None:
        if pending is None:
            return None
        return (f"axis {axis}: a switch is scheduled for sample {pending}; change parameters "
                f"after it, or set {AT_SAMPLE}={NOW} in the same call to cancel it")
    if requested < NOW:
        return f"axis {axis}: {AT_SAMPLE}={requested} must be {NOW} (now) or a sample index >= 0"
    if requested != NOW and requested <= newest:
        return (f"axis {axis}: {AT_SAMPLE}={requested} is not after sample {newest}, {LATE} "
                f"has already answered; schedule the switch further ahead (a larger margin)")
    return None


def due(switch: ScheduledSwitch[T] | None, k: int) -> bool:
    """True when the pending ``switch`` takes effect at sample ``k`` (or was passed by it).

    In real time the node answers only the newest measured sample, so a stalled axis can skip
    k_s; it then switches at the first sample after it (the node logs that sample).
    """
    return switch is not None and k >= switch.at_sample
