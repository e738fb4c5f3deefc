"""Geometry-grounded forecast (variant `roboocc-geo`): warp the last frame into the next grid
through the known poses, then let a small full-resolution head correct it.

The next pose is known when a forecast is asked for, so most of the next frame is the last
frame seen from elsewhere: for every voxel (i, j, k) of the next grid, its centre
c = ((i + .5), (j + .5), (k + .5)) in voxel units is mapped into the last grid,

    q = (G_last^-1 G_next) (c s) / s        (G = grid_to_world, s = voxel size),

exactly as the pose-warp baseline does (tools/eval/baselines.cpp, docs/metrics.md). What the
warp cannot give is what the head learns: space that comes into view (no source), the aliasing
of thin surfaces between two unsnapped lattices (the sub-voxel position of q), and the class of
what lies behind what was seen.

Warp features of a next-grid voxel (computed, not learned; the runtime's warp kernel is the twin
of `warp_features`):
- `code`: the nearest source's class 0..11, SOURCE_UNKNOWN (12) when that source is 255,
  SOURCE_OUTSIDE (13) when q lies outside the last grid (the baseline fills both with empty);
- `soft`: the trilinear (8-corner) histogram of source codes around q, 14 channels summing to 1
  (corners outside the grid count as SOURCE_OUTSIDE);
- `offset`: q - floor(q) - 0.5, the position of the centre inside its source voxel, in [-.5, .5).

Head (GeoHead), channels-first here, channels-last in the runtime:
    x = [embed(code) (E), soft (14), offset (3), embed(token forecast class) (E, optional)]
    h = relu(W_in x + b)                      1x1x1 conv to `hidden`
    h = relu(h + W_d dw3x3x3_d(h) + b_d)      for each dilation d ('same' zero padding):
                                              a depthwise dilated conv, then a pointwise C x C
                                              ("separable", the default; "dense": a full conv)
    logits = W_out h + b + prior_scale * onehot(warp class)
With `history` > 1 the input histogram is the mean of the last `history` frames' histograms
(fuse_history), and with prior "soft" the last term is that fused histogram (empty share scaled
by `empty_scale`) instead of a one-hot: pose-warp's nearest source becomes a vote of every known
source seen from several lattices, which undoes most of the aliasing between unsnapped grids and
fills space the last frame did not see. With head_region "unknown" the head's logits decide only
where no frame of the history has a known source; elsewhere the prior alone does.
The last term is the pose-warp forecast itself (codes 12, 13 -> empty, the baseline's fill
rule) with a learned scale: with W_out zero-initialised the untrained head *is* pose-warp,
and training learns only corrections to it.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .config import GeoHeadConfig

NUM_CLASSES = 12
SOURCE_UNKNOWN = 12
SOURCE_OUTSIDE = 13
NUM_CODES = 14
UNKNOWN_LABEL = 255


# ---------------------------------------------------------------------------------------------
# The warp


def source_coords(last_grid_to_world, next_grid_to_world, dims: Tuple[int, int, int],
                  voxel_size: float) -> torch.Tensor:
    """(X, Y, Z, 3) float64: each next-grid voxel centre in the last grid, in voxel units.

    Computed like the C++ baseline: double precision, q = R c + t / s."""
    g0 = torch.as_tensor(np.asarray(last_grid_to_world, dtype=np.float32).astype(np.float64))
    g1 = torch.as_tensor(np.asarray(next_grid_to_world, dtype=np.float32).astype(np.float64))
    m = _rigid_inverse(g0) @ g1
    r, t = m[:3, :3], m[:3, 3] / float(np.float32(voxel_size))
    axes = [torch.arange(n, dtype=torch.float64) + 0.5 for n in dims]
    c = torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1)  # (X, Y, Z, 3)
    return c @ r.T + t


def _rigid_inverse(m: torch.Tensor) -> torch.Tensor:
    out = torch.eye(4, dtype=m.dtype)
    rt = m[:3, :3].T
    out[:3, :3] = rt
    out[:3, 3] = -rt @ m[:3, 3]
    return out


def _codes_at(labels: torch.Tensor, ix, iy, iz) -> torch.Tensor:
    """Source code (0..13) at integer voxel coordinates (any shape), outside -> 13."""
    nx, ny, nz = labels.shape
    inside = (ix >= 0) & (iy >= 0) & (iz >= 0) & (ix < nx) & (iy < ny) & (iz < nz)
    flat = (ix.clamp(0, nx - 1) * ny + iy.clamp(0, ny - 1)) * nz + iz.clamp(0, nz - 1)
    v = labels.reshape(-1).long()[flat.reshape(-1)].reshape(flat.shape)
    v = torch.where(v == UNKNOWN_LABEL, torch.full_like(v, SOURCE_UNKNOWN), v)
    return torch.where(inside, v, torch.full_like(v, SOURCE_OUTSIDE))


def warp_features(last_labels, q: torch.Tensor):
    """Warp features of one frame: last labels (X, Y, Z) (0..11, 255) and source coordinates q
    (X, Y, Z, 3) -> code (X, Y, Z) int64, soft (14, X, Y, Z) float32, offset (3, X, Y, Z)."""
    labels = torch.as_tensor(np.asarray(last_labels))
    f = torch.floor(q)
    fi = f.long()
    code = _codes_at(labels, fi[..., 0], fi[..., 1], fi[..., 2])
    offset = (q - f - 0.5).float().permute(3, 0, 1, 2).contiguous()
    # Trilinear over source centres: u = q - 0.5, corners floor(u) + {0, 1}.
    u = q - 0.5
    u0 = torch.floor(u)
    w1 = (u - u0)
    w0 = 1.0 - w1
    u0 = u0.long()
    soft = torch.zeros((NUM_CODES,) + tuple(q.shape[:3]), dtype=torch.float64)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = ((w1[..., 0] if dx else w0[..., 0]) * (w1[..., 1] if dy else w0[..., 1]) *
                     (w1[..., 2] if dz else w0[..., 2]))
                c = _codes_at(labels, u0[..., 0] + dx, u0[..., 1] + dy, u0[..., 2] + dz)
                soft.scatter_add_(0, c[None], w[None])
    return code, soft.float(), offset


def fuse_history(features):
    """Warp features of the history (newest first, each from warp_features) -> the head's input:
    the newest frame's code and offset, and the mean of the frames' trilinear histograms (in
    double, newest first, then float32), so that every known source seen in the history votes."""
    code, soft, offset = features[0]
    if len(features) == 1:
        return code, soft, offset
    acc = soft.double()
    for _, s, _ in features[1:]:
        acc = acc + s.double()
    return code, (acc / len(features)).float(), offset


def pose_warp_classes(code: torch.Tensor) -> torch.Tensor:
    """The pose-warp baseline from the warp codes: no source or unknown source -> empty."""
    return torch.where(code >= NUM_CLASSES, torch.zeros_like(code), code)


# ---------------------------------------------------------------------------------------------
# The head


class Pointwise(nn.Module):
    """A 1x1x1 conv, y = W x + b per voxel of (B, C, X, Y, Z), weight (out, in). Run as a 1x1
    conv2d over (X * Y, Z): PyTorch 1.13's CPU Conv3d takes a slow path for 1x1x1 kernels and
    its skinny matmuls are slower still; its 2D 1x1 convolution is fast."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(cout, cin))
        self.bias = nn.Parameter(torch.zeros(cout))
        nn.init.kaiming_uniform_(self.weight, a=5 ** 0.5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, nx, ny, nz = x.shape
        y = F.conv2d(x.reshape(b, c, nx * ny, nz), self.weight[:, :, None, None], self.bias)
        return y.view(b, -1, nx, ny, nz)


class GeoHead(nn.Module):
    def __init__(self, cfg: GeoHeadConfig):
        super().__init__()
        self.cfg = cfg
        self.code_embed = nn.Embedding(NUM_CODES, cfg.embed_dim)
        self.token_embed = nn.Embedding(NUM_CLASSES, cfg.embed_dim) if cfg.token_input else None
        self.proj_in = Pointwise(cfg.in_channels, cfg.hidden)
        if cfg.block not in ("separable", "dense"):
            raise ValueError(f"unknown geo head block {cfg.block!r}")
        groups = cfg.hidden if cfg.block == "separable" else 1
        self.convs = nn.ModuleList(
            nn.Conv3d(cfg.hidden, cfg.hidden, cfg.kernel, padding=d * (cfg.kernel // 2), dilation=d,
                      groups=groups, bias=cfg.block == "dense")
            for d in cfg.dilations)
        self.points = nn.ModuleList(Pointwise(cfg.hidden, cfg.hidden) for _ in cfg.dilations) \
            if cfg.block == "separable" else None
        self.proj_out = Pointwise(cfg.hidden, NUM_CLASSES)
        self.prior_scale = nn.Parameter(torch.tensor(float(cfg.prior_scale_init)))
        self.initialize_weights()

    def initialize_weights(self) -> None:
        nn.init.normal_(self.code_embed.weight, std=0.5)
        if self.token_embed is not None:
            nn.init.normal_(self.token_embed.weight, std=0.5)
        for c in [self.proj_in, *self.convs, *(self.points or [])]:
            fan_in = c.weight[0].numel()
            nn.init.normal_(c.weight, std=(2.0 / fan_in) ** 0.5)
            c.weight.data *= 0.5
            if c.bias is not None:
                nn.init.zeros_(c.bias)
        # Zero output: the untrained head forecasts exactly what pose-warp does.
        nn.init.zeros_(self.proj_out.weight)
        nn.init.zeros_(self.proj_out.bias)

    def forward(self, code: torch.Tensor, soft: torch.Tensor, offset: torch.Tensor,
                token_class: Optional[torch.Tensor] = None) -> torch.Tensor:
        """code (B, X, Y, Z) int64 0..13, soft (B, 14, X, Y, Z), offset (B, 3, X, Y, Z),
        token_class (B, X, Y, Z) int64 0..11 (token_input only) -> logits (B, 12, X, Y, Z)."""
        parts = [self.code_embed(code).permute(0, 4, 1, 2, 3), soft, offset]
        if self.token_embed is not None:
            if token_class is None:
                raise ValueError("this head takes the token forecast as an input")
            parts.append(self.token_embed(token_class).permute(0, 4, 1, 2, 3))
        h = F.relu(self.proj_in(torch.cat(parts, dim=1)))
        for i, conv in enumerate(self.convs):
            u = conv(h)
            if self.points is not None:
                u = self.points[i](u)
            h = F.relu(h + u)
        logits = self.proj_out(h)
        prior = self.prior(code, soft).to(h.dtype)
        if self.cfg.head_region == "unknown":
            known = soft[:, :NUM_CLASSES].sum(1, keepdim=True) > 0
            return torch.where(known, self.prior_scale * prior, logits)
        return logits + self.prior_scale * prior

    def prior(self, code: torch.Tensor, soft: torch.Tensor) -> torch.Tensor:
        """(B, 12, X, Y, Z): one-hot of the pose-warp class ("nearest") or the fused class
        histogram with its empty share scaled ("soft"; zero where no source is known)."""
        if self.cfg.prior == "nearest":
            return F.one_hot(pose_warp_classes(code), NUM_CLASSES).permute(0, 4, 1, 2, 3)
        scale = torch.ones(NUM_CLASSES, dtype=soft.dtype)
        scale[0] = self.cfg.empty_scale
        return soft[:, :NUM_CLASSES] * scale.view(1, -1, 1, 1, 1)

    def unknown_mask(self, soft: torch.Tensor) -> torch.Tensor:
        """(B, X, Y, Z) bool: voxels with no known source in the history."""
        return soft[:, :NUM_CLASSES].sum(1) <= 0
