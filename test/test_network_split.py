"""The graph split over two hosts (two network namespaces joined by veth) with the lan setting.

Every packet stays inside the test's own two namespaces (see netns_helpers). The lockstep runs
put the plant alone on the machine side and the axes, interpolator and monitor on the other, so
the per-sample loop itself crosses the link (the hard case for packet loss); the deployment
split (plant and axes together) is what the cable test and docs/deployment.md use.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from graph_helpers import JobRun, run_job
from netns_helpers import NetnsPair, netns_pair, skip_reason
from split_graph import SplitRun, start_split, wait_split

from cnc_common.dds_profile import NetworkSetting, ReliabilityTimes

if TYPE_CHECKING:
    import subprocess
    from collections.abc import Iterator

pytestmark = [pytest.mark.timing,
              pytest.mark.skipif(skip_reason() is not None, reason=str(skip_reason()))]

ROOT = Path(__file__).resolve().parents[1]
CNC = ROOT / "scripts" / "cnc"
PLANT_ALONE = {"machine": ("plant",),
               "workstation": ("axis_x", "axis_y", "interpolator", "contour_monitor")}
LAN = NetworkSetting(mode="lan", interfaces=("set-per-host",), domain_id=21)
RUN_TIMEOUT_S = 120.0
_STAMP = re.compile(r"\[(\d+\.\d+)\]")


@dataclass
class Finished:
    """A finished split run: exit codes, the plant's lockstep rate and the trace."""

    codes: dict[str, int | None]
    rate: float
    run: SplitRun

    def trace(self) -> dict[str, np.ndarray]:
        with np.load(self.run.out_dir / "trace.npz") as data:
            return {k: data[k] for k in data.files}


def _stamp_of(log: str, text: str) -> float:
    for line in log.splitlines():
        match = _STAMP.search(line)
        if match and text in line:
            return float(match.group(1))
    raise AssertionError(f"no log line with {text!r} in:\n{log}")


def _lockstep_rate(plant_log: str, samples: int) -> float:
    """Samples per second between 'running' and 'complete' in the plant's log."""
    start = _stamp_of(plant_log, "every axis answered sample 0")
    end = _stamp_of(plant_log, "program complete after")
    return samples / (end - start)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> JobRun:
    """The test part on one host (``cnc run``, localhost setting): params and trace."""
    run_dir = tmp_path_factory.mktemp("one_host") / "run"
    run = run_job({"name": "one_host", "program": "contours/test_part.yaml"}, run_dir)
    assert run.code == 0, run.output
    return run


@pytest.fixture
def pair() -> Iterator[NetnsPair]:
    with netns_pair() as created:
        yield created


def _samples(reference: JobRun) -> int:
    return int(reference.trace()["k"].size)


def run_split(pair: NetnsPair, reference: JobRun, out: Path, *,
              setting: NetworkSetting = LAN,
              placement: dict[str, tuple[str, ...]] | None = None) -> Finished:
    run = start_split(pair, reference.run_dir / "params.yaml", out, setting=setting,
                      placement=placement or PLANT_ALONE)
    codes = wait_split(run, RUN_TIMEOUT_S)
    assert all(c == 0 for c in codes.values()), f"exit codes {codes}:\n{run.all_logs()}"
    return Finished(codes, _lockstep_rate(run.log("plant"), _samples(reference)), run)


def assert_identical(trace: dict[str, np.ndarray], reference: dict[str, np.ndarray]) -> None:
    assert sorted(trace) == sorted(reference)
    for key, expected in reference.items():
        np.testing.assert_array_equal(trace[key], expected, err_msg=key)


@pytest.fixture(scope="module")
def loss_free(reference: JobRun, tmp_path_factory: pytest.TempPathFactory) -> Finished:
    with netns_pair(f"{os.getpid() % 10000}f") as created:  # a tag of its own
        return run_split(created, reference, tmp_path_factory.mktemp("loss_free"))


def test_split_graph_in_lockstep_is_bit_identical_to_one_host(
        reference: JobRun, loss_free: Finished) -> None:
    assert_identical(loss_free.trace(), reference.trace())
    print(f"split lockstep: {loss_free.rate:.0f} samples/s")


@pytest.mark.parametrize("loss", [0.01, 0.05])
def test_packet_loss_keeps_lockstep_identical_and_half_its_rate(
        pair: NetnsPair, reference: JobRun, loss_free: Finished, tmp_path: Path,
        loss: float) -> None:
    reason = skip_reason(need_iptables=True)
    if reason is not None:
        pytest.skip(reason)
    pair.machine.drop(loss)  # in and out of the machine side's interface
    lossy = run_split(pair, reference, tmp_path)
    assert_identical(lossy.trace(), reference.trace())
    ratio = lossy.rate / loss_free.rate
    print(f"{loss:.0%} loss: {lossy.rate:.0f} samples/s, {ratio:.2f} of the loss-free "
          f"{loss_free.rate:.0f} samples/s")
    assert ratio >= 0.5


def test_rate_limited_link_keeps_lockstep_identical(
        pair: NetnsPair, reference: JobRun, tmp_path: Path) -> None:
    # 5 Mbit/s each way: the link, not the hosts, sets the pace (about a quarter of the
    # loss-free rate here). The lan default's 1 ms heartbeats congest it, 2 ms do not; at
    # 2 Mbit/s 20 ms are needed (docs/deployment.md).
    for host in pair.hosts:
        host.limit_rate("5mbit", burst="64kb", latency="100ms")
    slow_link = dataclasses.replace(LAN, times=ReliabilityTimes(heartbeat_period=0.002))
    limited = run_split(pair, reference, tmp_path, setting=slow_link)
    assert_identical(limited.trace(), reference.trace())
    print(f"5 Mbit/s link: {limited.rate:.0f} samples/s")


def test_two_domains_on_one_link_do_not_cross_talk(
        pair: NetnsPair, reference: JobRun, tmp_path: Path) -> None:
    runs = [start_split(pair, reference.run_dir / "params.yaml", tmp_path / f"domain{d}",
                        setting=NetworkSetting(mode="lan", interfaces=("x",), domain_id=d),
                        placement=PLANT_ALONE)
            for d in (31, 32)]
    for run in runs:
        codes = wait_split(run, RUN_TIMEOUT_S)
        assert all(c == 0 for c in codes.values()), f"exit codes {codes}:\n{run.all_logs()}"
        with np.load(run.out_dir / "trace.npz") as data:
            # A graph that heard the other's samples or commands would not be identical.
            assert_identical({k: data[k] for k in data.files}, reference.trace())


def test_without_multicast_the_peers_list_connects_the_hosts(
        pair: NetnsPair, reference: JobRun, tmp_path: Path) -> None:
    for host in pair.hosts:  # no multicast route: discovery can only go unicast to the peers
        host.ip("route", "del", "224.0.0.0/4", "dev", host.interface)
    peers = tuple(host.address for host in pair.hosts)
    setting = NetworkSetting(mode="lan", interfaces=("x",), peers=peers, domain_id=22)
    unicast = run_split(pair, reference, tmp_path, setting=setting)
    assert_identical(unicast.trace(), reference.trace())
    print(f"unicast peers only: {unicast.rate:.0f} samples/s")


def _bag_sample_count(bag: Path) -> int:
    """Distinct samples of joint_states in ``bag`` (the plant re-sends a waiting sample)."""
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    from cnc_common.cdr import decode_joint_state  # noqa: PLC0415

    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == "/cnc/joint_states"]
        stamps = set()
        for _, _, raw in reader.messages(connections=connections):
            msg = decode_joint_state(raw)
            stamps.add((msg.sec, msg.nanosec))
        return len(stamps)


def _record(pair: NetnsPair, run: SplitRun, bag: Path) -> subprocess.Popen[str]:
    """Start ``cnc record`` on the workstation, with the workstation's profile."""
    env = dict(os.environ)
    profile = next((run.out_dir / "workstation").glob("fastdds_*.xml"))
    env.update({"FASTRTPS_DEFAULT_PROFILES_FILE": str(profile), "ROS_DOMAIN_ID":
                str(LAN.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                "ROS_STATIC_PEERS": ""})
    return pair.workstation.start([str(CNC), "record", "--out", str(bag)], env,
                                  run.out_dir / "record.log")


def _wait_for(path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in path.read_text():
            return
        time.sleep(0.02)
    raise AssertionError(f"no {text!r} in {path} within {timeout} s:\n{path.read_text()}")


def test_pulled_cable_is_a_safe_stop_naming_the_lost_peers(
        pair: NetnsPair, reference: JobRun, tmp_path: Path) -> None:
    peer_timeout = 1.0
    # The recorder on the workstation is a fifth subscriber the plant waits for.
    overrides = {"plant": ["-p", f"peer_timeout:={peer_timeout}", "-p", "min_subscribers:=5"],
                 "axis_x": ["-p", f"peer_timeout:={peer_timeout}"],
                 "axis_y": ["-p", f"peer_timeout:={peer_timeout}"]}
    run = start_split(pair, reference.run_dir / "params.yaml", tmp_path, setting=LAN,
                      placement=PLANT_ALONE, overrides=overrides)
    bag = tmp_path / "bag"
    recorder = _record(pair, run, bag)
    _wait_for(run.logs["plant"], "every axis answered sample 0, running", RUN_TIMEOUT_S)
    time.sleep(0.5)  # mid-run: the run takes seconds across the link
    pulling = time.time()
    pair.machine.cable(up=False)
    pulled_at = time.time()  # the link is down by now (ip returned)
    codes = wait_split(run, time.monotonic() - run.started + 15.0)
    plant_log = run.log("plant")
    assert codes["plant"] == 1, plant_log
    fault = next(line for line in plant_log.splitlines() if "plant: fault:" in line)
    # The lost peers are the axes whose command for the waiting sample did not arrive: both,
    # or one when the other's had crossed just before the pull.
    named = [axis for axis in ("x", "y") if f"axis_{axis} (no message on /cnc/{axis}/command)"
             in fault]
    assert named, fault
    detected_after = _stamp_of(plant_log, "plant: fault:") - pulled_at
    print(f"cable pulled ({pulled_at - pulling:.3f} s for ip link set down): plant fault "
          f"{detected_after:.3f} s after: {fault}")
    # The watchdog checks every 20 ms, yet the fault came up to half a second late (measured
    # 1.01, 1.50, 1.52, 1.51 s with peer_timeout 1 s, the last three at load average 14-20;
    # the cause is not established). The bound leaves that slack and no more than one timeout.
    assert detected_after <= 2.0 * peer_timeout
    for axis in ("axis_x", "axis_y"):
        assert codes[axis] == 1, run.log(axis)
        assert "no /cnc/joint_states from the plant" in run.log(axis)
    recorder.send_signal(signal.SIGINT)
    recorder.wait(timeout=30.0)
    k_fault = int(re.search(r"no command for sample (\d+)", fault).group(1))  # type: ignore[union-attr]
    recorded = _bag_sample_count(bag)
    print(f"bag on the workstation: {recorded} samples of joint_states; fault at sample "
          f"{k_fault}")
    # Every sample the axes answered crossed the link, and the recorder sat beside them.
    assert k_fault - 20 <= recorded <= k_fault + 1


def _timing(output: str) -> str:
    line = next(line for line in output.splitlines() if "program complete" in line)
    return line.split("samples", 1)[1]


def _cnc_run_on(pair: NetnsPair, role: str, scenario: Path, out: Path,
                nodes: str) -> subprocess.Popen[str]:
    """``cnc run SCENARIO --nodes ...`` on one host, the network setting from the environment."""
    host = pair.machine if role == "machine" else pair.workstation
    out.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.update({"CNC_NETWORK": "lan", "CNC_NETWORK_INTERFACES": host.interface,
                "ROS_DOMAIN_ID": "23"})
    return host.start([str(CNC), "run", str(scenario), "--out", str(out), "--nodes", nodes],
                      env, out.parent / f"{role}.log")


def test_real_time_across_the_link_with_the_launcher_beside_one_host(
        pair: NetnsPair, tmp_path: Path) -> None:
    scenario = {"name": "rt", "program": "contours/test_part.yaml",
                "mode": "realtime"}
    one_host = run_job(scenario, tmp_path / "one_host")
    assert one_host.code == 0, one_host.output
    path = tmp_path / "rt.yaml"
    path.write_text(json.dumps(scenario))  # YAML is a superset of JSON
    # The deployment split: the per-sample loop on the machine PC, the rest on the workstation.
    machine = _cnc_run_on(pair, "machine", path, tmp_path / "m" / "run", "plant,axis_x,axis_y")
    workstation = _cnc_run_on(pair, "workstation", path, tmp_path / "w" / "run",
                              "interpolator,contour_monitor")
    for process in (machine, workstation):
        process.wait(timeout=RUN_TIMEOUT_S)
    machine_log = (tmp_path / "m" / "machine.log").read_text()
    workstation_log = (tmp_path / "w" / "workstation.log").read_text()
    assert machine.returncode == 0, machine_log
    assert workstation.returncode == 0, workstation_log
    split = json.loads((tmp_path / "w" / "run" / "results.json").read_text())
    one = one_host.results
    print(f"one host: max contour error {one['overall']['max_um']:.3f} um; "
          f"{_timing(one_host.output)}")
    print(f"across the link: max contour error {split['overall']['max_um']:.3f} um; "
          f"{_timing(machine_log)}")
    assert split["n_samples"] == one["n_samples"]
    assert "deadline misses" in _timing(machine_log)  # the plant ran on the wall clock
