"""Per-feature state standardisation by the offline dataset's statistics, fixed for good.

Chen et al.'s DT, online-dt and CORL's CQL all standardise each state feature by its mean
and std over the offline dataset. The statistics are buffers: saved and loaded with the
weights, never trained, and the identity until ``set_statistics`` is called.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def feature_statistics(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of every column of ``features`` [T, D], [D] each, float32. A constant
    feature (a radius, v_pref) gets std 1: standardising it only centres it."""
    mean, std = features.mean(0, dtype=np.float64), features.std(0, dtype=np.float64)
    return mean.astype(np.float32), np.where(std > 1e-6, std, 1.0).astype(np.float32)


class Standardize(nn.Module):
    """x [..., D] -> (x - mean) / std, per feature."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set_statistics(self, mean, std) -> None:
        """Standardise by ``mean`` and ``std`` ([D] each, e.g. from ``feature_statistics``)."""
        mean = torch.as_tensor(mean, dtype=self.mean.dtype, device=self.mean.device)
        std = torch.as_tensor(std, dtype=self.std.dtype, device=self.std.device)
        if mean.shape != self.mean.shape or std.shape != self.std.shape:
            raise ValueError(
                f"state statistics of shapes {tuple(mean.shape)} and {tuple(std.shape)}: "
                f"expected ({len(self.mean)},) each"
            )
        if not (bool(torch.isfinite(mean).all()) and bool((std > 0).all()) and bool(torch.isfinite(std).all())):
            raise ValueError("state statistics must be finite, with every std > 0")
        self.mean.copy_(mean)
        self.std.copy_(std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [..., D] -> [..., D]
        return (x - self.mean) / self.std
