"""A G-code part's run description and results, ROS-free (what the nodes exchange)."""

import numpy as np
import pytest

from cnc_interpolator.errors import PathError
from cnc_interpolator.gcode import GcodeError, parse_gcode
from cnc_interpolator.part_program import plan_part
from cnc_interpolator.program_format import validate_program
from cnc_interpolator.program_io import (
    describe_run,
    load_part,
    load_program,
    parse_part,
    parse_run,
    part_info,
)
from cnc_interpolator.results import evaluate_part_run, line_per_sample

TS = 1e-3
TEXT = "G21 G90 G64 P0.05\nG0 X1 Y0\nG1 X10 F2400\nY8\nX0\nM2\n"


@pytest.fixture(scope="module")
def part():
    return plan_part(parse_gcode(TEXT), ts=TS)


def test_run_description_round_trip(part):
    info = part_info(part, source="part.ngc")
    text = describe_run(part.commanded, ts=TS, axes=["x", "y"], n_samples=part.n_samples,
                        part=info)
    program, ts, axes, n = parse_run(text)
    assert program == part.commanded
    validate_program(program)  # the monitor's own check of the commanded path
    assert (ts, axes, n) == (TS, ["x", "y"], part.n_samples)
    assert parse_part(text) == info
    assert parse_part(describe_run(None, ts=TS, axes=["x", "y"], n_samples=3)) is None


def test_line_marks_give_back_the_line_of_every_sample(part):
    info = part_info(part, source="part.ngc")
    np.testing.assert_array_equal(line_per_sample(info["line_marks"], part.n_samples),
                                  part.line)
    assert info["cycle_time_s"] == pytest.approx((np.flatnonzero(part.line)[-1] + 1) * TS)
    assert info["blend_deviation_mm"] == pytest.approx(0.05)  # both corners use all of P


def test_part_results_measure_against_the_commanded_path(part):
    info = part_info(part, source="part.ngc")
    offset = part.position + np.array([0.0, 0.002])  # 2 um off in +Y everywhere
    result = evaluate_part_run(part.commanded, TS, ("x", "y"), offset, info)
    # On the reference itself the error is 0; shifted by 2 um it is at most 2 um.
    assert result.overall()["max_um"] == pytest.approx(2.0, abs=1e-6)
    assert result.overall()["blend_deviation_um"] == pytest.approx(50.0)
    worst = result.worst_lines()
    assert {w["line"] for w in worst} <= {2, 3, 4, 5}
    assert worst[0]["max_um"] == pytest.approx(result.overall()["max_um"])
    assert result.to_dict(scenario="s")["kind"] == "gcode"


def test_files(tmp_path):
    good = tmp_path / "good.nc"
    good.write_text(TEXT)
    assert load_part(good, ts=TS).n_samples > 0
    with pytest.raises(PathError, match="is G-code"):
        load_program(good)
    bad = tmp_path / "bad.tap"
    bad.write_text("G21\nG1 X1 F100\nG18\n")
    with pytest.raises(GcodeError, match=r"bad\.tap:3: G18: "):
        load_part(bad, ts=TS)
    empty = tmp_path / "empty.ngc"
    empty.write_text("G21 G90\nM2\n")
    with pytest.raises(PathError, match="no moves"):
        load_part(empty, ts=TS)
