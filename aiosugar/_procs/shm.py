"""Fast DDS shared-memory files of a process that did not exit cleanly.

A participant removes its ``/dev/shm`` segment and port files when it closes; a process killed
by a signal leaves them behind. The launcher records which files a component process has mapped
or open while it runs, and after a kill removes those of them that no live process still uses
(port files are shared by every participant on the host). Nothing else is ever touched.

Participants that died while nobody watched them (a launcher killed with its children, children
of a dead launcher killed later) are found by their lock instead: ``remove_zombie_segments``.
"""

from __future__ import annotations

import fcntl
import os
import stat
import time
from collections.abc import Iterable
from pathlib import Path

import anyio

SHM_DIR = "/dev/shm"
_PREFIX = "fastrtps_"
#: seconds a segment's lock file must exist before its free lock counts (its owner creates it
#: unlocked and locks it at once)
ZOMBIE_MIN_AGE_S = 1.0


def files_of(pid: int) -> set[str]:
    """The Fast DDS ``/dev/shm`` files process ``pid`` maps or holds open (empty if it is gone),
    with the lock and mutex files of each port it uses (a port's named mutex is opened only
    while in use, so it rarely shows in a snapshot)."""
    found = {path for path in _mapped_or_open(pid) if os.path.basename(path).startswith(_PREFIX)}
    for path in list(found):
        name = os.path.basename(path)
        if name.startswith(_PREFIX + "port") and not name.endswith("_el"):
            found |= {f"{path}_el", os.path.join(SHM_DIR, f"sem.{name}_mutex")}
    return found


async def snapshot(pid: int) -> set[str]:
    """``files_of(pid)``, read in a worker thread (it walks /proc)."""
    return await anyio.to_thread.run_sync(files_of, pid)


async def sweep(paths: Iterable[str]) -> list[str]:
    """``remove_orphans(paths)``, in a worker thread (it reads every process's maps)."""
    return await anyio.to_thread.run_sync(remove_orphans, paths)


def _mapped_or_open(pid: int) -> set[str]:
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


def own_segments(paths: Iterable[str]) -> set[str]:
    """The participant segments (and their lock files) among ``paths`` that the process they
    were read from owned: an owner holds its segment's ``_el`` lock open; readers map only the
    segment."""
    paths = set(paths)
    return {path for base in paths if (lock := f"{base}_el") in paths and "fastrtps_port" not in base
            for path in (base, lock)}


def remove_segments_of_dead(paths: Iterable[str]) -> list[str]:
    """Unlink the segments a dead participant owned, even while others still map them: their
    names are unique to it and never opened again, and a mapping outlives its name (other
    processes keep their mappings until they exit, so the orphan rule would never apply)."""
    return _unlink(own_segments(paths))


def remove_own_segments(paths: Iterable[str]) -> list[str]:
    """Unlink the segments (and their lock files) that the calling process owns among ``paths``
    (its own ``files_of``), ahead of closing its participant: a process that must end even if
    closing it hangs then leaves none behind. Peers that mapped them keep their mappings; one
    that has not opened them yet cannot any more, so this is for a process whose peers are gone
    or going."""
    return _unlink(own_segments(paths))


def orphans(paths: Iterable[str]) -> set[str]:
    """Those of ``paths`` that exist and that no live process maps or holds open (a port's lock
    and mutex files count as used while the port file is)."""
    candidates = {path for path in paths if os.path.exists(path)}
    in_use: set[str] = set()
    for pid in (int(entry) for entry in os.listdir("/proc") if entry.isdigit()):
        in_use |= _mapped_or_open(pid)
    return {path for path in candidates if path not in in_use and _port_file(path) not in in_use}


def _port_file(path: str) -> str:
    """The port file a lock or mutex file belongs to (the path itself otherwise)."""
    name = os.path.basename(path).removeprefix("sem.").removesuffix("_mutex").removesuffix("_el")
    return os.path.join(SHM_DIR, name)


def remove_orphans(paths: Iterable[str]) -> list[str]:
    """Remove those of ``paths`` that no live process maps or holds open; returns the removed."""
    return _unlink(orphans(paths))


def _unlink(paths: Iterable[str]) -> list[str]:
    """Unlink ``paths`` (in order); those removed here (one gone meanwhile is not an error)."""
    removed = []
    for path in sorted(paths):
        try:
            os.unlink(path)
            removed.append(path)
        except FileNotFoundError:
            pass
    return removed


def remove_zombie_segments(min_age: float = ZOMBIE_MIN_AGE_S,
                           among: Iterable[str] | None = None) -> list[str]:
    """Unlink the participant segments (and their lock files) in ``/dev/shm`` whose owner is dead.

    A Fast DDS participant holds an exclusive ``flock`` on its segment's ``_el`` file for as long
    as it lives (readers of the segment never open that file), and the system releases it when
    the process ends however it ends: a lock that can be taken has no owner left. Only files of
    this user, regular files not reached through a link, whose lock file is at least ``min_age``
    seconds old, are considered. Port files are left alone: participants reopen a port by its
    number, and Fast DDS reclaims a dead one itself when it does. ``among``: only these paths
    (the segments of a participant known dead, for which ``min_age`` may be 0). Returns the
    removed paths."""
    removed: list[str] = []
    try:
        names = os.listdir(SHM_DIR) if among is None else [os.path.basename(path) for path in among]
    except OSError:
        return removed
    uid, now = os.getuid(), time.time()
    for name in names:
        if not name.startswith(_PREFIX) or not name.endswith("_el") or name.startswith(_PREFIX + "port"):
            continue
        lock = os.path.join(SHM_DIR, name)
        try:
            fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            info = os.fstat(fd)
            if (not stat.S_ISREG(info.st_mode) or info.st_uid != uid
                    or now - max(info.st_mtime, info.st_ctime) < min_age):
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # its owner is alive
            segment = lock.removesuffix("_el")
            try:
                owned = os.lstat(segment).st_uid == uid
            except FileNotFoundError:
                owned = True
            removed += _unlink([segment, lock] if owned else [lock])
        finally:
            os.close(fd)
    return removed


async def sweep_zombies() -> list[str]:
    """``remove_zombie_segments()``, in a worker thread (it opens every segment lock)."""
    return await anyio.to_thread.run_sync(remove_zombie_segments)
