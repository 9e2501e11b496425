"""Same seed, same episode."""

import numpy as np

from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.episode import Episode, run_episode


def test_same_seed_gives_identical_episodes(system):
    a = run_episode(system, get_scenario("random", 11))
    b = run_episode(system, get_scenario("random", 11))
    for name in Episode.ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    c = run_episode(system, get_scenario("random", 12), max_duration=0.3)
    assert not np.array_equal(a.ball_pos[:300], c.ball_pos[:300])
