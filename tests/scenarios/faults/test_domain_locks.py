"""Domain locks are safe local files: private per-user directory, no link followed, nothing
truncated, another user's lock skipped (not raised). Run as root, "another user" is a uid the
files are chown-ed to, and a forked child that drops to that uid."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from aiosugar import testing as domain
from aiosugar.testing import DomainLockError, claim_domain, private_dir

OTHER_UID = 54321
THIRD_UID = 54322
needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="simulating another user needs root")


@pytest.fixture
def base() -> Iterator[Path]:
    """A directory every uid may enter (tmp_path is root's only), with a shared sticky one."""
    path = Path(tempfile.mkdtemp(prefix="aiosugar-locktest-"))
    path.chmod(0o755)
    (path / "shared").mkdir()
    (path / "shared").chmod(0o1777)
    try:
        yield path
    finally:
        shutil.rmtree(path)


@pytest.fixture
def few_ids(monkeypatch: pytest.MonkeyPatch) -> range:
    ids = range(3, 5)
    monkeypatch.setattr(domain, "DOMAIN_IDS", ids)
    return ids


def _as_user(uid: int, work: Callable[[], object]) -> object:
    """``work()`` run in a forked child under ``uid``: its JSON result, or its error as a string."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop to uid, run, report, never return into pytest
        try:
            os.close(read)
            os.setgid(uid)
            os.setuid(uid)
            try:
                result: object = {"ok": work()}
            except Exception as exc:
                result = {"error": f"{type(exc).__name__}: {exc}"}
            os.write(write, json.dumps(result).encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        raw = pipe.read()
    os.waitpid(pid, 0)
    return json.loads(raw)


def test_a_claim_lives_in_a_private_directory(base: Path) -> None:
    own = base / "own"
    claim = claim_domain(lock_dir=str(own), shared_dir=str(base / "shared"))
    try:
        info = os.lstat(own)
        assert stat.S_ISDIR(info.st_mode) and stat.S_IMODE(info.st_mode) == 0o700
        lock = own / f"domain-{claim.domain_id}.lock"
        assert stat.S_IMODE(lock.stat().st_mode) == 0o600
        marker = base / "shared" / f"aiosugar-domain-{claim.domain_id}.lock"
        assert stat.S_IMODE(marker.stat().st_mode) == 0o644  # others can probe it
        # both are held: a second claimer of the same user cannot take the id
        for path in (lock, marker):
            fd = os.open(path, os.O_RDONLY)
            try:
                with pytest.raises(BlockingIOError):
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            finally:
                os.close(fd)
    finally:
        claim.release()
        claim.release()  # idempotent


def test_the_default_directory_is_private_and_per_user(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    path = domain.lock_directory()
    assert path == f"/tmp/aiosugar-{os.geteuid()}"
    info = os.lstat(path)
    assert stat.S_ISDIR(info.st_mode) and info.st_uid == os.geteuid() and stat.S_IMODE(info.st_mode) == 0o700


def test_a_private_runtime_dir_is_preferred(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    runtime = tmp_path / "run"
    runtime.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(runtime))
    assert domain.lock_directory() == str(runtime / "aiosugar")
    runtime.chmod(0o755)  # not private: not used
    assert domain.lock_directory() == f"/tmp/aiosugar-{os.geteuid()}"


@pytest.mark.parametrize("where", ["own", "shared"])
def test_a_planted_symlink_is_not_followed(base: Path, few_ids: range, where: str, record) -> None:
    own, shared = base / "own", base / "shared"
    private_dir(str(own))
    target = base / "precious"
    target.write_text("fourteen bytes")
    for domain_id in few_ids:
        link = (own / f"domain-{domain_id}.lock" if where == "own"
                else shared / f"aiosugar-domain-{domain_id}.lock")
        link.symlink_to(target)
    with pytest.raises(RuntimeError, match="every ROS domain id"):
        claim_domain(lock_dir=str(own), shared_dir=str(shared))  # links are taken ids, skipped
    assert target.read_text() == "fourteen bytes"
    assert all(path.is_symlink() for path in (own if where == "own" else shared).iterdir())
    record("yes: not followed, target kept", None)


def test_a_planted_fifo_is_not_waited_on(base: Path, few_ids: range) -> None:
    shared = base / "shared"
    for domain_id in few_ids:
        os.mkfifo(shared / f"aiosugar-domain-{domain_id}.lock")
    with pytest.raises(RuntimeError, match="every ROS domain id"):
        claim_domain(lock_dir=str(base / "own"), shared_dir=str(shared))


def test_an_existing_lock_is_never_truncated(base: Path, few_ids: range) -> None:
    own, shared = base / "own", base / "shared"
    private_dir(str(own))
    for domain_id in few_ids:
        (own / f"domain-{domain_id}.lock").write_text("kept")
        (shared / f"aiosugar-domain-{domain_id}.lock").write_text("kept too")
    claim = claim_domain(lock_dir=str(own), shared_dir=str(shared))
    try:
        assert (own / f"domain-{claim.domain_id}.lock").read_text() == "kept"
        assert (shared / f"aiosugar-domain-{claim.domain_id}.lock").read_text() == "kept too"
    finally:
        claim.release()


@needs_root
@pytest.mark.parametrize("problem", ["symlink", "other owner", "open mode", "a file"])
def test_an_unsafe_lock_directory_is_refused(base: Path, problem: str) -> None:
    path = base / "own"
    if problem == "symlink":
        (base / "elsewhere").mkdir(mode=0o700)
        path.symlink_to(base / "elsewhere")
    elif problem == "a file":
        path.write_text("")
    else:
        path.mkdir(mode=0o700)
        if problem == "other owner":
            os.chown(path, OTHER_UID, OTHER_UID)
        else:
            path.chmod(0o777)
    with pytest.raises(DomainLockError, match=str(path)):
        claim_domain(lock_dir=str(path), shared_dir=str(base / "shared"))
    if problem in ("other owner", "open mode"):
        assert not any(path.iterdir())  # nothing created in it


@needs_root
def test_a_file_of_another_user_in_the_own_directory_is_skipped(base: Path, few_ids: range) -> None:
    own = base / "own"
    private_dir(str(own))
    for domain_id in few_ids:
        lock = own / f"domain-{domain_id}.lock"
        lock.write_text("")
        os.chown(lock, OTHER_UID, OTHER_UID)
    with pytest.raises(RuntimeError, match="every ROS domain id"):
        claim_domain(lock_dir=str(own), shared_dir=str(base / "shared"))


@needs_root
def test_another_users_lock_is_skipped_not_raised(base: Path, few_ids: range, record) -> None:
    """Another user's marker this user may not read is a taken id; a readable one they hold is
    taken too; the ids left are claimed as usual, and two users never share an id."""
    shared = base / "shared"
    first, second = few_ids
    unreadable = shared / f"aiosugar-domain-{first}.lock"
    unreadable.write_text("")
    unreadable.chmod(0o600)
    os.chown(unreadable, OTHER_UID, OTHER_UID)
    mine = base / "third"
    mine.mkdir(mode=0o700)
    os.chown(mine, THIRD_UID, THIRD_UID)

    def claim() -> int:
        return claim_domain(lock_dir=str(mine), shared_dir=str(shared)).domain_id

    assert _as_user(THIRD_UID, claim) == {"ok": second}
    # the other user holds the second id: nothing left for the third user, and it says so
    held = os.open(shared / f"aiosugar-domain-{second}.lock", os.O_RDONLY)
    try:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        result = _as_user(THIRD_UID, claim)
        assert isinstance(result, dict) and "every ROS domain id" in result["error"]
    finally:
        os.close(held)
    record("yes: skipped, never shared", None)
