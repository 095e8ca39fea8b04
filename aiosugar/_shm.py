"""Fast DDS shared-memory files of a process that did not exit cleanly.

A participant removes its ``/dev/shm`` segment and port files when it closes; a process killed
by a signal leaves them behind. The launcher records which files a component process has mapped
or open while it runs, and after a kill removes those of them that no live process still uses
(port files are shared by every participant on the host). Nothing else is ever touched.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

SHM_DIR = "/dev/shm"


def files_of(pid: int) -> set[str]:
    """The ``/dev/shm`` files process ``pid`` maps or holds open (empty if it is gone)."""
    found: set[str] = set()
    proc = Path(f"/proc/{pid}")
    try:
        for entry in (proc / "maps").read_text().splitlines():
            columns = entry.split(maxsplit=5)  # address perms offset dev inode [path]
            path = columns[5] if len(columns) == 6 else ""
            if path.startswith(SHM_DIR + "/"):
                found.add(path.removesuffix(" (deleted)"))
        for fd in (proc / "fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith(SHM_DIR + "/"):
                found.add(target)
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        pass
    return found


def orphans(paths: Iterable[str]) -> set[str]:
    """Those of ``paths`` that exist and that no live process maps or holds open."""
    candidates = {path for path in paths if os.path.exists(path)}
    for pid in (int(entry) for entry in os.listdir("/proc") if entry.isdigit()):
        if not candidates:
            break
        candidates -= files_of(pid)
    return candidates


def remove_orphans(paths: Iterable[str]) -> list[str]:
    """Remove those of ``paths`` that no live process maps or holds open; returns the removed."""
    removed = []
    for path in sorted(orphans(paths)):
        try:
            os.unlink(path)
            removed.append(path)
        except FileNotFoundError:
            pass
    return removed
