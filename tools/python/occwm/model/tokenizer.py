"""Stage 1: the occupancy scene tokenizer, a VQ-VAE over BEV-folded class embeddings.

    labels (B, X=60, Y=60, Z=36) uint8, 0..11 and 255 unknown
      -> class embedding per voxel (13 entries: 12 classes + "unknown"), D dims
      -> fold height into channels: (B, Z*D, X, Y), channel index = z * D + d
      -> encoder: conv3x3, ResBlocks @60, stride-2 conv3x3 -> 30x30, ResBlocks @30, GN, SiLU,
         conv1x1 to code_dim                                           z_e (B, 64, 30, 30)
      -> codebook (512 x 64): nearest code, straight-through           z_q, tokens (B, 30, 30)
      -> decoder: conv3x3, ResBlocks @30, nearest 2x upsample + conv3x3 -> 60x60, ResBlocks @60,
         GN, SiLU, conv1x1 to Z*D' channels, unfold to (B, X, Y, Z, D')
      -> classifier: one linear D' -> 12 shared by every voxel        logits (B, 12, X, Y, Z)

Decisions (the paper gives only "class embeddings concatenated over height, 2D conv encoder,
2x downsampling, 512 x 64 codebook, 2D conv decoder"):
- "Unknown" (255) is a 13th input embedding: the encoder sees what was not observed instead of
  mistaking it for empty; the decoder and every forecast predict only the 12 real classes, and
  the losses ignore unknown voxels.
- Output: a per-voxel linear D' -> 12 shared over all voxels (not OccWorld's weight tying to the
  input embedding): it has its own bias for the heavy class imbalance, and the input table keeps
  its "unknown" row without it leaking into the outputs.
- Upsampling is nearest-neighbour: exact and trivial to match in the C++ runtime.
- GroupNorm everywhere: batch-independent, identical in training and inference.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .blocks import ResBlock2d
from .config import TokenizerConfig
from .quantizer import QuantizerOutput, VectorQuantizer


class ClassEmbedding(nn.Module):
    """Per-voxel class embedding with an extra row for unknown, folded into BEV channels."""

    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        self.num_classes = cfg.num_classes
        self.unknown_label = cfg.unknown_label
        self.embedding = nn.Embedding(cfg.num_input_embeddings, cfg.class_embed_dim)

    def input_indices(self, labels: torch.Tensor) -> torch.Tensor:
        """uint8/int labels -> int64 embedding rows: 0..11 unchanged, 255 -> 12."""
        idx = labels.long()
        unknown = idx == self.unknown_label
        if bool(((idx < 0) | (idx >= self.num_classes)).logical_and(~unknown).any()):
            raise ValueError("labels must be 0..11 or 255")
        return torch.where(unknown, torch.full_like(idx, self.num_classes), idx)

    def forward(self, labels: torch.Tensor) -> torch.Tensor:
        b, x, y, z = labels.shape
        e = self.embedding(self.input_indices(labels))  # (B, X, Y, Z, D)
        return e.permute(0, 3, 4, 1, 2).reshape(b, z * e.shape[-1], x, y)  # channel = z*D + d


class Encoder(nn.Module):
    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        c1, c2 = cfg.channels
        z = cfg.grid[2]
        self.conv_in = nn.Conv2d(z * cfg.class_embed_dim, c1, 3, padding=1)
        self.res_full = nn.ModuleList(ResBlock2d(c1, cfg.num_groups) for _ in range(cfg.num_res_blocks))
        self.down = nn.Conv2d(c1, c2, 3, stride=2, padding=1)  # 60 -> 30
        self.res_half = nn.ModuleList(ResBlock2d(c2, cfg.num_groups) for _ in range(cfg.num_res_blocks))
        self.norm_out = nn.GroupNorm(cfg.num_groups, c2, eps=1e-6)
        self.conv_out = nn.Conv2d(c2, cfg.code_dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.conv_in(x)
        for blk in self.res_full:
            x = blk(x)
        x = self.down(x)
        for blk in self.res_half:
            x = blk(x)
        return self.conv_out(F.silu(self.norm_out(x)))


class Decoder(nn.Module):
    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        c1, c2 = cfg.channels
        self.grid = cfg.grid
        self.voxel_dim = cfg.decoder_voxel_dim
        self.conv_in = nn.Conv2d(cfg.code_dim, c2, 3, padding=1)
        self.res_half = nn.ModuleList(ResBlock2d(c2, cfg.num_groups) for _ in range(cfg.num_res_blocks))
        self.up = nn.Conv2d(c2, c1, 3, padding=1)  # applied after a nearest 2x upsample
        self.res_full = nn.ModuleList(ResBlock2d(c1, cfg.num_groups) for _ in range(cfg.num_res_blocks))
        self.norm_out = nn.GroupNorm(cfg.num_groups, c1, eps=1e-6)
        self.conv_out = nn.Conv2d(c1, cfg.grid[2] * cfg.decoder_voxel_dim, 1)
        self.classifier = nn.Linear(cfg.decoder_voxel_dim, cfg.num_classes)

    def forward(self, z_q: torch.Tensor) -> torch.Tensor:
        x = self.conv_in(z_q)
        for blk in self.res_half:
            x = blk(x)
        x = self.up(F.interpolate(x, scale_factor=2, mode="nearest"))
        for blk in self.res_full:
            x = blk(x)
        x = self.conv_out(F.silu(self.norm_out(x)))  # (B, Z*D', X, Y), channel = z*D' + d
        b, _, nx, ny = x.shape
        x = x.view(b, self.grid[2], self.voxel_dim, nx, ny).permute(0, 3, 4, 1, 2)  # (B, X, Y, Z, D')
        return self.classifier(x).permute(0, 4, 1, 2, 3).contiguous()  # (B, 12, X, Y, Z)


@dataclass
class TokenizerOutput:
    logits: torch.Tensor  # (B, 12, X, Y, Z)
    quant: QuantizerOutput


class OccTokenizer(nn.Module):
    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        self.cfg = cfg
        self.class_embed = ClassEmbedding(cfg)
        self.encoder = Encoder(cfg)
        self.codebook = VectorQuantizer(cfg.codebook_size, cfg.code_dim, cfg.commitment_beta,
                                        cfg.usage_decay, cfg.dead_code_threshold)
        self.decoder = Decoder(cfg)
        self.initialize_weights()

    def initialize_weights(self) -> None:
        # Convs keep PyTorch's default (Kaiming-uniform); GroupNorm starts as identity.
        nn.init.normal_(self.class_embed.embedding.weight, std=1.0)
        nn.init.xavier_uniform_(self.decoder.classifier.weight)
        nn.init.zeros_(self.decoder.classifier.bias)
        self.codebook.initialize_weights()

    def encode(self, labels: torch.Tensor) -> torch.Tensor:
        """labels (B, X, Y, Z) -> continuous encoder output z_e (B, code_dim, X/2, Y/2)."""
        return self.encoder(self.class_embed(labels))

    @torch.no_grad()
    def tokenize(self, labels: torch.Tensor) -> torch.Tensor:
        """labels (B, X, Y, Z) -> token indices (B, X/2, Y/2) int64."""
        z_e = self.encode(labels)
        b, d, h, w = z_e.shape
        return self.codebook.nearest(z_e.permute(0, 2, 3, 1).reshape(-1, d)).view(b, h, w)

    def decode(self, z_q: torch.Tensor) -> torch.Tensor:
        return self.decoder(z_q)

    def decode_tokens(self, indices: torch.Tensor) -> torch.Tensor:
        """token indices (B, H, W) -> class logits (B, 12, X, Y, Z)."""
        return self.decoder(self.codebook.lookup(indices))

    def forward(self, labels: torch.Tensor) -> TokenizerOutput:
        quant = self.codebook(self.encode(labels))
        return TokenizerOutput(logits=self.decoder(quant.z_q), quant=quant)
