"""Bounded, non-blocking output: lines go to a queue that a writer thread drains.

``OutputRelay`` never blocks whoever hands it a line: ``put`` cuts a line longer than
``MAX_LINE`` bytes (keeping its start and a marker saying how much was cut) and, when the queue
already holds ``MAX_QUEUED`` lines (the sink is blocked or slow), drops the line and counts it.
Its writer thread writes the lines to the sink; a write that fails (closed pipe, full disk,
closed file) drops that line and counts it too. Once a write succeeds again after drops, a line
saying how many were dropped is written first. The relay ends nobody: every error of the sink
is counted, never raised.

A component process routes all of its output through one (``capture``). Python's
``sys.stdout`` and ``sys.stderr`` and logging (``Handler``) hand their lines to it directly.
Descriptors 1 and 2, which C libraries (rcutils, Fast DDS) write to, become a non-blocking
internal pipe (``CAPTURE_PIPE_BYTES`` deep where the system allows) that a reader thread drains
into the relay: a C writer may hold Python's GIL while it writes, so it must never wait for a
Python thread to make room; when that pipe is full, what a C library writes is lost (its write
fails; the count of such losses is not known here).
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import logging
import os
import queue
import sys
import threading
from collections.abc import Callable
from typing import Any, TextIO

#: longest line written, in bytes (marker excluded); the rest of a longer line is cut
MAX_LINE = 16 * 1024
#: lines waiting for the sink; more are dropped (and counted)
MAX_QUEUED = 1000
#: the capacity asked for the internal pipe behind descriptors 1 and 2
CAPTURE_PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031
#: bytes read from a pipe at a time
READ_CHUNK = 65536

Sink = Callable[[bytes], None]


def cut(line: bytes, limit: int = MAX_LINE) -> bytes:
    """``line`` (without its newline) cut to ``limit`` bytes, with a marker saying how many were cut."""
    if len(line) <= limit:
        return line
    return line[:limit] + f" [... {len(line) - limit} bytes cut]".encode()


def fd_sink(fd: int) -> Sink:
    """Write every byte to ``fd`` (blocking; raises ``OSError`` as the write does)."""

    def write(data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]

    return write


def stream_sink(stream: TextIO) -> Sink:
    """Write to a text stream and flush it (raises what the stream raises)."""

    def write(data: bytes) -> None:
        stream.write(data.decode(errors="replace"))
        stream.flush()

    return write


def sink_for(stream: TextIO) -> Sink:
    """The descriptor of ``stream`` when it has one, else the stream itself: a writer blocked on
    the descriptor holds no lock the stream's other writers need."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation is an OSError
        return stream_sink(stream)
    return fd_sink(fd)


class Lines:
    """Splits a byte stream into lines; a line longer than ``max_line`` is handed on as soon as
    that much of it arrived (for ``cut``), and the rest of it is skipped."""

    def __init__(self, max_line: int = MAX_LINE) -> None:
        self._max_line = max_line
        self._pending = b""
        self._skipping = False

    def feed(self, chunk: bytes) -> list[bytes]:
        """The lines ``chunk`` completes (without their newlines)."""
        *lines, self._pending = (self._pending + chunk).split(b"\n")
        if self._skipping and lines:
            self._skipping = False
            lines = lines[1:]  # the end of a line handed on already
        if len(self._pending) > self._max_line:
            if not self._skipping:
                lines.append(self._pending)
            self._skipping, self._pending = True, b""
        return lines

    def end(self) -> list[bytes]:
        """The last line, if the stream did not end with a newline."""
        last, self._pending = self._pending, b""
        return [last] if last and not self._skipping else []


class OutputRelay:
    """Lines to ``sink`` from a writer thread of its own; see the module docstring."""

    def __init__(self, sink: Sink, name: str = "aiosugar-output", max_queued: int = MAX_QUEUED,
                 max_line: int = MAX_LINE) -> None:
        self._sink = sink
        self._max_line = max_line
        self._max_queued = max_queued
        self._queue: queue.Queue[bytes | None] = queue.Queue()  # bounded by put; stop's end mark always fits
        self._lock = threading.Lock()
        #: lines dropped (queue full or write failed) since the last report line
        self._unreported = 0
        #: every line dropped since the relay started
        self.dropped = 0
        self._writer = threading.Thread(target=self._write_lines, name=name, daemon=True)
        self._writer.start()
        self._readers: list[threading.Thread] = []
        self._captured: list[tuple[int, int]] = []
        self._streams: tuple[Any, Any] | None = None

    def stream(self, fileno: int) -> io.TextIOWrapper:
        """A text stream (line-buffered) whose lines go to this relay; ``fileno()`` is ``fileno``."""
        return io.TextIOWrapper(_RelayRaw(self, fileno), encoding="utf-8", errors="backslashreplace",
                                line_buffering=True, write_through=True)

    def put(self, line: bytes) -> bool:
        """Queue one line (newline excluded), cut to the limit; ``False`` if it was dropped."""
        if self._queue.qsize() >= self._max_queued:
            self._count_drop()
            return False
        self._queue.put_nowait(cut(line, self._max_line))
        return True

    def put_text(self, text: str) -> bool:
        """``put`` for text: one line per line of ``text``."""
        ok = True
        for line in text.split("\n"):
            ok = self.put(line.encode(errors="replace")) and ok
        return ok

    def _count_drop(self) -> None:
        with self._lock:
            self._unreported += 1
            self.dropped += 1

    def _write_lines(self) -> None:
        while (line := self._queue.get()) is not None:
            with self._lock:
                unreported, self._unreported = self._unreported, 0
            if unreported:
                line = (f"[aiosugar] {unreported} line(s) of output dropped (the output was blocked or "
                        f"failing)\n").encode() + line
            try:
                self._sink(line + b"\n")
            except Exception:  # a failing sink drops the line, never ends the relay
                with self._lock:
                    self._unreported += unreported + 1
                    self.dropped += 1

    def capture(self, fds: tuple[int, ...] = (1, 2)) -> None:
        """Route this process's output through the relay (see the module docstring): ``fds``
        become one non-blocking internal pipe drained by a reader thread, and ``sys.stdout`` and
        ``sys.stderr`` write to the relay itself; ``close`` puts everything back."""
        read_end, write_end = os.pipe()
        with contextlib.suppress(OSError):  # a smaller pipe still works, it is only fuller
            fcntl.fcntl(write_end, _F_SETPIPE_SZ, CAPTURE_PIPE_BYTES)
        os.set_blocking(write_end, False)
        for fd in fds:
            self._captured.append((fd, os.dup(fd)))
            os.dup2(write_end, fd)
        os.close(write_end)
        self._streams = (sys.stdout, sys.stderr)
        sys.stdout, sys.stderr = self.stream(1), self.stream(2)
        reader = threading.Thread(target=self._read_lines, args=(read_end,), name="aiosugar-output-reader",
                                  daemon=True)
        reader.start()
        self._readers.append(reader)

    def _read_lines(self, fd: int) -> None:
        lines = Lines(self._max_line)
        with open(fd, "rb", buffering=0) as pipe:
            while chunk := pipe.read(READ_CHUNK):
                for line in lines.feed(chunk):
                    self.put(line)
        for line in lines.end():
            self.put(line)

    def stop(self) -> None:
        """End the writer thread once it has written what is queued (returns at once)."""
        self._queue.put_nowait(None)

    def close(self, timeout: float = 1.0) -> bool:
        """Give back the captured descriptors, write what is queued within ``timeout`` s and stop;
        ``False`` if lines were still waiting then (the sink blocked: they are dropped)."""
        if self._streams is not None:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            sys.stdout, sys.stderr = self._streams
            self._streams = None
        for fd, saved in self._captured:
            with contextlib.suppress(OSError):
                os.dup2(saved, fd)
                os.close(saved)
        self._captured.clear()
        for reader in self._readers:  # ends once every writer of the pipe closed its end
            reader.join(timeout)
        self.stop()
        self._writer.join(timeout)
        return not self._writer.is_alive()


class _RelayRaw(io.RawIOBase):
    """Bytes written here are split into lines for the relay; it never blocks."""

    def __init__(self, relay: OutputRelay, fileno: int) -> None:
        super().__init__()
        self._relay = relay
        self._fileno = fileno
        self._lines = Lines()
        self._lock = threading.Lock()

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fileno

    def write(self, data: Any) -> int:
        with self._lock:
            lines = self._lines.feed(bytes(data))
        for line in lines:
            self._relay.put(line)
        return len(data)


class Handler(logging.Handler):
    """A logging handler that hands each formatted record to an ``OutputRelay`` (never blocks)."""

    def __init__(self, relay: OutputRelay, level: int = logging.NOTSET) -> None:
        super().__init__(level)
        self._relay = relay

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self._relay.put_text(self.format(record))
        except Exception:  # logging's own convention: report, never raise
            self.handleError(record)
