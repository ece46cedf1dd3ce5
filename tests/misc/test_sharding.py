"""The shard convention: 0-based, disjoint, and the union is the whole job."""

import pytest

from s2hgrasp.sharding import Shard


def test_union_of_shards_is_the_job():
    items = list(range(23))
    parts = [Shard.parse(f"{k}/5").take(items) for k in range(5)]
    assert sorted(x for p in parts for x in p) == items
    assert sum(len(p) for p in parts) == len(items)
    assert parts[0] == [0, 5, 10, 15, 20] and parts[4] == [4, 9, 14, 19]  # K, K + N, ...
    assert Shard.parse("2/8") == Shard(2, 8) and str(Shard(2, 8)) == "2/8"


@pytest.mark.parametrize("text", ["5/5", "-1/3", "a/b", "3", "1/0"])
def test_bad_shard(text):
    with pytest.raises(ValueError, match="shard"):
        Shard.parse(text)


def test_default_is_whole_job():
    assert Shard.parse(None).take([1, 2]) == [1, 2]
