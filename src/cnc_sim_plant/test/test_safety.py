"""The safety limits of one axis: LinuxCNC's following-error rule, travel, command; the window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cnc_common.errors import ConfigError
from cnc_sim_plant.config import PlantSettings, axis_specs, build_machine, plant_specs
from cnc_sim_plant.safety import (
    DEFAULTS,
    TRIM_BATCH,
    AxisLimits,
    ReferenceWindow,
    check_command,
    check_position,
    ferror_limit,
    limits_from_values,
    safety_specs,
)


def _linuxcnc_limit(min_ferror: float, max_ferror: float, vel_limit: float,
                    vel_cmd: float) -> float:
    # motion/control.c (LinuxCNC): ferror_limit = max_ferror * |vel_cmd| / vel_limit, raised
    # to min_ferror when below it.
    limit = max_ferror * math.fabs(vel_cmd) / vel_limit
    return max(limit, min_ferror)


@pytest.mark.parametrize("velocity", [0.0, 1.0, -10.0, 40.0, 199.9, 200.0, -500.0])
def test_the_following_error_limit_is_linuxcncs(velocity: float) -> None:
    limits = AxisLimits(min_ferror=0.05, ferror=2.0, max_velocity=200.0)
    assert ferror_limit(limits, velocity) == _linuxcnc_limit(0.05, 2.0, 200.0, velocity)


def test_following_error_at_and_beyond_the_limit() -> None:
    limits = AxisLimits(min_ferror=0.1, ferror=1.0, max_velocity=100.0)
    # At 50 mm/s the limit is 0.5 mm: 0.5 is allowed, anything beyond trips, both signs.
    assert check_position("x", limits, measured=0.0, reference=(0.5, 50.0), k=3) is None
    trip = check_position("x", limits, measured=1.0, reference=(0.4, -50.0), k=3)
    assert trip is not None
    assert (trip.quantity, trip.value, trip.limit, trip.k) == ("following error", -0.6, 0.5, 3)
    assert trip.describe() == ("axis x following error -0.6 mm exceeds its limit 0.5 mm at "
                               "sample 3")


def test_travel_limits_apply_to_the_measurement_and_the_reference() -> None:
    limits = AxisLimits(min_position=-10.0, max_position=10.0)
    assert check_position("y", limits, measured=10.0, reference=None, k=0) is None
    trip = check_position("y", limits, measured=10.001, reference=None, k=0)
    assert trip is not None
    assert (trip.quantity, trip.limit) == ("position", 10.0)
    trip = check_position("y", limits, measured=0.0, reference=(-10.5, 0.0), k=1)
    assert trip is not None
    assert (trip.quantity, trip.value, trip.limit) == ("reference position", -10.5, -10.0)
    trip = check_position("y", limits, measured=math.nan, reference=None, k=2)
    assert trip is not None  # a NaN measurement is outside every range
    assert trip.quantity == "position"


@pytest.mark.parametrize(("command", "trips"), [
    (0.0, False), (-100.0, False), (100.0, False), (100.0001, True), (-1e6, True),
    (math.nan, True), (-math.inf, True)])
def test_the_command_limit(command: float, trips: bool) -> None:
    trip = check_command("x", AxisLimits(max_command=100.0), command, 7)
    assert (trip is not None) == trips
    if trip is not None:
        assert (trip.quantity, trip.limit, trip.unit, trip.k) == ("command", 100.0, "V", 7)


def test_limits_are_validated_naming_axis_quantity_and_value() -> None:
    values = {s.name: s.default for s in safety_specs("x")}
    assert limits_from_values("x", values) == AxisLimits()
    with pytest.raises(ConfigError, match=r"axis x: min_position=5.0 mm must be below "
                                          r"max_position=-5.0 mm"):
        limits_from_values("x", values | {"x.min_position": 5.0, "x.max_position": -5.0})
    with pytest.raises(ConfigError, match=r"min_ferror=0.0 must be > 0"):
        AxisLimits(min_ferror=0.0)


def test_every_limit_is_declared_once_with_a_unit_and_the_dataclass_defaults() -> None:
    specs = {s.name.split(".", 1)[1]: s for s in safety_specs("z")}
    assert set(specs) == set(DEFAULTS)
    for name, spec in specs.items():
        assert spec.unit in {"mm", "mm/s", "V"}
        assert spec.default == getattr(AxisLimits(), name)
        assert spec.minimum is not None
        assert spec.maximum is not None
        assert spec.minimum <= float(spec.default) <= spec.maximum  # type: ignore[arg-type]
    names = {s.name for s in axis_specs("x")}
    assert {f"x.{n}" for n in DEFAULTS} <= names  # the plant declares them per axis


def test_the_window_joins_chunks_drops_checked_samples_and_ignores_resends() -> None:
    window = ReferenceWindow(("x", "y"))
    n = 2 * TRIM_BATCH
    rows = np.arange(2.0 * n).reshape(n, 2)
    window.extend(0, ("y", "x"), rows[:10], -rows[:10])  # columns in another order
    window.extend(10, ("y", "x"), rows[10:], -rows[10:])
    assert window.at(7) == [(15.0, -15.0), (14.0, -14.0)]
    window.trim(TRIM_BATCH + 1)
    assert window.at(TRIM_BATCH) is None  # dropped: checked
    window.extend(0, ("y", "x"), rows[: n - 2], -rows[: n - 2])  # an old chunk again
    last = [(2.0 * n - 1, 1 - 2.0 * n), (2.0 * n - 2, 2 - 2.0 * n)]
    assert window.at(n - 1) == last  # kept: the resend ends before it
    assert window.at(n) is None
    window.extend(n + 20, ("x", "y"), rows[:2], rows[:2])  # a gap: a new stream
    assert window.at(n - 1) is None
    assert window.at(n + 21) == [(2.0, 2.0), (3.0, 3.0)]
    with pytest.raises(ConfigError, match="lacks axis y"):
        window.extend(n + 22, ("x",), rows[:2, :1], rows[:2, :1])


def test_gain_scale_three_is_the_drive_given_three_times_the_command() -> None:
    specs = [*plant_specs(), *axis_specs("x"), *axis_specs("y")]
    values = {s.name: s.default for s in specs} | {"quantization": 0.0}
    plain = build_machine(PlantSettings.from_values(values))
    tripled = build_machine(PlantSettings.from_values(values | {"x.gain_scale": 3.0}))
    rng = np.random.default_rng(5)
    for _ in range(300):
        u = [float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-3.0, 3.0))]
        plain.advance([3.0 * u[0], u[1]])  # below the 10 V saturation the model is linear
        tripled.advance(u)
        assert tripled.measure() == plain.measure()  # 3 * u is the same product either way
        assert tripled.outputs() == u  # the DAC outputs the command; the gain is the drive's
