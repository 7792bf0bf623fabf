"""The network setting of a graph and the Fast DDS profile generated from it (no ROS imports).

Two settings:

* ``localhost`` (default): UDPv4 on 127.0.0.1 only, no shared memory, discovery on this host
  (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). This is config/dds/fastdds_localhost_udp.xml.
* ``lan``: UDPv4 on the named interfaces only, discovery on their subnets
  (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``), optionally a list of unicast peers for networks
  without multicast (``ROS_STATIC_PEERS``), and the reliable-protocol timing that keeps lockstep
  moving when packets are lost (see :class:`ReliabilityTimes`).

Both set ``ROS_DOMAIN_ID``. Shared memory stays off in both: its segments in /dev/shm are shared
between network namespaces and outlive SIGKILLed processes.

The setting comes from a scenario's ``network:`` mapping (:func:`network_from_mapping`) or from
the environment (:func:`network_from_environment`): ``CNC_NETWORK`` (localhost|lan),
``CNC_NETWORK_INTERFACES`` and ``CNC_NETWORK_PEERS`` (comma-separated) and ``ROS_DOMAIN_ID``.

For nodes started one by one, ``python -m cnc_common.dds_profile DIR`` writes the profile of
the environment's setting into DIR and prints the ``export`` lines of the nodes' environment.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape

from cnc_common.errors import ConfigError

__all__ = [
    "NETWORKS",
    "NetworkSetting",
    "ReliabilityTimes",
    "network_environment",
    "network_from_environment",
    "network_from_mapping",
    "profile_xml",
    "write_profile",
]

NETWORKS = ("localhost", "lan")
DOMAIN_ID_MAX = 232  # the largest id whose RTPS ports (7400 + 250 * id + ...) fit in 16 bits
_INTERFACE_NAME = re.compile(r"^[A-Za-z0-9_.:@-]{1,15}$")  # Linux IFNAMSIZ is 16 with the NUL
_TIME_KEYS = ("heartbeat_period", "nack_response_delay", "heartbeat_response_delay")
_KEYS = ("mode", "interfaces", "peers", "domain_id", *_TIME_KEYS)
_NS_PER_S = 1_000_000_000
_PARTICIPANT = {"localhost": "cnc_loopback_participant", "lan": "cnc_lan_participant"}


@dataclass(frozen=True)
class ReliabilityTimes:
    """Timing of Fast DDS's reliable protocol for every writer and reader, in seconds.

    A reliable reader delivers in order, so a lost packet holds every later sample back until
    the writer repairs it, and the writer repairs only after a reader's NACK, which answers a
    heartbeat. Lockstep has one sample in flight, so nothing else reveals the gap: each loss
    costs about ``heartbeat_period / 2 + heartbeat_response_delay + nack_response_delay``.
    Fast DDS's defaults are 3 s, 5 ms and 5 ms.

    Attributes:
        heartbeat_period: Writer heartbeat period while samples are unacknowledged, s.
        nack_response_delay: Writer delay before answering a NACK with the repair, s.
        heartbeat_response_delay: Reader delay before answering a heartbeat with a NACK, s.

    Measured (docs/deployment.md): 1 ms keeps lockstep at 0.74-0.80 of its loss-free rate with
    5 % loss (2 ms: 0.43, since the loop got faster) where the defaults stall for seconds per
    loss, but its heartbeats congest a link of 5 Mbit/s, where 2 ms works, and 2 ms congest
    one of 2 Mbit/s, where 20 ms works.
    """

    heartbeat_period: float = 0.001
    nack_response_delay: float = 0.0
    heartbeat_response_delay: float = 0.0

    def __post_init__(self) -> None:
        """Check every time is finite, non-negative and below one minute."""
        for name in ("heartbeat_period", "nack_response_delay", "heartbeat_response_delay"):
            value = getattr(self, name)
            if not 0.0 <= value <= 60.0:
                raise ConfigError(f"network {name}={value!r} s must be within 0 to 60 s")
        if self.heartbeat_period <= 0.0:
            raise ConfigError("network heartbeat_period=0 s must be positive")


@dataclass(frozen=True)
class NetworkSetting:
    """Where the graph's DDS traffic may go.

    Attributes:
        mode: ``localhost`` or ``lan``.
        interfaces: Network interfaces DDS may use (``lan`` only), e.g. ``("eth1",)``.
        peers: Unicast IPv4 addresses of the other hosts, for networks without multicast.
        domain_id: ROS_DOMAIN_ID: graphs on different ids never see each other.
        times: Reliable-protocol timing (``lan`` only; ``localhost`` keeps Fast DDS's).
    """

    mode: str = "localhost"
    interfaces: tuple[str, ...] = ()
    peers: tuple[str, ...] = ()
    domain_id: int = 0
    times: ReliabilityTimes = field(default_factory=ReliabilityTimes)

    def __post_init__(self) -> None:
        """Validate the mode, the interface names, the peers and the domain id."""
        if self.mode not in NETWORKS:
            raise ConfigError(f"network mode={self.mode!r} is not one of {', '.join(NETWORKS)}")
        if self.mode == "localhost" and (self.interfaces or self.peers):
            raise ConfigError("network mode=localhost takes no interfaces or peers; use mode=lan")
        if self.mode == "lan" and not self.interfaces:
            raise ConfigError("network mode=lan needs at least one interface (e.g. eth1)")
        for name in self.interfaces:
            if not _INTERFACE_NAME.match(name):
                raise ConfigError(f"network interface {name!r} is not a valid interface name "
                                  "(1 to 15 letters, digits or _.:@-)")
        for peer in self.peers:
            _check_peer(peer)
        if isinstance(self.domain_id, bool) or not 0 <= self.domain_id <= DOMAIN_ID_MAX:
            raise ConfigError(f"network domain_id={self.domain_id!r} must be an integer "
                              f"from 0 to {DOMAIN_ID_MAX}")


def _check_peer(peer: str) -> None:
    try:
        address = ipaddress.ip_address(peer)
    except ValueError:
        raise ConfigError(f"network peer {peer!r} is not an IPv4 address") from None
    if address.version != 4 or address.is_multicast or address.is_unspecified:
        raise ConfigError(f"network peer {peer!r} must be a unicast IPv4 address")


def _names(value: object, what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        return tuple(part.strip() for part in value.split(",") if part.strip())
    if isinstance(value, Sequence) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise ConfigError(f"network {what} must be a list of strings or a comma-separated string, "
                      f"not {value!r}")


def network_from_mapping(data: Mapping[str, object] | None) -> NetworkSetting:
    """Build the setting from a scenario's ``network:`` mapping (None: localhost).

    Keys: ``mode``, ``interfaces``, ``peers``, ``domain_id`` and, for slow links, the
    reliable-protocol times of :class:`ReliabilityTimes` (``heartbeat_period`` ..., s).

    Raises:
        ConfigError: an unknown key or a bad value.
    """
    if data is None:
        return NetworkSetting()
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise ConfigError(f"network: unknown key(s) {', '.join(unknown)}; "
                          f"known: {', '.join(_KEYS)}")
    domain = data.get("domain_id", 0)
    if not isinstance(domain, int):
        raise ConfigError(f"network domain_id={domain!r} must be an integer")
    times: dict[str, float] = {}
    for key in _TIME_KEYS:
        if key in data:
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"network {key}={value!r} must be a number of seconds")
            times[key] = float(value)
    return NetworkSetting(
        mode=str(data.get("mode", "localhost")),
        interfaces=_names(data.get("interfaces", ()), "interfaces"),
        peers=_names(data.get("peers", ()), "peers"),
        domain_id=domain,
        times=ReliabilityTimes(**times),
    )


def network_from_environment(env: Mapping[str, str]) -> NetworkSetting:
    """Build the setting from the environment variables (all optional).

    ``CNC_NETWORK`` (localhost|lan), ``CNC_NETWORK_INTERFACES`` and ``CNC_NETWORK_PEERS``
    (comma-separated) and ``ROS_DOMAIN_ID``.

    Raises:
        ConfigError: a bad value.
    """
    domain = env.get("ROS_DOMAIN_ID", "0").strip() or "0"
    if not domain.isdigit():
        raise ConfigError(f"ROS_DOMAIN_ID={domain!r} must be an integer from 0 to "
                          f"{DOMAIN_ID_MAX}")
    return NetworkSetting(
        mode=env.get("CNC_NETWORK", "localhost").strip() or "localhost",
        interfaces=_names(env.get("CNC_NETWORK_INTERFACES", ""), "interfaces"),
        peers=_names(env.get("CNC_NETWORK_PEERS", ""), "peers"),
        domain_id=int(domain),
    )


def _duration(seconds: float, indent: str) -> str:
    whole, ns = divmod(round(seconds * _NS_PER_S), _NS_PER_S)
    return f"{indent}<sec>{whole}</sec>\n{indent}<nanosec>{ns}</nanosec>\n"


def _times_xml(times: ReliabilityTimes) -> str:
    i = "        "
    writer = (
        f"  <data_writer profile_name=\"cnc_writer\" is_default_profile=\"true\">\n"
        f"    <times>\n"
        f"      <heartbeatPeriod>\n{_duration(times.heartbeat_period, i)}"
        f"      </heartbeatPeriod>\n"
        f"      <nackResponseDelay>\n{_duration(times.nack_response_delay, i)}"
        f"      </nackResponseDelay>\n"
        f"    </times>\n"
        f"  </data_writer>\n"
    )
    reader = (
        f"  <data_reader profile_name=\"cnc_reader\" is_default_profile=\"true\">\n"
        f"    <times>\n"
        f"      <heartbeatResponseDelay>\n{_duration(times.heartbeat_response_delay, i)}"
        f"      </heartbeatResponseDelay>\n"
        f"    </times>\n"
        f"  </data_reader>\n"
    )
    return writer + reader


def profile_xml(setting: NetworkSetting) -> str:
    """Return the Fast DDS XML profile of ``setting`` (the default participant, writer, reader)."""
    if setting.mode == "localhost":
        transport, allowed = "loopback_udp", ["      <address>127.0.0.1</address>\n"]
    else:
        transport = "lan_udp"
        allowed = [f"      <interface>{escape(n)}</interface>\n" for n in setting.interfaces]
    text = (
        "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n"
        f"<!-- Generated by cnc_common.dds_profile for network mode {setting.mode}. -->\n"
        "<profiles xmlns=\"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles\">\n"
        "  <transport_descriptors>\n"
        "    <transport_descriptor>\n"
        f"      <transport_id>{transport}</transport_id>\n"
        "      <type>UDPv4</type>\n"
        "      <interfaceWhiteList>\n"
        + "".join("  " + line for line in allowed)
        + "      </interfaceWhiteList>\n"
        "    </transport_descriptor>\n"
        "  </transport_descriptors>\n"
        f"  <participant profile_name=\"{_PARTICIPANT[setting.mode]}\" "
        "is_default_profile=\"true\">\n"
        "    <rtps>\n"
        "      <userTransports>\n"
        f"        <transport_id>{transport}</transport_id>\n"
        "      </userTransports>\n"
        "      <useBuiltinTransports>false</useBuiltinTransports>\n"
        "    </rtps>\n"
        "  </participant>\n"
    )
    if setting.mode == "lan":
        text += _times_xml(setting.times)
    return text + "</profiles>\n"


def network_environment(setting: NetworkSetting, profile: Path) -> dict[str, str]:
    """Return the environment every node of ``setting`` needs, with its profile at ``profile``.

    ``ROS_STATIC_PEERS`` is always set (empty without peers) so that a value inherited from the
    caller's shell cannot add peers the setting does not name.
    """
    return {
        "ROS_DOMAIN_ID": str(setting.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST" if setting.mode == "localhost" else "SUBNET",
        "ROS_STATIC_PEERS": ";".join(setting.peers),
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(profile),
    }


def write_profile(setting: NetworkSetting, directory: Path) -> dict[str, str]:
    """Write the profile of ``setting`` into ``directory``; return the nodes' environment."""
    path = directory / f"fastdds_{setting.mode}.xml"
    path.write_text(profile_xml(setting))
    return network_environment(setting, path)


def main(argv: Sequence[str] | None = None) -> int:
    """Write the environment's profile into a folder; print the shell exports for the nodes."""
    parser = argparse.ArgumentParser(prog="python -m cnc_common.dds_profile",
                                     description=main.__doc__)
    parser.add_argument("directory", type=Path, help="folder for the profile (created)")
    args = parser.parse_args(argv)
    try:
        setting = network_from_environment(os.environ)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.directory.mkdir(parents=True, exist_ok=True)
    for name, value in write_profile(setting, args.directory.resolve()).items():
        print(f"export {name}='{value}'")
    return 0


if __name__ == "__main__":
    sys.exit(main())
