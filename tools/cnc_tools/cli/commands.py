"""The sub-commands of ``cnc``: each turns parsed options into one call of the typed tools."""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

from cnc_common import yaml_io
from cnc_tools.launching.workspace import ROOT

if TYPE_CHECKING:
    import argparse
    from pathlib import Path

# Each command imports what it runs when it runs (function-level imports): the CLI then starts
# in a fraction of a second (`cnc --help`, `cnc param`) instead of about 3 s of scipy,
# matplotlib and rosbags. No cycle is behind any of them: nothing in cnc_tools imports the CLI.

__all__ = ["bench", "evaluate_laws", "identify", "param", "play", "record", "report",
           "rt_check", "run", "run_again", "switch", "tune_axes"]


def _stamped(kind: str) -> Path:
    return ROOT / "results" / f"{kind}-{time.strftime('%Y%m%d-%H%M%S')}"


def run(args: argparse.Namespace) -> int:
    """``cnc run``: the scenario (with the command line's overrides) on the graph."""
    from cnc_tools.jobs.job import run_scenario  # noqa: PLC0415
    from cnc_tools.launching.scenario import load_scenario  # noqa: PLC0415

    overrides = {key: value for key, value in (("mode", args.mode),
                                               ("controller", args.controller)) if value}
    code, _ = run_scenario(load_scenario(args.scenario, overrides), out=args.out,
                           execution=args.execution, record=True if args.record else None,
                           nodes=args.nodes)
    return code


def identify(args: argparse.Namespace) -> int:
    """``cnc identify``: the closed-loop identification experiment on the graph."""
    from cnc_tools.jobs import identify as job  # noqa: PLC0415

    machine = job.parse_machine(args.machine) if args.machine else {}
    machine |= {name: value for name, value in (("noise_std", args.noise),
                                                ("quantization", args.quantization),
                                                ("seed", args.seed)) if value is not None}
    flags = (("prbs.amplitude", args.amplitude), ("prbs.bits", args.bits),
             ("prbs.divider", args.divider), ("prbs.length", args.length),
             ("limits.max_following_error", args.max_following_error),
             ("limits.max_command", args.max_command),
             ("limits.max_excursion", args.max_excursion))
    ident = job.preset_overrides(args.preset) if args.preset else {}
    ident |= {name: value for name, value in flags if value is not None}
    ident |= job.parse_overrides(args.set)
    options = job.IdentifyOptions(axes=tuple(args.axes) if args.axes else None,
                                  machine=machine, identification=ident, push=args.push,
                                  execution=args.execution, mode=args.mode,
                                  external_plant=args.external_plant)
    if args.plan_only and not args.accuracy:
        print("error: --plan-only needs --accuracy", flush=True)
        return 2
    if args.accuracy:
        plan, planned = job.plan_overrides(options, job.parse_accuracy(args.accuracy))
        print("\n".join(plan.lines()), flush=True)
        if args.plan_only:
            return 0 if plan.feasible else 1
        if not plan.feasible:
            print(f"error: {plan.reason}", flush=True)
            return 1
        options = dataclasses.replace(options, identification=dict(ident) | planned)
    code, _ = job.run_identification(options, out=args.out)
    return code


def param(args: argparse.Namespace) -> int:
    """``cnc param``: list, get or set parameters of a running node."""
    from cnc_tools.params import tool as param_tool  # noqa: PLC0415

    timeout = param_tool.CLI_TIMEOUT_S if args.timeout is None else args.timeout
    return param_tool.main([args.verb, args.node, *args.rest], timeout=timeout)


def switch(args: argparse.Namespace) -> int:
    """``cnc switch``: every axis to a law at one common sample."""
    from cnc_tools.params import switch as switch_tool  # noqa: PLC0415

    return switch_tool.main(args.law, axes=args.axes, sets=args.set, margin=args.margin,
                            timeout=args.timeout, every=args.every)


def bench(args: argparse.Namespace) -> int:
    """``cnc bench``: the loop-rate benchmark."""
    from cnc_tools.benchmark.rates import main as bench_main  # noqa: PLC0415

    return bench_main(samples=args.samples)


def rt_check(args: argparse.Namespace) -> int:
    """``cnc rt-check``: the plant's sample clock beside cyclictest, per real-time measure."""
    from cnc_tools.benchmark.rtcheck import main as rt_check_main  # noqa: PLC0415

    scenario = yaml_io.safe_load(args.scenario.read_text()) if args.scenario else None
    return rt_check_main(variants=args.variants, executions=args.executions,
                         circles=args.circles, out=args.out or _stamped("rt-check"),
                         scenario=scenario, max_us=args.max_us)


def evaluate_laws(args: argparse.Namespace) -> int:
    """``cnc evaluate``: every law on every standard test; writes the tables and plots."""
    from cnc_tools.evaluation.evaluate import evaluate  # noqa: PLC0415
    from cnc_tools.evaluation.report import update_docs, write_report  # noqa: PLC0415

    def progress(done: int, total: int) -> None:
        if done % 10 == 0 or done == total:
            print(f"evaluate: {done}/{total} cases", flush=True)

    out = args.out or _stamped("evaluation")
    laws = tuple(args.laws) if args.laws else None
    results = evaluate(laws=laws, progress=progress)
    for path in write_report(results, out):
        print(f"wrote {path}")
    if args.docs is not None:
        print(f"wrote {update_docs(results, args.docs)}")
    # The same laws on the G-code parts of config/parts (look-ahead planner).
    from cnc_tools.evaluation.evaluate import (  # noqa: PLC0415
        VARIANT_ROWS,
        base_contexts,
        measured_stiction_params,
    )
    from cnc_tools.evaluation.parts import evaluate_parts  # noqa: PLC0415
    from cnc_tools.evaluation.parts_report import write_parts_report  # noqa: PLC0415

    measured = measured_stiction_params()
    contexts = {label: base_contexts(measured[label]) for label in VARIANT_ROWS}
    parts = evaluate_parts(contexts, base_contexts(measured["stiction"]), laws=laws,
                           progress=progress)
    for path in write_parts_report(parts, out):
        print(f"wrote {path}")
    return 0


def tune_axes(args: argparse.Namespace) -> int:
    """``cnc tune``: the tuning procedures on the running graph; writes tuned_axes.yaml."""
    from cnc_tools.jobs.tune import GraphExperiment, tune, write_tuned  # noqa: PLC0415

    out = args.out or _stamped("tune")
    out.mkdir(parents=True, exist_ok=True)
    machine = yaml_io.safe_load(args.machine) if args.machine else {}
    experiment = GraphExperiment(out, machine=machine, execution=args.execution)
    tuned = tune(experiment, friction=not args.no_friction)
    print(f"tuned parameters: {write_tuned(tuned, out / 'tuned_axes.yaml')}")
    return 0


def run_again(args: argparse.Namespace) -> int:
    """``cnc rerun``: a recorded contour again, lockstep, under another law."""
    from cnc_tools.jobs.rerun import rerun  # noqa: PLC0415

    out = args.out or args.bag.parent / f"rerun-{args.controller}-{time.strftime('%H%M%S')}"
    machine = yaml_io.safe_load(args.machine) if args.machine else {}
    code, _ = rerun(args.bag, out, controller=args.controller, machine=machine,
                    execution=args.execution)
    return code


def record(args: argparse.Namespace) -> int:
    """``cnc record``: topics of the running graph into a bag."""
    from cnc_tools.bags import record as bag_record  # noqa: PLC0415

    return bag_record.run(args)


def report(args: argparse.Namespace) -> int:
    """``cnc report``: the contour-error and circular-test report of a bag."""
    from cnc_tools.bags import report as bag_report  # noqa: PLC0415

    return bag_report.run(args)


def play(args: argparse.Namespace) -> int:
    """``cnc play``: a bag back into the graph."""
    from cnc_tools.bags import play as bag_play  # noqa: PLC0415

    return bag_play.run(args)
