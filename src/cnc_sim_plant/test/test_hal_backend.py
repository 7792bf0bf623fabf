"""The HAL backend's core (enable handshake, sampling, faults, safe stop) against a pin double.

The double stands in for a ``hal.component``: a dict of pins and a first-order drive that makes
``<axis>.enabled`` follow ``<axis>.enable`` after a number of polls. The real component is
exercised by test/test_hal_machine.py, which needs LinuxCNC HAL.
"""

from __future__ import annotations

import math
import re
from typing import Any

import pytest

from cnc_common.errors import ConfigError
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.hal_backend import HalMachine, hal_unavailable_reason, load_hal_file

AXES = ("x", "y")
TS = 1e-3


class FakePins:
    """Pins by name; drives become ready ``ready_after`` reads of .enabled after enable."""

    def __init__(self, ready_after: int = 3) -> None:
        self.values: dict[str, Any] = {"heartbeat": False, "watchdog-enable": False,
                                       "safety-fault": False}
        for axis in AXES:
            self.values |= {f"{axis}.command": 0.0, f"{axis}.position-fb": 1.5,
                            f"{axis}.velocity-fb": 0.0, f"{axis}.enable": False,
                            f"{axis}.enabled": False, f"{axis}.fault": False,
                            f"{axis}.ferror-fault": False}
        self.ready_after = ready_after
        self.polls = 0
        self.heartbeats = 0

    def __getitem__(self, name: str) -> Any:
        if name.endswith(".enabled") and self.values[name.replace("enabled", "enable")]:
            self.polls += 1
            if self.polls >= self.ready_after:
                self.values[name] = True
        return self.values[name]

    def __setitem__(self, name: str, value: Any) -> None:
        if name == "heartbeat" and value != self.values["heartbeat"]:
            self.heartbeats += 1
        self.values[name] = value


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def sleep(self, seconds: float) -> None:
        self.now += seconds

    def __call__(self) -> float:
        return self.now


def _enabled(pins: FakePins, **kwargs: Any) -> HalMachine:
    machine = HalMachine(pins, AXES, TS, saturation=10.0, **kwargs)
    clock = FakeClock()
    machine.enable(sleep=clock.sleep, clock=clock)
    return machine


def _assert_safe(pins: FakePins) -> None:
    for axis in AXES:
        assert pins.values[f"{axis}.command"] == 0.0
        assert pins.values[f"{axis}.enable"] is False
    assert pins.values["watchdog-enable"] is False


def test_enable_handshake_arms_the_watchdog_and_waits_for_every_drive() -> None:
    pins = FakePins(ready_after=5)
    machine = _enabled(pins)
    assert machine.enabled
    assert all(pins.values[f"{a}.enable"] and pins.values[f"{a}.enabled"] for a in AXES)
    assert pins.values["watchdog-enable"] is True
    assert pins.heartbeats >= 3  # the heartbeat runs while waiting, before the watchdog is armed


def test_a_drive_that_never_gets_ready_fails_the_handshake_and_is_left_safe() -> None:
    pins = FakePins(ready_after=10**9)
    machine = HalMachine(pins, AXES, TS, saturation=10.0, enable_timeout=0.05)
    clock = FakeClock()
    with pytest.raises(PlantError, match=r"axis x, y not ready .* 0.05 s after enable"):
        machine.enable(sleep=clock.sleep, clock=clock)
    _assert_safe(pins)


def test_a_drive_fault_before_enable_is_refused() -> None:
    pins = FakePins()
    pins.values["y.fault"] = True
    with pytest.raises(PlantError, match=r"drive fault on axis y before enable"):
        _enabled(pins)
    _assert_safe(pins)


def test_advance_writes_saturated_commands_and_toggles_the_heartbeat() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    beats = pins.heartbeats
    applied = machine.advance([12.5, -0.25])
    assert applied == [10.0, -0.25]  # the +-10 V DAC limit
    assert pins.values["x.command"] == 10.0
    assert pins.values["y.command"] == -0.25
    assert pins.heartbeats == beats + 1
    assert machine.k == 1


def test_measure_differences_positions_per_sample_or_takes_the_drive_velocity() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    assert machine.measure() == ([1.5, 1.5], [0.0, 0.0])
    machine.advance([0.0, 0.0])
    pins.values["x.position-fb"] = 1.502
    positions, velocities = machine.measure()
    assert positions == [1.502, 1.5]
    assert velocities[0] == pytest.approx(2.0, abs=1e-9)  # mm/s: 2 um in 1 ms
    assert machine.measure() == (positions, velocities)  # one reading per sample
    with_drive = _enabled(FakePins(), velocity_feedback=True)
    with_drive.port["y.velocity-fb"] = -3.25  # type: ignore[index]
    assert with_drive.measure()[1] == [0.0, -3.25]


def test_a_drive_fault_while_running_stops_the_machine_safely() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    machine.advance([1.0, 1.0])
    pins.values["x.fault"] = True
    with pytest.raises(PlantError, match=r"drive fault on axis x at sample 1 \(pin x.fault"):
        machine.advance([1.0, 1.0])
    _assert_safe(pins)


def test_hold_beats_while_sample_0_waits_and_stops_safely_on_a_fault() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    before = pins.heartbeats
    for _ in range(3):
        machine.hold()
    assert pins.heartbeats == before + 3  # HAL's watchdog keeps seeing a live plant
    assert machine.k == 0
    assert machine.enabled
    pins.values["y.fault"] = True
    with pytest.raises(PlantError, match=r"drive fault on axis y waiting for sample 0"):
        machine.hold()
    _assert_safe(pins)


def test_a_drive_that_drops_ready_while_running_is_a_fault() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    pins.ready_after = 10**9  # the drive stays down
    pins.values["y.enabled"] = False  # e.g. HAL's heartbeat watchdog tripped
    with pytest.raises(PlantError, match=r"drive of axis y dropped ready at sample 0"):
        machine.advance([0.5, 0.5])
    _assert_safe(pins)


def test_a_nan_command_is_refused_and_the_machine_left_safe() -> None:
    pins = FakePins()
    machine = _enabled(pins)
    with pytest.raises(PlantError, match=r"command of axis y at sample 0 is nan"):
        machine.advance([0.0, math.nan])
    _assert_safe(pins)


def test_commands_before_the_handshake_are_refused() -> None:
    machine = HalMachine(FakePins(), AXES, TS, saturation=10.0)
    with pytest.raises(PlantError, match="not enabled"):
        machine.advance([0.0, 0.0])


def test_close_leaves_the_machine_safe_once_and_releases_the_component() -> None:
    pins = FakePins()
    released: list[bool] = []
    machine = _enabled(pins, on_close=lambda: released.append(True))
    machine.advance([3.0, -3.0])
    machine.close()
    machine.close()
    _assert_safe(pins)
    assert released == [True]


def test_missing_hal_file_and_missing_halcmd_are_clear_errors(tmp_path, monkeypatch) -> None:
    with pytest.raises(ConfigError, match=r"HAL file '.*nope.hal' does not exist"):
        load_hal_file(tmp_path / "nope.hal")
    file = tmp_path / "m.hal"
    file.write_text("loadrt threads\n")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ConfigError, match=r"halcmd not found .*install_hal.sh"):
        load_hal_file(file)


def test_without_the_hal_module_the_reason_names_the_install_command(monkeypatch) -> None:
    import builtins  # noqa: PLC0415

    real_import = builtins.__import__

    def no_hal(name: str, *args: Any, **kwargs: Any) -> Any:
        if name in ("hal", "_hal"):
            raise ImportError("No module named 'hal'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(__import__("sys").modules, "hal", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_hal)
    reason = hal_unavailable_reason()
    assert reason is not None
    assert "scripts/install_hal.sh" in reason


class CountingPins(FakePins):
    """A servo thread that completes a period every ``reads_per_period`` reads of its count."""

    def __init__(self, reads_per_period: int) -> None:
        super().__init__()
        self.values["servo-count"] = 2**32 - 1
        self.reads = 0
        self.reads_per_period = reads_per_period

    def __getitem__(self, name: str) -> Any:
        if name == "servo-count" and self.reads_per_period:
            self.reads += 1
            if self.reads % self.reads_per_period == 0:
                self.values[name] = (self.values[name] + 1) % 2**32
        return super().__getitem__(name)


def test_the_servo_edge_is_the_first_read_that_sees_the_count_advance() -> None:
    pins = CountingPins(reads_per_period=4)
    clock = FakeClock()

    def tick() -> float:
        clock.now += 1e-5  # each clock read is 10 us of polling
        return clock.now

    machine = HalMachine(pins, AXES, TS, saturation=10.0, servo_clock=True)
    edge = machine.servo_edge(timeout=0.01, clock=tick)
    assert pins.values["servo-count"] == 0  # wrapped from 2**32 - 1
    assert edge == pytest.approx(clock.now, abs=1e-12)
    assert machine.servo_count() == 0


def test_a_servo_count_that_stands_still_gives_no_edge_and_the_wall_clock_none() -> None:
    clock = FakeClock()

    def tick() -> float:
        clock.now += 1e-4
        return clock.now

    standing = HalMachine(CountingPins(reads_per_period=0), AXES, TS, saturation=10.0,
                          servo_clock=True)
    assert standing.servo_edge(timeout=0.005, clock=tick) is None
    assert 0.005 <= clock.now <= 0.005 + 2e-4
    assert HalMachine(FakePins(), AXES, TS, saturation=10.0).servo_count() is None


def test_the_hal_side_trip_gets_the_reference_and_the_limit_plus_one_samples_travel() -> None:
    pins = FakePins()
    machine = _enabled(pins, hold_limits=(0.5, 0.7))
    # At enable, before any reference: hold where the axes are, within min_ferror.
    assert [pins.values[f"{a}.reference"] for a in AXES] == [1.5, 1.5]
    assert [pins.values[f"{a}.ferror-limit"] for a in AXES] == [0.5, 0.7]
    machine.expect([(2.0, 1.0, 100.0), (-3.0, 1.25, -50.0)])
    assert [pins.values[f"{a}.reference"] for a in AXES] == [2.0, -3.0]
    assert pins.values["x.ferror-limit"] == pytest.approx(1.0 + 100.0 * TS, abs=1e-15)
    assert pins.values["y.ferror-limit"] == pytest.approx(1.25 + 50.0 * TS, abs=1e-15)


@pytest.mark.parametrize(("pin", "message"), [
    ("y.ferror-fault", "HAL following-error trip on axis y at sample 0 (pin y.ferror-fault"),
    ("safety-fault", "HAL safety chain tripped at sample 0 (pin safety-fault)"),
])
def test_a_trip_on_the_hal_side_stops_the_plant_naming_it(pin: str, message: str) -> None:
    pins = FakePins()
    machine = _enabled(pins)
    pins.values[pin] = True
    with pytest.raises(PlantError, match=re.escape(message)):
        machine.advance([1.0, 1.0])
    _assert_safe(pins)
