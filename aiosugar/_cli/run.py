"""``aiosugar run RECIPE``: bring a recipe's launcher up, show each component's progress, and run
until SIGINT or SIGTERM.

- The recipe is loaded as ``inspect`` loads it (``aiosugar._cli.recipes``; its ``if __name__ ==
  "__main__":`` block does not run), within ``--timeout`` seconds; the bringup is bounded by the
  launcher's own ``activation_timeout``.
- Progress goes to stdout, one line per state a component takes (``Launcher.state_listeners``:
  pushed by the launcher, never polled), each with the seconds since the bringup began; then one
  line once the system is up, the state changes while it runs (a respawn, a component stopped
  from the command line) and one line once it is down. On a terminal the lines are coloured and
  the ``up`` line is followed by a table of when each component was spawned, configured and
  active; otherwise they are plain text. Lines, not a redrawn display: the launcher's log lines
  and its component processes' output share the terminal (on stderr) and would tear one.
- ``--log-level`` is aiosugar's level in this process and in every component process
  (``aiosugar.configure_logging``); without it, ``$AIOSUGAR_LOG_LEVEL`` or ``info``, unless the
  recipe configured logging itself.
- SIGINT or SIGTERM (once the recipe is loaded) shuts everything down, every component process
  reaped, and exits 0, during the bringup as well (``aiosugar.run``); so does the ``shutdown``
  action. A bringup that fails exits 1 after one line saying which component(s) and why
  (``BringupError``, after what the launcher logged); a recipe that cannot be routed exits 1 with
  one line; a recipe that raises while it loads, or an error of its code during the bringup,
  exits 1 after its traceback. Output written from the loop goes through a writer thread, so a
  stdout nobody reads never blocks the system.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
import traceback
from typing import TYPE_CHECKING, Annotated

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, app, unknown
from aiosugar._cli.recipes import DEFAULT_LOAD_TIMEOUT_S, load_recipe

if TYPE_CHECKING:
    from aiosugar._core.logs import OffLoopHandler
    from aiosugar._launch.launcher import Launcher

_RECIPE_HELP = ("A recipe file (recipe.py) or module (package.module), with ':NAME' for an attribute other "
                "than 'launcher': a Launcher, or a function without arguments that returns one.")
#: the lifecycle states a component's line names with what they mean for its bringup
MILESTONES = {"unconfigured": "spawned", "inactive": "configured", "active": "active"}
#: the colour of each state on a terminal (transition states are yellow)
_STYLES = {"active": "green", "inactive": "cyan", "unconfigured": "blue", "spawning": "blue",
           "finalized": "dim", "exited": "red", "errorprocessing": "red"}


@app.command("run")
def run_command(
    recipe: Annotated[str, typer.Argument(metavar="RECIPE", help=_RECIPE_HELP, show_default=False)],
    log_level: Annotated[str | None, typer.Option(
        "--log-level", help="aiosugar's log level here and in every component process (debug, info, "
        "warn, error, fatal; default: $AIOSUGAR_LOG_LEVEL or info).", show_default=False)] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="Seconds the recipe gets to load (import "
                                           "and build its launcher); the bringup is bounded by the "
                                           "launcher's activation_timeout.")] = DEFAULT_LOAD_TIMEOUT_S,
) -> None:
    """Bring a recipe up, showing each component spawned, configured and active; run until Ctrl-C.

    The recipe is loaded without running its `if __name__ == "__main__":` block. SIGINT or
    SIGTERM shuts every component down and exits 0; a bringup that fails exits 1 saying why.
    """
    from aiosugar._core.logs import LEVELS, LOG_LEVEL_ENV

    if not math.isfinite(timeout) or timeout <= 0:
        raise CliError(f"--timeout must be a positive number of seconds, not {timeout:g}", EXIT_USAGE)
    if log_level is not None and log_level.strip().lower() not in LEVELS:
        raise unknown("log level", log_level, LEVELS)
    try:
        loaded = load_recipe(recipe, timeout)
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    if log_level is not None:
        from aiosugar._core.logs import configure_logging

        os.environ[LOG_LEVEL_ENV] = log_level.strip().lower()  # what the recipe's code reads too
        configure_logging(log_level)
    try:
        loaded.launcher.routing()
    except (TypeError, ValueError) as error:
        raise CliError(f"recipe '{loaded.ref}' cannot be routed: {error}", EXIT_FAILURE) from None
    progress = Progress(loaded.launcher, str(loaded.ref), sys.stdout.isatty())
    try:
        serve(loaded.launcher, progress)
    finally:
        progress.close()


def serve(launcher: Launcher, progress: Progress) -> None:
    """Bring ``launcher`` up and run it until a signal or the ``shutdown`` action (see the module
    docstring for what fails how)."""
    from aiosugar._core.exceptions import AiosugarError
    from aiosugar._core.signals import run

    async def main() -> None:
        progress.begin()
        try:
            async with launcher:
                progress.up()
                await launcher.shutdown_requested.wait()
                progress.line("shutdown requested: shutting down")
        finally:
            progress.down()

    launcher.state_listeners.append(progress.changed)
    try:
        run(main())
    except AiosugarError as error:
        raise CliError(str(error).strip().splitlines()[0], EXIT_FAILURE) from None
    except Exception as error:  # the recipe's code raised during the bringup
        detail = "".join(traceback.format_exception(error))
        raise CliError(f"bringup failed: {type(error).__name__}: {error}", EXIT_FAILURE, detail) from None
    finally:
        launcher.state_listeners.remove(progress.changed)


class Progress:
    """The lines of ``aiosugar run``: what each component went through, when, and the summary."""

    def __init__(self, launcher: Launcher, recipe: str, terminal: bool) -> None:
        from aiosugar._core.logs import OffLoopHandler

        self._launcher = launcher
        self._recipe = recipe
        self._terminal = terminal
        self._writer: OffLoopHandler = OffLoopHandler(sys.stdout)
        self._writer.setFormatter(logging.Formatter("%(message)s"))
        self._start = time.monotonic()
        self._is_up = False
        #: per component: the seconds since the bringup began at which it reached each milestone
        self.reached: dict[str, dict[str, float]] = {}
        self._width = max((len(c.node_name) for c in launcher._components), default=0)

    def begin(self) -> None:
        self._start = time.monotonic()
        own = len(self._launcher._in_child)
        total = len(self._launcher._components)
        self.line(f"bringing up {self._recipe}: {total} component(s), {own} in processes of their own",
                  bold=True)

    def changed(self, name: str, state: str) -> None:
        """A ``Launcher.state_listeners`` entry: one line for ``state`` of ``name``."""
        elapsed = time.monotonic() - self._start
        milestone = MILESTONES.get(state)
        if milestone is not None and not self._is_up:
            self.reached.setdefault(name, {}).setdefault(milestone, elapsed)
        note = ""
        if state == "unconfigured":
            pid = self._launcher._pid_of(name)
            note = f"spawned, pid {pid}" if pid is not None else "created in the launcher's process"
        elif milestone is not None and milestone != state:
            note = milestone
        if self._terminal:
            from rich.markup import escape

            style = _STYLES.get(state, "yellow")
            text = (f"{elapsed:7.2f} s  [bold]{escape(name.ljust(self._width))}[/bold]  "
                    f"[{style}]{escape(state.ljust(15))}[/{style}] {escape(note)}")
            self._write(self._rendered(text))
        else:
            self._write(f"{elapsed:7.2f} s  {name.ljust(self._width)}  {state.ljust(15)} {note}".rstrip())

    def up(self) -> None:
        self._is_up = True
        elapsed = time.monotonic() - self._start
        launcher = self._launcher
        names = [c.node_name for c in launcher._components]
        self.line(f"up in {elapsed:.2f} s: {len(names)} component(s) "
                  f"({', '.join(f'{n} {launcher._state_of(n)}' for n in names) or 'none'}); "
                  "Ctrl-C or SIGTERM stops it", bold=True)
        if self._terminal and names:
            from rich.table import Table

            table = Table(title_justify="left")
            for column in ("Component", "Runs in", "Spawned", "Configured", "Active"):
                table.add_column(column)
            for name in names:
                pid = launcher._pid_of(name)
                times = self.reached.get(name, {})
                table.add_row(name, f"pid {pid}" if pid is not None else "the launcher's process",
                              *(f"{times[m]:.2f} s" if m in times else "-"
                                for m in ("spawned", "configured", "active")))
            self._write(self._rendered(table))

    def down(self) -> None:
        if self._is_up:
            self.line(f"down after {time.monotonic() - self._start:.2f} s", bold=True)

    def line(self, text: str, bold: bool = False) -> None:
        if self._terminal and bold:
            from rich.markup import escape

            self._write(self._rendered(f"[bold]{escape(text)}[/bold]"))
        else:
            self._write(text)

    def _rendered(self, renderable: object) -> str:
        from aiosugar._cli.output import console

        with console().capture() as captured:
            console().print(renderable)
        return captured.get().rstrip("\n")

    def _write(self, text: str) -> None:
        self._writer.emit(logging.makeLogRecord({"msg": text, "args": None}))

    def close(self) -> None:
        """Write what is queued (waits a second at most) and stop the writer."""
        self._writer.close()
