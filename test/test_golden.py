"""Golden outputs: today's behaviour, stored before the restructuring, reproduced bit for bit.

The files under ``test/golden/`` were written by the code as it stood before the contract
package, the model type and the state machines were introduced:

- ``main_job_trace.npz``: ``cnc run --out DIR`` of the default scenario (the standard test part,
  lockstep, isolated), the graph's per-sample trace;
- ``evaluate_results.json``: ``cnc evaluate --out DIR``, the whole ROS-free evaluation matrix
  (whose summary tables docs/evaluation.md must show, generated, not copied);
- ``identify_records.npz`` and ``identification.json``: ``cnc identify --out DIR``, the PRBS
  records the identification node kept and the models it identified from them.

Lockstep runs and the ROS-free core are deterministic, so every comparison here is exact.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from graph_helpers import run_job

from cnc_identification.config import defaults, settings_from_values
from cnc_identification.identification_node import Job, identify_jobs
from cnc_tools.evaluation.evaluate import evaluate
from cnc_tools.evaluation.report import docs_block, summary_markdown

GOLDEN = Path(__file__).parent / "golden"


def _plain(value: object) -> object:
    """JSON's own view of ``value`` (tuples become lists, NaN becomes None as in the report)."""
    if isinstance(value, float) and math.isnan(value):
        return None
    return json.loads(json.dumps(value))


def assert_main_job_trace_is_golden(run_dir: Path) -> None:
    """Assert that the run in ``run_dir`` wrote the golden main job's trace and figures."""
    with np.load(run_dir / "trace.npz") as data:
        trace = {k: data[k] for k in data.files}
    with np.load(GOLDEN / "main_job_trace.npz") as golden:
        assert sorted(trace) == sorted(golden.files)
        for name in golden.files:
            np.testing.assert_array_equal(trace[name], golden[name], err_msg=name)
    want = json.loads((GOLDEN / "main_job_results.json").read_text())
    results = json.loads((run_dir / "results.json").read_text())
    assert results["segments"] == want["segments"]


def test_main_job_trace_is_bit_identical(tmp_path) -> None:
    run = run_job({}, tmp_path / "run")
    assert run.code == 0, run.output
    assert_main_job_trace_is_golden(run.run_dir)


@pytest.mark.ros_free
def test_identified_models_are_bit_identical() -> None:
    golden = json.loads((GOLDEN / "identification.json").read_text())
    _, estimation = settings_from_values(defaults())
    with np.load(GOLDEN / "identify_records.npz") as records:
        jobs = [Job(axis, records[f"{axis}_u"], records[f"{axis}_y"], records[f"{axis}_r"])
                for axis in golden["plan"]["axes"]]
    results = identify_jobs(jobs, ts=golden["plan"]["ts"], kp=golden["plan"]["kp"],
                            estimation=estimation)
    for axis, summary, error in results:
        assert error is None, error
        assert _plain(summary) == golden["axes"][axis]["summary"], axis


@pytest.mark.ros_free
def test_evaluation_table_is_bit_identical() -> None:
    golden = json.loads((GOLDEN / "evaluate_results.json").read_text())
    results = evaluate()
    rows = [{k: _plain(v) for k, v in result.row().items()} for result in results]
    assert len(rows) == len(golden)
    for row, want in zip(rows, golden, strict=True):
        assert row == want, (row["law"], row["test"], row["condition"])
    # docs/evaluation.md shows what the code computes (scripts/cnc evaluate --docs rewrites it).
    page = (Path(__file__).parents[1] / "docs" / "evaluation.md").read_text()
    assert docs_block(page) == summary_markdown(results)
