"""The Decision Transformer policy network (Chen et al. 2021) used by DT, ODT and OTOFRL.

The paper feeds the causal transformer the sequence (R̂_1, s_1, a_1, ..., R̂_K, s_K, a_K)
and trains a deterministic policy pi(a_t | s_{-K,t}, R̂_{-K,t}) with the squared error of
eq. 16 (``loss_off``). The state is the flattened joint state of the N humans, 5 x 13 = 65
features, embedded by the "(65, 128)" layer of the Training Settings. The sizes Chen et al.
use for gym (128 hidden, 3 layers, 1 head, K = 20, dropout 0.1) are the defaults; the paper
gives none of them. Beyond the paper, ``DTConfig.state_encoder`` = "set" embeds each state by a
per-human network pooled over the humans (``models.set_encoder``) instead of that layer.

Padding is always on the LEFT: the last position of a window is the newest step. Training
(``forward``) and acting (``act``) share that convention and one code path, so a policy
cannot be trained on one padding and queried with another.

Two implementations compute the blocks (``DTConfig.implementation``): "reference", GPT-2's
block with torch's dropout, and "fast", the same function with cheaper dropout masks
(``models.dropout``) and a last block that computes only the state tokens it is read at. They
share every parameter; on the same weights and masks they agree to float rounding
(tests/test_fast_path.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from otofrl_lib.config import IMPLEMENTATIONS, STATE_ENCODERS
from otofrl_lib.models.dropout import drop_unscaled, scaled
from otofrl_lib.models.set_encoder import SetEncoder, pooled_statistics
from otofrl_lib.models.standardize import Standardize


@dataclass(frozen=True)
class DTConfig:
    """Sizes of the Decision Transformer; ``ValueError`` naming the field if one is out of range."""

    n_humans: int = 5  # N: humans in the joint state (5 pedestrians on the circle)
    human_features: int = 13  # features of one robot-human joint state, robot frame
    act_dim: int = 2  # robot velocity (v_x, v_y), holonomic
    hidden: int = 128  # token width; the paper's "(65, 128)" state embedding
    n_layers: int = 3  # transformer blocks (Chen et al., gym)
    n_heads: int = 1  # attention heads per block (Chen et al., gym); must divide hidden
    context: int = 20  # K: steps per window, 3K tokens (Chen et al., gym)
    max_timestep: int = 128  # rows of the timestep embedding; episodes have <= 100 steps (25 s)
    dropout: float = 0.1  # on embeddings, attention weights and residual branches (Chen et al.)
    v_max: float = 1.0  # speed bound of each action component, m/s (paper, Table "Hyperparameter")
    implementation: str = "fast"  # "fast" or "reference": how dropout and attention compute (_Block)
    state_encoder: str = "flat"  # "flat": the paper's (65, 128) layer; "set": models.set_encoder

    def __post_init__(self) -> None:
        for name in (
            "n_humans",
            "human_features",
            "act_dim",
            "hidden",
            "n_layers",
            "n_heads",
            "context",
            "max_timestep",
        ):
            value = getattr(self, name)
            if type(value) is not int or value <= 0:
                raise ValueError(f"DTConfig.{name} = {value!r}: expected an int > 0")
        if self.hidden % self.n_heads:
            raise ValueError(f"DTConfig.hidden = {self.hidden} is not divisible by n_heads = {self.n_heads}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"DTConfig.dropout = {self.dropout!r}: expected 0 <= dropout < 1")
        if not self.v_max > 0.0:
            raise ValueError(f"DTConfig.v_max = {self.v_max!r}: expected > 0")
        if self.implementation not in IMPLEMENTATIONS:
            raise ValueError(f"DTConfig.implementation = {self.implementation!r}: expected one of {IMPLEMENTATIONS}")
        if self.state_encoder not in STATE_ENCODERS:
            raise ValueError(f"DTConfig.state_encoder = {self.state_encoder!r}: expected one of {STATE_ENCODERS}")

    @property
    def state_dim(self) -> int:
        """Width of the flattened joint state, N * 13 = 65 at the paper's 5 humans."""
        return self.n_humans * self.human_features


class _Block(nn.Module):
    """GPT-2 block: pre-LayerNorm, causal multi-head self-attention, 4x GELU MLP, residuals."""

    def __init__(self, cfg: DTConfig) -> None:
        super().__init__()
        self.n_heads = cfg.n_heads
        self.dropout = cfg.dropout
        self.fast = cfg.implementation == "fast"
        self.ln_attn = nn.LayerNorm(cfg.hidden)
        self.qkv = nn.Linear(cfg.hidden, 3 * cfg.hidden)
        self.proj = nn.Linear(cfg.hidden, cfg.hidden)
        self.ln_mlp = nn.LayerNorm(cfg.hidden)
        self.mlp = nn.Sequential(
            nn.Linear(cfg.hidden, 4 * cfg.hidden),
            nn.GELU(approximate="tanh"),  # GPT-2's GELU, as in Chen et al.'s HuggingFace GPT2Model
            nn.Linear(4 * cfg.hidden, cfg.hidden),
            nn.Dropout(cfg.dropout),
        )
        self.resid_drop = nn.Dropout(cfg.dropout)

    def forward(
        self,
        x: torch.Tensor,  # [B, T, H] tokens, T = 3K
        allowed: torch.Tensor,  # [B, 1, T, T] bool, True where query i may attend key j
        state_tokens_only: bool = False,
    ) -> torch.Tensor:  # [B, T, H], or [B, K, H] at the state tokens
        """``state_tokens_only`` (fast implementation, last block): the output at the state tokens
        alone, the only ones read; keys and values still come from every token."""
        b, t, h = x.shape
        qkv = self.qkv(self.ln_attn(x)).view(b, t, 3, self.n_heads, h // self.n_heads)  # [B, T, 3, heads, H / heads]
        q, k, v = qkv.permute(2, 0, 3, 1, 4)  # each [B, heads, T, H / heads]
        p = self.dropout if self.training else 0.0
        if self.fast:
            if state_tokens_only:  # tokens are R̂_1, s_1, a_1, R̂_2, ...: the states sit at 1, 4, 7, ...
                x, q, allowed = x[:, 1::3], q[:, :, 1::3], allowed[:, :, 1::3]
            return self._fast_rest(x, q, k, v, allowed, p)
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed, dropout_p=p)  # [B, heads, T, H / heads]
        x = x + self.resid_drop(self.proj(y.transpose(1, 2).reshape(b, t, h)))
        return x + self.mlp(self.ln_mlp(x))

    def _fast_rest(self, x, q, k, v, allowed, p: float) -> torch.Tensor:
        """The block after Q, K, V for the T_q queries of ``q`` (x [B, T_q, H], allowed [B, 1, T_q, T]),
        with dropout as 0/1 masks whose 1/(1 - p) sits in the weights of the layer that follows the
        mask (``models.dropout``). With dropout on, torch's attention would draw its mask with
        ``bernoulli_``, so the attention is written out; off, it is torch's."""
        b, t_q, h = x.shape
        keep = 1.0 / (1.0 - p)
        if p:
            scores = (q @ k.transpose(-1, -2)) * (q.shape[-1] ** -0.5)  # [B, heads, T_q, T]
            weights = torch.softmax(scores.masked_fill(~allowed, float("-inf")), dim=-1)
            y = drop_unscaled(weights, p) @ v  # [B, heads, T_q, H / heads], unscaled
        else:
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed)  # [B, heads, T_q, H / heads]
        # proj carries the attention's 1/(1 - p) and the residual dropout's.
        out = F.linear(y.transpose(1, 2).reshape(b, t_q, h), *scaled(self.proj, keep**2, keep))
        x = x + drop_unscaled(out, p)  # [B, T_q, H]
        first, gelu, last = self.mlp[0], self.mlp[1], self.mlp[2]
        return x + drop_unscaled(F.linear(gelu(first(self.ln_mlp(x))), *scaled(last, keep, keep)), p)


class DecisionTransformer(nn.Module):
    """Deterministic DT: a window of K steps -> the action predicted at each step's state token.

    Inputs live on the model's device; states, actions and returns-to-go in the model's float
    dtype, timesteps as integers, mask as bool. ``mask`` is True for real steps; padding is on
    the left (``mask`` is False ... False True ... True along K). Padded steps' inputs are
    replaced by zeros before embedding and hidden from every real token, so their values
    (NaN included) never reach a real step's prediction; their own outputs are meaningless.
    """

    def __init__(self, cfg: DTConfig) -> None:
        super().__init__()
        self.cfg = cfg
        # Separate embeddings per modality, plus a learned embedding of the episode timestep
        # added to all three tokens of a step (Chen et al., Sec. 3: no positional embedding).
        self.embed_return = nn.Linear(1, cfg.hidden)
        if cfg.state_encoder == "set":  # every human through one network, pooled (models.set_encoder)
            self.embed_state = SetEncoder(cfg.human_features, cfg.hidden, human_hidden=cfg.hidden)
        else:
            self.embed_state = nn.Linear(cfg.state_dim, cfg.hidden)  # the paper's (65, 128) layer
        self.embed_action = nn.Linear(cfg.act_dim, cfg.hidden)
        self.embed_timestep = nn.Embedding(cfg.max_timestep, cfg.hidden)
        self.embed_ln = nn.LayerNorm(cfg.hidden)
        self.embed_drop = nn.Dropout(cfg.dropout)
        self.blocks = nn.ModuleList(_Block(cfg) for _ in range(cfg.n_layers))
        self.ln_out = nn.LayerNorm(cfg.hidden)
        self.predict_action = nn.Linear(cfg.hidden, cfg.act_dim)
        # Chen et al. and online-dt standardise every state feature by the offline dataset's mean
        # and std (``set_state_statistics``).
        self.standardize = Standardize(cfg.state_dim)
        self.apply(self._init_weights)
        # GPT-2 scales the projections that write into the residual stream by 1/sqrt(2 * layers).
        for block in self.blocks:
            nn.init.normal_(block.proj.weight, std=0.02 / (2 * cfg.n_layers) ** 0.5)
            nn.init.normal_(block.mlp[2].weight, std=0.02 / (2 * cfg.n_layers) ** 0.5)

    def set_state_statistics(self, mean, std) -> None:
        """Standardise states by ``mean`` and ``std`` ([N * F] each, e.g. ``TrajectoryWindows.state_statistics``);
        the set encoder's pooled over the humans, so that standardising keeps it blind to their order."""
        if self.cfg.state_encoder == "set":
            mean, std = pooled_statistics(mean, std, self.cfg.n_humans)
        self.standardize.set_statistics(mean, std)

    @staticmethod
    def _init_weights(module: nn.Module) -> None:
        """GPT-2 initialisation (normal 0.02, zero bias), as Chen et al.'s GPT2Model applies."""
        if isinstance(module, (nn.Linear, nn.Embedding)):
            nn.init.normal_(module.weight, std=0.02)
        if isinstance(module, nn.Linear):
            nn.init.zeros_(module.bias)

    def forward(
        self,
        states: torch.Tensor,  # [B, K, N, F] joint states, F = 13
        actions: torch.Tensor,  # [B, K, 2] actions taken (current step's: anything, e.g. zeros)
        returns_to_go: torch.Tensor,  # [B, K] or [B, K, 1] R̂ (from the RTGP in OTOFRL)
        timesteps: torch.Tensor,  # [B, K] int, step index within the episode
        mask: torch.Tensor,  # [B, K] bool, True = real step, padding on the left
    ) -> torch.Tensor:  # [B, K, 2] predicted a_t, from R̂_<=t, s_<=t, a_<t
        """The deterministic head on the state tokens: tanh bounds each component by v_max."""
        features = self.state_features(states, actions, returns_to_go, timesteps, mask)  # [B, K, H]
        return torch.tanh(self.predict_action(features)) * self.cfg.v_max

    def state_features(
        self,
        states: torch.Tensor,  # [B, K, N, F] joint states, F = 13
        actions: torch.Tensor,  # [B, K, 2] actions taken (current step's: anything, e.g. zeros)
        returns_to_go: torch.Tensor,  # [B, K] or [B, K, 1] R̂ (from the RTGP in OTOFRL)
        timesteps: torch.Tensor,  # [B, K] int, step index within the episode
        mask: torch.Tensor,  # [B, K] bool, True = real step, padding on the left
    ) -> torch.Tensor:  # [B, K, H] output of the state token s_t, from R̂_<=t, s_<=t, a_<t
        """The trunk up to the final LayerNorm, read at each step's state token.

        Shared by every action head (the DT's deterministic one, the ODT's Gaussian one), so
        the checks, the padding and the causal masking live in one place.
        """
        self._check_inputs(states, actions, returns_to_go, timesteps, mask)
        b, k = mask.shape
        real = mask.unsqueeze(-1)  # [B, K, 1]
        # Zeroing padded inputs keeps garbage (inf, NaN, out-of-table timesteps) out of the
        # arithmetic: attention gives padded keys weight 0, but 0 * NaN is still NaN.
        standardised = self.standardize(states.reshape(b, k, self.cfg.state_dim))  # [B, K, N*F]
        s = torch.where(real, standardised, 0.0)  # [B, K, N*F]
        if self.cfg.state_encoder == "set":  # it reads the humans' rows; both implementations embed alike
            s = s.reshape(b, k, self.cfg.n_humans, self.cfg.human_features)  # [B, K, N, F]
        a = torch.where(real, actions, 0.0)  # [B, K, 2]
        r = torch.where(real, returns_to_go.reshape(b, k, 1), 0.0)  # [B, K, 1]
        time = self.embed_timestep(torch.where(mask, timesteps, 0))  # [B, K, H]
        tokens = torch.stack(
            (self.embed_return(r) + time, self.embed_state(s) + time, self.embed_action(a) + time), dim=2
        ).reshape(b, 3 * k, self.cfg.hidden)  # [B, 3K, H] as R̂_1, s_1, a_1, R̂_2, ...
        x = self._embedding_dropout(tokens)  # [B, 3K, H]
        allowed = self._attention_mask(mask)
        for block in self.blocks[:-1]:
            x = block(x, allowed)
        # Read a_t off the state token s_t: it has seen R̂_<=t, s_<=t and a_<t, not a_t.
        if self.cfg.implementation == "fast":  # the last block computes the state tokens alone
            return self.ln_out(self.blocks[-1](x, allowed, state_tokens_only=True))  # [B, K, H]
        x = self.ln_out(self.blocks[-1](x, allowed)).reshape(b, k, 3, self.cfg.hidden)  # [B, K, 3, H]
        return x[:, :, 1]

    def _embedding_dropout(self, tokens: torch.Tensor) -> torch.Tensor:  # [B, 3K, H] -> [B, 3K, H]
        """LayerNorm, then dropout; the fast implementation puts dropout's 1/(1 - p) into the LayerNorm's affine."""
        p = self.cfg.dropout if self.training else 0.0
        if self.cfg.implementation == "reference" or not p:
            return self.embed_drop(self.embed_ln(tokens))
        keep = 1.0 / (1.0 - p)
        ln = self.embed_ln
        return drop_unscaled(F.layer_norm(tokens, ln.normalized_shape, *scaled(ln, keep, keep), ln.eps), p)

    @torch.no_grad()
    def act(
        self,
        states: torch.Tensor,  # [B, K, N, F] last K steps, the current one last
        actions: torch.Tensor,  # [B, K, 2] the current step's entry is ignored by causality
        returns_to_go: torch.Tensor,  # [B, K] or [B, K, 1]
        timesteps: torch.Tensor,  # [B, K] int
        mask: torch.Tensor,  # [B, K] bool, left padding; the last step must be real
    ) -> torch.Tensor:  # [B, 2] action for the current step
        """The action at the current (last) step; the caller chooses train/eval mode (dropout)."""
        pred = self.forward(states, actions, returns_to_go, timesteps, mask)  # [B, K, 2]
        self._require_current_step(mask)
        return pred[:, -1]

    @staticmethod
    def _require_current_step(mask: torch.Tensor) -> None:  # [B, K] bool
        """Acting reads the last position, so it must hold the current (real) step."""
        if not bool(mask[:, -1].all()):
            raise ValueError("mask[:, -1] must be True: the current step is the last position (left padding)")

    @staticmethod
    def _attention_mask(mask: torch.Tensor) -> torch.Tensor:  # [B, K] bool -> [B, 1, 3K, 3K] bool
        """Causal and key-is-real, plus the diagonal so an all-padding query row is never empty."""
        real = mask.repeat_interleave(3, dim=1)  # [B, 3K], a step's three tokens share its flag
        t = real.shape[1]
        causal = torch.ones(t, t, dtype=torch.bool, device=mask.device).tril()  # [3K, 3K]
        itself = torch.eye(t, dtype=torch.bool, device=mask.device)  # [3K, 3K]
        return ((causal & real[:, None, :]) | itself).unsqueeze(1)

    def _check_inputs(
        self,
        states: torch.Tensor,  # [B, K, N, F]
        actions: torch.Tensor,  # [B, K, 2]
        returns_to_go: torch.Tensor,  # [B, K] or [B, K, 1]
        timesteps: torch.Tensor,  # [B, K]
        mask: torch.Tensor,  # [B, K]
    ) -> None:
        """Fail loudly on the mistakes that would otherwise train silently on the wrong thing."""
        cfg = self.cfg
        if mask.dtype != torch.bool or mask.dim() != 2:
            raise ValueError(f"mask must be a [B, K] bool tensor, got {mask.dtype} {tuple(mask.shape)}")
        b, k = mask.shape
        expected = {
            "states": (states, (b, k, cfg.n_humans, cfg.human_features)),
            "actions": (actions, (b, k, cfg.act_dim)),
            "timesteps": (timesteps, (b, k)),
        }
        for name, (tensor, shape) in expected.items():
            if tuple(tensor.shape) != shape:
                raise ValueError(f"{name} has shape {tuple(tensor.shape)}, expected {shape}")
        if tuple(returns_to_go.shape) not in ((b, k), (b, k, 1)):
            raise ValueError(f"returns_to_go has shape {tuple(returns_to_go.shape)}, expected {(b, k)} or [B, K, 1]")
        if k > cfg.context:
            raise ValueError(f"window of {k} steps is longer than DTConfig.context = {cfg.context}")
        if timesteps.dtype.is_floating_point or timesteps.dtype == torch.bool:
            raise ValueError(f"timesteps must be integers, got {timesteps.dtype}")
        if k > 1 and bool((mask[:, :-1] & ~mask[:, 1:]).any()):
            raise ValueError("mask has a padded step after a real one: padding must be on the left")
        if bool((mask & ((timesteps < 0) | (timesteps >= cfg.max_timestep))).any()):
            raise ValueError(f"a real step's timestep is outside [0, DTConfig.max_timestep = {cfg.max_timestep})")


def masked_action_mse(
    pred: torch.Tensor,  # [B, K, 2] predicted actions
    target: torch.Tensor,  # [B, K, 2] dataset actions
    mask: torch.Tensor,  # [B, K] bool, True = real step
) -> torch.Tensor:  # [] scalar
    """Eq. 16: squared action error averaged over the real steps (and action components).

    Averaging over components rather than summing them only rescales eq. 16 by 1/2. Padded
    entries are selected away, not multiplied by 0, so non-finite padding cannot leak in.
    """
    real = mask.unsqueeze(-1).expand_as(pred)  # [B, K, 2]
    error = torch.where(real, pred - target, 0.0)  # [B, K, 2], selected before squaring
    return (error**2).sum() / real.sum().clamp(min=1)
