"""Training objectives (the networks do not compute their own losses).

Stage 1 (tokenizer): cross-entropy + Lovasz-softmax + the quantizer's embedding loss, with
voxels labelled 255 (unknown) ignored by both per-voxel terms.
Stage 2 (world model): cross-entropy over the 512 codes of the next frame's tokens.

Lovasz-softmax (Berman, Triki, Blaschko, CVPR 2018). For a class c let fg_i = [y_i = c] and
m_i = |fg_i - p_i(c)| in [0, 1]. The Jaccard loss of a set S of mispredicted voxels is
    Delta(S) = 1 - |fg minus S| / |fg union S|
and loss_c is its Lovasz extension evaluated at m:
    sort m in decreasing order (permutation pi),
    g_k = Delta({pi_1..pi_k}) - Delta({pi_1..pi_{k-1}}),   loss_c = sum_k m_{pi_k} g_k
(equivalently the integral over theta in [0, 1] of Delta({i : m_i >= theta})). The loss is the
mean of loss_c over the classes present in the known ground truth, over all voxels of the batch
together. For a hard one-hot prediction m is 0/1 and loss_c = 1 - IoU_c exactly.
"""
from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F

from .tokenizer import TokenizerOutput

IGNORE = 255


def occupancy_ce(logits: torch.Tensor, labels: torch.Tensor, weight: Optional[torch.Tensor] = None,
                 ignore_index: int = IGNORE) -> torch.Tensor:
    """logits (B, K, X, Y, Z), labels (B, X, Y, Z) with `ignore_index` for unknown."""
    return F.cross_entropy(logits, labels.long(), weight=weight, ignore_index=ignore_index)


def lovasz_grad(fg_sorted: torch.Tensor) -> torch.Tensor:
    """Increments g_k of the Jaccard loss along errors sorted in decreasing order.

    fg_sorted: (N,) 0/1 float, ground-truth membership of the voxels in that order.
    """
    gts = fg_sorted.sum()
    # After the first k errors: intersection = fg not yet counted as error, union = fg + extra errors.
    intersection = gts - fg_sorted.cumsum(0)
    union = gts + (1.0 - fg_sorted).cumsum(0)
    jaccard = 1.0 - intersection / union
    if jaccard.numel() > 1:
        jaccard = torch.cat([jaccard[:1], jaccard[1:] - jaccard[:-1]])
    return jaccard


def lovasz_softmax_flat(probs: torch.Tensor, labels: torch.Tensor, classes: str = "present") -> torch.Tensor:
    """probs (N, K) softmax outputs, labels (N,) int64 in 0..K-1 (no ignored entries)."""
    if probs.numel() == 0:
        return probs.sum() * 0.0
    losses = []
    for c in range(probs.shape[1]):
        fg = (labels == c).to(probs.dtype)
        if classes == "present" and fg.sum() == 0:
            continue
        errors = (fg - probs[:, c]).abs()
        errors_sorted, perm = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, lovasz_grad(fg[perm])))
    if not losses:
        return probs.sum() * 0.0
    return torch.stack(losses).mean()


def lovasz_softmax(logits: torch.Tensor, labels: torch.Tensor, ignore_index: int = IGNORE,
                   classes: str = "present") -> torch.Tensor:
    """logits (B, K, ...) and labels (B, ...): Lovasz-softmax over all non-ignored voxels."""
    k = logits.shape[1]
    probs = torch.softmax(logits, dim=1).movedim(1, -1).reshape(-1, k)
    labels = labels.reshape(-1).long()
    keep = labels != ignore_index
    return lovasz_softmax_flat(probs[keep], labels[keep], classes)


def tokenizer_loss(out: TokenizerOutput, labels: torch.Tensor, w_ce: float = 1.0,
                   w_lovasz: float = 1.0, w_embed: float = 1.0,
                   class_weight: Optional[torch.Tensor] = None) -> dict:
    ce = occupancy_ce(out.logits, labels, class_weight)
    lov = lovasz_softmax(out.logits, labels)
    total = w_ce * ce + w_lovasz * lov + w_embed * out.quant.loss
    return {"loss": total, "ce": ce, "lovasz": lov, "embed": out.quant.loss}


def token_ce(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """World model: logits (B, 512, T, X, Y), targets (B, T, X, Y) = tokens of frames 1..T."""
    return F.cross_entropy(logits, targets.long())
