"""Occupancy forecasting metrics, matching runtime/include/occwm/metrics.h exactly.

- A C x C confusion matrix (GT label x predicted label over 0..C-1; C = the class count of the
  table scored: 12 for the standard table, 13 with the people track's person, at most
  MAX_CLASSES), accumulated over the whole evaluated set, not averaged per frame.
- Voxels whose ground truth is 255 (unknown) are excluded; so are voxels outside the optional
  mask (mask != 0 counts).
- A predicted 255 counts as empty (forecasts have no "unknown" class).
- IoU is the geometric occupied (any class 1..C-1) versus empty (0) IoU.
- Per-class IoU for classes 1..C-1; a class with TP + FP + FN == 0 is absent: NaN here (None in
  as_dict()/JSON), left out of the mIoU mean, never scored 1.0. mIoU is NaN if every class is
  absent, IoU is NaN if nothing is occupied in either GT or prediction.

Counts are exact integers (uint64) and the scores are computed with the same double-precision
operations in the same order as the C++ code, so both give identical numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occwm.classes import EMPTY, MAX_CLASSES, NUM_CLASSES, UNKNOWN, class_names, valid_labels

__all__ = ["Confusion", "Scores", "score"]


def _flat_u8(a, what: str) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype != np.uint8:
        if a.dtype.kind not in "iub" or (a.size and (a.min() < 0 or a.max() > 255)):
            raise ValueError(f"metrics: {what} must hold uint8 labels, got {a.dtype}")
        a = a.astype(np.uint8)
    return a.reshape(-1)


class Confusion:
    """counts[gt, pred] over labels 0..classes-1, uint64 (classes x classes).

    Confusion(classes=12): the class count of the table scored (2..MAX_CLASSES; occwm::Confusion)."""

    def __init__(self, classes: int = NUM_CLASSES, counts=None):
        classes = int(classes)
        if classes < 2 or classes > MAX_CLASSES:
            raise ValueError(f"metrics: {classes} classes, expected 2..{MAX_CLASSES}")
        self.classes = classes
        if counts is None:
            counts = np.zeros((classes, classes), dtype=np.uint64)
        counts = np.asarray(counts, dtype=np.uint64)
        if counts.shape != (classes, classes):
            raise ValueError(f"metrics: counts have shape {counts.shape}, expected {(classes, classes)}")
        self.counts = counts.copy()

    def __repr__(self) -> str:
        return f"Confusion(classes={self.classes}, total={self.total()})"

    def add(self, gt, pred, mask=None) -> "Confusion":
        """Adds one frame (any shape; gt, pred and mask must have the same number of voxels).
        Raises ValueError on a size mismatch or on labels outside 0..classes-1 / 255 (checked
        over all voxels, masked or not, as the C++ code does)."""
        n = self.classes
        g = _flat_u8(gt, "ground truth")
        p = _flat_u8(pred, "prediction")
        if g.size != p.size:
            raise ValueError(f"metrics: ground truth has {g.size} voxels, prediction {p.size}")
        m = None
        if mask is not None:
            m = np.asarray(mask).reshape(-1)
            if m.size != g.size:
                raise ValueError(f"metrics: mask has {m.size} voxels, ground truth {g.size}")
        valid = valid_labels(n)
        bad = ~(valid[g] & valid[p])
        if bad.any():
            i = int(np.argmax(bad))
            v = int(p[i]) if valid[g[i]] else int(g[i])
            raise ValueError(
                f"metrics: label {v} at voxel {i} is not a class (0..{n - 1}) or unknown (255)"
            )
        keep = g != UNKNOWN
        if m is not None:
            keep &= m != 0
        gk = g[keep].astype(np.int64)
        pk = p[keep].astype(np.int64)
        pk[pk == UNKNOWN] = EMPTY
        local = np.bincount(gk * n + pk, minlength=n * n)
        self.counts += local.reshape(n, n).astype(np.uint64)
        return self

    def merge(self, other: "Confusion") -> "Confusion":
        """Adds the counts; an empty confusion takes the other's class count. Raises ValueError
        when both hold counts of different class counts (Confusion::merge)."""
        if other.classes != self.classes:
            if other.total() == 0:
                return self
            if self.total() != 0:
                raise ValueError(f"metrics: merging counts of {other.classes} classes into "
                                 f"counts of {self.classes}")
            self.classes = other.classes
            self.counts = np.zeros((other.classes, other.classes), dtype=np.uint64)
        self.counts += other.counts
        return self

    def total(self) -> int:
        return int(self.counts.sum(dtype=np.uint64))

    def __eq__(self, other) -> bool:
        return (isinstance(other, Confusion) and self.classes == other.classes
                and np.array_equal(self.counts, other.counts))


@dataclass
class Scores:
    iou: float  # geometric, in [0, 1]; NaN when undefined
    miou: float  # mean over present classes; NaN when none is present
    per_class: list[float]  # index c-1 for class c (1..classes-1); NaN when absent
    present: list[bool]
    voxels: int  # voxels counted (GT known, inside the region)
    classes: int = NUM_CLASSES  # the class count scored (per_class holds classes - 1 entries)

    @property
    def names(self) -> tuple[str, ...]:
        """The semantic classes' names, 1..classes-1 (person for 12)."""
        return class_names(self.classes)

    def per_class_by_name(self) -> dict[str, float | None]:
        return {n: (v if p else None) for n, v, p in zip(self.names, self.per_class, self.present)}

    def as_dict(self, percent: bool = True) -> dict:
        """JSON-ready: absent/undefined values are None. percent=True scales to 0-100 (the
        units `occwm eval --json` reports)."""
        k = 100.0 if percent else 1.0

        def num(v: float):
            return None if math.isnan(v) else v * k

        return {
            "units": "percent" if percent else "fraction",
            "iou": num(self.iou),
            "miou": num(self.miou),
            "per_class_iou": {
                n: (num(v) if p else None)
                for n, v, p in zip(self.names, self.per_class, self.present)
            },
            "voxels": self.voxels,
        }


def score(c: Confusion) -> Scores:
    classes = c.classes
    counts = [[int(v) for v in row] for row in c.counts]
    tp = fp = fn = 0
    for g in range(classes):
        for p in range(classes):
            go, po = g != EMPTY, p != EMPTY
            if go and po:
                tp += counts[g][p]
            elif not go and po:
                fp += counts[g][p]
            elif go and not po:
                fn += counts[g][p]
    geo = tp + fp + fn
    iou = math.nan if geo == 0 else float(tp) / float(geo)
    per_class, present = [], []
    total = 0.0
    n = 0
    for cls in range(1, classes):
        ctp = counts[cls][cls]
        cfp = sum(counts[o][cls] for o in range(classes) if o != cls)
        cfn = sum(counts[cls][o] for o in range(classes) if o != cls)
        den = ctp + cfp + cfn
        present.append(den > 0)
        if den > 0:
            v = float(ctp) / float(den)
            per_class.append(v)
            total += v
            n += 1
        else:
            per_class.append(math.nan)
    miou = math.nan if n == 0 else total / n
    return Scores(iou, miou, per_class, present, c.total(), classes)
