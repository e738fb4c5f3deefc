"""Vector quantizer of the scene tokenizer: a 512 x 64 codebook with a straight-through estimator.

Nearest-code lookup uses squared Euclidean distance, ties resolved to the lowest code index
(torch.argmin's rule; the C++ runtime must resolve ties the same way).

Losses (van den Oord et al., VQ-VAE):
    codebook   = || sg[z_e] - e ||^2   moves the codes towards the encoder outputs
    commitment = || z_e - sg[e] ||^2   keeps the encoder close to its codes (weight beta)
    embedding loss = codebook + beta * commitment   (the paper's L_embed)

Usage statistics: `perplexity` (exp of the entropy of the batch's code histogram; 512 = all
codes equally used, 1 = collapse) and `codes_used` per batch; plus an EMA of per-code
assignment counts (`usage`, updated in training mode only) from which `dead_codes()` counts
codes used less than `dead_code_threshold` times per batch on average.

Dead-code restart (`restart_dead_codes`): the trainer may call it every few hundred steps with
a batch of encoder outputs; each dead code is moved onto a randomly chosen encoder output of
that batch (plus small noise so restarted codes do not coincide) and its usage counter is reset
to the average, so it is not restarted again straight away. It is never called by forward();
the restart is part of the training recipe, not of the model.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F


@dataclass
class QuantizerOutput:
    z_q: torch.Tensor  # (B, D, H, W) quantized, with straight-through gradient to z_e
    indices: torch.Tensor  # (B, H, W) int64 code indices
    loss: torch.Tensor  # embedding loss = codebook + beta * commitment
    codebook_loss: torch.Tensor
    commitment_loss: torch.Tensor
    perplexity: torch.Tensor
    codes_used: int


class VectorQuantizer(nn.Module):
    def __init__(self, num_codes: int = 512, code_dim: int = 64, beta: float = 0.25,
                 usage_decay: float = 0.99, dead_code_threshold: float = 0.03):
        super().__init__()
        self.num_codes = num_codes
        self.code_dim = code_dim
        self.beta = beta
        self.usage_decay = usage_decay
        self.dead_code_threshold = dead_code_threshold
        self.embedding = nn.Embedding(num_codes, code_dim)
        # Training statistics only: not part of the exported model.
        self.register_buffer("usage", torch.ones(num_codes), persistent=False)
        self.initialize_weights()

    def initialize_weights(self) -> None:
        # VQ-VAE's uniform(-1/K, 1/K): small codes that the codebook loss pulls onto the data.
        nn.init.uniform_(self.embedding.weight, -1.0 / self.num_codes, 1.0 / self.num_codes)

    def nearest(self, z_flat: torch.Tensor) -> torch.Tensor:
        """(N, D) vectors -> (N,) index of the nearest code (lowest index on ties)."""
        e = self.embedding.weight
        # ||z||^2 is the same for every code, so it does not change the argmin.
        d = (e * e).sum(1)[None, :] - 2.0 * z_flat @ e.t()
        return d.argmin(dim=1)

    def lookup(self, indices: torch.Tensor) -> torch.Tensor:
        """(B, H, W) indices -> (B, D, H, W) code vectors."""
        return self.embedding(indices).permute(0, 3, 1, 2).contiguous()

    def forward(self, z_e: torch.Tensor) -> QuantizerOutput:
        b, d, h, w = z_e.shape
        z_flat = z_e.permute(0, 2, 3, 1).reshape(-1, d)
        with torch.no_grad():
            idx = self.nearest(z_flat)
        e = self.embedding(idx)
        codebook_loss = F.mse_loss(e, z_flat.detach())
        commitment_loss = F.mse_loss(z_flat, e.detach())
        # Straight-through: forward value is e, gradient w.r.t. z_e is the identity.
        z_q_flat = z_flat + (e - z_flat).detach()
        z_q = z_q_flat.view(b, h, w, d).permute(0, 3, 1, 2).contiguous()
        counts = torch.bincount(idx, minlength=self.num_codes).to(z_e.dtype)
        if self.training:
            with torch.no_grad():
                self.usage.mul_(self.usage_decay).add_(counts.to(self.usage.dtype), alpha=1 - self.usage_decay)
        return QuantizerOutput(
            z_q=z_q,
            indices=idx.view(b, h, w),
            loss=codebook_loss + self.beta * commitment_loss,
            codebook_loss=codebook_loss,
            commitment_loss=commitment_loss,
            perplexity=perplexity(counts),
            codes_used=int((counts > 0).sum()),
        )

    def dead_codes(self) -> int:
        return int((self.usage < self.dead_code_threshold).sum())

    @torch.no_grad()
    def restart_dead_codes(self, z_e: torch.Tensor, noise: float = 1e-3,
                           generator: torch.Generator | None = None) -> int:
        """Move every dead code onto a random encoder output of `z_e` (B, D, H, W). Returns the count."""
        dead = (self.usage < self.dead_code_threshold).nonzero().flatten()
        if dead.numel() == 0:
            return 0
        z_flat = z_e.permute(0, 2, 3, 1).reshape(-1, self.code_dim)
        pick = torch.randint(0, z_flat.shape[0], (dead.numel(),), generator=generator, device=z_flat.device)
        new = z_flat[pick] + noise * torch.randn(dead.numel(), self.code_dim, generator=generator,
                                                 device=z_flat.device, dtype=z_flat.dtype)
        self.embedding.weight[dead] = new.to(self.embedding.weight.dtype)
        self.usage[dead] = self.usage.mean()
        return int(dead.numel())


def perplexity(counts: torch.Tensor) -> torch.Tensor:
    """exp(entropy) of a code histogram: the effective number of codes in use."""
    p = counts / counts.sum().clamp_min(1)
    return torch.exp(-(p * torch.log(p.clamp_min(1e-12))).sum())
