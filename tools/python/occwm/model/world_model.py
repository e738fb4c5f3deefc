"""Stage 2: the RoboOccWorld world model and its ablation / baseline variants.

    tokens (B, T, 30, 30) int64, poses (B, T, 18)
      -> input_embed: frozen codebook lookup (O_Z, 64 dims) + learned linear to C
      -> encoder: N layers, each  spatio-temporal block -> temporal block
      -> middle:  ResNet blocks, 2D, per frame
      -> decoder: N layers, each  temporal block -> spatio-temporal block
      -> head: LayerNorm + linear to 512 code logits       logits (B, 512, T, 30, 30)

logits[:, :, t] is the forecast of frame t+1's tokens from frames <= t and pose[:, t] (the pose
of t+1 relative to t). Blocks by variant (config.VARIANTS):

    variant     spatio-temporal block                 temporal block
    roboocc     hsta     HSTA (causal 3D convs)       ccsa           CCSA (pose)
    ccsa-only   spatial  HSTA with k_t = 1 (2D)       ccsa           CCSA (pose)
    hsta-only   hsta     HSTA                         temporal_attn  causal attention, no pose
    occworld    spatial  HSTA with k_t = 1 (2D)       temporal_attn  causal attention, no pose

The attribute names in that table are the parameter names (e.g.
`encoder.layers.0.hsta.long.conv1.weight`, `decoder.layers.5.ccsa.modulation.weight`).

Decisions:
- Input embedding: the tokenizer's codebook vectors (a frozen buffer `input_embed.codebook`,
  copied from the trained tokenizer with `load_codebook`) followed by a learned linear
  `input_embed.proj`. The runtime may fold both into one 512 x C table.
- Middle blocks are 2D and per frame (GroupNorm, SiLU, 3x3 convs): they mix space, carry no
  streaming state, and GroupNorm keeps them causal even in training mode.
- Spatial mixing in the per-frame variants keeps HSTA's structure with every temporal kernel
  set to 1 (7x7 and 3x3 2D convs, 1x1 "long" branch); so the ablations remove exactly the
  temporal receptive field of the convs. This costs about a third of HSTA's parameters and
  FLOPs (flops.py prints both); the ablations are the paper's "without HSTA", not equal-size.
- The pose-free temporal block (TemporalAttention) is CCSA minus the pose: same attention,
  FFN and post-norm, LayerNorm with learned affine instead of adaLN.
- OccWorld-style baseline: a simplification in the same budget (per-frame spatial aggregation
  + causal temporal attention, no pose), not OccWorld's own U-Net/Swin architecture.

Streaming: `step(state, token_frame, pose)` runs one frame through the same modules, keeping
per-layer state: the last k_t - 1 inputs of every causal conv and the keys/values of the last
`attn_window` frames of every attention. In eval mode it reproduces `forward_full` exactly
(up to float rounding), frame by frame; that is the blueprint for the C++ runtime.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

from .blocks import ResBlock2d
from .ccsa import CCSA, CausalStateAttention, TemporalAttention
from .config import WorldModelConfig
from .hsta import HSTA, CausalConv3d


def channels_last(x: torch.Tensor) -> torch.Tensor:
    """(B, C, T, X, Y) -> (B, T, X, Y, C)."""
    return x.permute(0, 2, 3, 4, 1)


def channels_first(x: torch.Tensor) -> torch.Tensor:
    """(B, T, X, Y, C) -> (B, C, T, X, Y)."""
    return x.permute(0, 4, 1, 2, 3)


class InputEmbedding(nn.Module):
    def __init__(self, cfg: WorldModelConfig):
        super().__init__()
        # Frozen copy of the tokenizer's codebook: O_Z are "the codebook vectors of the tokens".
        self.register_buffer("codebook", torch.randn(cfg.codebook_size, cfg.code_dim))
        self.proj = nn.Linear(cfg.code_dim, cfg.dim)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        """tokens (...,) int64 -> (..., C)."""
        return self.proj(F.embedding(tokens, self.codebook))


class WorldLayer(nn.Module):
    """One encoder layer (spatio-temporal then temporal) or decoder layer (temporal first)."""

    def __init__(self, cfg: WorldModelConfig, temporal_first: bool):
        super().__init__()
        self.temporal_first = temporal_first
        if cfg.uses_hsta:
            self.spatio_name = "hsta"
            spatio = HSTA(cfg.dim, cfg.long_kernel, cfg.short_kernels)
        else:
            self.spatio_name = "spatial"
            flat = lambda k: (1,) + tuple(k[1:])  # noqa: E731  (drop the temporal extent)
            spatio = HSTA(cfg.dim, flat(cfg.long_kernel), tuple(flat(k) for k in cfg.short_kernels))
        if cfg.uses_ccsa:
            self.temporal_name = "ccsa"
            temporal = CCSA(cfg.dim, cfg.num_heads, cfg.ffn_dim, cfg.pose_dim, cfg.pose_hidden,
                            cfg.attn_window, cfg.temporal_bias, cfg.norm_eps)
        else:
            self.temporal_name = "temporal_attn"
            temporal = TemporalAttention(cfg.dim, cfg.num_heads, cfg.ffn_dim, cfg.attn_window,
                                         cfg.temporal_bias, cfg.norm_eps)
        self.add_module(self.spatio_name, spatio)
        self.add_module(self.temporal_name, temporal)

    @property
    def spatio(self) -> HSTA:
        return getattr(self, self.spatio_name)

    @property
    def temporal(self) -> nn.Module:
        return getattr(self, self.temporal_name)

    def forward(self, x: torch.Tensor, pose: Optional[torch.Tensor]) -> torch.Tensor:
        """x (B, C, T, X, Y) -> (B, C, T, X, Y)."""
        run_temporal = lambda h: channels_first(self.temporal(channels_last(h), pose))  # noqa: E731
        if self.temporal_first:
            return self.spatio(run_temporal(x))
        return run_temporal(self.spatio(x))

    def step(self, x: torch.Tensor, pose: Optional[torch.Tensor], cache: dict) -> torch.Tensor:
        """x (B, C, X, Y) one frame -> (B, C, X, Y)."""
        def run_temporal(h):
            return self.temporal.step(h.permute(0, 2, 3, 1), pose, cache).permute(0, 3, 1, 2)
        if self.temporal_first:
            return self.spatio.step(run_temporal(x), cache)
        return run_temporal(self.spatio.step(x, cache))


class Stack(nn.Module):
    def __init__(self, cfg: WorldModelConfig, depth: int, temporal_first: bool):
        super().__init__()
        self.layers = nn.ModuleList(WorldLayer(cfg, temporal_first) for _ in range(depth))

    def forward(self, x, pose):
        for layer in self.layers:
            x = layer(x, pose)
        return x

    def step(self, x, pose, cache):
        for layer in self.layers:
            x = layer.step(x, pose, cache)
        return x


class Middle(nn.Module):
    """ResNet blocks applied to every frame independently."""

    def __init__(self, cfg: WorldModelConfig):
        super().__init__()
        self.blocks = nn.ModuleList(ResBlock2d(cfg.dim, cfg.mid_groups, cfg.norm_eps)
                                    for _ in range(cfg.mid_blocks))

    def step(self, x: torch.Tensor) -> torch.Tensor:
        for blk in self.blocks:
            x = blk(x)
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, t, nx, ny = x.shape
        y = self.step(x.transpose(1, 2).reshape(b * t, c, nx, ny))
        return y.view(b, t, c, nx, ny).transpose(1, 2)


class Head(nn.Module):
    def __init__(self, cfg: WorldModelConfig):
        super().__init__()
        self.norm = nn.LayerNorm(cfg.dim, eps=cfg.norm_eps)
        self.proj = nn.Linear(cfg.dim, cfg.codebook_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., C) -> (..., 512)."""
        return self.proj(self.norm(x))


@dataclass
class StreamState:
    """Everything the streaming path remembers between frames.

    cache maps a layer's qualified name to its state:
      CausalConv3d         -> (B, C_in, k_t - 1, X, Y) its last k_t - 1 inputs, oldest first
      CausalStateAttention -> (K, V), each (B*X*Y, heads, n <= attn_window, head_dim)
    """

    frame: int = 0
    cache: Dict[str, object] = field(default_factory=dict)


class RoboOccWorld(nn.Module):
    def __init__(self, cfg: WorldModelConfig):
        super().__init__()
        self.cfg = cfg
        self.input_embed = InputEmbedding(cfg)
        self.encoder = Stack(cfg, cfg.enc_layers, temporal_first=False)
        self.middle = Middle(cfg)
        self.decoder = Stack(cfg, cfg.dec_layers, temporal_first=True)
        self.head = Head(cfg)
        # Name every stateful layer after its parameters: the runtime's state buffers follow.
        for name, m in self.named_modules():
            if isinstance(m, (CausalConv3d, CausalStateAttention)):
                m.state_key = name
        self.initialize_weights()

    def initialize_weights(self) -> None:
        def init(m):
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)
        self.apply(init)  # convs keep PyTorch's default Kaiming-uniform init
        for m in self.modules():
            if isinstance(m, CCSA):  # adaLN-Zero: every CCSA block starts pose-independent
                nn.init.zeros_(m.modulation.weight)
                nn.init.zeros_(m.modulation.bias)

    @torch.no_grad()
    def load_codebook(self, codebook: torch.Tensor) -> None:
        self.input_embed.codebook.copy_(codebook)

    def _check_pose(self, poses: Optional[torch.Tensor]) -> Optional[torch.Tensor]:
        if not self.cfg.uses_pose:
            return None
        if poses is None:
            raise ValueError(f"variant {self.cfg.variant!r} needs poses")
        return poses

    def forward_full(self, tokens: torch.Tensor, poses: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Teacher-forced path. tokens (B, T, X, Y) int64, poses (B, T, pose_dim) -> (B, 512, T, X, Y)."""
        poses = self._check_pose(poses)
        x = channels_first(self.input_embed(tokens))
        x = self.encoder(x, poses)
        x = self.middle(x)
        x = self.decoder(x, poses)
        return self.head(channels_last(x)).permute(0, 4, 1, 2, 3)

    forward = forward_full

    def init_state(self, batch: int, hw: Tuple[int, int] = (30, 30), device=None, dtype=None) -> StreamState:
        device = device or self.head.proj.weight.device
        dtype = dtype or self.head.proj.weight.dtype
        state = StreamState()
        for m in self.modules():
            if isinstance(m, CausalConv3d) and m.time_pad > 0:
                state.cache[m.state_key] = m.init_state(batch, hw, device, dtype)
            elif isinstance(m, CausalStateAttention):
                state.cache[m.state_key] = m.init_state(batch, hw, device, dtype)
        return state

    def step(self, state: StreamState, token_frame: torch.Tensor,
             pose: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Streaming path: one frame in, the next frame's logits out; `state` advances in place.

        token_frame (B, X, Y) int64, pose (B, pose_dim) -> logits (B, 512, X, Y).
        Needs eval mode (BatchNorm must use its running statistics).
        """
        if self.training:
            raise RuntimeError("step() needs eval mode: call model.eval() first")
        pose = self._check_pose(pose)
        x = self.input_embed(token_frame).permute(0, 3, 1, 2)  # (B, C, X, Y)
        x = self.encoder.step(x, pose, state.cache)
        x = self.middle.step(x)
        x = self.decoder.step(x, pose, state.cache)
        state.frame += 1
        return self.head(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)
