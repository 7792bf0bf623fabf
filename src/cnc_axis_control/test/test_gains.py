"""Axis models, matched gains and the stable gain range."""

import math

import numpy as np
import pytest

from cnc_axis_control.errors import ControllerError, ModelError
from cnc_axis_control.gains import check_kp, kp_stability_limit, matched_gains
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2

MODELS = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3) for a, v in TABLE_A2.items()}


@pytest.mark.parametrize(("axis", "kv"), [("x", 25.5), ("y", 23.4)])
def test_velocity_gain_matches_design_note(axis: str, kv: float) -> None:
    # The design proposal's figures: Kv = B(1)/(A1(1) Ts) is about 25.5 (X) and 23.4 (Y) mm/s/V.
    assert MODELS[axis].velocity_gain == pytest.approx(kv, abs=0.05)


@pytest.mark.parametrize("axis", sorted(MODELS))
def test_stability_limit_is_where_closed_loop_poles_cross_the_unit_circle(axis: str) -> None:
    model = MODELS[axis]
    limit = kp_stability_limit(model)
    # Outside reference: the closed-loop poles from numpy.roots of A + kp q^-d B.
    assert np.abs(model.closed_loop_poles(0.999 * limit)).max() < 1.0
    assert np.abs(model.closed_loop_poles(1.001 * limit)).max() > 1.0
    assert check_kp(model, 0.99 * limit) is None
    reason = check_kp(model, 1.01 * limit, axis=axis)
    assert reason is not None
    assert f"axis {axis}" in reason
    assert "stable range" in reason


def test_matched_gains_equalise_the_loop_gain() -> None:
    gains = matched_gains(MODELS, loop_gain=100.0)
    for axis, kp in gains.items():
        assert kp * MODELS[axis].velocity_gain == pytest.approx(100.0, rel=1e-12)
    with pytest.raises(ControllerError, match="outside the stable range"):
        matched_gains(MODELS, loop_gain=5000.0)
    with pytest.raises(ControllerError, match="must be positive"):
        matched_gains(MODELS, loop_gain=-1.0)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [({"a": (2.0, 1.0)}, "monic"), ({"delay": 0}, "delay"), ({"b": (math.nan,)}, "finite"),
     ({"b": (0.01, -0.01)}, "static gain"), ({"b": (0.0,)}, "nonzero coefficient")],
)
def test_bad_models_are_rejected(kwargs: dict[str, object], words: str) -> None:
    base = {"b": (0.01,), "a": (1.0, -1.0), "delay": 1, "ts": 1e-3} | kwargs
    with pytest.raises(ModelError, match=words):
        AxisModel(**base)  # type: ignore[arg-type]
