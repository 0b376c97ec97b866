"""The squashed Gaussian policy distribution of ODT's head and CQL's actor.

a = v_max * tanh(u), u ~ N(mean, exp(log_std)^2): every draw respects the speed bound. The tanh
log-Jacobian in its stable form 2 (log 2 - u - softplus(-2u)) and the one-sample entropy estimate are
online-dt's (``TanhTransform``, ``SquashedNormal.entropy``, decision_transformer/models/
decision_transformer.py), as is the 1e-6 margin inside the bound that keeps atanh finite on boundary
actions (main.py ``_get_env_spec``).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

BOUND_MARGIN = 1e-6  # online-dt's action range is [low + 1e-6, high - 1e-6]; relative to v_max here


class SquashedGaussian:
    """a = v_max * tanh(u), u ~ N(mean, exp(log_std)^2) independently per action component.

    The event is the last axis (the action components); everything before it is batch.
    """

    def __init__(
        self,
        mean: torch.Tensor,  # [..., A] mean of the pre-tanh Gaussian
        log_std: torch.Tensor,  # [..., A] log standard deviation of the pre-tanh Gaussian
        v_max: float,  # action bound: each component lies in (-v_max, v_max)
    ) -> None:
        if mean.shape != log_std.shape or mean.dim() == 0:
            raise ValueError(
                f"mean {tuple(mean.shape)} and log_std {tuple(log_std.shape)}: expected equal [..., A] shapes"
            )
        if not v_max > 0.0:
            raise ValueError(f"v_max = {v_max!r}: expected > 0")
        # At least fp32 whatever produced them (a bf16 autocast): densities and tanh need it.
        precision = torch.promote_types(mean.dtype, torch.float32)
        self.mean = mean.to(precision)
        self.log_std = log_std.to(precision)
        self.v_max = float(v_max)

    def _log_prob_pre_tanh(self, u: torch.Tensor) -> torch.Tensor:  # [..., A] -> [...]
        """log density of a = v_max tanh(u), evaluated at the pre-tanh u (no atanh needed)."""
        z = (u - self.mean) * torch.exp(-self.log_std)  # [..., A] standardised
        gaussian = -0.5 * z**2 - self.log_std - 0.5 * math.log(2 * math.pi)  # [..., A]
        # log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)): exact, and it neither rounds
        # 1 - tanh^2 to 0 for large |u| nor loses precision near 0 as the direct form does.
        log_dtanh = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))  # [..., A]
        # Change of variables a = v_max tanh(u): subtract log|da/du| = log v_max + log_dtanh.
        return (gaussian - log_dtanh).sum(-1) - self.mean.shape[-1] * math.log(self.v_max)

    def log_prob(self, action: torch.Tensor) -> torch.Tensor:  # [..., A] -> [...]
        """log pi(action), summed over the components; actions on or past the bound are clamped
        1e-6 (relative) inside it, where atanh is finite, as online-dt clamps its dataset."""
        limit = 1.0 - BOUND_MARGIN
        y = (action / self.v_max).clamp(-limit, limit)  # [..., A] in (-1, 1)
        return self._log_prob_pre_tanh(torch.atanh(y))

    def _sample_pre_tanh(self, shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
        noise = torch.randn(
            shape + self.mean.shape, generator=generator, dtype=self.mean.dtype, device=self.mean.device
        )  # [*shape, ..., A]
        return self.mean + torch.exp(self.log_std) * noise  # reparameterised: differentiable

    def rsample(self, generator: torch.Generator | None = None) -> torch.Tensor:  # [..., A]
        """One reparameterised draw, inside (-v_max, v_max) (up to float rounding at the bound)."""
        return torch.tanh(self._sample_pre_tanh((), generator)) * self.v_max

    def rsample_with_log_prob(self, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One reparameterised draw [..., A] and its log-density [...], scored at the pre-tanh
        draw so a saturated tanh cannot bias it (SAC's actor and CQL's sampled actions)."""
        u = self._sample_pre_tanh((), generator)  # [..., A]
        return torch.tanh(u) * self.v_max, self._log_prob_pre_tanh(u)

    def entropy(self, n_samples: int = 1, generator: torch.Generator | None = None) -> torch.Tensor:  # [...]
        """Monte Carlo -E[log pi(a)] over n_samples reparameterised draws (online-dt uses 1)."""
        if type(n_samples) is not int or n_samples < 1:
            raise ValueError(f"n_samples = {n_samples!r}: expected an int >= 1")
        u = self._sample_pre_tanh((n_samples,), generator)  # [n, ..., A]
        # Scored at the pre-tanh draw: going through a and atanh would clamp saturated draws
        # (tanh(u) rounds to 1) and bias the estimate; online-dt avoids this with its cache.
        return -self._log_prob_pre_tanh(u).mean(0)

    def mode(self) -> torch.Tensor:  # [..., A]
        """v_max tanh(mean): the deterministic (evaluation) action, online-dt's ``mean``."""
        return torch.tanh(self.mean) * self.v_max
