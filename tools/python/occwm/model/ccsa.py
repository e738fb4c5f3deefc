"""CCSA: Conditional Causal State Attention (paper Sec. 3.2, Eq. 7-11), and its pose-free twin.

Layout: the stream is (B, T, X, Y, C) here (channels last, one token per BEV cell and frame).

    T_P = pose_mlp(P)                                     two linears with SiLU between
    (a1, b1, g1, a2, b2, g2) = modulation(SiLU(T_P))      one linear, zero-initialised
    O_I1 = a1 * CSA(O_I, O_H, O_H) + O_I;   O_I1 = modulate(Norm(O_I1), b1, g1)
    O_I2 = a2 * FFN(O_I1) + O_I1;           O_I2 = modulate(Norm(O_I2), b2, g2)

Decisions where the paper is silent:
- O_I and O_H, the paper's "causal embeddings" of O_Z, are both the block input itself (the
  same sequence). The learned embeddings are CSA's separate query projection (applied to O_I)
  and key/value projections (applied to O_H). CSA is thus causal self-attention; a separate
  linear in front of q/k/v would compose with them into one linear and add nothing, and
  keeping O_I = input makes the residual start from the input.
- CSA is per BEV cell across time (method.md): each of the X*Y cells is a sequence of T tokens,
  a query at frame t attends to frames t-W+1..t (W = attn_window; W >= the 16-frame training
  window makes it exactly the paper's causal mask during training and evaluation, and it
  bounds the runtime's K/V cache).
- No absolute temporal position: the only temporal signal is an ALiBi-style bias
  -slope_h * (t - s) on the scores (slope_h = 2^(-8 (h + 1) / H)), which is causal and
  shift-invariant, so streaming from any start equals full recompute. `temporal_bias="none"`
  switches it off. The slopes are a buffer so the runtime reads them rather than re-deriving.
- Norm = LayerNorm without affine (the modulation supplies scale and shift), eps 1e-6.
- Pose conditioning is per frame: frame t's output is the forecast of frame t+1, so its
  condition is the pose encoding of t+1 relative to t; modulation params are (B, T, C).
- The "MLP of 1 linear layer" is preceded by a SiLU (DiT's adaLN): without it, pose_mlp's
  second linear and the modulation linear would collapse into one linear map.
- Zero-initialised modulation: at initialisation a = b = g = 0, so the block is LayerNorm(input)
  and the pose has no effect until training moves the modulation weights (DiT's adaLN-Zero).
- FFN = fc1 -> SiLU -> fc2. SiLU rather than GELU keeps the runtime's op set to ReLU/SiLU.
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

Cache = Dict[str, object]


def modulate(x: torch.Tensor, scale: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """adaLN: x * (1 + scale) + shift (the paper's Norm(.) * (1 + beta) + gamma)."""
    return x * (1 + scale) + shift


def alibi_slopes(num_heads: int) -> torch.Tensor:
    return torch.tensor([2.0 ** (-8.0 * (h + 1) / num_heads) for h in range(num_heads)])


class CausalStateAttention(nn.Module):
    """Multi-head attention per BEV cell across time, causal within a window of W frames.

    forward(o_i, o_h): queries from o_i, keys and values from o_h, both (B, T, X, Y, C).
    step(o_i, o_h, cache): one frame (B, X, Y, C); keys/values of the last W frames are cached.
    """

    def __init__(self, dim: int, num_heads: int, window: int, temporal_bias: str = "alibi"):
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.window = window
        self.q_proj = nn.Linear(dim, dim)
        self.k_proj = nn.Linear(dim, dim)
        self.v_proj = nn.Linear(dim, dim)
        self.out_proj = nn.Linear(dim, dim)
        slopes = alibi_slopes(num_heads) if temporal_bias == "alibi" else torch.zeros(num_heads)
        self.register_buffer("alibi_slopes", slopes)
        self.state_key = ""

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        # (B, T, X, Y, C) -> (B*X*Y, heads, T, head_dim): one sequence per BEV cell.
        b, t, nx, ny, c = x.shape
        x = x.permute(0, 2, 3, 1, 4).reshape(b * nx * ny, t, self.num_heads, self.head_dim)
        return x.transpose(1, 2)

    def _attend(self, q, k, v, bias):
        scores = (q @ k.transpose(-1, -2)) * (1.0 / math.sqrt(self.head_dim)) + bias
        return torch.softmax(scores, dim=-1) @ v

    def score_bias(self, t: int, device=None, dtype=None) -> torch.Tensor:
        """(heads, T, T): -slope * (t - s) where s <= t and t - s < W, else -inf."""
        pos = torch.arange(t, device=device)
        dist = (pos[:, None] - pos[None, :]).to(dtype or torch.float32)  # query - key
        allowed = (dist >= 0) & (dist < self.window)
        bias = -self.alibi_slopes.to(dist.dtype)[:, None, None] * dist
        return bias.masked_fill(~allowed, float("-inf"))

    def forward(self, o_i: torch.Tensor, o_h: torch.Tensor) -> torch.Tensor:
        b, t, nx, ny, c = o_i.shape
        q, k, v = self._heads(self.q_proj(o_i)), self._heads(self.k_proj(o_h)), self._heads(self.v_proj(o_h))
        y = self._attend(q, k, v, self.score_bias(t, o_i.device, o_i.dtype))  # (N, heads, T, hd)
        y = y.transpose(1, 2).reshape(b, nx, ny, t, c).permute(0, 3, 1, 2, 4)
        return self.out_proj(y)

    def init_state(self, batch: int, hw: Tuple[int, int], device=None, dtype=None):
        n = batch * hw[0] * hw[1]
        empty = torch.zeros(n, self.num_heads, 0, self.head_dim, device=device, dtype=dtype)
        return (empty, empty.clone())

    def step(self, o_i: torch.Tensor, o_h: torch.Tensor, cache: Cache) -> torch.Tensor:
        b, nx, ny, c = o_i.shape
        q, k, v = (self._heads(p(x)[:, None]) for p, x in
                   ((self.q_proj, o_i), (self.k_proj, o_h), (self.v_proj, o_h)))
        k_cache, v_cache = cache[self.state_key]
        # Keep the last W frames, the current one included (oldest first).
        k_all = torch.cat([k_cache, k], dim=2)[:, :, -self.window:]
        v_all = torch.cat([v_cache, v], dim=2)[:, :, -self.window:]
        cache[self.state_key] = (k_all, v_all)
        n = k_all.shape[2]
        dist = torch.arange(n - 1, -1, -1, device=o_i.device, dtype=o_i.dtype)  # query - key
        bias = -self.alibi_slopes.to(o_i.dtype)[:, None, None] * dist  # (heads, 1, n)
        y = self._attend(q, k_all, v_all, bias)  # (N, heads, 1, hd)
        return self.out_proj(y.transpose(1, 2).reshape(b, nx, ny, c))


class FFN(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.silu(self.fc1(x)))


class PoseMLP(nn.Module):
    """Pose tokens T_P: two linear layers on the pose encoding, SiLU between."""

    def __init__(self, pose_dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(pose_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)

    def forward(self, pose: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.silu(self.fc1(pose)))


class CCSA(nn.Module):
    def __init__(self, dim: int, num_heads: int, ffn_dim: int, pose_dim: int, pose_hidden: int,
                 window: int, temporal_bias: str = "alibi", eps: float = 1e-6):
        super().__init__()
        self.pose_mlp = PoseMLP(pose_dim, pose_hidden)
        self.modulation = nn.Linear(pose_hidden, 6 * dim)
        self.attn = CausalStateAttention(dim, num_heads, window, temporal_bias)
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=eps)
        self.ffn = FFN(dim, ffn_dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=eps)

    def conditions(self, pose: torch.Tensor):
        """pose (..., pose_dim) -> six (..., C) tensors a1, b1, g1, a2, b2, g2."""
        return self.modulation(F.silu(self.pose_mlp(pose))).chunk(6, dim=-1)

    def _block(self, o: torch.Tensor, attn_out: torch.Tensor, cond) -> torch.Tensor:
        a1, b1, g1, a2, b2, g2 = cond
        o1 = modulate(self.norm1(a1 * attn_out + o), b1, g1)
        return modulate(self.norm2(a2 * self.ffn(o1) + o1), b2, g2)

    def forward(self, x: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """x (B, T, X, Y, C), pose (B, T, pose_dim) -> (B, T, X, Y, C)."""
        cond = [c[:, :, None, None, :] for c in self.conditions(pose)]  # broadcast over X, Y
        return self._block(x, self.attn(x, x), cond)

    def step(self, x: torch.Tensor, pose: torch.Tensor, cache: Cache) -> torch.Tensor:
        """x (B, X, Y, C), pose (B, pose_dim) -> (B, X, Y, C)."""
        cond = [c[:, None, None, :] for c in self.conditions(pose)]
        return self._block(x, self.attn.step(x, x, cache), cond)


class TemporalAttention(nn.Module):
    """Pose-free twin of CCSA for the `hsta-only` and `occworld` variants.

    The same causal per-cell attention and FFN with the same post-norm residual structure;
    the adaLN modulation is replaced by LayerNorm's own learned affine and a1 = a2 = 1.
    So the only difference from CCSA is the pose condition.
    """

    def __init__(self, dim: int, num_heads: int, ffn_dim: int, window: int,
                 temporal_bias: str = "alibi", eps: float = 1e-6):
        super().__init__()
        self.attn = CausalStateAttention(dim, num_heads, window, temporal_bias)
        self.norm1 = nn.LayerNorm(dim, eps=eps)
        self.ffn = FFN(dim, ffn_dim)
        self.norm2 = nn.LayerNorm(dim, eps=eps)

    def _block(self, o: torch.Tensor, attn_out: torch.Tensor) -> torch.Tensor:
        o1 = self.norm1(attn_out + o)
        return self.norm2(self.ffn(o1) + o1)

    def forward(self, x: torch.Tensor, pose: Optional[torch.Tensor] = None) -> torch.Tensor:
        return self._block(x, self.attn(x, x))

    def step(self, x: torch.Tensor, pose: Optional[torch.Tensor], cache: Cache) -> torch.Tensor:
        return self._block(x, self.attn.step(x, x, cache))
