"""Sample stamps and parameter specs of the graph contract."""

import math

import pytest

from cnc_common.errors import ConfigError
from cnc_common.interface import (
    ParamSpec,
    check_in_range,
    display_every,
    merge_specs,
    sample_of,
    stamp_of,
)


@pytest.mark.parametrize("ts", [1e-3, 2.5e-4, 0.01])
def test_stamps_round_trip_exactly_over_long_runs(ts: float) -> None:
    for k in [0, 1, 999, 10**6, 10**9 + 7]:
        sec, nanosec = stamp_of(k, ts)
        assert 0 <= nanosec < 1_000_000_000
        assert sample_of(sec, nanosec, ts) == k


def test_off_grid_stamp_is_rejected() -> None:
    with pytest.raises(ConfigError, match="not a multiple"):
        sample_of(0, 500_000, 1e-3)


def test_range_check_names_quantity_value_and_limit() -> None:
    spec = ParamSpec("kp", 1.0, "Gain.", "V/mm", 0.0, 10.0)
    assert check_in_range(spec, 5.0) is None
    assert check_in_range(spec, 20.0) == "kp=20.0 V/mm is above the maximum 10.0 V/mm"
    assert "finite" in str(check_in_range(spec, float("nan")))
    choice = ParamSpec("mode", "a", "Mode.", choices=("a", "b"))
    assert check_in_range(choice, "c") == "mode='c' is not one of a, b"


def test_conflicting_declarations_are_rejected() -> None:
    a = ParamSpec("kp", 1.0, "Gain.", "V/mm", 0.0, 10.0)
    b = ParamSpec("kp", 2.0, "Gain.", "V/mm", 0.0, 10.0)
    assert merge_specs([[a], [a]]) == {"kp": a}
    with pytest.raises(ConfigError, match="declared twice"):
        merge_specs([[a], [b]])


@pytest.mark.parametrize(("ts", "rate", "period_s"), [
    (0.001, 50.0, 0.02), (0.0005, 50.0, 0.02), (0.001, 30.0, 0.033), (0.001, 2000.0, 0.001)])
def test_display_every_is_the_sample_count_nearest_the_display_period(
        ts: float, rate: float, period_s: float) -> None:
    every = display_every(ts, rate)
    # The displayed period is the whole number of samples nearest 1/rate, never below one sample.
    assert every >= 1
    assert abs(every * ts - period_s) <= ts / 2 + 1e-12


@pytest.mark.parametrize(("ts", "rate", "quantity"), [(0.0, 50.0, "sample time"),
                                                      (0.001, 0.0, "display rate"),
                                                      (0.001, math.nan, "display rate")])
def test_display_every_refuses_non_positive_inputs(ts: float, rate: float, quantity: str) -> None:
    with pytest.raises(ConfigError, match=quantity):
        display_every(ts, rate)
