"""HSTA: Hybrid Spatio-Temporal Aggregation (paper Sec. 3.2, Eq. 3-6), with causal 3D convs.

Layout: (B, C, T, X, Y), as torch's Conv3d wants it.

    long  (kernel 7 x 1 x 1):   L1 = ReLU(conv1(BN(O_Z)));   L2 = ReLU(conv2(L1) + O_Z)
    short (3x7x7 then 3x3x3):   S1 = ReLU(conv1(BN(O_Z)));   S2 = ReLU(conv2(S1) + O_Z)
    out = fuse([L2, S2])        fuse: 1x1x1 conv, 2C -> C

Decisions where the paper is silent:
- "7 or 3 in the spatial dimension" is read as S1 7x7, S2 3x3 (method.md).
- Each branch has its own BatchNorm3d (the equations write Norm in both branches separately).
- No residual around the whole block: each branch already adds O_Z, and the paper writes the
  output as the fusion of L2 and S2 only.
- Causal: time is zero-padded by k_t - 1 frames on the past side only, space symmetrically by
  k/2 ('same'). The output at frame t therefore depends on frames t-k_t+1..t.
- The zero padding is applied to the *normalised* input. A runtime must not fold the BN into
  the following conv: at padded positions BN would turn the zeros into its shift.
- Causality holds exactly in eval mode, where BatchNorm is a fixed per-channel affine map. In
  training mode its batch statistics are pooled over all B*T*X*Y positions (as in the paper),
  so a frame's output depends on later frames only through one mean and variance per channel;
  that weak leak disappears in eval, which is what the tests and the runtime check.

Streaming (`step`): a CausalConv3d keeps its last k_t - 1 input frames (zeros at the start, the
same zeros as the full path's padding) and produces one output frame per call.
"""
from __future__ import annotations

from typing import Dict, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

Cache = Dict[str, torch.Tensor]


class CausalConv3d(nn.Conv3d):
    """Conv3d padded on the past side only in time and 'same' in space.

    Subclasses nn.Conv3d so its tensors are exported as `<name>.weight` / `<name>.bias`.
    `state_key` is set by the owning model to the module's qualified name; it keys this
    layer's streaming buffer in the cache dict.
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: Tuple[int, int, int]):
        kt, kx, ky = kernel_size
        if kx % 2 == 0 or ky % 2 == 0:
            raise ValueError("spatial kernel sizes must be odd for 'same' padding")
        super().__init__(in_channels, out_channels, kernel_size, padding=(0, kx // 2, ky // 2))
        self.time_pad = kt - 1
        self.state_key = ""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, T, X, Y) -> (B, C_out, T, X, Y); output frame t sees input frames t-k_t+1..t."""
        xp = F.pad(x, (0, 0, 0, 0, self.time_pad, 0))
        if self.kernel_size[1:] == (1, 1):
            return super().forward(xp)
        # Same result, computed as one 2D conv per output frame over its k_t input frames
        # stacked on channels (tap-major, oldest first), with the weight viewed as
        # (C_out, k_t * C_in, kx, ky). Why: with batch 1 and few channels torch's CPU conv3d
        # falls back to a kernel up to 20x slower; folding time into the batch of a conv2d
        # reaches the fast one. It is also how a runtime evaluates one streaming step.
        b, c, t, nx, ny = x.shape
        kt = self.kernel_size[0]
        frames = torch.cat([xp[:, :, i:i + t] for i in range(kt)], dim=1)  # (B, k_t*C, T, X, Y)
        frames = frames.transpose(1, 2).reshape(b * t, kt * c, nx, ny)
        w = self.weight.transpose(1, 2).reshape(self.out_channels, kt * c, *self.kernel_size[1:])
        y = F.conv2d(frames, w, self.bias, padding=self.padding[1:])
        return y.view(b, t, self.out_channels, nx, ny).transpose(1, 2)

    def init_state(self, batch: int, hw: Tuple[int, int], device=None, dtype=None) -> torch.Tensor:
        return torch.zeros(batch, self.in_channels, self.time_pad, *hw, device=device, dtype=dtype)

    def step(self, x: torch.Tensor, cache: Cache) -> torch.Tensor:
        """One frame (B, C_in, X, Y) -> one output frame (B, C_out, X, Y)."""
        if self.time_pad == 0:
            return super().forward(x[:, :, None])[:, :, 0]
        window = torch.cat([cache[self.state_key], x[:, :, None]], dim=2)  # (B, C, k_t, X, Y)
        cache[self.state_key] = window[:, :, 1:]
        return super().forward(window)[:, :, 0]


class HSTABranch(nn.Module):
    """One window: Y1 = ReLU(conv1(BN(x))); Y2 = ReLU(conv2(Y1) + x)."""

    def __init__(self, dim: int, kernel1: Tuple[int, int, int], kernel2: Tuple[int, int, int]):
        super().__init__()
        self.norm = nn.BatchNorm3d(dim)
        self.conv1 = CausalConv3d(dim, dim, kernel1)
        self.conv2 = CausalConv3d(dim, dim, kernel2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.conv1(self.norm(x)))
        return F.relu(self.conv2(y) + x)

    def step(self, x: torch.Tensor, cache: Cache) -> torch.Tensor:
        y = F.relu(self.conv1.step(self.norm(x[:, :, None])[:, :, 0], cache))
        return F.relu(self.conv2.step(y, cache) + x)


class HSTA(nn.Module):
    """Long- and short-term causal windows on the same input, concatenated and fused.

    With every temporal kernel set to 1 the same module is a purely per-frame spatial
    aggregation block; the `ccsa-only` and `occworld` variants use it that way.
    """

    def __init__(self, dim: int, long_kernel=(7, 1, 1), short_kernels=((3, 7, 7), (3, 3, 3))):
        super().__init__()
        self.long = HSTABranch(dim, long_kernel, long_kernel)
        self.short = HSTABranch(dim, short_kernels[0], short_kernels[1])
        self.fuse = nn.Conv3d(2 * dim, dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fuse(torch.cat([self.long(x), self.short(x)], dim=1))

    def step(self, x: torch.Tensor, cache: Cache) -> torch.Tensor:
        y = torch.cat([self.long.step(x, cache), self.short.step(x, cache)], dim=1)
        return self.fuse(y[:, :, None])[:, :, 0]
