"""The README tells the truth: its commands run as written, its links resolve, it stays short.

A fenced block right after ``<!-- runnable -->`` is executed line by line from the repository
root, as a newcomer would type it; after ``<!-- runnable: help -->`` each line is parsed by the
real ``cnc`` argument parser (so every sub-command and flag exists as written) and run with
``--help`` appended (so the command starts). The main job's run is also held against the golden
trace stored before the restructuring.
"""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest
from test_golden import assert_main_job_trace_is_golden

from cnc_tools.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MARKER = re.compile(r"<!-- runnable(: help)? -->\n```[a-z]*\n(.*?)```", re.DOTALL)
MAX_LINES = 200


def _blocks(kind: str) -> list[str]:
    text = README.read_text()
    return [line for help_flag, body in MARKER.findall(text)
            if (help_flag == ": help") == (kind == "help")
            for line in body.splitlines() if line.strip()]


def test_readme_is_short_and_has_runnable_commands() -> None:
    assert len(README.read_text().splitlines()) <= MAX_LINES
    assert _blocks("run"), "no runnable block"
    assert _blocks("help"), "no help block"


def test_links_and_pictures_resolve() -> None:
    for doc in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", doc.read_text()):
            assert (doc.parent / target).exists(), f"{doc.name} links to missing {target}"


def test_no_issue_numbers_or_outside_paths_in_the_docs() -> None:
    for doc in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text()
        assert not re.search(r"\bissues? #?\d", text, re.IGNORECASE), doc.name
        assert "../shared" not in text, doc.name


@pytest.mark.parametrize("line", _blocks("help"))
def test_help_block_commands_exist_as_written(line: str) -> None:
    words = shlex.split(line)
    assert words[0] == "scripts/cnc", line
    build_parser().parse_args(words[1:])  # exits (SystemExit) on an unknown command or flag
    done = subprocess.run([*words, "--help"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert "usage: cnc" in done.stdout


@pytest.mark.parametrize("line", _blocks("run"))
def test_runnable_commands_run_as_written(line: str) -> None:
    done = subprocess.run(line, shell=True, cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    if line == "bash scripts/main_job.sh":
        results = re.search(r"^results: (\S+)$", done.stdout, re.MULTILINE)
        assert results, done.stdout
        run_dir = Path(results.group(1)).parent
        assert (run_dir / "bag").is_dir()
        assert (run_dir / "report" / "report.json").is_file()
        assert_main_job_trace_is_golden(run_dir)
