"""The Return-to-Go predictor (RTGP): a spatio-temporal fusion transformer (paper, eqs. (6)-(15)).

For every step t of a context window it predicts R̂_t, the return token that precedes
s_t and a_t in the online DT's sequence (R̂_1, s_1, a_1, ..., R̂_t, s_t, a_t). R̂_t must
therefore exist before a_t is chosen, so the paper's E_s = [s_t, a_t, r_t] and eq. (15)'s
R̂(s_t, a_t) are read as "the step's state with the latest known action and reward":
step t's tokens carry s_t, a_{t-1} and r_{t-1} (zeros at an episode's first step).

Data flow for one window (B batch, K steps, N humans, H = ``hidden``)::

    E_s = [s_t^i, a_{t-1}, r_{t-1}]              [B, K, N, 13 + 2 + 1]   one token per human
    f   = f_p(E_s)                               [B, K, N, H]            eq. (6)
    spatial block(f)  ||  temporal block(f + timestep embedding)         eqs. (7)-(13), run in parallel
    fuse = FC([spatial, temporal])               [B, K, N, H]
    f_st = temporal block(spatial block(fuse))   [B, K, N, H]
    R̂_t = f_R([Average_i f_st, FC(s_t flattened)])   [B, K]              eq. (14)

A spatial block attends across the N humans of one step; a temporal block attends along
the K steps of one human, causally (step t sees steps <= t) and never to padded steps.
Every prediction R̂_t therefore depends on steps <= t only, and on the humans as a set.

Choices where the paper is silent
---------------------------------
- Previous action and reward in step t's tokens, as explained above; the caller shifts them.
- The spatial block has no mask: every step holds all N humans (the simulator's count is fixed).
- The temporal block uses the same structure as the spatial one (FC+ReLU Q/K/V, multi-head
  attention, residual, LayerNorm, FFN), plus a causal and padding mask; each token may always
  attend to itself, so padded steps (whose outputs are never used) give no NaN rows.
- Order along time comes from a learned timestep embedding (table of ``max_timestep`` rows)
  added to the first temporal block's input only; the second temporal block receives it
  through the fused features.
- The FFN of a block is Linear(H, 4H) -> ReLU -> Linear(4H, H), the usual transformer width.
- The fusion FC is Linear(2H, H) followed by ReLU, like the paper's other FC layers.
- Dropout (``dropout``) is applied to the attention weights, after f_o and after the FFN.
- The state embedding of eq. (14) is the paper's "(65, 128)" layer, Linear(N*13, H) -> ReLU of
  the flattened s_t. Flattening depends on the order of the human rows, so the rows are first
  sorted by their distance to the robot (feature ``sort_feature``, d_i), making R̂ invariant to
  the order in which the humans are listed.
- f_R is Linear(2H, 2H) -> ReLU -> Linear(2H, 1); at H = 128 its last layer is the paper's
  "(256, 1)".
- Padded steps' inputs are replaced by zeros before use, so even non-finite padding cannot
  reach real steps through 0 * NaN in the attention.
- Inputs are taken as given: any normalisation of states or rewards is the caller's.

Two implementations compute the blocks (``RTGPConfig.implementation``): "reference", the
equations as written with torch's dropout, and "fast", the same function with fewer passes
over memory (``EncoderBlock._fast``). They share every parameter, so a checkpoint loads into
either; on the same weights and dropout masks they agree to float rounding
(tests/test_fast_path.py); from the same seed they draw other masks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from otofrl_lib.config import IMPLEMENTATIONS, ConfigError
from otofrl_lib.models.dropout import drop_unscaled, scaled
from otofrl_lib.sim.observe import FEATURES

ROBOT_FEATURES = 6  # the robot self-state s^r leads every row of s_t (eq. (1))


@dataclass(frozen=True)
class RTGPConfig:
    n_humans: int = 5  # N: human rows per observation (the simulator's crowd size)
    human_features: int = 13  # features per row: 6 robot self-state, then 7 human (eqs. (1)-(3))
    act_dim: int = 2  # action [v_x, v_y] (eq. (4))
    hidden: int = 128  # H: width of every token feature (the paper's "(65, 128)" output)
    n_heads: int = 4  # attention heads per block (eq. (11)); must divide hidden
    max_timestep: int = 128  # rows of the timestep-embedding table; timesteps must be below it
    dropout: float = 0.1  # dropout probability (attention weights, f_o and FFN outputs)
    context: int = 20  # K: the longest window forward accepts (the DT's context length)
    sort_feature: int = FEATURES.index("d_i")  # row feature the flattened s_t is ordered by (eq. (14))
    implementation: str = "fast"  # "fast" or "reference": how the encoder blocks compute (EncoderBlock)

    def __post_init__(self):
        for name in ("n_humans", "human_features", "act_dim", "hidden", "n_heads", "max_timestep", "context"):
            value = getattr(self, name)
            if type(value) is not int or value <= 0:
                raise ConfigError(f"RTGPConfig.{name} = {value!r}: expected an int > 0")
        if self.human_features <= ROBOT_FEATURES:
            raise ConfigError(
                f"RTGPConfig.human_features = {self.human_features}: must exceed the {ROBOT_FEATURES} robot features"
            )
        if self.hidden % self.n_heads:
            raise ConfigError(f"RTGPConfig.n_heads = {self.n_heads}: must divide hidden = {self.hidden}")
        if type(self.dropout) not in (int, float) or not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"RTGPConfig.dropout = {self.dropout!r}: expected a number in [0, 1)")
        if self.implementation not in IMPLEMENTATIONS:
            raise ConfigError(f"RTGPConfig.implementation = {self.implementation!r}: expected one of {IMPLEMENTATIONS}")
        if type(self.sort_feature) is not int or not ROBOT_FEATURES <= self.sort_feature < self.human_features:
            raise ConfigError(
                f"RTGPConfig.sort_feature = {self.sort_feature!r}: expected a human-feature index in "
                f"[{ROBOT_FEATURES}, {self.human_features})"
            )

    @property
    def token_dim(self) -> int:
        """Width of one E_s token: a human row, a_{t-1} and r_{t-1} (eq. (6)'s input)."""
        return self.human_features + self.act_dim + 1

    @property
    def state_dim(self) -> int:
        """Width of the flattened s_t (65 at the default config: the paper's "(65, 128)")."""
        return self.n_humans * self.human_features


class EncoderBlock(nn.Module):
    """One spatial or temporal encoder block, eqs. (7)-(13), attending along dim -2 of [T, L, H].

    T indexes independent sequences (steps for the spatial block, humans for the temporal
    one), L the tokens attended across (humans, resp. steps). ``fast`` picks the
    implementation (``RTGPConfig.implementation``); both compute the same function.
    """

    def __init__(self, hidden: int, n_heads: int, dropout: float, fast: bool):
        super().__init__()
        self.n_heads = n_heads
        self.d_k = hidden // n_heads
        self.fast = fast
        # Eqs. (7)-(9): Q, K and V are each an FC layer with ReLU of the block's input.
        self.f_q = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU())
        self.f_k = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU())
        self.f_v = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU())
        self.f_o = nn.Linear(hidden, hidden)  # eq. (11): merges the h heads
        self.norm = nn.LayerNorm(hidden)  # eq. (13)'s LN
        self.ffn = nn.Sequential(nn.Linear(hidden, 4 * hidden), nn.ReLU(), nn.Linear(4 * hidden, hidden))
        self.dropout = nn.Dropout(dropout)

    def _heads(self, x: Tensor) -> Tensor:
        """[T, L, H] -> [T, h, L, d_k]."""
        t, length, _ = x.shape
        return x.view(t, length, self.n_heads, self.d_k).transpose(1, 2)

    def forward(self, f: Tensor, allowed: Tensor | None = None, last_only: bool = False) -> Tensor:
        """Block output [T, L, H] for input f [T, L, H]; ``allowed`` [T, L, L] True = query may see key.

        ``last_only``: the output at the last token only, [T, 1, H]: keys and values still come
        from every token, but the query, the merge and the FFN run for that one token.
        """
        if allowed is not None and last_only:
            allowed = allowed[:, -1:]  # [T, 1, L]
        return self._fast(f, allowed, last_only) if self.fast else self._reference(f, allowed, last_only)

    def _reference(self, f: Tensor, allowed: Tensor | None, last_only: bool) -> Tensor:
        """The block as the equations read: three projections, torch's dropout."""
        f_q = f[:, -1:] if last_only else f  # [T, L_q, H], the tokens whose output is wanted
        q = self._heads(self.f_q(f_q))  # [T, h, L_q, d_k]
        k = self._heads(self.f_k(f))  # [T, h, L, d_k]
        v = self._heads(self.f_v(f))  # [T, h, L, d_k]
        scores = q @ k.transpose(-1, -2) / math.sqrt(self.d_k)  # [T, h, L_q, L], eq. (10)
        if allowed is not None:
            scores = scores.masked_fill(~allowed[:, None], float("-inf"))  # [T, h, L_q, L]
        weights = self.dropout(torch.softmax(scores, dim=-1))  # [T, h, L_q, L]
        heads = (weights @ v).transpose(1, 2).reshape(f_q.shape)  # [T, L_q, H], eq. (11)'s [head_i]
        f_prime = self.dropout(self.f_o(heads)) + f_q  # [T, L_q, H], eqs. (11)-(12)
        return self.dropout(self.ffn(self.norm(f_prime))) + f_prime  # [T, L_q, H], eq. (13)

    def _fast(self, f: Tensor, allowed: Tensor | None, last_only: bool) -> Tensor:
        """The same block with one matrix product for Q, K and V, eq. (10)'s 1/sqrt(d_k) moved into
        f_q (ReLU(c z) = c ReLU(z) for c > 0), and dropout as 0/1 masks whose 1/(1 - p) sits in the
        weights of the layer that follows the mask (``models.dropout``)."""
        hidden = f.shape[-1]
        p = self.dropout.p if self.training else 0.0
        keep = 1.0 / (1.0 - p)
        f_q = f[:, -1:] if last_only else f  # [T, L_q, H]
        w_q, b_q = scaled(self.f_q[0], self.d_k**-0.5, self.d_k**-0.5)
        weights, biases = [self.f_k[0].weight, self.f_v[0].weight], [self.f_k[0].bias, self.f_v[0].bias]
        if last_only:  # the query of the last token alone, K and V of every token in one product
            q = F.relu(F.linear(f_q, w_q, b_q))  # [T, 1, H]
            k, v = F.relu(F.linear(f, torch.cat(weights), torch.cat(biases))).split(hidden, dim=-1)  # [T, L, H] each
        else:
            qkv = F.relu(F.linear(f, torch.cat([w_q, *weights]), torch.cat([b_q, *biases])))  # [T, L, 3H]
            q, k, v = qkv.split(hidden, dim=-1)  # [T, L, H] each
        scores = self._heads(q) @ self._heads(k).transpose(-1, -2)  # [T, h, L_q, L], eq. (10)
        if allowed is not None:
            scores = scores.masked_fill(~allowed[:, None], float("-inf"))  # [T, h, L_q, L]
        weights = drop_unscaled(torch.softmax(scores, dim=-1), p)  # [T, h, L_q, L], unscaled
        heads = (weights @ self._heads(v)).transpose(1, 2).reshape(f_q.shape)  # [T, L_q, H]
        # f_o carries the attention's 1/(1 - p) and its own: eqs. (11)-(12).
        f_prime = drop_unscaled(F.linear(heads, *scaled(self.f_o, keep**2, keep)), p) + f_q  # [T, L_q, H]
        first, _, last = self.ffn
        ffn = F.linear(F.relu(first(self.norm(f_prime))), *scaled(last, keep, keep))  # [T, L_q, H]
        return drop_unscaled(ffn, p) + f_prime  # eq. (13)


class RTGP(nn.Module):
    """Return-to-Go predictor: R̂_t for every step of a window, each from steps <= t only."""

    def __init__(self, cfg: RTGPConfig):
        super().__init__()
        self.cfg = cfg
        h, fast = cfg.hidden, cfg.implementation == "fast"
        self.f_p = nn.Sequential(nn.Linear(cfg.token_dim, h), nn.ReLU())  # eq. (6)
        self.timestep_embedding = nn.Embedding(cfg.max_timestep, h)
        self.spatial_1 = EncoderBlock(h, cfg.n_heads, cfg.dropout, fast)  # global spatial state encoder
        self.temporal_1 = EncoderBlock(h, cfg.n_heads, cfg.dropout, fast)  # local temporal state encoder
        self.fuse = nn.Sequential(nn.Linear(2 * h, h), nn.ReLU())  # merges the two parallel encoders
        self.spatial_2 = EncoderBlock(h, cfg.n_heads, cfg.dropout, fast)  # the further spatial transformer
        self.temporal_2 = EncoderBlock(h, cfg.n_heads, cfg.dropout, fast)  # the further temporal transformer
        self.state_embedding = nn.Sequential(nn.Linear(cfg.state_dim, h), nn.ReLU())  # "(65, 128)"
        self.f_r = nn.Sequential(nn.Linear(2 * h, 2 * h), nn.ReLU(), nn.Linear(2 * h, 1))  # eq. (14)

    def _spatial(self, block: EncoderBlock, x: Tensor) -> Tensor:
        """Attention across the humans of each step: [B, K, N, H] -> [B, K, N, H]."""
        b, k, n, h = x.shape
        return block(x.reshape(b * k, n, h)).view(b, k, n, h)

    def _temporal(self, block: EncoderBlock, x: Tensor, allowed: Tensor, last_only: bool = False) -> Tensor:
        """Attention along time for each human: [B, K, N, H] -> [B, K_out, N, H]; allowed [B, K, K].

        K_out = K, or 1 (the last step) with ``last_only``."""
        b, k, n, h = x.shape
        per_human = x.transpose(1, 2).reshape(b * n, k, h)  # [B*N, K, H]
        out = block(per_human, allowed.repeat_interleave(n, dim=0), last_only)  # [B*N, K_out, H]
        return out.view(b, n, out.shape[1], h).transpose(1, 2)  # [B, K_out, N, H]

    def _check(self, states: Tensor, prev_actions: Tensor, prev_rewards: Tensor, timesteps: Tensor, mask: Tensor):
        cfg = self.cfg
        b, k = mask.shape
        expected = {
            "states": (states, (b, k, cfg.n_humans, cfg.human_features)),
            "prev_actions": (prev_actions, (b, k, cfg.act_dim)),
            "prev_rewards": (prev_rewards, (b, k)),
            "timesteps": (timesteps, (b, k)),
        }
        for name, (tensor, shape) in expected.items():
            if tuple(tensor.shape) != shape:
                raise ValueError(f"{name} has shape {tuple(tensor.shape)}, expected {shape}")
        if k > cfg.context:
            raise ValueError(f"window of {k} steps is longer than RTGPConfig.context = {cfg.context}")

    def forward(
        self,
        states: Tensor,  # [B, K, N, F]
        prev_actions: Tensor,  # [B, K, A]
        prev_rewards: Tensor,  # [B, K]
        timesteps: Tensor,  # [B, K] long
        mask: Tensor,  # [B, K] bool
        last_only: bool = False,
    ) -> Tensor:
        """Predicted return-to-go R̂_t [B, K] at every step of the window (eq. (14)); with
        ``last_only``, R̂ [B, 1] at the last step alone, about a fifth cheaper (the last temporal
        block and the head run for that step only).

        ``states[:, t]`` is s_t; ``prev_actions[:, t]`` and ``prev_rewards[:, t]`` are a_{t-1}
        and r_{t-1}, already shifted by the caller (zeros at an episode's first step), so
        that R̂_t is available before a_t is chosen. ``timesteps`` are the steps' indices in
        their episodes, each below ``max_timestep``. ``mask`` is True at real steps; padding
        sits on the LEFT of the window and its values are ignored. Any K from 1 to
        ``context`` is accepted. Outputs at padded steps are meaningless; R̂_t at a real
        step depends only on the real steps <= t.
        """
        self._check(states, prev_actions, prev_rewards, timesteps, mask)
        b, k, n, _ = states.shape
        real = mask[..., None]  # [B, K, 1]
        states = torch.where(real[..., None], states, 0.0)  # [B, K, N, F]
        prev_actions = torch.where(real, prev_actions, 0.0)  # [B, K, A]
        prev_rewards = torch.where(mask, prev_rewards, 0.0)  # [B, K]
        timesteps = torch.where(mask, timesteps, 0)  # [B, K]

        step = torch.cat([prev_actions, prev_rewards[..., None]], dim=-1)  # [B, K, A + 1]
        e_s = torch.cat([states, step[:, :, None].expand(b, k, n, step.shape[-1])], dim=-1)  # [B, K, N, F + A + 1]
        f = self.f_p(e_s)  # [B, K, N, H], eq. (6)

        causal = torch.ones(k, k, dtype=torch.bool, device=mask.device).tril()  # [K, K] key <= query
        itself = torch.eye(k, dtype=torch.bool, device=mask.device)  # [K, K]
        allowed = (causal & mask[:, None, :]) | itself  # [B, K, K]

        spatial = self._spatial(self.spatial_1, f)  # [B, K, N, H]
        temporal_in = f + self.timestep_embedding(timesteps)[:, :, None]  # [B, K, N, H]
        temporal = self._temporal(self.temporal_1, temporal_in, allowed)  # [B, K, N, H]
        fused = self.fuse(torch.cat([spatial, temporal], dim=-1))  # [B, K, N, H]
        f_st = self._temporal(
            self.temporal_2, self._spatial(self.spatial_2, fused), allowed, last_only
        )  # [B, K', N, H]

        # Eq. (14): the flattened s_t, its human rows ordered by distance to the robot.
        states = states[:, -1:] if last_only else states  # [B, K', N, F], K' = 1 or K
        order = states[..., self.cfg.sort_feature].argsort(dim=-1, stable=True)  # [B, K', N]
        sorted_states = states.gather(2, order[..., None].expand_as(states))  # [B, K', N, F]
        state_emb = self.state_embedding(sorted_states.reshape(b, states.shape[1], -1))  # [B, K', H]
        head_in = torch.cat([f_st.mean(dim=2), state_emb], dim=-1)  # [B, K', 2H]
        return self.f_r(head_in).squeeze(-1)  # [B, K']

    @torch.no_grad()
    def predict(
        self,
        states: Tensor,  # [B, K, N, F]
        prev_actions: Tensor,  # [B, K, A]
        prev_rewards: Tensor,  # [B, K]
        timesteps: Tensor,  # [B, K] long
        mask: Tensor,  # [B, K] bool
    ) -> Tensor:
        """R̂ [B] at the window's last step, without gradients (for rollouts; set eval() first)."""
        return self.forward(states, prev_actions, prev_rewards, timesteps, mask, last_only=True)[:, 0]  # [B]


def masked_mse(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Eq. (15)'s loss: mean of (G_t - R̂_t)^2 over the real steps; pred, target, mask [B, K]."""
    squared = torch.where(mask, (target - pred) ** 2, 0.0)  # [B, K]
    return squared.sum() / mask.sum().clamp(min=1)  # []
