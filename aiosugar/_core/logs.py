"""aiosugar's own logging: one level and one format for the launcher's process and every
component process alike.

Everything aiosugar logs goes to loggers under ``aiosugar`` (``aiosugar.launcher``,
``aiosugar.component``, ...). ``configure_logging`` gives that tree one handler and one level;
the launcher passes both to each component process it starts, which applies them the same way
(its records reach the launcher's output through the process's relay), so one call sets them
everywhere. The level is, first found: the ``level`` argument, ``$AIOSUGAR_LOG_LEVEL``,
``info``.

Guarantees: ``configure_logging`` installs at most one handler of its own on the ``aiosugar``
logger (a second call replaces it), never touches the root logger or other libraries' loggers,
and does not propagate aiosugar's records to the root logger once it has run (no line printed
twice). ``configure_default_logging`` does nothing when the application has configured logging
itself (a handler on the root or the ``aiosugar`` logger): a recipe's own setup always wins.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import sys
import threading
from typing import TextIO

from aiosugar._core.log import LOG_LEVELS

#: the environment variable read for the level when none is given
LOG_LEVEL_ENV = "AIOSUGAR_LOG_LEVEL"
#: the format of aiosugar's records unless another is given
DEFAULT_FORMAT = "%(levelname)s %(name)s: %(message)s"
#: level names accepted (any case), as ROS names them, with Python's ``warning``/``critical`` too
LEVELS = {**LOG_LEVELS, "warning": logging.WARNING, "critical": logging.CRITICAL}

_ROOT = "aiosugar"
_MARK = "_aiosugar_handler"
#: records a blocked log stream may hold back before more are dropped (and counted)
_BACKLOG = 10_000
#: seconds ``flush`` and ``close`` wait for the writer thread
_FLUSH_S = 1.0


class OffLoopHandler(logging.Handler):
    """Writes records to ``stream`` from a thread of its own, so logging never blocks the
    caller (the loop): a record is formatted on the caller's thread and queued. A stream that
    blocks (a pipe nobody reads) fills a queue of ``backlog`` records; records beyond it are
    dropped, counted, and the next line written says how many. A stream that fails (a closed
    pipe, a full disk) loses the records written to it, silently: there is nowhere to report it.
    ``flush`` and ``close`` wait at most a second for what is queued to be written."""

    def __init__(self, stream: TextIO, backlog: int = _BACKLOG) -> None:
        super().__init__()
        self._stream = stream
        self._queue: queue.Queue[str | None] = queue.Queue(maxsize=backlog)
        self._dropped = 0
        self._idle = threading.Condition()
        self._pending = 0
        self._thread = threading.Thread(target=self._write, name="aiosugar log writer", daemon=True)
        self._thread.start()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            line = self.format(record)
        except Exception:
            self.handleError(record)
            return
        with self._idle:
            try:
                self._queue.put_nowait(line)
            except queue.Full:
                self._dropped += 1
                return
            self._pending += 1

    def _write(self) -> None:
        while (line := self._queue.get()) is not None:
            with self._idle:
                dropped, self._dropped = self._dropped, 0
            try:
                if dropped:
                    self._stream.write(f"[aiosugar] {dropped} log record(s) dropped: "
                                       "the log stream was blocked\n")
                self._stream.write(line + "\n")
                self._stream.flush()
            except (OSError, ValueError):
                pass  # the stream is closed or failing: there is nowhere to report it
            with self._idle:
                self._pending -= 1
                self._idle.notify_all()

    def flush(self) -> None:
        with self._idle:
            self._idle.wait_for(lambda: self._pending == 0, timeout=_FLUSH_S)

    def close(self) -> None:
        self.flush()
        with contextlib.suppress(queue.Full):  # a blocked stream: the daemon writer ends with the process
            self._queue.put_nowait(None)
        super().close()


def level_of(level: str | int | None) -> int:
    """The logging level of a name (``LEVELS``, any case) or number; ``$AIOSUGAR_LOG_LEVEL`` or
    ``info`` for None. ``ValueError`` naming the accepted names for anything else."""
    if level is None:
        level = os.environ.get(LOG_LEVEL_ENV) or "info"
    if isinstance(level, bool):
        raise ValueError(f"a log level is one of {', '.join(LEVELS)} or a number, not {level!r}")
    if isinstance(level, int):
        return level
    if isinstance(level, str) and level.strip().lower() in LEVELS:
        return LEVELS[level.strip().lower()]
    where = f" (from ${LOG_LEVEL_ENV})" if level == os.environ.get(LOG_LEVEL_ENV) else ""
    raise ValueError(f"a log level is one of {', '.join(LEVELS)} or a number, not {level!r}{where}")


def configure_logging(level: str | int | None = None, *, fmt: str | None = None,
                      handler: logging.Handler | None = None, stream: TextIO | None = None) -> None:
    """Give aiosugar's loggers one level and one handler (by default an ``OffLoopHandler`` on
    ``stream`` or stderr, formatted with ``fmt`` or ``DEFAULT_FORMAT``: logging never blocks
    the loop, even on a stream that does). Component processes the
    launcher starts afterwards use the same level and format. ``ValueError`` for an unknown level."""
    resolved = level_of(level)
    logger = logging.getLogger(_ROOT)
    for old in [h for h in logger.handlers if getattr(h, _MARK, False)]:
        logger.removeHandler(old)
        old.close()
    if handler is None:
        handler = OffLoopHandler(stream if stream is not None else sys.stderr)
    if handler.formatter is None or fmt is not None:
        handler.setFormatter(logging.Formatter(fmt or DEFAULT_FORMAT))
    setattr(handler, _MARK, True)
    logger.addHandler(handler)
    logger.setLevel(resolved)
    logger.propagate = False


def configure_default_logging() -> None:
    """``configure_logging()`` unless the application configured logging itself (a handler on
    the root logger or on ``aiosugar``): what ``Launcher.bringup()`` and ``aiosugar.run`` call,
    so a recipe that sets nothing up still reports its bringup and shutdown."""
    if logging.getLogger().handlers or logging.getLogger(_ROOT).handlers:
        return
    configure_logging()


def current_settings() -> tuple[int, str | None]:
    """The level aiosugar logs at in this process and the format of its own handler (None when
    ``configure_logging`` has not run): what each component process is given."""
    logger = logging.getLogger(_ROOT)
    ours = [h for h in logger.handlers if getattr(h, _MARK, False)]
    formatter = ours[0].formatter if ours else None
    return logger.getEffectiveLevel(), (formatter._fmt if formatter is not None else None)


def configure_process_logging(level: int, fmt: str | None, handler: logging.Handler) -> None:
    """A component process's logging: every record of the process (aiosugar's and the user
    code's) goes to ``handler`` (its relay to the launcher), formatted with ``fmt`` or
    ``DEFAULT_FORMAT``, at ``level``."""
    handler.setFormatter(logging.Formatter(fmt or DEFAULT_FORMAT))
    logging.basicConfig(handlers=[handler], level=level, force=True)
    logging.getLogger(_ROOT).setLevel(level)
