"""The plant's parameter table and the machines it builds."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from cnc_sim_plant.config import (
    PHYSICAL_DEFAULTS,
    PlantSettings,
    axis_specs,
    build_machine,
    plant_specs,
)
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_fit import REFINED, default_axis_params
from cnc_sim_plant.physical_ros import params_to_ros_parameters

CONFIG = Path(__file__).resolve().parents[3] / "config"


def _values(model: str, **overrides: object) -> dict[str, object]:
    specs = [*plant_specs(), *axis_specs("x", model), *axis_specs("y", model)]
    return {s.name: s.default for s in specs} | {"model": model} | overrides


@pytest.mark.parametrize("axis", ["x", "y"])
def test_physical_defaults_are_the_fit_and_the_config_file(axis: str) -> None:
    fresh = params_to_ros_parameters(default_axis_params(axis), axis)
    stored = {f"physical.{axis}.{k}": v for k, v in PHYSICAL_DEFAULTS[axis].items()}
    assert set(fresh) == set(stored)
    for name, value in fresh.items():
        if name.rsplit(".", 1)[1] not in REFINED:  # those: test_config_holds_the_default_fit
            assert stored[name] == pytest.approx(value, rel=1e-9), name
    config = yaml.safe_load((CONFIG / "physical_axes.yaml").read_text())
    for name, value in stored.items():
        assert config["plant"]["ros__parameters"][name] == pytest.approx(value, rel=1e-12), name


@pytest.mark.parametrize("model", ["identified", "physical"])
def test_every_model_builds_and_moves(model: str) -> None:
    machine = build_machine(PlantSettings.from_values(_values(model, quantization=0.0)))
    if model == "physical":
        assert isinstance(machine._axes[0].model, PhysicalAxis)
    for _ in range(300):
        machine.advance([1.0, -1.0])
    positions, velocities = machine.measure()
    # 1 V for 0.3 s at Kv ~ 23-26 mm/s/V: about 7 mm, in the commanded directions.
    assert 5.0 < positions[0] < 9.0
    assert -9.0 < positions[1] < -5.0
    assert np.isfinite(velocities).all()


def test_bad_axis_names_are_rejected() -> None:
    with pytest.raises(ValueError, match="distinct identifiers"):
        PlantSettings.from_values(_values("identified", axes=["x", "x"]))
