"""The bounded output relay: long lines cut, a failing or blocked sink drops and counts, never blocks."""

import threading
import time

from aiosugar._procs.output import MAX_LINE, Lines, OutputRelay, cut


def test_a_long_line_is_cut_with_a_marker() -> None:
    line = b"x" * (MAX_LINE + 10)
    assert cut(line) == b"x" * MAX_LINE + b" [... 10 bytes cut]"
    assert cut(b"short") == b"short"


def test_lines_hand_on_the_start_of_an_endless_line_and_skip_its_rest() -> None:
    lines = Lines(max_line=8)
    assert lines.feed(b"ab\ncd") == [b"ab"]
    assert lines.feed(b"efghijklmn") == [b"cdefghijklmn"]  # its start, for cut()
    assert lines.feed(b"opq\nrs\n") == [b"rs"]  # the rest of it skipped
    assert lines.feed(b"tail") == [] and lines.end() == [b"tail"]


def _wait(check, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < deadline, "not within the deadline"
        time.sleep(0.005)


def test_a_failing_sink_drops_and_counts_then_reports_once_it_works() -> None:
    written: list[bytes] = []
    failing = threading.Event()
    failing.set()

    def sink(data: bytes) -> None:
        if failing.is_set():
            raise OSError(28, "No space left on device")
        written.append(data)

    relay = OutputRelay(sink)
    for i in range(5):
        relay.put(f"lost {i}".encode())
    _wait(lambda: relay.dropped == 5)
    failing.clear()
    relay.put(b"back")
    assert relay.close(5.0)
    assert written == [b"[aiosugar] 5 line(s) of output dropped (the output was blocked or failing)\nback\n"]


def test_a_blocked_sink_never_blocks_put_and_bounds_the_queue() -> None:
    release = threading.Event()
    relay = OutputRelay(lambda _: release.wait(10), max_queued=10)
    start = time.monotonic()
    accepted = sum(relay.put(b"line") for _ in range(10_000))
    assert time.monotonic() - start < 1.0
    assert accepted <= 11 and relay.dropped == 10_000 - accepted
    release.set()
    assert relay.close(5.0)
