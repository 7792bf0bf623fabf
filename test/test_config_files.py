"""Every shipped configuration file loads and names only parameters the nodes declare."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cnc_interpolator.program_io import load_program
from cnc_interpolator.trajectory import sample_program
from cnc_tools.launching.scenario import (
    ScenarioError,
    load_scenario,
    node_parameters,
    plant_parameter_names,
    scenario_from_dict,
)

pytestmark = pytest.mark.ros_free

CONFIG = Path(__file__).resolve().parents[1] / "config"


CONTOURS = sorted((CONFIG / "contours").glob("*.yaml"))
SCENARIOS = sorted((CONFIG / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", CONTOURS, ids=lambda p: p.stem)
def test_contour_files_are_valid_programs(path: Path) -> None:
    program = load_program(path)
    traj = sample_program(program, dt=1e-3)
    assert traj.n_samples > 100


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_files_build_their_graph(path: Path, tmp_path: Path) -> None:
    params = node_parameters(load_scenario(path), tmp_path)
    assert set(params) >= {"plant", "axis_x", "axis_y", "interpolator", "contour_monitor"}


def test_physical_params_file_names_only_plant_parameters() -> None:
    data = yaml.safe_load((CONFIG / "physical_axes.yaml").read_text())
    names = set(data["plant"]["ros__parameters"])
    assert names <= plant_parameter_names(["x", "y"], "physical")


def test_a_misspelt_parameter_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"plant: unknown parameters \['quantisation'\]"):
        node_parameters(scenario_from_dict({"machine": {"quantisation": 0.0}}), tmp_path)


def test_a_hal_scenario_selects_the_hal_backend_in_real_time(tmp_path: Path) -> None:
    scenario = scenario_from_dict({"hal": {"machine": "hal/sim_machine.hal",
                                           "nets": "hal/plant_nets.hal"}})
    assert scenario.mode == "realtime"
    plant = node_parameters(scenario, tmp_path)["plant"]
    assert plant["backend"] == "hal"
    assert plant["hal.nets_file"] == str(CONFIG / "hal" / "plant_nets.hal")
    assert plant["mode"] == "realtime"


@pytest.mark.parametrize(("hal", "mode", "message"), [
    ({"machine": "hal/none.hal"}, "realtime", r"hal.machine: file 'hal/none.hal' not found"),
    ({"machine": "hal/sim_machine.hal", "pins": 1}, "realtime",
     r"must be a mapping with keys machine and/or nets"),
    ({"nets": "hal/plant_nets.hal"}, "lockstep", r"mode='lockstep': a HAL machine runs on the "
                                                 r"wall clock; use realtime"),
])
def test_bad_hal_scenarios_are_refused(hal: dict[str, object], mode: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict({"hal": hal, "mode": mode})
