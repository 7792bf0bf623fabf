"""``cnc identify --accuracy``: the plan printed without starting anything, and refusals.

The expected numbers come from the planner itself (``plan_overrides``, the function the
command calls), never pasted: the command must print what the planner computed. ``--machine``
selects the plant (``{model: physical}``: the physical drive, planned within its linear range
and above its friction floors).
"""

from __future__ import annotations

import dataclasses
import re
import subprocess

import pytest
from graph_helpers import CNC

from cnc_common.table_a2 import TABLE_A2
from cnc_tools.jobs.identify import (
    FRICTION_MIN_AMPLITUDE,
    FRICTION_MIN_DIVIDER,
    IdentifyOptions,
    drive_command_step,
    parse_machine,
    plan_overrides,
)
from cnc_tools.launching.scenario import ScenarioError

pytestmark = pytest.mark.ros_free

NOISE = 0.0002  # mm


def _cnc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CNC), "identify", "--noise", str(NOISE), *args],
                          capture_output=True, text=True, timeout=60, check=False)


def _percentages(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"([0-9.]+) %", line)]


def test_plan_only_prints_the_plan_and_the_predicted_standard_deviations() -> None:
    done = _cnc("--accuracy", "1%", "--plan-only")
    assert done.returncode == 0, done.stdout + done.stderr
    plan, _ = plan_overrides(IdentifyOptions(machine={"noise_std": NOISE}), 0.01)
    lines = done.stdout.strip().splitlines()
    d = plan.design
    assert lines[0].startswith(f"plan: Kp = {d.kp:.4g} V/mm, PRBS n = {d.bits}, "
                               f"p = {d.divider}, +-{d.amplitude:.4g} mm, N = {d.length}")
    for axis in ("x", "y"):
        [line] = [x for x in lines if x.startswith(f"  axis {axis} predicted (3 sigma")]
        printed = _percentages(line)
        expected = [100 * plan.n_sigma * r for r in plan.relative_std[axis]]
        assert len(printed) == len(plan.names)
        assert all(abs(p - e) <= 0.005 for p, e in zip(printed, expected, strict=True))
        assert max(printed) <= 1.0  # the request, met on every coefficient
    assert "friction:" in done.stdout
    assert "Traceback" not in done.stderr
    assert "plant:" not in done.stdout  # nothing started


def test_an_impossible_accuracy_names_the_limit_and_the_best_reachable() -> None:
    done = _cnc("--accuracy", "0.01%", "--plan-only")
    assert done.returncode == 1, done.stdout + done.stderr
    plan, _ = plan_overrides(IdentifyOptions(machine={"noise_std": NOISE}), 0.0001)
    assert not plan.feasible
    out = done.stdout
    assert out.startswith("best reachable plan (request impossible)")
    [reason] = [x.strip() for x in out.splitlines() if "is not reachable" in x]
    assert reason == plan.reason
    assert reason.startswith("0.01 % is not reachable: within the duration limit 60 s and "
                             f"the {plan.amplitude_limit} limit")
    assert abs(_percentages(reason)[-1] - 100 * plan.worst) <= 0.005 * 100 * plan.worst


def test_an_impossible_accuracy_starts_nothing_without_plan_only() -> None:
    done = _cnc("--accuracy", "0.01%")
    assert done.returncode == 1, done.stdout + done.stderr
    assert "error: 0.01 % is not reachable" in done.stdout
    assert "plant:" not in done.stdout


def test_machine_physical_plans_the_physical_drive() -> None:
    done = _cnc("--machine", "{model: physical}", "--accuracy", "5%",
                "--max-following-error", "1", "--plan-only")
    assert done.returncode == 0, done.stdout + done.stderr
    options = IdentifyOptions(machine={"model": "physical", "noise_std": NOISE},
                              identification={"limits.max_following_error": 1.0})
    plan, _ = plan_overrides(options, 0.05)
    assert done.stdout.strip().splitlines() == plan.lines()
    assert "amplitude set by the drive's linear range" in done.stdout
    linear, _ = plan_overrides(dataclasses.replace(options, machine={"noise_std": NOISE}), 0.05)
    d = plan.design
    assert d != linear.design  # the flag reached the planner ...
    # ... which kept the PRBS's command steps (2 Kp a) within the drive's linear range
    # and the amplitude and clock above the friction floors.
    plant = {"model": "physical"}
    assert all(2.0 * d.kp * d.amplitude <= drive_command_step(plant, a) for a in TABLE_A2)
    assert d.amplitude >= FRICTION_MIN_AMPLITUDE
    assert d.divider >= FRICTION_MIN_DIVIDER
    assert "plant:" not in done.stdout  # nothing started


def test_a_misspelt_machine_parameter_is_refused_before_planning() -> None:
    # ROS would ignore an undeclared plant parameter: planned silently on the linear model.
    options = IdentifyOptions(machine={"modle": "physical", "noise_std": NOISE})
    with pytest.raises(ScenarioError, match=re.escape("plant: unknown parameters ['modle']")):
        plan_overrides(options, 0.05)


def test_parse_machine_reads_a_mapping_of_plant_parameters() -> None:
    assert parse_machine("{model: physical, physical.x.coulomb_friction: 0}") == {
        "model": "physical", "physical.x.coulomb_friction": 0}
    assert parse_machine("{noise_std: 2e-4}") == {"noise_std": 2e-4}  # YAML 1.2 floats


@pytest.mark.parametrize(("text", "message"), [
    ("physical", "must be a YAML mapping of plant parameters"),
    ("[model, physical]", "must be a YAML mapping of plant parameters"),
    ("{model: [", "is not YAML: expected the node content"),
])
def test_parse_machine_refuses_what_is_not_a_mapping(text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(f"--machine {text!r} ") + ".*" +
                       re.escape(message)):
        parse_machine(text)
