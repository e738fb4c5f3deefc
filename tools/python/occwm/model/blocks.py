"""Small building blocks shared by the tokenizer and the world model."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


class ResBlock2d(nn.Module):
    """Pre-activation residual block: GN -> SiLU -> conv3x3 -> GN -> SiLU -> conv3x3, + input.

    GroupNorm (not BatchNorm) so that a sample's output never depends on the rest of the batch,
    which keeps train and eval behaviour alike and the world model causal even while training.
    """

    def __init__(self, channels: int, num_groups: int = 8, eps: float = 1e-6):
        super().__init__()
        self.norm1 = nn.GroupNorm(num_groups, channels, eps=eps)
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.norm2 = nn.GroupNorm(num_groups, channels, eps=eps)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.conv2(F.silu(self.norm2(h)))
        return x + h
