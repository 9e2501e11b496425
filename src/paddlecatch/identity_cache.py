"""A cache of what is derived from an object, looked up by the object's identity.

Configs and systems are frozen dataclasses: what is derived from one (the
ball step's kernel arguments, the planner's screen system, a system in another
start pose) never changes, but hashing the dataclass on every call would cost
more than the work saved on a per-tick path. The cache keeps the object itself
beside the result, so an id reused by a new object never returns a stale entry.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

R = TypeVar("R")

MAX_ENTRIES = 64


def by_identity(fn: Callable[..., R]) -> Callable[..., R]:
    """``fn(obj, *key)`` computed once per (object, hashable ``key``)."""
    entries: dict[tuple, tuple] = {}

    @functools.wraps(fn)
    def cached(obj, *key):
        entry = entries.get((id(obj), *key))
        if entry is not None and entry[0] is obj:
            return entry[1]
        if len(entries) >= MAX_ENTRIES:
            entries.clear()
        value = fn(obj, *key)
        entries[(id(obj), *key)] = (obj, value)
        return value

    return cached


__all__ = ["by_identity"]
