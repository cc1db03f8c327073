"""The running average of a network's weights (Polyak averaging)."""

from __future__ import annotations

import pytest
import torch

from locsafe_core.rl.weight_average import WeightAverage


def _weights(value: float) -> dict[str, torch.Tensor]:
    return {"w": torch.full((2, 3), value), "steps": torch.tensor(int(value))}


def test_plain_mean_during_warm_up_then_exponential():
    avg = WeightAverage(rate=0.25)
    values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    for v in values:
        avg.update(_weights(v))
    # weights 1, 1/2, 1/3, 1/4 (= rate): the mean of the first four; then rate 0.25
    expected = sum(values[:4]) / 4
    for v in values[4:]:
        expected = 0.75 * expected + 0.25 * v
    assert torch.allclose(avg.state_dict()["w"], torch.full((2, 3), expected))
    assert avg.state_dict()["steps"].item() == 6  # integer entries are copied, not averaged
    assert avg.updates == 6


def test_rate_one_is_the_last_weights_and_the_input_is_left_alone():
    avg = WeightAverage(rate=1.0)
    first = _weights(1.0)
    avg.update(first)
    avg.update(_weights(7.0))
    assert torch.equal(avg.state_dict()["w"], torch.full((2, 3), 7.0))
    assert torch.equal(first["w"], torch.full((2, 3), 1.0))
    copy = avg.state_dict()
    copy["w"].zero_()  # a copy: the average itself is untouched
    assert torch.equal(avg.state_dict()["w"], torch.full((2, 3), 7.0))


def test_state_round_trip_resumes_exactly():
    a = WeightAverage(rate=0.1)
    for v in range(5):
        a.update(_weights(float(v)))
    b = WeightAverage.from_state(a.state())
    for avg in (a, b):
        avg.update(_weights(9.0))
    assert torch.equal(a.state_dict()["w"], b.state_dict()["w"]) and a.updates == b.updates == 6


def test_bad_input_is_refused_by_name():
    for rate in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="rate must lie in"):
            WeightAverage(rate)
    with pytest.raises(RuntimeError, match="no weights averaged yet"):
        WeightAverage(0.5).state_dict()
    avg = WeightAverage(0.5)
    avg.update(_weights(1.0))
    with pytest.raises(ValueError, match="weights hold"):
        avg.update({"other": torch.zeros(1)})
