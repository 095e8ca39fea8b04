"""``aiosugar trace``: the runs of events as they complete, anywhere in the ROS domain.

Every engine with a node publishes each run it completes on ``/aiosugar/runs`` (an
``aiosugar_interfaces/msg/RunTrace``: owner, its run number, event, trigger, each action's outcome)
while something subscribes, so this command sees the runs of every owner of every system in the
domain: the Monitors, components in a launcher's process and in processes of their own.

- ``--event NAME`` keeps the runs of the events of that name (or id); ``--owner NAME`` those of the
  owner of that name (``/full/name``, or its last part: ``planner`` is ``/robot/planner``).
- Each run is a block of lines (the run, then one line per action: its duration and its result or
  error), or with ``--json`` one JSON object a line.
- An owner's run numbers go 1, 2, ...: a number skipped is a run whose trace was lost (a slow
  reader, a lost sample); each gap is reported on stderr and counted in the summary.
- Deadlines: with ``--count N`` the runs must come within ``--timeout`` (exit 1 otherwise, saying
  how many came); without it the command runs until interrupted, or for ``--timeout`` seconds
  when it is given (then exit 0). A run that completed before the command subscribed is not shown.
"""

from __future__ import annotations

import asyncio
import datetime
import json
import sys
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import CliError, JsonOption, app
from aiosugar._cli.live import DEFAULT_TIMEOUT_S, check_timeout, run
from aiosugar._cli.output import console
from aiosugar._cli.topic import check_count, deadline, short_of

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

#: how many run traces the subscription holds for a reader that falls behind
_DEPTH = 1000
#: characters of a result or an error shown in the text output
_SHOWN = 200


_Event = Annotated[str | None, typer.Option(
    "--event", "-e", help="Only the runs of this event (name or id).", show_default=False)]
_Owner = Annotated[str | None, typer.Option(
    "--owner", "-o", help="Only the runs of this owner (its node name, full or its last part).",
    show_default=False)]
_Count = Annotated[int | None, typer.Option(
    "--count", "-c", help="Stop after this many runs.", show_default=False)]
_Timeout = Annotated[float | None, typer.Option(
    "--timeout", show_default=False,
    help=f"Seconds the command may run (default {DEFAULT_TIMEOUT_S:g} with --count, else until "
         "interrupted).")]


@app.command("trace")
def trace_command(event: _Event = None, owner: _Owner = None, count: _Count = None,
                  json_output: JsonOption = False, timeout: _Timeout = None) -> None:
    """Print the runs of events as they complete (event, owner, trigger, each action's outcome)."""
    check_count(count, 1)
    limit = deadline(count, timeout) if count is not None else None
    stream_for = check_timeout(timeout) if count is None and timeout is not None else None
    progress = Progress()

    async def work(node: RosNode) -> None:
        from aiosugar_interfaces.msg import RunTrace

        from aiosugar._engine.engine import RUNS_TOPIC

        subscription = node.subscribe(RUNS_TOPIC, RunTrace, _DEPTH)
        try:
            async with asyncio.timeout(stream_for):
                async for msg in subscription:
                    traced = plain_run(msg)
                    progress.saw(traced)
                    if not matches(traced, event, owner):
                        continue
                    show(traced, json_output)
                    progress.shown += 1
                    if count is not None and progress.shown >= count:
                        break
        except TimeoutError:  # the duration of a stream without --count
            pass
        finally:
            subscription.close()

    try:
        run(work, limit, "trace")
    except CliError as error:
        raise short_of(error, progress.shown, count, f"run(s) seen{progress.gaps_text()}") from None
    if progress.lost:
        sys.stderr.write(f"{progress.gaps_text().strip('; ')}\n")


class Progress:
    """What the command saw: runs shown, and per owner the last run number (for gaps)."""

    def __init__(self) -> None:
        self.shown = 0
        self.lost = 0
        self._last: dict[str, int] = {}

    def saw(self, traced: dict[str, Any]) -> None:
        """A run of ``traced["owner"]``: a run number skipped since its last one is a lost trace
        (a new process of the owner starts again at 1)."""
        name, seq = traced["owner"], traced["seq"]
        last = self._last.get(name)
        self._last[name] = seq
        if last is not None and seq > last + 1:
            self.lost += seq - last - 1
            sys.stderr.write(f"{seq - last - 1} run trace(s) of {name} lost (runs {last + 1} to {seq - 1})\n")
            sys.stderr.flush()

    def gaps_text(self) -> str:
        return f"; {self.lost} run trace(s) lost" if self.lost else ""


def plain_run(msg: Any) -> dict[str, Any]:
    """A ``RunTrace`` as plain data (what ``--json`` prints)."""
    actions = []
    for action in msg.actions:
        entry: dict[str, Any] = {"action": action.action, "ok": bool(action.success),
                                 "duration_s": round(_seconds(action.end) - _seconds(action.start), 6)}
        if action.success:
            entry["result"] = _loads(action.result_json)
        else:
            entry["error"] = _loads(action.error_json)
        actions.append(entry)
    return {"owner": msg.owner, "seq": int(msg.seq), "event": msg.event, "event_id": msg.event_id,
            "trigger_id": msg.trigger_id, "start": _seconds(msg.start), "ok": all(a["ok"] for a in actions),
            "actions": actions}


def matches(traced: dict[str, Any], event: str | None, owner: str | None) -> bool:
    """Whether the run is of event ``event`` (name or id) and of owner ``owner`` (full node name,
    or its last part), each when given."""
    if event is not None and event not in (traced["event"], traced["event_id"]):
        return False
    if owner is not None:
        full = traced["owner"]
        wanted = owner if owner.startswith("/") else None
        if full != wanted and full.rsplit("/", 1)[-1] != owner.strip("/"):
            return False
    return True


def show(traced: dict[str, Any], as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(traced, ensure_ascii=False) + "\n")
        sys.stdout.flush()
        return
    from rich.text import Text

    stamp = datetime.datetime.fromtimestamp(traced["start"]).strftime("%H:%M:%S.%f")[:-3]
    trigger = f" (trigger {traced['trigger_id']})" if traced["trigger_id"] else ""
    out = console()
    out.print(Text(f"{stamp} {traced['owner']} run {traced['seq']}: event '{traced['event']}'{trigger}",
                   style="bold"))
    for action in traced["actions"]:
        took = f"{action['duration_s'] * 1000:.1f} ms"
        if action["ok"]:
            line = Text(f"  ok    {action['action']}  {took}  → {_cut(action['result'])}")
        else:
            error = action["error"] if isinstance(action["error"], dict) else {"message": action["error"]}
            kind = error.get("type", "Error")
            line = Text(f"  {'cancelled' if kind == 'Cancelled' else 'error':<5} {action['action']}  {took}  "
                        f"{kind}: {_cut(error.get('message', ''))}", style="red")
        out.print(line, overflow="fold")


def _cut(value: Any) -> str:
    text = value if isinstance(value, str) else json.dumps(value, ensure_ascii=False)
    return text if len(text) <= _SHOWN else f"{text[:_SHOWN]}… ({len(text)} characters)"


def _loads(text: str) -> Any:
    try:
        return json.loads(text) if text else None
    except ValueError:
        return text


def _seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec / 1e9
