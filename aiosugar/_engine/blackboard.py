"""The per-owner blackboard: the latest message of every watched topic, with its reception."""

from __future__ import annotations

import itertools
from typing import Any, NamedTuple


class Entry(NamedTuple):
    """One reception: the message, when it arrived (monotonic seconds) and a unique id.

    Immutable. A named tuple so that ``put``, on every message's path, builds it with
    ``tuple.__new__``: no Python-level constructor (a frozen dataclass's costs ~3x more).
    """

    msg: Any
    stamp: float
    reception: int


_new_entry = tuple.__new__


class Blackboard:
    """Topic key → latest ``Entry``. Owned by one loop: a single writer, so no locks.

    Expiration is lazy: an entry older than the longest ``data_timeout`` any reader registered for
    its key is dropped when next looked up (readers also apply their own, shorter, TTLs).
    """

    def __init__(self) -> None:
        self._entries: dict[str, Entry] = {}
        self._ttl: dict[str, float] = {}
        self._receptions = itertools.count(1)

    def watch(self, key: str, ttl: float) -> None:
        """Register a reader of ``key`` whose data expires after ``ttl`` seconds."""
        self._ttl[key] = max(ttl, self._ttl.get(key, 0.0))

    def put(self, key: str, msg: Any, now: float) -> Entry:
        entry = self._entries[key] = _new_entry(Entry, (msg, now, next(self._receptions)))
        return entry

    def get(self, key: str, now: float) -> Entry | None:
        entry = self._entries.get(key)
        if entry is not None and now - entry.stamp > self._ttl.get(key, float("inf")):
            del self._entries[key]
            return None
        return entry

    def peek(self, key: str) -> Entry | None:
        """The latest entry of ``key`` as it stands, expired or not: nothing is dropped (what
        introspection reads)."""
        return self._entries.get(key)

    def __len__(self) -> int:
        return len(self._entries)
