"""Two private network namespaces joined by a veth pair: a two-host network inside one machine.

Every address lives only inside the two namespaces (10.200.0.1 and 10.200.0.2 on the veth
ends), and the namespaces hold nothing but their loopback and their veth end, so no packet can
reach any other host: the kernel has nowhere else to send it. DDS multicast discovery
(239.255.0.1) travels on the veth only, through a route that exists only inside the namespaces.

Faults are made with what these machines have (no ``tc netem``): ``iptables -m statistic``
drops a share of the packets, ``tc qdisc tbf`` limits the rate, ``ip link set down`` pulls the
cable. Creating namespaces needs root; callers skip otherwise (:func:`skip_reason`).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence
    from pathlib import Path

__all__ = ["Host", "NetnsPair", "netns_pair", "skip_reason"]

SUBNET = "10.200.0"
_POLL_S = 0.05


def _run(*command: str) -> None:
    subprocess.run(list(command), check=True, capture_output=True, text=True)


def skip_reason(*, need_iptables: bool = False) -> str | None:
    """Why two-namespace tests cannot run here, or None when they can."""
    if os.geteuid() != 0:
        return "needs root to create network namespaces (ip netns add); CI runs as root"
    if shutil.which("ip") is None:
        return "needs iproute2 (the ip command) to create network namespaces"
    if need_iptables and shutil.which("iptables") is None:
        return "needs iptables to drop packets inside a namespace (apt-get install iptables)"
    return None


@dataclass
class Host:
    """One namespace of the pair: a 'host' with one network interface.

    Attributes:
        netns: Namespace name (as ``ip netns`` knows it).
        interface: Its veth end.
        address: Its IPv4 address (exists only inside the namespace pair).
        processes: Processes started in it (stopped by the pair's teardown).
    """

    netns: str
    interface: str
    address: str
    processes: list[subprocess.Popen[str]] = field(default_factory=list)

    def start(
        self, command: Sequence[str], env: dict[str, str], log: Path
    ) -> subprocess.Popen[str]:
        """Start ``command`` inside the namespace, its output going to ``log``."""
        with log.open("w") as out:
            process = subprocess.Popen(["ip", "netns", "exec", self.netns, *command], env=env,
                                       stdout=out, stderr=subprocess.STDOUT, text=True,
                                       start_new_session=True)
        self.processes.append(process)
        return process

    def ip(self, *args: str) -> None:
        """Run ``ip`` inside the namespace."""
        _run("ip", "-n", self.netns, *args)

    def inside(self, *command: str) -> None:
        """Run a command inside the namespace and wait for it (it must succeed)."""
        _run("ip", "netns", "exec", self.netns, *command)

    def drop(self, probability: float) -> None:
        """Drop ``probability`` of the packets in and out of the veth end, at random."""
        for chain, flag in (("INPUT", "-i"), ("OUTPUT", "-o")):
            self.inside("iptables", "-A", chain, flag, self.interface, "-m", "statistic",
                        "--mode", "random", "--probability", f"{probability}", "-j", "DROP")

    def limit_rate(self, rate: str, burst: str = "16kb", latency: str = "50ms") -> None:
        """Limit the veth end's egress with a token bucket (``tc qdisc tbf``), e.g. ``2mbit``."""
        self.inside("tc", "qdisc", "add", "dev", self.interface, "root", "tbf", "rate", rate,
                    "burst", burst, "latency", latency)

    def cable(self, *, up: bool) -> None:
        """Plug (``up``) or pull the veth end."""
        self.ip("link", "set", self.interface, "up" if up else "down")

    def stop_all(self) -> None:
        """Kill every process started here (their whole sessions) and reap them."""
        for process in self.processes:
            if process.poll() is None:
                with suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@dataclass
class NetnsPair:
    """The machine PC (``machine``) and the workstation (``workstation``), joined by veth."""

    machine: Host
    workstation: Host

    @property
    def hosts(self) -> tuple[Host, Host]:
        return self.machine, self.workstation

    def interfaces_only_ours(self) -> bool:
        """True when each namespace has nothing but loopback and its veth end."""
        for host in self.hosts:
            out = subprocess.run(["ip", "-n", host.netns, "-o", "link", "show"], check=True,
                                 capture_output=True, text=True).stdout
            names = sorted(line.split(":")[1].strip().split("@")[0] for line in out.splitlines())
            if names != sorted(["lo", host.interface]):
                return False
        return True


def _create(tag: str) -> NetnsPair:
    machine = Host(f"cnc{tag}m", f"vm{tag}", f"{SUBNET}.1")
    workstation = Host(f"cnc{tag}w", f"vw{tag}", f"{SUBNET}.2")
    for host in (machine, workstation):
        _run("ip", "netns", "add", host.netns)
    _run("ip", "-n", machine.netns, "link", "add", machine.interface, "type", "veth", "peer",
         "name", workstation.interface, "netns", workstation.netns)
    for host in (machine, workstation):
        host.ip("link", "set", "lo", "up")
        host.ip("addr", "add", f"{host.address}/24", "dev", host.interface)
        host.ip("link", "set", host.interface, "up")
        # Multicast discovery goes out of the veth end only (there is no other interface).
        host.ip("route", "add", "224.0.0.0/4", "dev", host.interface)
    return NetnsPair(machine, workstation)


def _delete(pair: NetnsPair) -> None:
    for host in pair.hosts:
        host.stop_all()
    for host in pair.hosts:
        # Anything still inside (a grandchild) dies with a SIGKILL before the namespace goes.
        pids = subprocess.run(["ip", "netns", "pids", host.netns], check=False,
                              capture_output=True, text=True).stdout.split()
        for pid in pids:
            with suppress(ProcessLookupError):
                os.kill(int(pid), signal.SIGKILL)
        deadline = time.monotonic() + 5.0
        while pids and time.monotonic() < deadline:
            pids = subprocess.run(["ip", "netns", "pids", host.netns], check=False,
                                  capture_output=True, text=True).stdout.split()
            time.sleep(_POLL_S)
        subprocess.run(["ip", "netns", "delete", host.netns], check=False, capture_output=True)


@contextmanager
def netns_pair(tag: str | None = None) -> Iterator[NetnsPair]:
    """Create the namespace pair, yield it, and always delete it (and its processes) after.

    Args:
        tag: A short unique tag for the names (default: from this process's pid).
    """
    tag = tag or f"{os.getpid() % 100000}"
    pair: NetnsPair | None = None
    try:
        pair = _create(tag)
        if not pair.interfaces_only_ours():
            raise RuntimeError("a test namespace holds interfaces it did not create")
        yield pair
    finally:
        if pair is None:
            pair = NetnsPair(Host(f"cnc{tag}m", "", ""), Host(f"cnc{tag}w", "", ""))
        _delete(pair)
