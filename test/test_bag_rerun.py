"""Lockstep re-run of a recorded contour: same law, same samples; another law runs."""

from __future__ import annotations

import json

import numpy as np
from graph_helpers import run_job

from cnc_tools.bags.read import read_run
from cnc_tools.jobs.rerun import rerun


def _recorded_positions(bag) -> np.ndarray:
    """Positions (N, axes) of the recorded joint_states, one per sample (resends dropped)."""
    run = read_run(bag)
    first = {}
    for stamp, position in zip(run.stamp_ns.tolist(), run.position, strict=True):
        first.setdefault(stamp, position)
    return np.array([first[s] for s in sorted(first)])


def test_rerun_reproduces_the_recording_and_runs_another_law(tmp_path) -> None:
    base = run_job({"name": "recorded", "record": True}, tmp_path / "base")
    assert base.code == 0, base.output
    recorded = _recorded_positions(base.run_dir / "bag")
    assert recorded.shape[0] == base.results["n_samples"]

    code, same = rerun(base.run_dir / "bag", tmp_path / "same", controller="p")
    assert code == 0
    np.testing.assert_array_equal(_recorded_positions(same / "bag"), recorded)

    code, other = rerun(base.run_dir / "bag", tmp_path / "other", controller="zpetc")
    assert code == 0
    report = json.loads((other / "report" / "report.json").read_text())
    online = json.loads((other / "results.json").read_text())
    assert report["overall"]["max_um"] == online["overall"]["max_um"]
    # ZPETC follows the same contour closer than P (measured 0.86 um against 5.15 um).
    assert online["overall"]["max_um"] < base.results["overall"]["max_um"]
