"""The identity cache returns what was derived from this very object, never a stale entry."""

from dataclasses import dataclass

from paddlecatch.identity_cache import MAX_ENTRIES, by_identity


@dataclass(frozen=True)
class Config:
    x: float


def test_same_object_computes_once_and_equal_objects_do_not_share():
    calls = []

    @by_identity
    def derived(cfg, scale=1.0):
        calls.append(cfg)
        return cfg.x * scale

    a, b = Config(1.0), Config(1.0)
    assert derived(a) == 1.0 and derived(a) == 1.0
    assert derived(a, 3.0) == 3.0
    assert len(calls) == 2  # once per (object, key)
    assert derived(b) == 1.0 and calls[-1] is b  # an equal object is another object


def test_a_reused_id_never_returns_a_stale_value():
    @by_identity
    def derived(cfg):
        return cfg.x

    seen = set()
    for k in range(3 * MAX_ENTRIES):  # new objects; CPython reuses the ids of freed ones
        cfg = Config(float(k))
        seen.add(id(cfg))
        assert derived(cfg) == float(k)
    assert len(seen) < 3 * MAX_ENTRIES  # ids were reused, so the check above mattered
