"""The aligned world model's inputs, exactly (the runtime's twin; occwm.train.aligned_cache holds
the fast float32 version training uses).

For a forecast of the frame at grid pose G_next, each history frame (labels, G) is warped into
the next grid: the trilinear histogram of its codes around each next-grid voxel centre, codes
0..K-1 the classes, K unknown, K+1 outside the source grid (occwm.model.geo's warp with K
classes; the eval baseline history-vote's arithmetic: per frame in double, rounded to float,
accumulated in double over the frames newest first, divided by their count, rounded to float).

    vote     (K + 2, X, Y, Z)   mean of the frames' histograms
    newest   (K + 2, X, Y, Z)   the newest frame's own
    pooled   (2 (K + 2), X/2, Y/2, Z)   [vote, newest], mean over 2 x 2 voxels in x and y
"""
from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np
import torch

from .geo import source_coords

UNKNOWN_LABEL = 255


def _codes_at(labels: torch.Tensor, classes: int, ix, iy, iz) -> torch.Tensor:
    nx, ny, nz = labels.shape
    inside = (ix >= 0) & (iy >= 0) & (iz >= 0) & (ix < nx) & (iy < ny) & (iz < nz)
    flat = (ix.clamp(0, nx - 1) * ny + iy.clamp(0, ny - 1)) * nz + iz.clamp(0, nz - 1)
    v = labels.reshape(-1).long()[flat.reshape(-1)].reshape(flat.shape)
    v = torch.where(v == UNKNOWN_LABEL, torch.full_like(v, classes), v)
    return torch.where(inside, v, torch.full_like(v, classes + 1))


def code_histogram(labels, q: torch.Tensor, classes: int) -> torch.Tensor:
    """(K + 2, X, Y, Z) float32: the trilinear code histogram of `labels` (its values 0..K-1 or
    255) at source coordinates q (X, Y, Z, 3, voxel units, float64), computed in double."""
    lab = torch.as_tensor(np.asarray(labels))
    u = q - 0.5
    u0 = torch.floor(u)
    w1 = u - u0
    w0 = 1.0 - w1
    u0 = u0.long()
    hist = torch.zeros((classes + 2,) + tuple(q.shape[:3]), dtype=torch.float64)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = ((w1[..., 0] if dx else w0[..., 0]) * (w1[..., 1] if dy else w0[..., 1]) *
                     (w1[..., 2] if dz else w0[..., 2]))
                c = _codes_at(lab, classes, u0[..., 0] + dx, u0[..., 1] + dy, u0[..., 2] + dz)
                hist.scatter_add_(0, c[None], w[None])
    return hist.float()


def pool_xy(h: torch.Tensor, pool: int = 2) -> torch.Tensor:
    """(C, X, Y, Z) -> (C, X/pool, Y/pool, Z), the mean over pool x pool voxels in x and y."""
    c, nx, ny, nz = h.shape
    return h.view(c, nx // pool, pool, ny // pool, pool, nz).mean((2, 4))


def history_inputs(sources: Sequence[Tuple[np.ndarray, np.ndarray]], next_grid_to_world,
                   voxel_size: float, classes: int, pool: int = 2):
    """sources: (labels (X, Y, Z), grid_to_world 4x4) of the history frames, newest first ->
    pooled (2 (K + 2), X/pool, Y/pool, Z) and vote classes (K, X, Y, Z), float32."""
    if not sources:
        raise ValueError("aligned inputs: no history frame")
    dims = tuple(np.asarray(sources[0][0]).shape)
    hists = [code_histogram(lab, source_coords(g, next_grid_to_world, dims, voxel_size), classes)
             for lab, g in sources]
    acc = hists[0].double()
    for h in hists[1:]:
        acc = acc + h.double()
    vote = (acc / len(hists)).float()
    pooled = pool_xy(torch.cat([vote, hists[0]], 0), pool)
    return pooled, vote[:classes]
