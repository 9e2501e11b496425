"""A family of random throws with its ranges: a ``THROW_DISTRIBUTIONS`` entry, narrowed or
moved by an evaluation's ``[throws]`` table.

Each family (``ball/scenarios.py``) is a frozen dataclass whose ``*_range`` fields are
(low, high) pairs; :func:`throw_family` replaces some of them, checked here. The
rules, by family:

* ``human`` and ``toss``: any finite pair with low <= high (``human``'s
  ``speed_range`` above 0: the flight time divides by it; ``toss`` rejects
  ranges that admit no throw when it draws one).
* ``gentle``: within the default range (its sampler draws until a lob fits the
  workspace, so a range outside the defaults could draw for ever).
"""

from __future__ import annotations

import dataclasses
import math

from paddlecatch.ball.scenarios import THROW_DISTRIBUTIONS, Scenario
from paddlecatch.exceptions import ConfigError

Ranges = tuple[tuple[str, tuple[float, float]], ...]  # ((field, (low, high)), ...)
NARROW_ONLY = ("gentle",)  # families whose ranges may only narrow their defaults


def range_fields(family: str) -> dict[str, tuple[float, float]]:
    """The ``*_range`` fields of ``family`` and their defaults."""
    default = THROW_DISTRIBUTIONS[family]()
    return {f.name: tuple(getattr(default, f.name)) for f in dataclasses.fields(default)
            if f.name.endswith("_range")}


def _pair(name: str, value) -> tuple[float, float]:
    valid = "a [low, high] pair of finite numbers with low <= high"
    if (not isinstance(value, (list, tuple)) or len(value) != 2 or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
            for x in value) or value[0] > value[1]):
        raise ConfigError(name, f"got {value!r}", valid)
    return float(value[0]), float(value[1])


def check_ranges(family: str, ranges: dict) -> Ranges:
    """``ranges`` ({field: [low, high]}) checked for ``family``, as sorted pairs.

    Raises:
        ConfigError: an unknown family or field, or a pair outside its valid range
            (named ``throws.<field>``).
    """
    if family not in THROW_DISTRIBUTIONS:
        raise ConfigError("throws", f"unknown distribution {family!r}",
                          ", ".join(THROW_DISTRIBUTIONS))
    fields = range_fields(family)
    out = []
    for key, value in ranges.items():
        name = f"throws.{key}"
        if key not in fields:
            raise ConfigError(name, f"not a range of the {family} throws", ", ".join(fields))
        low, high = _pair(name, value)
        d_low, d_high = fields[key]
        if family in NARROW_ONLY and not d_low <= low <= high <= d_high:
            raise ConfigError(name, f"got {[low, high]}",
                              f"within the default [{d_low:g}, {d_high:g}] ({family} throws "
                              "may only narrow their ranges)")
        if family == "human" and key == "speed_range" and low <= 0.0:
            raise ConfigError(name, f"got {[low, high]}", "speeds above 0 m/s")
        out.append((key, (low, high)))
    sampler = dataclasses.replace(THROW_DISTRIBUTIONS[family](), **dict(out))
    try:
        sampler.sample(0)  # the ranges admit a throw (toss raises when they do not)
    except ConfigError as exc:
        raise ConfigError("throws", exc.message, exc.valid) from None
    return tuple(sorted(out))


def draw_throw(family: str, seed: int, ranges: Ranges = ()) -> Scenario:
    """The ``random`` throw of ``seed`` from ``family`` with ``ranges`` replaced (checked
    by :func:`check_ranges`); with no ranges, the same throw as ``get_scenario``."""
    sampler = dataclasses.replace(THROW_DISTRIBUTIONS[family](), **dict(ranges))
    return sampler.sample(seed)
