"""Dropout masks of the fast implementation of the DT and the RTGP (``implementation: fast``).

On the CPU, torch's dropout draws every element with ``bernoulli_``: one Mersenne-Twister
number per element, on one thread, about a quarter of a DT or RTGP update at batch 256
(``python -m otofrl_lib.bench train``). Here an element costs half a draw of numpy's SFC64
(one 32-bit half of a 64-bit word), and the generator's seed is one draw from torch's global
generator. So ``torch.manual_seed``, ``train.common.seeded`` and the generator states that
checkpoints store govern these masks exactly as they govern ``nn.Dropout``'s: the same seed
gives the same masks, and a resumed run draws what an uninterrupted one would have.

An element is kept when its 32-bit integer is below round((1 - p) * 2^32), so P(keep) is
1 - p to within 2^-33. On CUDA the mask comes from ``torch.rand`` on the device.

Masks are 0/1, not scaled by 1 / (1 - p): each caller folds that factor into the weights of
the layer whose output is masked (W / (1 - p), b / (1 - p)), the same function with one
multiplication per element less.
"""

from __future__ import annotations

import math

import numpy as np
import torch

_SEED_BOUND = 2**63 - 1  # seeds are drawn in [0, 2^63 - 1): numpy takes any non-negative integer


def keep_mask(shape: tuple[int, ...], p: float, device: torch.device) -> torch.Tensor:
    """A uint8 tensor of ``shape`` on ``device``: 1 with probability 1 - p, else 0, independently."""
    if not 0.0 <= p < 1.0:
        raise ValueError(f"dropout probability {p!r}: expected 0 <= p < 1")
    if p == 0.0:
        return torch.ones(shape, dtype=torch.uint8, device=device)
    if device.type != "cpu":
        return (torch.rand(shape, device=device) >= p).to(torch.uint8)
    n = math.prod(shape)
    seed = int(torch.randint(_SEED_BOUND, (), dtype=torch.int64))
    words = np.random.SFC64(seed).random_raw((n + 1) // 2)  # [ceil(n / 2)] uint64
    uniform = words.view(np.uint32)[:n]  # [n] independent uniform 32-bit integers
    threshold = np.uint32(min(round((1.0 - p) * 2**32), 2**32 - 1))
    return torch.from_numpy((uniform < threshold).view(np.uint8)).view(shape)


def drop_unscaled(x: torch.Tensor, p: float) -> torch.Tensor:
    """``x`` with each element zeroed with probability ``p`` and NOT rescaled: the 1 / (1 - p) is in the
    weights that produced ``x`` (``scaled``). ``p`` = 0 returns ``x`` itself."""
    return x * keep_mask(x.shape, p, x.device) if p else x


def scaled(layer: torch.nn.Module, weight_factor: float, bias_factor: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The weight and bias of ``layer`` (a Linear or a LayerNorm) times the factors; the tensors themselves
    at factors 1 (evaluation)."""
    if weight_factor == bias_factor == 1.0:
        return layer.weight, layer.bias
    return layer.weight * weight_factor, layer.bias * bias_factor
