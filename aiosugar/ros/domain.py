"""Re-exports :mod:`aiosugar.testing` (the domain claim for tests) under its documented older path.

New code imports from :mod:`aiosugar.testing`; these names keep importing from here.
"""

from ..testing import (
    DOMAIN_IDS,
    SHARED_LOCK_DIR,
    DomainClaim,
    DomainLockError,
    claim_domain,
    isolated_ros_env,
    lock_directory,
    private_dir,
)

__all__ = [
    "DOMAIN_IDS",
    "SHARED_LOCK_DIR",
    "DomainClaim",
    "DomainLockError",
    "claim_domain",
    "isolated_ros_env",
    "lock_directory",
    "private_dir",
]
