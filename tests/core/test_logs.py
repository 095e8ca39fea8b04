"""aiosugar's logging: one level and one format, set once, for the launcher's process and every
component process alike (``aiosugar.configure_logging``, ``$AIOSUGAR_LOG_LEVEL``)."""

from __future__ import annotations

import io
import logging
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from aiosugar import configure_logging
from aiosugar._core import logs

RECIPE = Path(__file__).parents[1] / "_support" / "recipes" / "log_levels.py"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _restore_logging() -> Iterator[None]:
    logger = logging.getLogger("aiosugar")
    state = (list(logger.handlers), logger.level, logger.propagate)
    yield
    logger.handlers[:], logger.level, logger.propagate = state


def test_one_handler_one_level_no_duplicate_lines() -> None:
    first, second = io.StringIO(), io.StringIO()
    configure_logging("debug", stream=first)
    configure_logging("warn", stream=second, fmt="%(name)s|%(message)s")
    logging.getLogger("aiosugar.launcher").info("hidden")
    logging.getLogger("aiosugar.launcher").warning("shown")
    for handler in logging.getLogger("aiosugar").handlers:
        handler.flush()
    assert first.getvalue() == ""
    assert second.getvalue() == "aiosugar.launcher|shown\n"
    assert logs.current_settings() == (logging.WARNING, "%(name)s|%(message)s")


def test_a_blocked_stream_never_blocks_the_logger_and_drops_are_counted() -> None:
    import threading

    class Blocked(io.StringIO):
        def __init__(self) -> None:
            super().__init__()
            self.release = threading.Event()

        def write(self, text: str) -> int:
            self.release.wait(10)
            return super().write(text)

    stream = Blocked()
    handler = logs.OffLoopHandler(stream, backlog=5)
    handler.setFormatter(logging.Formatter("%(message)s"))
    record = logging.LogRecord("aiosugar.x", logging.INFO, __file__, 1, "line", None, None)
    for _ in range(50):  # returns at once: the writer thread is the one that waits
        handler.emit(record)
    stream.release.set()
    handler.emit(record)  # written after the queue drains: says how many were dropped
    handler.flush()
    handler.close()
    text = stream.getvalue()
    counted = re.findall(r"\[aiosugar\] (\d+) log record\(s\) dropped: the log stream", text)
    dropped = sum(int(n) for n in counted)
    assert dropped >= 40 and dropped + text.count("line\n") == 51, text  # nothing lost uncounted


def test_the_level_comes_from_the_argument_the_environment_or_info(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(logs.LOG_LEVEL_ENV, "ERROR")
    assert logs.level_of(None) == logging.ERROR
    assert logs.level_of("debug") == logging.DEBUG
    monkeypatch.delenv(logs.LOG_LEVEL_ENV)
    assert logs.level_of(None) == logging.INFO
    with pytest.raises(ValueError, match="a log level is one of debug, info"):
        logs.level_of("loud")
    monkeypatch.setenv(logs.LOG_LEVEL_ENV, "loud")
    with pytest.raises(ValueError, match=r"from \$AIOSUGAR_LOG_LEVEL"):
        configure_logging()


def test_the_default_setup_yields_to_the_application() -> None:
    root = logging.getLogger()
    handler = logging.NullHandler()
    root.addHandler(handler)
    try:
        logs.configure_default_logging()
        ours = [h for h in logging.getLogger("aiosugar").handlers if getattr(h, "_aiosugar_handler", False)]
        assert ours == []
    finally:
        root.removeHandler(handler)


def _recipe(level: str, env_level: str | None = None) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop(logs.LOG_LEVEL_ENV, None)
    if env_level is not None:
        env[logs.LOG_LEVEL_ENV] = env_level
    done = subprocess.run([sys.executable, str(RECIPE), level], capture_output=True, text=True, timeout=90,
                          env=env, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


@pytest.mark.processes
@pytest.mark.parametrize(("level", "env_level", "shown", "hidden"), [
    ("debug", None, ["debug", "info", "warning", "error"], []),
    ("error", None, ["error"], ["debug", "info", "warning"]),
    ("-", "warn", ["warning", "error"], ["debug", "info"]),
    ("-", None, ["info", "warning", "error"], ["debug"]),
], ids=["debug", "error", "from-env", "default-info"])
def test_one_level_for_the_launcher_and_its_component_processes(level: str, env_level: str | None,
                                                                shown: list[str], hidden: list[str]) -> None:
    output = _recipe(level, env_level)
    for name in ("here", "there"):  # in this process, and in a component process
        for word in shown:
            assert f"{name} says {word}" in output, output
        for word in hidden:
            assert f"{name} says {word}" not in output, output
    if "info" in shown:  # the bringup and the shutdown report what they do
        assert "bringing up 2 component(s), 1 in processes of their own" in output
        assert "shut down" in output
