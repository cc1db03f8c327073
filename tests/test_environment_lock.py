"""environment.lock pins everything, pulls no CUDA, and covers pyproject's deps."""

from __future__ import annotations

import re
import tomllib

from locsafe_core.paths import REPO_ROOT

LOCK = REPO_ROOT / "environment.lock"


def _pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([^\s;]+)", line)
        assert m, f"not pinned with ==: {line!r}"
        pins[m.group(1).lower().replace("_", "-")] = m.group(2)
    return pins


def test_every_line_pinned_and_no_cuda():
    pins = _pins()
    assert pins["torch"] == "2.13.0+cpu"
    cuda = [n for n in pins if n.startswith(("nvidia-", "cuda-", "triton"))]
    assert not cuda, f"CUDA packages in the lock: {cuda}"


def test_direct_requirements_are_locked():
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    pins = _pins()
    for req in project["dependencies"]:
        name = re.split(r"[=<>!~\[ ]", req, maxsplit=1)[0].lower().replace("_", "-")
        assert name in pins, f"{name} is a direct requirement but not in environment.lock"
