"""`cnc rt-check`'s pure parts: cyclictest's histogram, the plant's timing line, the variants.

Quantiles are checked against numpy's inverted-CDF quantile of the samples the histogram was
built from; a real cyclictest run (when installed) against its own summary lines.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from typing import TYPE_CHECKING

import numpy as np
import pytest

from cnc_tools.benchmark.rtcheck import (
    VARIANTS,
    circles_program,
    parse_cyclictest,
    parse_plant_timing,
    quantile_from_histogram,
    scenarios,
)
from cnc_tools.launching.scenario import ScenarioError, node_parameters, scenario_from_dict

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    from pathlib import Path


def _histogram_text(samples: np.ndarray, max_us: int) -> str:
    """cyclictest -q -h MAX's output format (one thread) for integer latencies in µs."""
    inside = samples[samples < max_us]
    counts = np.bincount(inside, minlength=max_us)
    lines = ["# /dev/cpu_dma_latency set to 0us", "# Histogram"]
    lines += [f"{us:06d} {count:06d}" for us, count in enumerate(counts)]
    lines += [f"# Total: {samples.size:09d}", f"# Min Latencies: {samples.min():05d}",
              f"# Max Latencies: {samples.max():05d}",
              f"# Histogram Overflows: {samples.size - inside.size:05d}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("q", [0.5, 0.99, 0.999])
def test_histogram_quantiles_match_numpy(q: float) -> None:
    rng = np.random.default_rng(11)
    samples = np.rint(rng.lognormal(2.5, 0.8, size=20_000)).astype(int)
    counts = dict(enumerate(np.bincount(samples)))
    expected = np.quantile(samples, q, method="inverted_cdf")
    assert quantile_from_histogram(counts, 0, q) == expected


def test_cyclictest_output_is_parsed_with_overflows_above_every_bin() -> None:
    rng = np.random.default_rng(5)
    samples = np.rint(rng.exponential(20.0, size=5000)).astype(int)
    max_us = int(np.quantile(samples, 0.995))  # 0.5 % overflow: p99 inside, p99.9 beyond
    floor = parse_cyclictest(_histogram_text(samples, max_us))
    assert floor.samples == samples.size
    assert floor.overflows == int((samples >= max_us).sum())
    assert floor.p99_us == np.quantile(samples, 0.99, method="inverted_cdf")
    assert math.isinf(floor.p999_us)
    assert floor.max_us == samples.max()


def test_output_without_a_histogram_is_refused() -> None:
    with pytest.raises(ValueError, match="no histogram"):
        parse_cyclictest("cyclictest: unable to change scheduling policy!\n")


@pytest.mark.skipif(shutil.which("cyclictest") is None, reason="cyclictest not installed "
                    "(scripts/install_rt_tools.sh)")
def test_a_real_cyclictest_histogram_agrees_with_its_summary() -> None:
    done = subprocess.run(["cyclictest", "-m", "-i", "1000", "-q", "-D", "1", "-h", "100000"],
                          capture_output=True, text=True, check=True, timeout=30)
    floor = parse_cyclictest(done.stdout)
    total = int(next(line for line in done.stdout.splitlines()
                     if line.startswith("# Total:")).split()[-1])
    assert floor.samples == total
    assert floor.p99_us <= floor.p999_us <= floor.max_us


def test_the_plant_timing_line_is_parsed() -> None:
    rng = np.random.default_rng(3)
    mean, jitter, p99, peak = rng.uniform(900.0, 30000.0, size=4).round(1)
    misses, k = 17, 4088
    text = (f"[INFO] [1.0] [plant]: unrelated line\n[INFO] [2.0] [plant]: plant: program "
            f"complete after {k} samples; period mean {mean:.1f} us, jitter {jitter:.1f} us, "
            f"p99 {p99:.1f} us, max {peak:.1f} us, deadline misses {misses}\n")
    tick = parse_plant_timing(text)
    assert tick is not None
    assert (tick.samples, tick.mean_us, tick.p99_us, tick.max_us, tick.misses) == (
        k, mean, p99, peak, misses)
    assert tick.miss_percent == pytest.approx(100.0 * misses / k)
    assert parse_plant_timing("no timing here") is None


def test_every_variant_is_a_valid_scenario_of_the_graph(tmp_path: Path) -> None:
    runs = scenarios({"program": circles_program(1)}, list(VARIANTS), ["isolated", "composed"])
    assert len(runs) == 2 * len(VARIANTS)
    for label, data in runs:
        scenario = scenario_from_dict(data)
        assert (scenario.mode, scenario.execution) == ("realtime", label.split("/")[0])
        node_parameters(scenario, tmp_path)  # the nodes named in `cpus` exist


def test_an_unknown_variant_or_node_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="variant"):
        scenarios({}, ["turbo"], ["isolated"])
    scenario = scenario_from_dict({"realtime": {"cpus": {"plantt": [0]}}})
    with pytest.raises(ScenarioError, match="plantt is not a node of this graph"):
        node_parameters(scenario, tmp_path)
    with pytest.raises(ScenarioError, match="unknown realtime keys"):
        scenario_from_dict({"realtime": {"priority": 80}})
