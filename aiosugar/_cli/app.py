"""The typer application of ``aiosugar`` and what every command shares.

Every command follows these rules, so that commands read alike:

- a command module of ``aiosugar._cli`` registers its commands on ``app`` (``@app.command()``, or
  a ``typer.Typer`` group with ``app.add_typer``) and is named in ``COMMAND_MODULES``; it imports
  the launcher side and rclpy inside its functions, so ``aiosugar --help`` stays quick;
- a listing prints rich tables on stdout; with ``--json`` (``JsonOption``) the same data as one
  JSON document on stdout (``output.print_json``) and nothing else there;
- bad input (a missing file, an unknown name) raises ``CliError`` with ``EXIT_USAGE``: one line on
  stderr naming it, with its close matches (``unknown``); a failure of the user's code (a
  recipe that does not import) exits with ``EXIT_FAILURE`` after its traceback; success is 0.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Iterable, Sequence
from typing import Annotated

import typer

#: the exit code of a command that failed (the user's code raised, a recipe cannot be routed)
EXIT_FAILURE = 1
#: the exit code of bad input: a missing file, an unknown name, an option that does not apply
EXIT_USAGE = 2
#: the modules that register commands on ``app``, imported by ``main`` (in help order)
COMMAND_MODULES: tuple[str, ...] = ("aiosugar._cli.inspect", "aiosugar._cli.call", "aiosugar._cli.param",
                                    "aiosugar._cli.lifecycle", "aiosugar._cli.topic",
                                    "aiosugar._cli.trace", "aiosugar._cli.observe", "aiosugar._cli.run")

#: ``--json``: print the listing as one JSON document on stdout instead of tables
JsonOption = Annotated[bool, typer.Option("--json", help="Print the same data as JSON on stdout.")]

app = typer.Typer(
    name="aiosugar",
    help="See and drive aiosugar systems: inspect a recipe's routing without starting ROS; call, "
         "configure and watch a running one over ROS.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
)


class CliError(Exception):
    """A command ends with ``message`` (printed on stderr) and exit ``code``; ``detail`` (a
    traceback, for instance) is printed before the message as it is."""

    def __init__(self, message: str, code: int = EXIT_USAGE, detail: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.code = code
        self.detail = detail

    def show(self) -> None:
        if self.detail:
            sys.stderr.write(self.detail if self.detail.endswith("\n") else f"{self.detail}\n")
        sys.stderr.write(f"aiosugar: {self.message}\n")
        sys.stderr.flush()


def close_matches(name: str, candidates: Iterable[str], n: int = 5, cutoff: float = 0.5) -> list[str]:
    """The candidates that read like ``name``, best first (``difflib``, as Python's own hints;
    ``cutoff`` is its similarity threshold, 0 to 1)."""
    return difflib.get_close_matches(name, list(dict.fromkeys(candidates)), n=n, cutoff=cutoff)


def unknown(what: str, name: str, candidates: Iterable[str]) -> CliError:
    """The usage error of an unknown ``what`` (``component``, ``topic`` …) ``name``, with its
    close matches among ``candidates``, in one line."""
    matches = close_matches(name, candidates)
    hint = f" (close matches: {', '.join(matches)})" if matches else ""
    return CliError(f"unknown {what} '{name}'{hint}", EXIT_USAGE)


def _version(value: bool) -> None:
    if value:
        from aiosugar import __version__

        typer.echo(f"aiosugar {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                 help="Print the version and exit.")] = False) -> None:
    """See and drive aiosugar systems: inspect a recipe's routing without starting ROS."""


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); exits with the command's code."""
    for module in COMMAND_MODULES:
        importlib.import_module(module)
    try:
        app(args=None if argv is None else list(argv), prog_name="aiosugar")
    except CliError as error:
        error.show()
        sys.exit(error.code)
