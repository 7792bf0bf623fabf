"""The ``cnc`` command: run, identify, evaluate, tune, param, bench, record, report, play.

See ``cnc --help``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _run(args: argparse.Namespace) -> int:
    from cnc_tools.job import run_scenario  # noqa: PLC0415
    from cnc_tools.scenario import load_scenario  # noqa: PLC0415

    code, _ = run_scenario(load_scenario(args.scenario), out=args.out, execution=args.execution,
                           record=True if args.record else None)
    return code


def _identify(args: argparse.Namespace) -> int:
    from cnc_tools.identify import IdentifyOptions, parse_overrides, run_identification  # noqa: PLC0415

    machine = {name: value for name, value in (("noise_std", args.noise),
                                               ("quantization", args.quantization),
                                               ("seed", args.seed)) if value is not None}
    flags = (("prbs.amplitude", args.amplitude), ("prbs.bits", args.bits),
             ("prbs.divider", args.divider), ("prbs.length", args.length),
             ("limits.max_following_error", args.max_following_error),
             ("limits.max_command", args.max_command),
             ("limits.max_excursion", args.max_excursion))
    ident = {name: value for name, value in flags if value is not None}
    ident |= parse_overrides(args.set)
    options = IdentifyOptions(axes=tuple(args.axes) if args.axes else None, machine=machine,
                              identification=ident, push=args.push, execution=args.execution,
                              mode=args.mode, external_plant=args.external_plant)
    code, _ = run_identification(options, out=args.out)
    return code


def _param(args: argparse.Namespace) -> int:
    from cnc_tools import param_tool  # noqa: PLC0415

    timeout = param_tool.CLI_TIMEOUT_S if args.timeout is None else args.timeout
    return param_tool.main([args.verb, args.node, *args.rest], timeout=timeout)


def _bench(args: argparse.Namespace) -> int:
    from cnc_tools.bench import main as bench_main  # noqa: PLC0415

    return bench_main(samples=args.samples)


def _evaluate(args: argparse.Namespace) -> int:
    import time  # noqa: PLC0415

    from cnc_tools.evaluate import evaluate  # noqa: PLC0415
    from cnc_tools.evaluation_report import write_report  # noqa: PLC0415
    from cnc_tools.workspace import ROOT  # noqa: PLC0415

    def progress(done: int, total: int) -> None:
        if done % 10 == 0 or done == total:
            print(f"evaluate: {done}/{total} cases", flush=True)

    out = args.out or ROOT / "results" / f"evaluation-{time.strftime('%Y%m%d-%H%M%S')}"
    results = evaluate(laws=tuple(args.laws) if args.laws else None, progress=progress)
    for path in write_report(results, out):
        print(f"wrote {path}")
    return 0


def _tune(args: argparse.Namespace) -> int:
    import time  # noqa: PLC0415

    import yaml  # noqa: PLC0415

    from cnc_tools.experiment import GraphExperiment, tune, write_tuned  # noqa: PLC0415
    from cnc_tools.workspace import ROOT  # noqa: PLC0415

    out = args.out or ROOT / "results" / f"tune-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    machine = yaml.safe_load(args.machine) if args.machine else {}
    experiment = GraphExperiment(out, machine=machine, execution=args.execution)
    tuned = tune(experiment, friction=not args.no_friction)
    print(f"tuned parameters: {write_tuned(tuned, out / 'tuned_axes.yaml')}")
    return 0


def _record(args: argparse.Namespace) -> int:
    from cnc_tools.bag_record import run  # noqa: PLC0415

    return run(args)


def _report(args: argparse.Namespace) -> int:
    from cnc_tools.bag_report import run  # noqa: PLC0415

    return run(args)


def _play(args: argparse.Namespace) -> int:
    from cnc_tools.bag_play import run  # noqa: PLC0415

    return run(args)


def _add_bag_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from cnc_tools import bag_play, bag_record, bag_report  # noqa: PLC0415

    record = sub.add_parser("record", help="record topics into a rosbag2 (mcap or sqlite3)")
    bag_record.add_arguments(record)
    record.set_defaults(func=_record)
    report = sub.add_parser("report", help="contour-error and circular-test report of a bag")
    bag_report.add_arguments(report)
    report.set_defaults(func=_report)
    player = sub.add_parser("play", help="play a rosbag2 back into the graph")
    bag_play.add_arguments(player)
    player.set_defaults(func=_play)


def _rerun(args: argparse.Namespace) -> int:
    import time  # noqa: PLC0415

    import yaml  # noqa: PLC0415

    from cnc_tools.rerun import rerun  # noqa: PLC0415

    out = args.out or args.bag.parent / f"rerun-{args.controller}-{time.strftime('%H%M%S')}"
    machine = yaml.safe_load(args.machine) if args.machine else {}
    code, _ = rerun(args.bag, out, controller=args.controller, machine=machine,
                    execution=args.execution)
    return code


def _add_rerun(sub: Any) -> None:
    again = sub.add_parser("rerun", help="run a recorded contour again, lockstep")
    again.add_argument("bag", type=Path, help="a bag recorded by cnc run --record")
    again.add_argument("--controller", default="p", help="law of the re-run (default p)")
    again.add_argument("--machine", help="plant overrides as YAML")
    again.add_argument("--execution", choices=("isolated", "composed"))
    again.add_argument("--out", type=Path, help="results folder")
    again.set_defaults(func=_rerun)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cnc", description="CNC contouring stack on ROS 2.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario (default: the standard test part)")
    run.add_argument("scenario", nargs="?", type=Path, help="scenario YAML file")
    run.add_argument("--execution", choices=("isolated", "composed"), help="override")
    run.add_argument("--out", type=Path, help="results folder (default results/<name>-<time>)")
    run.add_argument("--record", action="store_true", help="record the run into <out>/bag and "
                     "write its report into <out>/report (as the scenario key record: true)")
    run.set_defaults(func=_run)
    ident = sub.add_parser("identify", help="identify the axis models (closed-loop PRBS, CLOE)")
    ident.add_argument("--axes", nargs="+", metavar="AXIS", help="axes to identify, in order "
                       "(default: every machine axis)")
    ident.add_argument("--noise", type=float, metavar="MM", help="plant noise_std [mm]")
    ident.add_argument("--quantization", type=float, metavar="MM", help="encoder BLU [mm]")
    ident.add_argument("--seed", type=int, help="seed of the plant's noise")
    ident.add_argument("--amplitude", type=float, metavar="MM", help="PRBS amplitude [mm]")
    ident.add_argument("--bits", type=int, help="PRBS register length n")
    ident.add_argument("--divider", type=int, help="PRBS clock divider p")
    ident.add_argument("--length", type=int, help="PRBS samples per axis")
    ident.add_argument("--max-following-error", type=float, metavar="MM", help="abort limit")
    ident.add_argument("--max-command", type=float, metavar="V", help="abort limit")
    ident.add_argument("--max-excursion", type=float, metavar="MM", help="abort limit")
    ident.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                       help="other identification-node parameters, e.g. estimate.delay_max=3")
    ident.add_argument("--push", action="store_true",
                       help="push the models into the running axis nodes")
    ident.add_argument("--external-plant", action="store_true",
                       help="do not start the simulated machine; identify the running plant")
    ident.add_argument("--execution", choices=("isolated", "composed"), default="isolated")
    ident.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ident.add_argument("--out", type=Path, help="results folder "
                       "(default results/identify-<time>)")
    ident.set_defaults(func=_identify)
    param = sub.add_parser("param", help="list/get/set parameters of a running node")
    param.add_argument("verb", choices=("list", "get", "set"))
    param.add_argument("node", help="node name, e.g. /axis_x")
    param.add_argument("rest", nargs="*", help="names, or name value pairs for set")
    param.add_argument("--timeout", type=float,
                       help="seconds to wait for the node's services and each answer "
                       "(default 15)")
    param.set_defaults(func=_param)
    evaluation = sub.add_parser("evaluate", help="run every law on every standard test")
    evaluation.add_argument("--laws", nargs="*", help="laws to include (default: all)")
    evaluation.add_argument("--out", type=Path, help="report folder")
    evaluation.set_defaults(func=_evaluate)
    tuning = sub.add_parser("tune", help="run the tuning procedures on the running graph")
    tuning.add_argument("--machine", help="plant overrides as YAML, e.g. '{model: physical}'")
    tuning.add_argument("--execution", choices=("isolated", "composed"), default="composed")
    tuning.add_argument("--no-friction", action="store_true", help="skip d_b and u_max")
    tuning.add_argument("--out", type=Path, help="results folder")
    tuning.set_defaults(func=_tune)
    _add_rerun(sub)
    bench = sub.add_parser("bench", help="measure loop rates (isolated, composed, core)")
    bench.add_argument("--samples", type=int, default=5000)
    bench.set_defaults(func=_bench)
    _add_bag_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the sub-command; return its exit code."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as error:  # scenario, program, gain and HAL errors: one line, no traceback
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
