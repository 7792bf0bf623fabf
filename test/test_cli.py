"""The cnc command line as a new user meets it: help everywhere, overrides, set-up hints."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from typing import TYPE_CHECKING

import pytest
from graph_helpers import ROOT

from cnc_tools.cli.parser import build_parser
from cnc_tools.launching.scenario import ScenarioError, load_scenario, scenario_from_dict

if TYPE_CHECKING:
    from pathlib import Path


def _commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_option_of_every_command_has_help_text() -> None:
    commands = _commands(build_parser())
    assert {"run", "identify", "evaluate", "tune", "rerun", "param", "bench", "record",
            "report", "play"} <= set(commands)
    silent = [f"{name} {action.option_strings or action.dest}"
              for name, parser in commands.items() for action in parser._actions
              if not action.help and not isinstance(action, argparse._HelpAction)]
    assert silent == []


def test_the_top_level_help_has_examples_of_real_commands() -> None:
    text = build_parser().format_help()
    examples = [line.split()[:2] for line in text.split("examples:")[1].splitlines()
                if line.strip().startswith("cnc ")]
    commands = set(_commands(build_parser()))
    assert len(examples) >= 5
    assert {word for _, word in examples} - {"<command>"} <= commands


def test_run_overrides_mode_and_controller_without_a_scenario_file() -> None:
    args = build_parser().parse_args(["run", "--mode", "realtime", "--controller", "zpetc"])
    scenario = load_scenario(args.scenario, {"mode": args.mode, "controller": args.controller})
    assert (scenario.mode, scenario.controller) == ("realtime", "zpetc")
    assert scenario.program == scenario_from_dict({}).program  # still the standard test part


def test_run_overrides_win_over_the_scenario_file_and_are_checked(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: mine\nmode: realtime\ncontroller: p\n")
    scenario = load_scenario(path, {"mode": "lockstep"})
    assert (scenario.name, scenario.mode, scenario.controller) == ("mine", "lockstep", "p")
    with pytest.raises(ScenarioError, match=r"controller='nosuch' is not one of p, "):
        load_scenario(path, {"controller": "nosuch"})


def test_an_inline_program_names_every_missing_key_at_once() -> None:
    program = {"segments": [{"type": "line", "start": [0.0, 0.0], "end": [1.0, 1.0]}]}
    with pytest.raises(ValueError, match=r"missing required keys 'feedrate', 'acceleration'$"):
        scenario_from_dict({"program": program})


def test_cnc_before_set_up_says_to_run_the_set_up(tmp_path: Path) -> None:
    clone = tmp_path / "clone"
    (clone / "scripts").mkdir(parents=True)
    for name in ("cnc", "env.sh"):
        shutil.copy(ROOT / "scripts" / name, clone / "scripts" / name)
    done = subprocess.run(["bash", str(clone / "scripts" / "cnc"), "--help"],
                          capture_output=True, text=True, timeout=30, check=False)
    assert done.returncode == 2
    assert "bash scripts/setup.sh" in done.stderr
    assert "No such file" not in done.stderr
    sourced = subprocess.run(["bash", "-c", f"source {clone}/scripts/env.sh"],
                             capture_output=True, text=True, timeout=30, check=False)
    assert sourced.returncode == 1
    assert "run `bash scripts/setup.sh` first" in sourced.stderr
