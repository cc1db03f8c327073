from dataclasses import dataclass

import numpy as np
import pytest

from locsafe_core.repro.memo import cached, memo_path


@dataclass(frozen=True)
class Cfg:
    n: int


def test_computes_once_per_config_and_recovers_from_corruption():
    calls = []

    def compute(n):
        calls.append(n)
        return {"x": np.arange(n)}

    a = cached("t", Cfg(3), lambda: compute(3))
    b = cached("t", Cfg(3), lambda: compute(3))
    assert calls == [3] and np.array_equal(a["x"], b["x"])
    cached("t", Cfg(4), lambda: compute(4))
    assert calls == [3, 4]
    memo_path("t", Cfg(3)).write_bytes(b"\x80garbage")
    with pytest.warns(UserWarning, match="unreadable cache entry"):
        c = cached("t", Cfg(3), lambda: compute(3))
    assert calls == [3, 4, 3] and np.array_equal(c["x"], a["x"])
