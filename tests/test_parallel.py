from __future__ import annotations

import pytest

from latentim.errors import LatentIMError
from latentim.parallel import parallel_imap, parallel_map


def _square(x: int) -> int:
    return x * x


def test_parallel_map_keeps_order_with_two_workers() -> None:
    assert parallel_map(_square, range(10), n_jobs=2) == [x * x for x in range(10)]


def test_unordered_gives_every_result() -> None:
    assert sorted(parallel_imap(_square, range(6), n_jobs=2, ordered=False)) == [0, 1, 4, 9, 16, 25]


def test_dask_without_scheduler_is_refused() -> None:
    with pytest.raises(LatentIMError, match="--scheduler"):
        list(parallel_imap(_square, [1], backend="dask"))
