"""Acceptance (a): perfect model, no quantization - TSEEC, ZPETC and the radial feedforward.

Both axes run the Table A.2 models with the same models in the laws (a perfect model).
Steady state is the cruise of a segment from 0.15 s after it starts to 30 ms before it ends
(the preview laws start acting on the deceleration before it comes). The contour error is
the geometric distance to the programmed path (``cnc_interpolator.contour.contour_error``).
"""

import numpy as np
import pytest
from law_harness import laws, linear_machine, radial_um, run, steady

from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Program
from cnc_interpolator.standard_parts import circle_program, line_program

TARGET_UM = 0.05

PROGRAMS = [
    *[(f"line{angle:.0f}@{feed:.0f}", line_program(angle, feed, length=60.0))
      for angle in (45.0, 30.0) for feed in (1000.0, 3000.0, 6000.0)],
    *[(f"circle@{feed:.0f}", circle_program(10.0, feed)) for feed in (1000.0, 2000.0, 4000.0)],
]


def _steady_contour_um(name: str, program: Program) -> float:
    result, traj = run(laws(name), linear_machine(), program)
    mask = steady(traj)
    assert mask.sum() > 100
    return float(contour_error(program.segments, result.measured[mask]).max() * 1e3)


@pytest.mark.parametrize("name", ["tseec", "zpetc"])
@pytest.mark.parametrize(("label", "program"), PROGRAMS, ids=[p[0] for p in PROGRAMS])
def test_model_based_feedforward_has_no_steady_contour_error(
        name: str, label: str, program: Program) -> None:
    assert _steady_contour_um(name, program) < TARGET_UM, label


def test_radial_feedforward_removes_the_matched_p_radial_error() -> None:
    # 10 mm circle at 4000 mm/min: matched P leaves R (1 - |Gcl(j w)|) = 6.1 (X), 6.9 (Y) um.
    program = circle_program(10.0, 4000.0)
    centre = (10.0, 0.0)
    radial = {}
    for name in ("p", "feedforward"):
        result, traj = run(laws(name), linear_machine(), program)
        radial[name] = np.abs(radial_um(result.measured[steady(traj)], centre, 10.0)).max()
    assert radial["p"] == pytest.approx(6.9, abs=0.1)
    assert radial["feedforward"] < radial["p"] / 10.0
