"""ByteCache: least recently used entries go first, the budget always holds, oversized values are not kept."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from service.caches import ByteCache, array_bytes


def test_the_oldest_entries_go_first_and_reads_refresh() -> None:
    cache: ByteCache[str, bytes] = ByteCache(10, len)
    cache.put("a", b"1234")
    cache.put("b", b"1234")
    assert cache.get("a") == b"1234"  # a is now the newest
    cache.put("c", b"1234")
    assert cache.get("b") is None and cache.get("a") == b"1234" and cache.get("c") == b"1234"
    assert cache.stats() == {"entries": 2, "bytes": 8, "max_bytes": 10}
    cache.put("big", b"x" * 11)
    assert cache.get("big") is None and cache.stats()["entries"] == 2


@settings(max_examples=50, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 40)), max_size=40), st.integers(0, 64))
def test_the_budget_always_holds(puts: list[tuple[int, int]], budget: int) -> None:
    cache: ByteCache[int, bytes] = ByteCache(budget, len)
    for key, size in puts:
        cache.put(key, b"x" * size)
        stats = cache.stats()
        assert stats["bytes"] <= budget
        held = [k for k in range(7) if cache.get(k) is not None]
        assert stats["entries"] == len(held)
        if size <= budget:
            assert cache.get(key) == b"x" * size  # the newest value always fits


def test_array_bytes_counts_each_array_once() -> None:
    base = np.zeros(1000)
    view = base[10:20]

    class Holder:
        def __init__(self) -> None:
            self.arrays = {"a": base, "b": view, "c": [base]}

    assert 8000 <= array_bytes(Holder()) < 8000 + 2000
