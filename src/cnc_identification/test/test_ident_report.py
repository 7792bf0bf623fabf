"""Results as plain data, the model message, the axis params file and Tables A.1/A.2."""

from __future__ import annotations

import json

import pytest
import yaml
from ident_cases import AXES, TS, record

from cnc_common.transfer_function import MODEL_PARAMETERS, PARAM_A, PARAM_B, PARAM_DELAY
from cnc_identification import DiscreteModel, identify_axis
from cnc_identification.report import (
    axis_params,
    format_tables,
    model_message,
    polynomial_text,
    summarize,
)


@pytest.fixture(scope="module")
def summary() -> dict:
    rec = record(AXES["X"])
    result = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, delays=(2, 3),
                           methods=("cloe", "fcloe", "afcloe"))
    data = summarize(result)
    assert json.loads(json.dumps(data)) == data  # plain JSON data
    return data


def test_summary_has_every_candidate_and_the_selected_model(summary):
    assert [(c["method"], c["delay"]) for c in summary["candidates"]] == [
        ("afcloe", 2), ("cloe", 2), ("fcloe", 2), ("afcloe", 3), ("cloe", 3), ("fcloe", 3)]
    selected = [c for c in summary["candidates"] if c["selected"]]
    assert len(selected) == 1
    model = summary["model"]
    assert (selected[0]["method"], selected[0]["delay"]) == (model["method"], model["delay"])
    assert model["delay"] == 3
    assert selected[0]["rn_max"] == pytest.approx(model["rn_max"])
    assert summary["n_samples"] > 3900
    assert model["n_samples"] > 3900
    assert DiscreteModel.from_dict(model).a1 == pytest.approx(summary["a1"])


def test_tables_a1_and_a2(summary):
    text = format_tables("x", summary)
    assert "Table A.1" in text
    assert "Table A.2" in text
    for label in ("CLOE", "F-CLOE", "AF-CLOE"):
        assert f"    {label} " in text
    assert text.count("<- selected") == 1
    assert "d = 2:" in text
    assert "d = 3:" in text
    assert f"B  = {polynomial_text(summary['model']['b'])}" in text
    assert "A1 = 1 - 0.7" in text  # Table A.2: A1 = 1 - 0.79755510 q^-1 + 0.25367240 q^-2


def test_model_message_reads_back_as_the_model(summary):
    text = model_message("x", summary["model"], time="2026-01-01T00:00:00+00:00")
    data = json.loads(text)
    assert data["axis"] == "x"
    assert data["time"].startswith("2026")
    for key in ("a", "b", "delay", "ts", "method", "r0", "rn_max", "passed_validation",
                "n_samples"):
        assert key in data
    assert DiscreteModel.from_dict(data) == DiscreteModel.from_dict(summary["model"])


def test_axis_params_file_layout(summary):
    doc = yaml.safe_load(yaml.safe_dump(axis_params({"x": summary["model"]})))
    params = doc["axis_x"]["ros__parameters"]
    assert set(params) == set(MODEL_PARAMETERS)
    assert params[PARAM_B] == summary["model"]["b"]
    assert params[PARAM_A] == summary["model"]["a"]
    assert params[PARAM_DELAY] == 3
    assert isinstance(params[PARAM_DELAY], int)


def test_polynomial_text():
    assert polynomial_text([1.0, -1.5, 0.0, 0.25]) == "1 - 1.5 q^-1 + 0.25 q^-3"
    assert polynomial_text([-0.5, 2.0], digits=3) == "-0.5 + 2 q^-1"


def test_the_report_prints_every_coefficient_with_three_sigma():
    rec = record(AXES["Y"])
    result = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, delays=(3,),
                           methods=("fcloe",), refine=True)
    data = summarize(result, uncertainty=True)
    assert json.loads(json.dumps(data)) == data
    assert result.uncertainty is not None
    spread = data["uncertainty"]
    assert spread["names"] == ["a1", "a2", "b0", "b1", "b2"]
    assert spread["theta"] == pytest.approx([*data["a1"][1:], *data["model"]["b"]], rel=1e-12)
    text = format_tables("y", data)
    for name, theta, std in zip(spread["names"], spread["theta"], spread["std"], strict=True):
        assert f"{name:>3} = {theta: .8f} +- {3 * std:.2e} (3 sigma" in text
    assert "|G| band to 50 Hz: within +-" in text
    assert "uncertainty" not in summarize(result)  # the plain summary keeps its keys
