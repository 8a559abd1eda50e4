"""Mixup for the payload classifier (``TrainConfig.mixup``)."""

import numpy as np
import pytest
import torch

from perception.payload.models import ClassifierConfig
from perception.tasks import PayloadTask
from perception.train import TrainConfig


def _task(classes: int) -> PayloadTask:
    return PayloadTask(None, ClassifierConfig(num_classes=classes, input_size=32))  # type: ignore[arg-type]


def test_mixup_blends_images_and_labels_by_the_same_lambda():
    n = 16
    x = torch.zeros(n, 3, 32, 32)
    for i in range(n):  # sample i lights one pixel of its own, so a blend shows its partner and weight
        x[i, 0, 0, i] = 1.0
    y = torch.tensor([0, 1, 2, 0] * 4)
    mixed = _task(3).mix({"x": x, "y": y}, np.random.default_rng(3), 0.4)
    onehot = torch.nn.functional.one_hot(y, 3).float()
    lit = mixed["x"][:, 0, 0, :n]
    lams = []
    for i in range(n):
        others = [j for j in range(n) if j != i and lit[i, j] > 0]
        assert len(others) <= 1 and torch.count_nonzero(mixed["x"][i]) == len(others) + 1
        j = others[0] if others else i
        lam = float(lit[i, i]) if others else 1.0
        lams.append(lam if others else None)
        assert torch.allclose(mixed["y"][i], lam * onehot[i] + (1.0 - lam) * onehot[j], atol=1e-6)
    seen = [v for v in lams if v is not None]
    assert seen and max(seen) - min(seen) < 1e-6 and 0.0 < seen[0] < 1.0  # one lambda for the whole batch
    assert torch.allclose(mixed["y"].sum(1), torch.ones(n))


def test_mixup_is_deterministic_and_off_by_default():
    b = {"x": torch.rand(8, 3, 32, 32), "y": torch.tensor([0, 1] * 4)}
    a1 = _task(2).mix(b, np.random.default_rng(5), 0.2)
    a2 = _task(2).mix(b, np.random.default_rng(5), 0.2)
    assert torch.equal(a1["x"], a2["x"]) and torch.equal(a1["y"], a2["y"])
    assert TrainConfig().mixup == 0.0
    with pytest.raises(ValueError, match="mixup"):
        TrainConfig(mixup=-1.0)
