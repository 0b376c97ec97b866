"""Building blocks every network of the project shares."""

from __future__ import annotations

from torch import nn


def mlp(sizes: list[int], last_relu: bool = False) -> nn.Sequential:
    """Linear layers of the given sizes ``[in, hidden..., out]`` with ReLU between them (and after the last if
    asked); ``mlp([s, *[h] * k, o])`` is k hidden layers of width h."""
    layers = []
    for i, (a, b) in enumerate(zip(sizes, sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)
