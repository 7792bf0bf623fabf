"""Acceptance at delay d + 1: every law on the 10 mm circle at 1000 mm/min, one sample late.

In real time an axis node answers some samples one period late and the plant applies its
previous command then (``cnc_sim_plant.lockstep.CommandGate.take_latest``), so the machine sees
the law with the model's delay d at some samples and d + 1 at others. Each law runs built for
real time (the axis node's ``mode: realtime``) against

* the Table A.2 machine with one more sample of delay than the law's model (d + 1), and with
  30 % of the samples late at random (seeded), and
* the physical drive (friction, 1 um encoder) with every sample late (d + 1),

and is compared with its own lockstep run at delay d. Parametrized over ``registry.LAWS``.
Run with ``-s`` to see the contour errors.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from law_harness import (
    LateMachine,
    delayed_linear_machine,
    laws,
    linear_machine,
    physical_machine,
    run,
)

from cnc_axis_control.registry import LAWS
from cnc_interpolator.contour import contour_error
from cnc_interpolator.standard_parts import circle_program

if TYPE_CHECKING:
    from collections.abc import Callable

    from cnc_common.machine import SampledMachine

PROGRAM = circle_program(10.0, 1000.0)
U_LIMIT = 10.0  # V: the DAC range; a law that reaches it is no longer in linear control
# um: about twice P's own contour error on the physical drive at delay d (5.6 um); the lockstep
# ISMC design, unstable at d + 1, leaves the path by 346 um (Table A.2) and 163 um (physical).
CONTOUR_LIMIT_UM = 10.0
LATE_SHARE = 0.3

RUNS: dict[str, Callable[[], SampledMachine]] = {
    "table_a2 d+1": lambda: delayed_linear_machine(1),
    "table_a2 30% late": lambda: LateMachine(linear_machine(), late=LATE_SHARE),
    "physical d+1": lambda: LateMachine(physical_machine(), late=1.0),
}
"""Real-time runs (the laws built for real time), by the machine they run on."""

BASELINES: dict[str, Callable[[], SampledMachine]] = {
    "table_a2": linear_machine, "physical": physical_machine}
"""Lockstep runs at delay d, per machine."""


def _contour_um(name: str, *, realtime: bool, machine: SampledMachine) -> tuple[float, float]:
    """Return (max contour error in um, max |u| in V) of law ``name`` on the circle."""
    result, _ = run(laws(name, realtime=realtime), machine, PROGRAM)
    assert np.isfinite(result.measured).all()
    assert np.isfinite(result.command).all()
    error = contour_error(PROGRAM.segments, result.measured)
    return float(error.max() * 1e3), float(np.abs(result.command).max())


@pytest.mark.parametrize("name", list(LAWS))
def test_every_law_stays_stable_and_on_the_path_one_sample_late(name: str) -> None:
    baseline = {m: _contour_um(name, realtime=False, machine=f())[0]
                for m, f in BASELINES.items()}
    lines = [f"{name}: lockstep d " + ", ".join(f"{m} {e:.3g} um" for m, e in baseline.items())]
    for label, machine in RUNS.items():
        contour, command = _contour_um(name, realtime=True, machine=machine())
        lines.append(f"  real time, {label}: {contour:.3g} um (max |u| {command:.3g} V)")
        assert command < U_LIMIT, (label, command)
        assert contour < CONTOUR_LIMIT_UM, (label, contour)
    print("\n".join(lines))


def test_the_lockstep_ismc_design_leaves_the_path_one_sample_late() -> None:
    # What the real-time design (and the robustness check, which finds a pole at |z| = 1.13
    # for this design at d + 1) is for: run lockstep's ISMC against the d + 1 machine.
    contour, command = _contour_um("ismc", realtime=False, machine=delayed_linear_machine(1))
    assert contour > 10.0 * CONTOUR_LIMIT_UM
    assert command >= U_LIMIT  # driven into the DAC limit


def test_every_sample_late_is_one_sample_more_delay() -> None:
    late, _ = run(laws("p"), LateMachine(linear_machine(), late=1.0), PROGRAM)
    delayed, _ = run(laws("p"), delayed_linear_machine(1), PROGRAM)
    np.testing.assert_array_equal(late.measured, delayed.measured)
