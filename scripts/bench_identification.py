"""Benchmark of the closed-loop identification core (not a test).

Times the identification of one 4000-sample record (Table A.2 X axis, P loop Kp = 1 V/mm,
PRBS +-0.1 mm with n = 9, p = 2, 0.2 um measurement noise) with each of the four methods
(CLOE, F-CLOE, AF-CLOE, X-CLOE) at the known delay d = 3, with the passes each needs, and
compares the total with the 0.14 s target. Pre-processing and closed-loop validation are
included in the per-method time. The full default delay search (d = 1..4) is timed too
(target 0.7 s). Every time is measured for both per-sample loops, the compiled kernel
(:mod:`cnc_identification.cloe_kernel`, the default) and the pure-Python reference loop
(``kernel="python"``, the implementation before the kernel), in the same run, and printed
with their ratio; the two must give the same estimates (checked here too).

Usage::

    .venv/bin/python scripts/bench_identification.py [--repeats 3] [--axis X]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "cnc_identification"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "cnc_common"))

from cnc_common.table_a2 import TABLE_A2 as THESIS_TABLE
from cnc_identification import (
    ALL_METHODS,
    estimate,
    identify_axis,
    prbs,
    preprocess,
    simulate_closed_loop_experiment,
    validate,
)

TARGET_S = 0.14
SEARCH_TARGET_S = 0.7
KERNELS = ("python", "compiled")
# Table A.2 by the thesis's axis names: (A, B without its trailing zero coefficient).
TABLE_A2 = {axis.upper(): (table["a"], table["b"][:3]) for axis, table in THESIS_TABLE.items()}


def _record(axis: str, n_samples: int) -> tuple[list[float], list[float], list[float]]:
    """Simulated experiment (u, y, r)."""
    a, b = TABLE_A2[axis]
    r = prbs(9, divider=2, amplitude=0.1, length=n_samples)
    rec = simulate_closed_loop_experiment(a, b, 3, r, kp=1.0, noise_std=2e-4, seed=0)
    return rec.u.tolist(), rec.y.tolist(), rec.r.tolist()


def _time_method(u: list[float], y: list[float], r: list[float], method: str,
                 kernel: str) -> tuple[float, int, tuple[float, ...]]:
    """Seconds, passes and estimate of pre-processing + estimation + validation."""
    start = time.perf_counter()
    data = preprocess(u, y, ts=1e-3, reference=r)
    est = estimate(data, method, orders=(2, 2), delay=3, kernel=kernel)
    validate(data, a1=est.a1, b1=est.b1, delay=3)
    return time.perf_counter() - start, est.passes, est.theta


def _best(runs: list[float]) -> str:
    """Best and median of repeated runs."""
    return f"{min(runs):7.3f} s ({statistics.median(runs):.3f})"


def _methods(u: list[float], y: list[float], r: list[float], repeats: int) -> None:
    """Time the four methods with both kernels; print the table and the ratio."""
    totals = dict.fromkeys(KERNELS, 0.0)
    print(f"  {'method':<7} {'python [s]':>18} {'compiled [s]':>18}  passes  ratio")
    for method in ALL_METHODS:
        runs = {k: [_time_method(u, y, r, str(method), k) for _ in range(repeats)]
                for k in KERNELS}
        if runs["python"][0][2] != runs["compiled"][0][2]:
            raise SystemExit(f"{method}: the kernels disagree")
        best = {k: min(t for t, _, _ in runs[k]) for k in KERNELS}
        for k in KERNELS:
            totals[k] += best[k]
        print(f"  {method!s:<7} {_best([t for t, _, _ in runs['python']]):>18} "
              f"{_best([t for t, _, _ in runs['compiled']]):>18}  {runs['python'][0][1]:6d}"
              f"  {best['python'] / best['compiled']:5.1f}x")
    print(f"  {'total':<7} {totals['python']:7.3f} s {'':10} {totals['compiled']:7.3f} s"
          f" {'':17} {totals['python'] / totals['compiled']:5.1f}x   compiled / "
          f"{TARGET_S} s target: {totals['compiled'] / TARGET_S:.2f}")


def _search(u: list[float], y: list[float], r: list[float]) -> None:
    """Time the full delay search with both kernels."""
    times, models = {}, {}
    for k in KERNELS:
        start = time.perf_counter()
        res = identify_axis(u, y, ts=1e-3, reference=r, kernel=k)
        times[k] = time.perf_counter() - start
        models[k] = res.model
    if models["python"] != models["compiled"]:
        raise SystemExit("delay search: the kernels disagree")
    model = models["compiled"]
    print(f"full delay search d = 1..4 x 4 methods: python {times['python']:.3f} s, compiled "
          f"{times['compiled']:.3f} s, ratio {times['python'] / times['compiled']:.1f}x, "
          f"compiled / {SEARCH_TARGET_S} s target: {times['compiled'] / SEARCH_TARGET_S:.2f} "
          f"(selected d = {model.delay}, {model.method})")


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per method (best kept)")
    parser.add_argument("--axis", choices=sorted(TABLE_A2), default="X")
    parser.add_argument("--samples", type=int, default=4000)
    args = parser.parse_args()
    u, y, r = _record(args.axis, args.samples)
    start = time.perf_counter()
    _time_method(u, y, r, "afcloe", "compiled")
    print(f"first compiled call (numba cache load or compilation): "
          f"{time.perf_counter() - start:.2f} s")
    print(f"axis {args.axis}, N = {args.samples}, best of {args.repeats} runs "
          f"(median in brackets)")
    _methods(u, y, r, args.repeats)
    _search(u, y, r)


if __name__ == "__main__":
    main()
