"""Help texts (units, one example per command), enum choices and shell completion."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from etsearch.cli import app

ROOT = typer.main.get_command(app)


def _commands(
    group: Any = ROOT, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], Any]]:
    """Every command a user can run, with its path (``("energy", "table1")``)."""
    if hasattr(group, "commands"):  # a group (Typer vendors its own click)
        if path and group.invoke_without_command:  # ``etsearch energy`` runs on its own
            yield path, group
        for name, sub in group.commands.items():
            yield from _commands(sub, (*path, name))
    else:
        yield path, group


COMMANDS = dict(_commands())


def _help(path: tuple[str, ...]) -> str:
    result = CliRunner().invoke(app, [*path, "--help"], terminal_width=400)
    assert result.exit_code == 0, result.output
    return result.output


def test_every_command_is_walked() -> None:
    names = {" ".join(p) for p in COMMANDS}
    assert {"run", "sweep", "energy", "energy table1", "bench policies", "estimate"} <= names


@pytest.mark.parametrize("path", list(COMMANDS), ids=" ".join)
def test_every_command_has_one_example_that_parses(path: tuple[str, ...]) -> None:
    text = _help(path)
    examples = re.findall(r"Example: (etsearch .+)", text)
    assert len(examples) == 1, f"{' '.join(path)}: {examples}"
    argv = shlex.split(examples[0])[1:]
    assert tuple(argv[: len(path)]) == path, examples[0]
    # The example's options exist and its values parse (choices, numbers, counts).
    command = COMMANDS[path]
    with command.make_context(" ".join(path), argv[len(path) :], resilient_parsing=False) as ctx:
        assert ctx.params


def _groups(group: Any = ROOT, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """Every command group under the root that needs a subcommand (``bench``, ``cache``)."""
    for name, sub in getattr(group, "commands", {}).items():
        if hasattr(sub, "commands"):
            if not sub.invoke_without_command:
                yield (*path, name), sub
            yield from _groups(sub, (*path, name))


GROUPS = dict(_groups())


@pytest.mark.parametrize("path", list(GROUPS), ids=" ".join)
def test_every_group_has_one_example_of_a_subcommand_that_parses(path: tuple[str, ...]) -> None:
    examples = re.findall(r"Example: (etsearch .+)", _help(path))
    assert len(examples) == 1, f"{' '.join(path)}: {examples}"
    argv = shlex.split(examples[0])[1:]
    assert tuple(argv[: len(path)]) == path, examples[0]
    sub = GROUPS[path].commands[argv[len(path)]]
    with sub.make_context(argv[len(path)], argv[len(path) + 1 :], resilient_parsing=False) as ctx:
        assert ctx.params


def test_the_groups_are_walked() -> None:
    assert {("bench",), ("cache",), ("schema",)} <= set(GROUPS)


@pytest.mark.parametrize("path", list(COMMANDS), ids=" ".join)
def test_no_option_shows_a_python_type_as_its_value(path: tuple[str, ...]) -> None:
    """A repeated option shows what one occurrence takes (``--set <section.field=value>``)."""
    assert not re.findall(r"<list\[[^>]*\]>", _help(path))


def test_set_is_shown_as_a_repeated_option() -> None:
    text = _help(("run",))
    assert "--set <section.field=value>" in text and "repeat the option" in text


def _bracketed_units(command: Any) -> set[str]:
    found: set[str] = set()
    for param in command.params:
        found |= set(re.findall(r"\[[^\]|]{1,6}\]", getattr(param, "help", None) or ""))
    return found


def test_units_in_brackets_show_in_the_help() -> None:
    checked = 0
    for path, command in COMMANDS.items():
        text = _help(path)
        for unit in _bracketed_units(command):
            assert unit in text, f"{' '.join(path)} --help lost {unit}"
            checked += 1
    assert checked >= 5
    text = _help(("energy",))
    assert "optical centre X Y Z in [m], camera arm base frame" in text
    assert "τ_delay in [s]" in text


@pytest.mark.parametrize(
    ("words", "expected"),
    [
        ("etsearch run s.yaml --backend ", {"analytic", "mujoco"}),
        ("etsearch estimate f.png --estimator ", {"liu2013", "immerkaer", "two_frame"}),
        ("etsearch energy table1 --gravity ", {"full", "balanced"}),
        ("etsearch sweep s.yaml --executor ", {"local", "ray"}),
    ],
)
def test_shells_complete_the_choices(words: str, expected: set[str]) -> None:
    env = {
        **os.environ,
        "_ETSEARCH_COMPLETE": "complete_bash",
        "COMP_WORDS": words,
        "COMP_CWORD": str(len(words.split())),
    }
    done = subprocess.run(
        [sys.executable, "-m", "etsearch"], env=env, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert expected <= set(done.stdout.split())


def test_install_completion_writes_the_bash_script(tmp_path: Path) -> None:
    env = {**os.environ, "HOME": str(tmp_path), "SHELL": "/bin/bash"}
    # Typer's own switch: take the shell from the argument instead of detecting it from the
    # parent processes (which fails when the tests run under a process that is not a shell)
    env["_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION"] = "1"
    done = subprocess.run(
        [sys.executable, "-m", "etsearch", "--install-completion", "bash"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    script = tmp_path / ".bash_completions" / "etsearch.sh"
    assert "_ETSEARCH_COMPLETE=complete_bash" in script.read_text()
    assert str(script) in (tmp_path / ".bashrc").read_text()


def test_an_unknown_choice_is_a_usage_error_naming_the_choices() -> None:
    result = CliRunner().invoke(app, ["run", "x.yaml", "--backend", "gazebo"])
    assert result.exit_code == 2
    assert "'gazebo' is not one of 'analytic', 'mujoco'" in result.output
