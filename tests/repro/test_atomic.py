import json
import os

import pytest

from locsafe_core.repro import atomic


def test_write_json_roundtrip(tmp_path):
    import numpy as np

    dest = atomic.write_json(tmp_path / "a" / "x.json", {"v": np.float32(1.5), "arr": np.arange(3)})
    assert json.loads(dest.read_text()) == {"v": 1.5, "arr": [0, 1, 2]}


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    dest = tmp_path / "x.txt"
    atomic.write_text(dest, "old")
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(dest) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    assert dest.read_text() == "old"
    assert os.listdir(tmp_path) == ["x.txt"]


def test_atomic_directory_replaces_whole(tmp_path):
    dest = tmp_path / "art"
    with atomic.atomic_directory(dest) as tmp:
        (tmp / "a").write_text("1")
    with pytest.raises(ValueError):
        with atomic.atomic_directory(dest) as tmp:
            (tmp / "b").write_text("2")
            raise ValueError("crash")
    assert sorted(os.listdir(dest)) == ["a"]
    with atomic.atomic_directory(dest) as tmp:
        (tmp / "c").write_text("3")
    assert sorted(os.listdir(dest)) == ["c"]
    assert sorted(os.listdir(tmp_path)) == ["art"]
