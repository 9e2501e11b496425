"""Compiled: the planner's acceptance checks of a batch of rollouts, as one pass.

:func:`paddlecatch.planning.intercept.passes` asks this after every batch of
rollouts; :func:`paddlecatch.planning.intercept.accept` is the reference
(``tests/test_planner.py`` checks they agree, NaN and infinities included).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True)
def count_failures(records, scale, sign, threshold, check_of, joint_speed, whip_limit, whip,
                   limits_ok, limits, active, counts, ok):
    """ok (B,): whether each rollout passes every ``active`` check; counts (K,) += the
    rollouts that fail each check (a rollout counts for every check it fails).

    ``records``: a tuple of M arrays (B,) - record m of row b, times ``scale[m]``
    and ``sign[m]`` (+1: must be at most the bound, -1: at least it), must be at
    most ``threshold[m]`` (the bound times the sign), else check ``check_of[m]``
    fails; a NaN record fails too (as every comparison with NaN is False).
    ``joint_speed`` (B, 7) [rad/s] must be within ``whip_limit`` (7,) for check
    ``whip``; check ``limits`` (if >= 0) fails where ``limits_ok`` (B,) is False.
    Returns ``ok``."""
    B = joint_speed.shape[0]
    K = active.shape[0]
    bad = [False] * K
    for b in range(B):
        for k in range(K):
            bad[k] = False
        for j in range(7):
            if not joint_speed[b, j] <= whip_limit[j]:
                bad[whip] = True
        if limits >= 0 and not limits_ok[b]:
            bad[limits] = True
        for m, rec in enumerate(records):  # a tuple of arrays of one type
            if not sign[m] * (rec[b] * scale[m]) <= threshold[m]:
                bad[check_of[m]] = True
        row_ok = True
        for k in range(K):
            if active[k] and bad[k]:
                counts[k] += 1
                row_ok = False
        ok[b] = row_ok
    return ok
