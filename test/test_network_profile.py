"""The network setting and the Fast DDS profile generated from it (no ROS, no network)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cnc_common.dds_profile import (
    DOMAIN_ID_MAX,
    NETWORKS,
    NetworkSetting,
    ReliabilityTimes,
    main,
    network_environment,
    network_from_environment,
    network_from_mapping,
    profile_xml,
    write_profile,
)
from cnc_common.errors import ConfigError

pytestmark = pytest.mark.ros_free

ROOT = Path(__file__).resolve().parents[1]
NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _canonical(element: ET.Element) -> tuple[object, ...]:
    """Tag, attributes, stripped text and children: the XML's content without layout."""
    return (element.tag, sorted(element.attrib.items()), (element.text or "").strip(),
            tuple(_canonical(child) for child in element))


def _seconds(element: ET.Element | None) -> float:
    assert element is not None
    sec = element.find("f:sec", NS)
    nanosec = element.find("f:nanosec", NS)
    assert sec is not None
    assert nanosec is not None
    return int(sec.text or "") + int(nanosec.text or "") * 1e-9


def test_localhost_is_the_shipped_loopback_profile() -> None:
    shipped = ET.parse(ROOT / "config" / "dds" / "fastdds_localhost_udp.xml").getroot()
    generated = ET.fromstring(profile_xml(NetworkSetting()))
    assert _canonical(generated) == _canonical(shipped)


def test_lan_profile_names_the_interfaces_and_the_reliable_timing() -> None:
    times = ReliabilityTimes(heartbeat_period=0.0025, nack_response_delay=1.5,
                             heartbeat_response_delay=0.0)
    setting = NetworkSetting(mode="lan", interfaces=("eth1", "enp3s0"), times=times)
    root = ET.fromstring(profile_xml(setting))
    names = [e.text for e in root.iterfind(".//f:interfaceWhiteList/f:interface", NS)]
    assert names == ["eth1", "enp3s0"]
    assert root.find(".//f:interfaceWhiteList/f:address", NS) is None
    assert root.findtext(".//f:useBuiltinTransports", namespaces=NS) == "false"  # no SHM
    writer = root.find("f:data_writer/f:times", NS)
    reader = root.find("f:data_reader/f:times", NS)
    assert writer is not None
    assert reader is not None
    # Durations are split into whole seconds and nanoseconds (Fast DDS's durationType).
    assert _seconds(writer.find("f:heartbeatPeriod", NS)) == pytest.approx(0.0025, abs=1e-9)
    assert _seconds(writer.find("f:nackResponseDelay", NS)) == pytest.approx(1.5, abs=1e-9)
    assert _seconds(reader.find("f:heartbeatResponseDelay", NS)) == pytest.approx(0.0, abs=1e-9)
    for element in root.iter():
        if element.tag.endswith("}nanosec"):
            assert 0 <= int(element.text or "") < 1_000_000_000


def test_localhost_keeps_fast_dds_timing() -> None:
    root = ET.fromstring(profile_xml(NetworkSetting()))
    assert root.find("f:data_writer", NS) is None
    assert root.find("f:data_reader", NS) is None


@pytest.mark.parametrize("mode", NETWORKS)
def test_environment_of_every_mode(tmp_path: Path, mode: str) -> None:
    interfaces = ("veth0",) if mode == "lan" else ()
    peers = ("10.200.0.2", "10.200.0.3") if mode == "lan" else ()
    setting = NetworkSetting(mode=mode, interfaces=interfaces, peers=peers, domain_id=42)
    env = write_profile(setting, tmp_path)
    profile = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert profile.read_text() == profile_xml(setting)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == ("LOCALHOST" if mode == "localhost"
                                                   else "SUBNET")
    assert env["ROS_STATIC_PEERS"] == ";".join(peers)
    assert env == network_environment(setting, profile)


def test_command_line_prints_the_exports(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    for name, value in {"CNC_NETWORK": "lan", "CNC_NETWORK_INTERFACES": "eth1",
                        "ROS_DOMAIN_ID": "9"}.items():
        monkeypatch.setenv(name, value)
    monkeypatch.delenv("CNC_NETWORK_PEERS", raising=False)
    assert main([str(tmp_path / "dds")]) == 0
    lines = capsys.readouterr().out.splitlines()
    profile = tmp_path / "dds" / "fastdds_lan.xml"
    assert f"export FASTRTPS_DEFAULT_PROFILES_FILE='{profile}'" in lines
    assert "export ROS_DOMAIN_ID='9'" in lines
    assert "export ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET'" in lines
    assert "<interface>eth1</interface>" in profile.read_text()


def test_command_line_refuses_a_bad_environment(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CNC_NETWORK", "wifi")
    assert main([str(tmp_path)]) == 2
    assert "error: network mode='wifi' is not one of localhost, lan" in capsys.readouterr().err


def test_scenario_sets_the_reliable_timing() -> None:
    setting = network_from_mapping({"mode": "lan", "interfaces": ["eth1"],
                                    "heartbeat_period": 0.02})
    assert setting.times == ReliabilityTimes(heartbeat_period=0.02)


def test_scenario_mapping_and_environment_agree() -> None:
    from_scenario = network_from_mapping(
        {"mode": "lan", "interfaces": ["eth1"], "peers": ["192.168.7.2"], "domain_id": 7})
    from_env = network_from_environment(
        {"CNC_NETWORK": "lan", "CNC_NETWORK_INTERFACES": "eth1",
         "CNC_NETWORK_PEERS": " 192.168.7.2 ", "ROS_DOMAIN_ID": "7"})
    assert from_scenario == from_env
    assert network_from_mapping(None) == network_from_environment({}) == NetworkSetting()


@pytest.mark.parametrize(("data", "message"), [
    ({"mode": "wan"}, "network mode='wan' is not one of localhost, lan"),
    ({"mode": "lan"}, "network mode=lan needs at least one interface"),
    ({"interfaces": ["eth0"]}, "network mode=localhost takes no interfaces or peers"),
    ({"mode": "lan", "interfaces": ["eth 0"]}, "network interface 'eth 0' is not a valid"),
    ({"mode": "lan", "interfaces": ["a" * 16]}, "is not a valid interface name"),
    ({"mode": "lan", "interfaces": ["eth0"], "peers": ["host.local"]},
     "network peer 'host.local' is not an IPv4 address"),
    ({"mode": "lan", "interfaces": ["eth0"], "peers": ["239.255.0.1"]},
     "network peer '239.255.0.1' must be a unicast IPv4 address"),
    ({"domain_id": DOMAIN_ID_MAX + 1}, f"network domain_id=233 must be an integer from 0 to "
                                       f"{DOMAIN_ID_MAX}"),
    ({"domain_id": "3"}, "network domain_id='3' must be an integer"),
    ({"interfaces": 5}, "network interfaces must be a list of strings"),
    ({"mode": "lan", "port": 1}, "network: unknown key(s) port; known: mode, interfaces"),
    ({"heartbeat_period": "fast"}, "network heartbeat_period='fast' must be a number of seconds"),
    ({"heartbeat_period": 0}, "network heartbeat_period=0 s must be positive"),
])
def test_bad_settings_are_refused_naming_the_value(data: dict[str, object],
                                                   message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        network_from_mapping(data)
    assert message in str(caught.value)


@pytest.mark.parametrize(("env", "message"), [
    ({"ROS_DOMAIN_ID": "x1"}, "ROS_DOMAIN_ID='x1' must be an integer"),
    ({"CNC_NETWORK": "lan"}, "network mode=lan needs at least one interface"),
])
def test_bad_environment_is_refused_naming_the_variable(env: dict[str, str],
                                                        message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        network_from_environment(env)
    assert message in str(caught.value)


@pytest.mark.parametrize(("times", "message"), [
    ({"heartbeat_period": 0.0}, "heartbeat_period=0 s must be positive"),
    ({"heartbeat_period": 61.0}, "heartbeat_period=61.0 s must be within 0 to 60 s"),
    ({"nack_response_delay": -1.0}, "nack_response_delay=-1.0 s must be within 0 to 60 s"),
    ({"heartbeat_response_delay": float("nan")}, "heartbeat_response_delay=nan s"),
])
def test_bad_timing_is_refused(times: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        ReliabilityTimes(**times)
    assert message in str(caught.value)


def test_scenario_key_network_reaches_the_scenario() -> None:
    from cnc_tools.launching.scenario import scenario_from_dict  # noqa: PLC0415

    scenario = scenario_from_dict({"network": {"mode": "lan", "interfaces": ["eth1"],
                                               "domain_id": 7}})
    assert scenario.network == NetworkSetting(mode="lan", interfaces=("eth1",), domain_id=7)


def test_scenario_without_network_takes_the_environment(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from cnc_tools.launching.scenario import scenario_from_dict  # noqa: PLC0415

    monkeypatch.setenv("CNC_NETWORK", "lan")
    monkeypatch.setenv("CNC_NETWORK_INTERFACES", "enp3s0")
    monkeypatch.delenv("CNC_NETWORK_PEERS", raising=False)
    monkeypatch.setenv("ROS_DOMAIN_ID", "5")
    assert scenario_from_dict({}).network == NetworkSetting(
        mode="lan", interfaces=("enp3s0",), domain_id=5)


@pytest.mark.parametrize(("network", "message"), [
    ("lan", "network='lan' must be a mapping"),
    ({"mode": "lan"}, "network mode=lan needs at least one interface"),
])
def test_bad_network_key_is_a_scenario_error(network: object, message: str) -> None:
    from cnc_tools.launching.scenario import ScenarioError, scenario_from_dict  # noqa: PLC0415

    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"network": network})
    assert message in str(caught.value)


def test_launcher_starts_a_subset_and_refuses_unknown_nodes() -> None:
    from cnc_tools.launching.launcher import Graph, NodeLaunch, subset  # noqa: PLC0415

    graph = Graph(tuple(NodeLaunch(n, "pkg", "exe", "m:C") for n in
                        ("plant", "axis_x", "axis_y", "interpolator", "contour_monitor")),
                  extra_env={"ROS_DOMAIN_ID": "7"})
    part = subset(graph, ["axis_y", "plant", "axis_x"])
    assert [n.name for n in part.nodes] == ["plant", "axis_x", "axis_y"]  # graph order
    assert part.extra_env == {"ROS_DOMAIN_ID": "7"}
    with pytest.raises(ValueError, match="--nodes plant,axis_z: axis_z is not a node of this "
                                         "graph; its nodes are plant, axis_x"):
        subset(graph, ["plant", "axis_z"])
