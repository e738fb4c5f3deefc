"""Dataset statistics of occupancy sequences, the Python twin of `occwm stats` (tools/eval/stats.cpp).

    /usr/bin/python3 -m occwm.stats DIR_OR_FILE... [--json]

Fractions are 0..1 (None where the denominator is zero); camera motion is measured between
consecutive frames (file order) within each sequence. The class shares and the missing classes
cover classes 1..C-1 of the largest class table seen (C = 13 with the people track's person). The JSON keys are those of
`occwm stats --json`, with the same meaning: "observation" (frames with observed labels, their
known fraction, and the observation scored against the ground truth with occwm.metrics, whole
and inside the in-view mask, fractions) and "odometry_drift" (the mean error of the believed
camera motion against the true one, between consecutive frames and over 16 frames, for pairs
ending at a frame with an observed pose) are null for files without an observation channel.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from occwm import metrics
from occwm.classes import MAX_CLASSES, NUM_CLASSES, SEMANTIC_NAMES, UNKNOWN, class_entry
from occwm.sequence import (
    FormatError,
    Frame,
    Sequence,
    class_count,
    list_sequence_files,
    observed_cam_to_world,
    read_sequence,
)

# The real Occ-ScanNet statistics (docs/real-data-facts.md), fractions.
REAL_UNKNOWN_FRACTION = 0.599
REAL_EMPTY_FRACTION_OF_KNOWN = 0.941
REAL_CLASS_SHARE = dict(
    zip(
        SEMANTIC_NAMES,
        (0.004, 0.223, 0.204, 0.017, 0.109, 0.053, 0.069, 0.117, 0.001, 0.154, 0.049),
    )
)


def _ratio(a: int, b: int) -> float:
    return math.nan if b == 0 else float(a) / float(b)


def _none_if_nan(v: float):
    return None if math.isnan(v) else v


@dataclass
class DatasetStats:
    sequences: int = 0
    frames: int = 0
    voxels: int = 0
    classes: int = NUM_CLASSES  # the largest class table seen
    class_voxels: list[int] = field(default_factory=lambda: [0] * MAX_CLASSES)  # label 0..31
    unknown: int = 0
    masked_frames: int = 0
    masked_voxels: int = 0
    in_view: int = 0
    in_view_known: int = 0
    motion_pairs: int = 0
    translation_sum_m: float = 0.0
    rotation_sum_deg: float = 0.0
    # The observation channel (format 1.2): frames with observed labels, their voxels and known
    # voxels, the observation scored against the ground truth (whole / inside the in-view mask).
    observed_frames: int = 0
    observed_voxels: int = 0
    observed_known: int = 0
    observed_vs_truth: metrics.Confusion = field(default_factory=metrics.Confusion)
    observed_vs_truth_in_view: metrics.Confusion = field(default_factory=metrics.Confusion)
    # Odometry drift: the error of the believed motion against the true one, between consecutive
    # frames and over 16 frames (pairs ending at a frame with an observed pose).
    drift_pairs: int = 0
    drift_translation_sum_m: float = 0.0
    drift_rotation_sum_deg: float = 0.0
    drift16_pairs: int = 0
    drift16_translation_sum_m: float = 0.0
    drift16_rotation_sum_deg: float = 0.0

    def merge(self, o: "DatasetStats") -> "DatasetStats":
        self.classes = max(self.classes, o.classes)
        if (self.observed_vs_truth.classes != o.observed_vs_truth.classes
                and self.observed_vs_truth.total() == 0 and o.observed_vs_truth.total() == 0):
            n = max(self.observed_vs_truth.classes, o.observed_vs_truth.classes)
            self.observed_vs_truth = metrics.Confusion(n)
            self.observed_vs_truth_in_view = metrics.Confusion(n)
        self.sequences += o.sequences
        self.frames += o.frames
        self.voxels += o.voxels
        self.class_voxels = [a + b for a, b in zip(self.class_voxels, o.class_voxels)]
        self.unknown += o.unknown
        self.masked_frames += o.masked_frames
        self.masked_voxels += o.masked_voxels
        self.in_view += o.in_view
        self.in_view_known += o.in_view_known
        self.motion_pairs += o.motion_pairs
        self.translation_sum_m += o.translation_sum_m
        self.rotation_sum_deg += o.rotation_sum_deg
        self.observed_frames += o.observed_frames
        self.observed_voxels += o.observed_voxels
        self.observed_known += o.observed_known
        self.observed_vs_truth.merge(o.observed_vs_truth)
        self.observed_vs_truth_in_view.merge(o.observed_vs_truth_in_view)
        self.drift_pairs += o.drift_pairs
        self.drift_translation_sum_m += o.drift_translation_sum_m
        self.drift_rotation_sum_deg += o.drift_rotation_sum_deg
        self.drift16_pairs += o.drift16_pairs
        self.drift16_translation_sum_m += o.drift16_translation_sum_m
        self.drift16_rotation_sum_deg += o.drift16_rotation_sum_deg
        return self

    @property
    def known(self) -> int:
        return self.voxels - self.unknown

    @property
    def occupied(self) -> int:
        return sum(self.class_voxels[1:])

    def unknown_fraction(self) -> float:
        return _ratio(self.unknown, self.voxels)

    def empty_fraction_of_known(self) -> float:
        return _ratio(self.class_voxels[0], self.known)

    def class_share_of_occupied(self, c: int) -> float:
        return _ratio(self.class_voxels[c], self.occupied)

    def classes_missing(self) -> list[str]:
        return [class_entry(c).name for c in range(1, self.classes) if self.class_voxels[c] == 0]

    def to_json(self) -> dict:
        return {
            "sequences": self.sequences,
            "frames": self.frames,
            "voxels": self.voxels,
            "unknown_fraction": _none_if_nan(self.unknown_fraction()),
            "empty_fraction_of_known": _none_if_nan(self.empty_fraction_of_known()),
            "occupied_fraction_of_known": _none_if_nan(_ratio(self.occupied, self.known)),
            "class_share_of_occupied": {
                class_entry(c).name: _none_if_nan(self.class_share_of_occupied(c))
                for c in range(1, self.classes)
            },
            "classes_missing": self.classes_missing(),
            "in_view": (
                {
                    "frames_with_mask": self.masked_frames,
                    "in_view_fraction": _none_if_nan(_ratio(self.in_view, self.masked_voxels)),
                    "known_fraction_in_view": _none_if_nan(
                        _ratio(self.in_view_known, self.in_view)
                    ),
                }
                if self.masked_frames > 0
                else None
            ),
            "mean_translation_m": _none_if_nan(
                math.nan if self.motion_pairs == 0 else self.translation_sum_m / self.motion_pairs
            ),
            "mean_rotation_deg": _none_if_nan(
                math.nan if self.motion_pairs == 0 else self.rotation_sum_deg / self.motion_pairs
            ),
            "observation": self._observation_json(),
            "odometry_drift": self._drift_json(),
            "units": "fractions (0..1); translation in metres, rotation in degrees, "
            "per consecutive frame pair",
        }

    def _observation_json(self):
        if self.observed_frames == 0:
            return None
        whole = metrics.score(self.observed_vs_truth)
        view = metrics.score(self.observed_vs_truth_in_view)
        return {
            "frames": self.observed_frames,
            "known_fraction": _none_if_nan(_ratio(self.observed_known, self.observed_voxels)),
            "iou": _none_if_nan(whole.iou),
            "miou": _none_if_nan(whole.miou),
            "iou_in_view": _none_if_nan(view.iou),
            "miou_in_view": _none_if_nan(view.miou),
        }

    def _drift_json(self):
        if self.drift_pairs == 0:
            return None

        def mean(total: float, n: int):
            return None if n == 0 else total / n

        return {
            "per_frame_translation_m": mean(self.drift_translation_sum_m, self.drift_pairs),
            "per_frame_rotation_deg": mean(self.drift_rotation_sum_deg, self.drift_pairs),
            "over_16_frames_translation_m": mean(self.drift16_translation_sum_m, self.drift16_pairs),
            "over_16_frames_rotation_deg": mean(self.drift16_rotation_sum_deg, self.drift16_pairs),
        }


def _angle_deg(r: np.ndarray) -> float:
    cosang = min(max((float(np.trace(r)) - 1.0) / 2.0, -1.0), 1.0)
    return math.acos(cosang) * 180.0 / math.pi


def _rigid_inverse(m: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    rt = m[:3, :3].T
    out[:3, :3] = rt
    out[:3, 3] = -rt @ m[:3, 3]
    return out


def _drift(a: Frame, b: Frame) -> tuple[float, float]:
    """The error of the believed motion from frame a to frame b against the true one:
    (translation in metres, rotation in degrees), as stats.cpp add_drift."""
    f64 = lambda m: np.asarray(m, dtype=np.float64)  # noqa: E731
    rel_true = _rigid_inverse(f64(a.cam_to_world)) @ f64(b.cam_to_world)
    rel_obs = _rigid_inverse(f64(observed_cam_to_world(a))) @ f64(observed_cam_to_world(b))
    err = _rigid_inverse(rel_true) @ rel_obs
    return float(np.linalg.norm(err[:3, 3])), _angle_deg(err[:3, :3])


def compute_stats(seq: Sequence) -> DatasetStats:
    s = DatasetStats(sequences=1)
    s.classes = class_count(seq)
    s.observed_vs_truth = metrics.Confusion(s.classes)
    s.observed_vs_truth_in_view = metrics.Confusion(s.classes)
    prev = None
    for t, f in enumerate(seq.frames):
        s.frames += 1
        s.voxels += int(f.labels.size)
        hist = np.bincount(f.labels.reshape(-1), minlength=256)
        for c in range(MAX_CLASSES):
            s.class_voxels[c] += int(hist[c])
        s.unknown += int(hist[UNKNOWN])
        if f.in_view is not None:
            s.masked_frames += 1
            s.masked_voxels += int(f.in_view.size)
            iv = f.in_view.reshape(-1)
            s.in_view += int(iv.sum())
            s.in_view_known += int((iv & (f.labels.reshape(-1) != UNKNOWN)).sum())
        if f.observed is not None:
            s.observed_frames += 1
            s.observed_voxels += int(f.observed.size)
            s.observed_known += int((f.observed.reshape(-1) != UNKNOWN).sum())
            s.observed_vs_truth.add(f.labels, f.observed)
            if f.in_view is not None:
                s.observed_vs_truth_in_view.add(f.labels, f.observed, f.in_view)
        if f.observed_cam_to_world is not None and t > 0:
            dt, dr = _drift(seq.frames[t - 1], f)
            s.drift_translation_sum_m += dt
            s.drift_rotation_sum_deg += dr
            s.drift_pairs += 1
            if t >= 16:
                dt, dr = _drift(seq.frames[t - 16], f)
                s.drift16_translation_sum_m += dt
                s.drift16_rotation_sum_deg += dr
                s.drift16_pairs += 1
        if prev is not None:
            a = prev.cam_to_world.astype(np.float64)
            b = f.cam_to_world.astype(np.float64)
            s.translation_sum_m += float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
            rel = a[:3, :3].T @ b[:3, :3]
            cosang = min(max((float(np.trace(rel)) - 1.0) / 2.0, -1.0), 1.0)
            s.rotation_sum_deg += math.acos(cosang) * 180.0 / math.pi
            s.motion_pairs += 1
        prev = f
    return s


def compute_stats_files(paths) -> DatasetStats:
    total = DatasetStats()
    for p in paths:
        total.merge(compute_stats(read_sequence(p)))
    return total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m occwm.stats", description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+", help=".occseq files or directories of them")
    ap.add_argument("--json", action="store_true", help="print JSON (default: a short summary)")
    args = ap.parse_args(argv)
    try:
        files = [f for p in args.paths for f in list_sequence_files(p)]
        st = compute_stats_files(files)
    except (FormatError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    j = st.to_json()
    if args.json:
        print(json.dumps(j, indent=2))
        return 0

    def pct(v):
        return "-" if v is None else f"{100 * v:.1f}"

    print(f"sequences {st.sequences}, frames {st.frames}, voxels {st.voxels}")
    print(f"unknown % of all voxels: {pct(j['unknown_fraction'])} (real {pct(REAL_UNKNOWN_FRACTION)})")
    print(
        f"empty % of known: {pct(j['empty_fraction_of_known'])} "
        f"(real {pct(REAL_EMPTY_FRACTION_OF_KNOWN)})"
    )
    for name, v in j["class_share_of_occupied"].items():
        print(f"  {name:10s} % of occupied: {pct(v):>5s} (real {pct(REAL_CLASS_SHARE.get(name))})")
    obs = j["observation"]
    if obs is not None:
        print(f"observation ({obs['frames']} frames): known % {pct(obs['known_fraction'])}, IoU / mIoU "
              f"vs ground truth {pct(obs['iou'])} / {pct(obs['miou'])}, in view "
              f"{pct(obs['iou_in_view'])} / {pct(obs['miou_in_view'])}")
    drift = j["odometry_drift"]
    if drift is not None:

        def num(v, f):
            return "-" if v is None else format(v, f)

        print(f"odometry drift per frame: {num(drift['per_frame_translation_m'], '.4f')} m / "
              f"{num(drift['per_frame_rotation_deg'], '.3f')} deg; over 16 frames: "
              f"{num(drift['over_16_frames_translation_m'], '.4f')} m / "
              f"{num(drift['over_16_frames_rotation_deg'], '.3f')} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
