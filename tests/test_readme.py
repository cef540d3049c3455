"""The README's Quick start stays true: CI runs its test command verbatim."""

import re

from tests.conftest import REPO


def quick_start_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.+?)\n```", section)


def test_quick_start_has_exactly_two_commands() -> None:
    run, test = quick_start_commands()
    assert run.endswith("graspapp run tasks/can_850g.yaml")
    assert test.endswith("pytest")


def test_ci_runs_the_readme_test_command() -> None:
    _, test = quick_start_commands()
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert test in ci


def test_every_command_is_in_the_reference() -> None:
    from app.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # noqa: SLF001 - argparse has no public accessor
    text = (REPO / "README.md").read_text()
    missing = [name for name in commands if f"graspapp {name}" not in text]
    assert not missing, f"README lacks these commands: {missing}"
