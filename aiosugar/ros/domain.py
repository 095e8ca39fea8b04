"""Isolated ROS environments for tests, benchmarks and child processes on one machine."""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
from typing import IO

from . import FAST_DISCOVERY_PROFILE

#: Domain ids that are safe on Linux: higher ids overlap the ephemeral port range.
DOMAIN_IDS = range(0, 102)


class DomainClaim:
    """A ROS domain id held exclusively (an ``flock``) by this process until released.

    Parallel test or benchmark runs on the same machine each claim a different id, so they see
    neither each other's data nor each other's graph.
    """

    def __init__(self, domain_id: int, lock: IO[str]) -> None:
        self.domain_id = domain_id
        self._lock = lock

    def env(self) -> dict[str, str]:
        """Environment for ROS processes of this claim: the domain, loopback only, fast discovery."""
        return {
            "ROS_DOMAIN_ID": str(self.domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(FAST_DISCOVERY_PROFILE),
        }

    def release(self) -> None:
        self._lock.close()


def claim_domain(lock_dir: str = "/tmp") -> DomainClaim:
    """Claim a free domain id (random order), or raise ``RuntimeError`` if all are taken."""
    ids = list(DOMAIN_IDS)
    random.shuffle(ids)
    for domain_id in ids:
        lock = open(os.path.join(lock_dir, f"aiosugar-domain-{domain_id}.lock"), "w")  # noqa: SIM115
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return DomainClaim(domain_id, lock)
    raise RuntimeError(f"every ROS domain id in {DOMAIN_IDS} is claimed by another run")


@contextlib.contextmanager
def isolated_ros_env(lock_dir: str = "/tmp"):  # type: ignore[no-untyped-def]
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
