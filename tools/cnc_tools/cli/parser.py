"""The argparse tree of ``cnc``: every sub-command, every option with its help text."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TypeAlias

from cnc_tools.bags.options import add_play_arguments, add_record_arguments, add_report_arguments
from cnc_tools.benchmark.rtcheck import VARIANTS
from cnc_tools.cli import commands
from cnc_tools.launching.launcher import EXECUTIONS

__all__ = ["build_parser"]

MODES = ("lockstep", "realtime")
EXAMPLES = """\
examples:
  cnc run                                  the standard test part, matched P control
  cnc run --controller zpetc --record      another law, recorded and reported
  cnc run config/scenarios/line45_equal_gains.yaml --mode realtime
  cnc identify --axes x y --push           identify the axes, load the models into the nodes
  cnc evaluate --laws p zpetc              the evaluation matrix of two laws
  cnc param list /axis_x                   parameters of a running node, with ranges
  cnc param set /axis_x kp 50              switch a gain while the graph runs
  cnc switch tseec                         switch every axis at the same sample
  cnc report results/<run>/bag             report of a recorded run
  cnc <command> --help                     the options of one command
"""
# argparse names no public type for the object add_subparsers returns.
_SubParsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _add_run(sub: _SubParsers) -> None:
    run = sub.add_parser("run", help="run a scenario (default: the standard test part)",
                         description="Run a scenario on the graph and print its contour-error "
                         "summary; the results stay in results/<name>-<time>/.")
    run.add_argument("scenario", nargs="?", type=Path,
                     help="scenario YAML file, or a G-code part (.ngc, .nc, .gcode, .tap) run "
                     "with the default machine and laws (default: the standard test part "
                     "under P)")
    run.add_argument("--execution", choices=EXECUTIONS,
                     help="override: isolated (one process per node) or composed (one process)")
    run.add_argument("--mode", choices=MODES,
                     help="override: lockstep (sample by sample) or realtime (wall clock)")
    run.add_argument("--controller", metavar="LAW",
                     help="override: the law of every axis (p, zpetc, tseec, ismc, ...; a wrong "
                     "name is refused with the list)")
    run.add_argument("--out", type=Path, help="results folder (default results/<name>-<time>)")
    run.add_argument("--record", action="store_true", help="record the run into <out>/bag and "
                     "write its report into <out>/report (as the scenario key record: true)")
    run.add_argument("--nodes", metavar="NAMES", type=lambda text: [n.strip() for n in
                     text.split(",") if n.strip()],
                     help="start only these nodes, e.g. plant,axis_x,axis_y on the machine PC "
                     "and interpolator,contour_monitor on the workstation (docs/deployment.md)")
    run.set_defaults(func=commands.run)


def _add_identify(sub: _SubParsers) -> None:
    ident = sub.add_parser("identify", help="identify the axis models (closed-loop PRBS, CLOE)")
    ident.add_argument("--axes", nargs="+", metavar="AXIS", help="axes to identify, in order "
                       "(default: every machine axis)")
    ident.add_argument("--machine", metavar="YAML", help="plant overrides as YAML (flat "
                       "parameter names), e.g. '{model: physical}' for the physical drive "
                       "(friction, torque limit), which --accuracy plans within its linear "
                       "range and friction floors; --noise, --quantization and --seed win")
    ident.add_argument("--noise", type=float, metavar="MM", help="plant noise_std [mm]")
    ident.add_argument("--quantization", type=float, metavar="MM", help="encoder BLU [mm]")
    ident.add_argument("--seed", type=int, help="seed of the plant's noise")
    ident.add_argument("--amplitude", type=float, metavar="MM", help="PRBS amplitude [mm]")
    ident.add_argument("--bits", type=int, help="PRBS register length n")
    ident.add_argument("--divider", type=int, help="PRBS clock divider p")
    ident.add_argument("--length", type=int, help="PRBS samples per axis")
    ident.add_argument("--max-following-error", type=float, metavar="MM",
                       help="abort the experiment beyond this following error [mm]")
    ident.add_argument("--max-command", type=float, metavar="V",
                       help="abort the experiment beyond this command [V]")
    ident.add_argument("--max-excursion", type=float, metavar="MM",
                       help="abort the experiment beyond this travel from the start [mm]")
    ident.add_argument("--accuracy", metavar="PCT", help="plan the shortest experiment that "
                       "identifies every coefficient to this accuracy at 3 sigma, e.g. 1%%, "
                       "then run it")
    ident.add_argument("--plan-only", action="store_true", help="with --accuracy: print the "
                       "plan and its predicted standard deviations, start nothing")
    ident.add_argument("--preset", choices=["thesis"], help="a named experiment (thesis: "
                       "Kp = 1 V/mm, PRBS n = 9, p = 2, +-0.1 mm, N = 4000)")
    ident.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                       help="other identification-node parameters, e.g. estimate.delay_max=3")
    ident.add_argument("--push", action="store_true",
                       help="push the models into the running axis nodes")
    ident.add_argument("--external-plant", action="store_true",
                       help="do not start the simulated machine; identify the running plant")
    ident.add_argument("--execution", choices=EXECUTIONS, default="isolated",
                       help="one process per node (isolated, default) or one process (composed)")
    ident.add_argument("--mode", choices=MODES, default="lockstep",
                       help="lockstep (default: sample by sample) or realtime (wall clock)")
    ident.add_argument("--out", type=Path, help="results folder "
                       "(default results/identify-<time>)")
    ident.set_defaults(func=commands.identify)


def _add_param(sub: _SubParsers) -> None:
    param = sub.add_parser("param", help="list/get/set parameters of a running node")
    param.add_argument("verb", choices=("list", "get", "set"),
                       help="list (names, types, ranges, units), get NAME..., set NAME VALUE...")
    param.add_argument("node", help="node name, e.g. /axis_x")
    param.add_argument("rest", nargs="*", help="names, or name value pairs for set")
    param.add_argument("--timeout", type=float,
                       help="seconds to wait for the node's services and each answer "
                       "(default 15)")
    param.set_defaults(func=commands.param)


def _add_switch(sub: _SubParsers) -> None:
    switch = sub.add_parser("switch", help="switch every axis to a law at the same sample",
                            description="Switch the axes of the running graph to LAW at one "
                            "common future sample, each with its bumpless handover: every axis "
                            "is validated first, and either all switch or none does. Several "
                            "laws switch one after the other, --every seconds apart, from one "
                            "process (the graph is discovered once).")
    switch.add_argument("law", metavar="LAW", nargs="+",
                        help="the law (p, zpetc, tseec, ismc, ...), or a sequence of laws")
    switch.add_argument("--every", type=float, default=1.0, metavar="S",
                        help="seconds between the switches of a sequence (default 1)")
    switch.add_argument("--axes", nargs="+", metavar="AXIS",
                        help="axes to switch (default: every machine axis)")
    switch.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                        help="law parameters set in the same switch, e.g. tseec.gain=0.9")
    switch.add_argument("--margin", type=float, default=0.25, metavar="S",
                        help="time from the newest sample to the switch (default 0.25 s)")
    switch.add_argument("--timeout", type=float, default=15.0, metavar="S",
                        help="seconds to wait for discovery and each answer (default 15)")
    switch.set_defaults(func=commands.switch)


def _add_evaluate_tune(sub: _SubParsers) -> None:
    evaluation = sub.add_parser("evaluate", help="run every law on every standard test")
    evaluation.add_argument("--laws", nargs="*", metavar="LAW",
                            help="laws to include (default: all)")
    evaluation.add_argument("--out", type=Path,
                            help="report folder (default results/evaluation-<time>)")
    evaluation.add_argument("--docs", type=Path, metavar="PAGE",
                            help="also write the summary tables into the generated block of "
                                 "a docs page (docs/evaluation.md)")
    evaluation.set_defaults(func=commands.evaluate_laws)
    tuning = sub.add_parser("tune", help="run the tuning procedures on the running graph")
    tuning.add_argument("--machine", help="plant overrides as YAML, e.g. '{model: physical}'")
    tuning.add_argument("--execution", choices=EXECUTIONS, default="composed",
                        help="one process (composed, default) or one process per node "
                        "(isolated) for each experiment run")
    tuning.add_argument("--no-friction", action="store_true", help="skip d_b and u_max")
    tuning.add_argument("--out", type=Path, help="results folder (default results/tune-<time>)")
    tuning.set_defaults(func=commands.tune_axes)


def _add_rerun_bench(sub: _SubParsers) -> None:
    again = sub.add_parser("rerun", help="run a recorded contour again, lockstep")
    again.add_argument("bag", type=Path, help="a bag recorded by cnc run --record")
    again.add_argument("--controller", default="p", metavar="LAW",
                       help="law of the re-run (default p)")
    again.add_argument("--machine", help="plant overrides as YAML")
    again.add_argument("--execution", choices=EXECUTIONS,
                       help="one process per node (isolated) or one process (composed)")
    again.add_argument("--out", type=Path, help="results folder "
                       "(default <bag>/../rerun-<law>-<time>)")
    again.set_defaults(func=commands.run_again)
    bench = sub.add_parser("bench", help="measure loop rates (isolated, composed, core)")
    bench.add_argument("--samples", type=int, default=5000,
                       help="samples per closed-loop run (default 5000)")
    bench.set_defaults(func=commands.bench)


def _add_rt_check(sub: _SubParsers) -> None:
    check = sub.add_parser("rt-check", help="the plant's sample clock beside cyclictest, per "
                           "real-time measure", description="Run the real-time graph once per "
                           "variant of the real-time measures and print the plant's tick "
                           "p99/max/misses next to cyclictest's p99/p99.9/max, measured in the "
                           "same seconds.")
    check.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), default=list(VARIANTS),
                       metavar="NAME", help="measures to try, one run each (default: all): "
                       + "; ".join(f"{k} = {v or 'nothing'}" for k, v in VARIANTS.items()))
    check.add_argument("--executions", nargs="+", choices=EXECUTIONS, default=list(EXECUTIONS),
                       help="isolated and/or composed (default: both)")
    check.add_argument("--circles", type=int, default=4,
                       help="R10 circles at 1000 mm/min per run, about 3.8 s each (default 4)")
    check.add_argument("--scenario", type=Path, help="run this scenario instead of the circles "
                       "(its realtime, mode and execution keys are replaced)")
    check.add_argument("--max-us", type=int, default=20000,
                       help="cyclictest histogram range, us (default 20000)")
    check.add_argument("--out", type=Path, help="runs folder (default results/rt-check-<time>)")
    check.set_defaults(func=commands.rt_check)


def _add_bag_commands(sub: _SubParsers) -> None:
    record = sub.add_parser("record", help="record topics into a rosbag2 (mcap or sqlite3)")
    add_record_arguments(record)
    record.set_defaults(func=commands.record)
    report = sub.add_parser("report", help="contour-error and circular-test report of a bag")
    add_report_arguments(report)
    report.set_defaults(func=commands.report)
    player = sub.add_parser("play", help="play a rosbag2 back into the graph")
    add_play_arguments(player)
    player.set_defaults(func=commands.play)


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of ``cnc`` and all its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="cnc", description="CNC contouring stack on ROS 2: run, identify, evaluate and "
        "tune the control laws on the simulated (or HAL) machine; record and report runs.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_add_run, _add_identify, _add_param, _add_switch, _add_evaluate_tune,
                _add_rerun_bench, _add_rt_check, _add_bag_commands):
        add(sub)
    return parser
