"""Test support: isolated ROS environments for tests, benchmarks and child processes on one machine.

A claim of domain id ``N`` is two ``flock``s, held until released:

- the user's own lock, ``domain-N.lock`` in a private directory of the user (``lock_directory()``:
  ``$XDG_RUNTIME_DIR/aiosugar`` when that runtime directory is the user's and private, else
  ``/tmp/aiosugar-<uid>``), created mode 0700 and refused when it is not a real directory owned
  by the user with mode 0700;
- a marker visible to every user, ``aiosugar-domain-N.lock`` in the shared directory (``/tmp``),
  so that two users on one host never pick the same id. It is opened read-only: never written,
  never truncated. A marker another user holds, or cannot be opened safely (another user's file
  this user may not read, a symbolic link, anything but a regular file), counts as taken and is
  skipped.

Every file is opened with ``O_NOFOLLOW | O_NONBLOCK`` (a planted symbolic link or FIFO is never
followed or waited on) and without ``O_TRUNC``. Not guaranteed: exclusion against a process that
uses the same domain id without claiming it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import os
import random
import stat
from collections.abc import Iterator

from .errors import AiosugarError
from .ros import FAST_DISCOVERY_PROFILE

log = logging.getLogger("aiosugar.ros")

#: Domain ids that are safe on Linux: higher ids overlap the ephemeral port range.
DOMAIN_IDS = range(0, 102)
#: where every user's claims are visible to every other user
SHARED_LOCK_DIR = "/tmp"

_OPEN_FLAGS = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


class DomainLockError(AiosugarError, RuntimeError):
    """The directory for domain locks is unsafe (not a private directory of this user)."""


class DomainClaim:
    """A ROS domain id held exclusively (``flock``s) by this process until released.

    Parallel test or benchmark runs on the same machine, of one user or several, each claim a
    different id, so they see neither each other's data nor each other's graph.
    """

    def __init__(self, domain_id: int, *fds: int) -> None:
        self.domain_id = domain_id
        self._fds = list(fds)

    def env(self) -> dict[str, str]:
        """Environment for ROS processes of this claim: the domain, loopback only, fast discovery."""
        return {
            "ROS_DOMAIN_ID": str(self.domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(FAST_DISCOVERY_PROFILE),
        }

    def release(self) -> None:
        """Give the id back (closing the files releases their locks); idempotent."""
        fds, self._fds = self._fds, []
        for fd in fds:
            os.close(fd)


def lock_directory() -> str:
    """This user's private directory for domain locks, created (mode 0700) if missing.

    ``$XDG_RUNTIME_DIR/aiosugar`` when ``XDG_RUNTIME_DIR`` is a private directory of this user,
    else ``/tmp/aiosugar-<uid>``. Raises ``DomainLockError`` when that path is not a real
    directory owned by this user with mode 0700 (it is never chmod-ed or replaced: another user
    may have planted it).
    """
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime and _is_private_dir(runtime):
        return private_dir(os.path.join(runtime, "aiosugar"))
    return private_dir(os.path.join(SHARED_LOCK_DIR, f"aiosugar-{os.geteuid()}"))


def private_dir(path: str) -> str:
    """``path``, created mode 0700 if missing; ``DomainLockError`` unless it is then a directory
    (not a symbolic link) owned by this user that nobody else may enter."""
    with contextlib.suppress(FileExistsError):
        os.mkdir(path, 0o700)
    try:
        info = os.lstat(path)
    except OSError as exc:
        raise DomainLockError(f"domain lock directory {path}: {exc.strerror}") from None
    problem = _private_dir_problem(info)
    if problem:
        raise DomainLockError(f"domain lock directory {path} is {problem}: refusing to keep locks there "
                              "(remove it, or pass claim_domain(lock_dir=...) a private directory)")
    return path


def _is_private_dir(path: str) -> bool:
    try:
        return not _private_dir_problem(os.lstat(path))
    except OSError:
        return False


def _private_dir_problem(info: os.stat_result) -> str:
    if stat.S_ISLNK(info.st_mode):
        return "a symbolic link"
    if not stat.S_ISDIR(info.st_mode):
        return "not a directory"
    if info.st_uid != os.geteuid():
        return f"owned by uid {info.st_uid}, not by this user (uid {os.geteuid()})"
    if stat.S_IMODE(info.st_mode) & 0o077:
        return f"open to other users (mode {stat.S_IMODE(info.st_mode):04o}, not 0700)"
    return ""


def claim_domain(lock_dir: str | None = None, shared_dir: str | None = SHARED_LOCK_DIR) -> DomainClaim:
    """Claim a free domain id (random order), or raise ``RuntimeError`` if all are taken.

    ``lock_dir``: this user's private lock directory (``lock_directory()`` when None; a given one
    is checked the same way, ``DomainLockError`` if unsafe). ``shared_dir``: where the claims of
    every user are visible (None: this user's claims only).
    """
    own_dir = lock_directory() if lock_dir is None else private_dir(lock_dir)
    ids = list(DOMAIN_IDS)
    random.shuffle(ids)
    for domain_id in ids:
        own = _lock(os.path.join(own_dir, f"domain-{domain_id}.lock"), os.O_RDWR | os.O_CREAT, own=True)
        if own is None:
            continue
        if shared_dir is None:
            return DomainClaim(domain_id, own)
        marker = _lock(os.path.join(shared_dir, f"aiosugar-domain-{domain_id}.lock"), os.O_RDONLY, own=False)
        if marker is None:
            os.close(own)
            continue
        return DomainClaim(domain_id, own, marker)
    raise RuntimeError(f"every ROS domain id in {DOMAIN_IDS} is claimed by another run")


def _lock(path: str, flags: int, *, own: bool) -> int | None:
    """An open descriptor of ``path`` holding an exclusive ``flock``, or None when it is taken or
    cannot be opened safely (a link, not a regular file, not ours in our own directory, not
    readable). A shared marker is created if missing (mode 0644, so others can probe it)."""
    try:
        fd = _open(path, flags, 0o600 if own else 0o644)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.EACCES, errno.EPERM, errno.ENXIO, errno.EISDIR):
            raise
        log.debug("domain lock %s skipped: %s", path, exc.strerror)
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or (own and info.st_uid != os.geteuid()):
            log.debug("domain lock %s skipped: not a regular file of this user", path)
            os.close(fd)
            return None
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # works on a read-only descriptor too
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _open(path: str, flags: int, mode: int) -> int:
    """Open ``path`` without following a link; a missing file is created (exclusively, so a file
    planted meanwhile is opened as found, never taken over by ``O_CREAT``)."""
    access = flags & ~os.O_CREAT
    while True:
        try:
            return os.open(path, access | _OPEN_FLAGS)
        except FileNotFoundError:
            pass
        try:
            fd = os.open(path, access | os.O_CREAT | os.O_EXCL | _OPEN_FLAGS, mode)
        except FileExistsError:
            continue  # created by another claimer meanwhile: open it as found
        os.fchmod(fd, mode)  # whatever the umask: a marker others cannot read would block its id
        return fd


@contextlib.contextmanager
def isolated_ros_env(lock_dir: str | None = None) -> Iterator[DomainClaim]:
    """Claim a domain and export its environment to this process (and its children)."""
    claim = claim_domain(lock_dir)
    saved = {key: os.environ.get(key) for key in claim.env()}
    os.environ.update(claim.env())
    try:
        yield claim
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        claim.release()
