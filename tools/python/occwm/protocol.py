"""The evaluation protocols' shared pieces in Python, the twins of the C++ tools/eval
(protocol.cpp, baselines.cpp, history_vote.cpp), numpy only:

- what a method is fed: each frame's observation channel (sequence format 1.2: observed labels
  and the believed poses; the ground truth where a frame has none), for history frames and for
  the pose of the frame to forecast; forecasts are scored against the ground-truth labels
  (`Scene.observed*` of occwm.train.data hold the fed arrays);
- region "unseen" (`unseen_mask`): the target voxels that no observed history frame of the
  window knows: each observed history frame's known/unknown map (observed label != 255)
  pose-warped (nearest voxel, the pose-warp arithmetic) into the target grid through the TRUE
  grid poses; in autoregressive rollouts the fed-back forecasts are not history;
- region "dynamic" (`dynamic_mask`): the target voxels where a person is in the target's ground
  truth, or was in any observed history frame's GROUND TRUTH (each such frame's person voxels
  pose-warped, nearest voxel, into the target grid through the true grid poses);
- the baselines copy-last, pose-warp, history-vote and motion (`BASELINES`), forecasting the
  labels the C++ baselines forecast, with the same double-precision operations in the same order
  (history-vote votes over the class table's classes; motion moves the people: motion.cpp);
- `evaluate_window`: one window of a protocol (history frames, steps, feedback) with a
  forecaster (reset / observe / forecast), exactly as protocol.cpp's evaluate_window.

A forecaster here: use_classes(count) (the class count of the data's table, before reset);
reset(dims, voxel_size); observe(labels, pose, predicted) with pose = (cam_to_world,
grid_to_world) 4x4 each; forecast(pose) -> (X, Y, Z) uint8 labels 0..count-1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from occwm import metrics
from occwm.classes import EMPTY, NUM_CLASSES, PERSON, UNKNOWN, class_count

FILL = EMPTY  # baselines.h kFillLabel: unknown and outside forecast as empty
# history-vote's codes for the standard table: the classes, then unknown and outside (for a table
# of C classes: C and C + 1)
NUM_CODES = NUM_CLASSES + 2
UNKNOWN_CODE, OUTSIDE_CODE = NUM_CLASSES, NUM_CLASSES + 1
REGIONS = ("whole", "view", "unseen", "dynamic")
# The regions scored against the window's observed history (not for --pred files or recon).
HISTORY_REGIONS = ("unseen", "dynamic")
MOTION_MATCH_M = 1.0  # motion: the farthest a person's centroid is matched, metres


@dataclass(frozen=True)
class ProtocolSpec:
    history: int
    steps: int
    feedback: bool

    @property
    def frames_needed(self) -> int:
        return self.history + self.steps


NEXT = ProtocolSpec(1, 16, False)
AUTOREGRESSIVE = ProtocolSpec(6, 6, True)
SPECS = {"next": NEXT, "autoregressive": AUTOREGRESSIVE}


# ---------------------------------------------------------------------------------------------
# Warps


def _mat(m) -> List[List[float]]:
    """A 4x4 pose (float32 or float64) as Python doubles, [row][col]."""
    a = np.asarray(m, dtype=np.float64).reshape(4, 4)
    return [[float(a[i, j]) for j in range(4)] for i in range(4)]


def _rigid_inverse(a: List[List[float]]) -> List[List[float]]:
    """geometry_eigen.h rigid_inverse (Eigen, double): R^T and -R^T t, the latter as Eigen's
    3-term dot product, x0 + (x1 + x2)."""
    inv = [[0.0] * 4 for _ in range(4)]
    for i in range(3):
        for j in range(3):
            inv[i][j] = a[j][i]
        x = [(-a[k][i]) * a[k][3] for k in range(3)]
        inv[i][3] = x[0] + (x[1] + x[2])
    inv[3][3] = 1.0
    return inv


def _pose_warp_transform(prev_g2w, next_g2w, voxel_size: float):
    """baselines.cpp pose_warp's m = rigid_inverse(prev) * next (Eigen, double) -> (r, t / s):
    rigid_inverse as _rigid_inverse; the 4x4 product's coefficients summed in order k = 0..3
    (Eigen's vectorised lazy product)."""
    a, b = _mat(prev_g2w), _mat(next_g2w)
    inv = _rigid_inverse(a)
    m = [[0.0] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(4):
            s = inv[i][0] * b[0][j]
            for k in range(1, 4):
                s = s + inv[i][k] * b[k][j]
            m[i][j] = s
    vs = float(np.float32(voxel_size))
    r = [[m[i][j] for j in range(3)] for i in range(3)]
    t = [m[i][3] / vs for i in range(3)]
    return r, t


def _relative_vote(a_g2w, b_g2w, voxel_size: float):
    """history_vote.cpp relative(): inv(a) b in double with plain left-to-right sums -> (r, t / s)."""
    a, b = _mat(a_g2w), _mat(b_g2w)
    inv = [[0.0] * 4 for _ in range(4)]
    for i in range(3):
        for j in range(3):
            inv[i][j] = a[j][i]
        inv[i][3] = -((a[0][i] * a[0][3] + a[1][i] * a[1][3]) + a[2][i] * a[2][3])
    inv[3][3] = 1.0
    out = [[0.0] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s = s + inv[i][k] * b[k][j]
            out[i][j] = s
    vs = float(np.float32(voxel_size))
    return [[out[i][j] for j in range(3)] for i in range(3)], [out[i][3] / vs for i in range(3)]


def _source_coords(r, t, dims) -> List[np.ndarray]:
    """Each target voxel centre in the source grid, in voxel units: per axis a,
    q_a = ((r[a][0] cx + r[a][1] cy) + t[a]) + r[a][2] cz, (X, Y, Z) float64 each."""
    nx, ny, nz = dims
    cx = (np.arange(nx, dtype=np.float64) + 0.5)[:, None, None]
    cy = (np.arange(ny, dtype=np.float64) + 0.5)[None, :, None]
    cz = (np.arange(nz, dtype=np.float64) + 0.5)[None, None, :]
    return [((r[a][0] * cx + r[a][1] * cy) + t[a]) + r[a][2] * cz for a in range(3)]


def pose_warp(prev, prev_g2w, next_g2w, voxel_size: float) -> np.ndarray:
    """The pose-warp baseline (baselines.cpp pose_warp): each next-grid voxel centre mapped into
    the previous grid through the grid poses takes the nearest previous voxel's label; unknown
    and outside -> empty."""
    prev = np.asarray(prev)
    dims = prev.shape
    r, t = _pose_warp_transform(prev_g2w, next_g2w, voxel_size)
    q = _source_coords(r, t, dims)
    inside = None
    flat = None
    for a in range(3):
        i = np.floor(q[a], out=q[a]).astype(np.int64)  # integral: the cast is exact in range
        ok = (i >= 0) & (i < dims[a])
        inside = ok if inside is None else inside & ok
        flat = i if flat is None else flat * dims[a] + i
    src = prev.reshape(-1)
    out = src[np.where(inside, flat, 0)]
    out[~inside | (out == UNKNOWN)] = FILL
    return out.astype(np.uint8, copy=False)


def copy_last(prev) -> np.ndarray:
    prev = np.asarray(prev)
    return np.where(prev == UNKNOWN, FILL, prev).astype(np.uint8)


def unseen_mask(history: Sequence[np.ndarray], history_g2w: Sequence, target_g2w,
                voxel_size: float) -> np.ndarray:
    """protocol.cpp unseen_mask: (X, Y, Z) uint8, 1 where no history frame knows the target voxel
    (each history frame's known map, labels != 255, pose-warped into the target grid through the
    grid poses given, is 0 or outside there)."""
    if len(history) != len(history_g2w):
        raise ValueError("unseen mask: history labels and poses differ in number")
    if not history:
        raise ValueError("unseen mask: no history frame")
    mask = np.ones(np.asarray(history[0]).shape, dtype=np.uint8)
    for lab, g in zip(history, history_g2w):
        known = (np.asarray(lab) != UNKNOWN).astype(np.uint8)
        mask[pose_warp(known, g, target_g2w, voxel_size) != 0] = 0
    return mask


def dynamic_mask(history: Sequence[np.ndarray], history_g2w: Sequence, target, target_g2w,
                 voxel_size: float) -> np.ndarray:
    """protocol.cpp dynamic_mask: (X, Y, Z) uint8, 1 where the target labels hold a person or
    where any history frame's person voxels land, pose-warped (nearest voxel) into the target
    grid through the grid poses given. Pass ground-truth labels (the region is where people
    are and were, not where the robot saw them)."""
    if len(history) != len(history_g2w):
        raise ValueError("dynamic mask: history labels and poses differ in number")
    target = np.asarray(target)
    mask = (target == PERSON).astype(np.uint8)
    for lab, g in zip(history, history_g2w):
        person = (np.asarray(lab) == PERSON).astype(np.uint8)
        if not person.any():
            continue
        mask |= pose_warp(person, g, target_g2w, voxel_size)
    return mask


def scene_dynamic_mask(scene, history: Sequence[int], target: int) -> np.ndarray:
    """dynamic_mask of a scene's target frame from the GROUND-TRUTH labels of its history frames
    (positions) and of the target, warped through the frames' true grid poses."""
    return dynamic_mask([scene.labels[h] for h in history], [scene.grid_to_world[h] for h in history],
                        scene.labels[target], scene.grid_to_world[target], scene.voxel_size)


def scene_unseen_mask(scene, history: Sequence[int], target: int) -> np.ndarray:
    """unseen_mask of a scene's target frame from the observed labels of its history frames
    (positions), warped through the frames' true grid poses."""
    return unseen_mask([scene.observed[h] for h in history], [scene.grid_to_world[h] for h in history],
                       scene.grid_to_world[target], scene.voxel_size)


def region_mask(scene, target: int, region: str, history: Optional[Sequence[int]] = None,
                cache: Optional[dict] = None):
    """The voxels a target frame is scored on: None (whole), its in-view mask (view), the unseen
    mask from the observed history frames (unseen; positions in `history`) or the dynamic mask
    (dynamic: people in the target and in those frames' ground truth). `cache`, a dict kept by
    the caller, holds the masks already computed (several methods scored on the same frames
    compute each once)."""
    if region == "whole":
        return None
    if region == "view":
        if scene.in_view is None:
            raise SystemExit(f"{scene.path}: --region view needs in-view masks on every frame")
        return scene.in_view[target]
    if region in HISTORY_REGIONS:
        if not history:
            raise ValueError(f"region {region} needs the window's observed history frames")
        make = scene_unseen_mask if region == "unseen" else scene_dynamic_mask
        if cache is None:
            return make(scene, history, target)
        key = (region, id(scene), target, tuple(history))
        if key not in cache:  # (the scene is kept with its mask, so that its id stays its own)
            cache[key] = (scene, make(scene, history, target))
        return cache[key][1]
    raise ValueError(f"unknown region {region!r} (choices: {', '.join(REGIONS)})")


# ---------------------------------------------------------------------------------------------
# Baselines


def _count(classes) -> int:
    """A class count from a count or a class table (entries with an .id)."""
    return int(classes) if isinstance(classes, (int, np.integer)) else class_count(classes)


class Forecaster:
    name = "?"
    classes = NUM_CLASSES

    def use_classes(self, classes) -> None:
        """The class count (or class table) of the data about to be evaluated; the protocol
        calls it before reset() (Forecaster::use_classes)."""
        self.classes = _count(classes)

    def reset(self, dims: Tuple[int, int, int], voxel_size: float) -> None:
        self.dims, self.voxel_size = tuple(dims), float(voxel_size)

    def observe(self, labels: np.ndarray, pose, predicted: bool = False) -> None:
        raise NotImplementedError

    def forecast(self, pose) -> np.ndarray:
        raise NotImplementedError


class _LastFrame(Forecaster):
    def reset(self, dims, voxel_size):
        super().reset(dims, voxel_size)
        self.last = None
        self.last_g2w = None

    def observe(self, labels, pose, predicted=False):
        labels = np.asarray(labels)
        if labels.shape != self.dims:
            raise ValueError(f"{self.name}: observation has shape {labels.shape}, grid {self.dims}")
        self.last = labels.copy()
        self.last_g2w = np.asarray(pose[1])

    def _require(self):
        if self.last is None:
            raise RuntimeError(f"{self.name}: forecast before any observation")


class CopyLast(_LastFrame):
    name = "copy-last"

    def forecast(self, pose):
        self._require()
        return copy_last(self.last)


class PoseWarp(_LastFrame):
    name = "pose-warp"

    def forecast(self, pose):
        self._require()
        return pose_warp(self.last, self.last_g2w, pose[1], self.voxel_size)


def _padded_codes(labels: np.ndarray, classes: int = NUM_CLASSES) -> np.ndarray:
    """Source codes 0..classes+1 of a frame (unknown = classes) with a border of outside
    (classes + 1), 2 voxels below and 3 above on every axis: every trilinear corner of a clamped
    index (-2 .. n + 2) falls inside."""
    codes = np.where(labels == UNKNOWN, classes, labels).astype(np.int64)
    return np.pad(codes, [(2, 3)] * 3, constant_values=classes + 1)


class HistoryVote(Forecaster):
    """history_vote.cpp: the last `history` observed frames (forecasts fed back are ignored),
    each source's trilinear class histogram at the warped voxel centre (corners summed in order,
    in double, then float), averaged over the sources, empty's weight x empty_scale (float),
    argmax over the table's classes (lowest class on ties), empty where no source knows the
    voxel."""

    name = "history-vote"

    def __init__(self, history: int = 16, empty_scale: float = 0.8):
        if history < 1:
            raise ValueError("history-vote: history must be >= 1")
        self.history, self.empty_scale = history, np.float32(empty_scale)

    def reset(self, dims, voxel_size):
        super().reset(dims, voxel_size)
        self.sources: List[Tuple[np.ndarray, np.ndarray]] = []  # newest first

    def observe(self, labels, pose, predicted=False):
        if predicted:
            return
        labels = np.asarray(labels)
        if labels.shape != self.dims:
            raise ValueError(f"history-vote: observation has shape {labels.shape}, grid {self.dims}")
        self.sources.insert(0, (_padded_codes(labels, self.classes), np.asarray(pose[1])))
        del self.sources[self.history:]

    def _histogram(self, codes: np.ndarray, r, t) -> np.ndarray:
        """(N, classes + 2) float64: the trilinear code histogram of one source (its padded
        codes) at every target voxel centre."""
        dims = self.dims
        n = int(np.prod(dims))
        q = _source_coords(r, t, dims)
        pdims = codes.shape
        base = None
        w1 = []
        for a in range(3):
            u = q[a] - 0.5
            f = np.floor(u)
            w1.append((u - f).reshape(-1))
            # clamp_index: v > -2 ? (v < n + 1 ? v : n + 1) : -2, then + 2 into the padding
            i = (np.minimum(np.maximum(f, -2.0), dims[a] + 1.0).astype(np.int64) + 2).reshape(-1)
            base = i if base is None else base * pdims[a] + i
        w0 = [1.0 - w for w in w1]
        flat_codes = codes.reshape(-1)
        ncodes = self.classes + 2
        ar = np.arange(0, ncodes * n, ncodes, dtype=np.int64)
        hist = np.zeros(ncodes * n, dtype=np.float64)
        for dx in (0, 1):
            wx = w1[0] if dx else w0[0]
            for dy in (0, 1):
                wxy = wx * (w1[1] if dy else w0[1])
                for dz in (0, 1):
                    wt = wxy * (w1[2] if dz else w0[2])
                    off = (dx * pdims[1] + dy) * pdims[2] + dz
                    idx = flat_codes[base + off] + ar
                    # One code per voxel and corner: no index repeats, so the corners add in
                    # C++'s order, the first onto 0.
                    hist[idx] += wt
        return hist.reshape(n, ncodes)

    def forecast(self, pose):
        if not self.sources:
            raise RuntimeError("history-vote: forecast before any observation")
        n = int(np.prod(self.dims))
        acc = np.zeros((n, self.classes), dtype=np.float64)
        for codes, g in self.sources:
            r, t = _relative_vote(g, pose[1], self.voxel_size)
            h = self._histogram(codes, r, t)[:, :self.classes]
            acc += h.astype(np.float32).astype(np.float64)
        count = len(self.sources)
        p = (acc if count == 1 else acc / count).astype(np.float32)
        known = (p > 0.0).any(axis=1)
        p[:, 0] = p[:, 0] * self.empty_scale
        best = np.argmax(p, axis=1)  # the first maximum: the lowest class on ties
        return np.where(known, best, EMPTY).astype(np.uint8).reshape(self.dims)


def _person_blobs(labels: np.ndarray, g2w, voxel_size: float):
    """motion.cpp person_blobs: the 26-connected components of person voxels of one frame, found
    in the C++ scan and stack order, as (points, centroid): the world centres of the voxels in
    the order visited ((N, 3) float64, grid_to_world x the voxel centre as Eigen sums it) and their
    mean (summed in that order, then divided)."""
    labels = np.asarray(labels)
    seeds = np.argwhere(labels == PERSON)
    if len(seeds) == 0:
        return []
    nx, ny, nz = labels.shape
    person = {(int(i), int(j), int(k)) for i, j, k in seeds}
    done = set()
    m = _mat(g2w)
    s = float(np.float32(voxel_size))
    blobs = []
    for seed in sorted(person):  # the (i, j, k) scan order
        if seed in done:
            continue
        done.add(seed)
        stack, visited = [seed], []
        while stack:
            c = stack.pop()
            visited.append(c)
            x0, y0, z0 = c
            for a in (-1, 0, 1):
                x = x0 + a
                if x < 0 or x >= nx:
                    continue
                for b in (-1, 0, 1):
                    y = y0 + b
                    if y < 0 or y >= ny:
                        continue
                    for d in (-1, 0, 1):
                        z = z0 + d
                        if z < 0 or z >= nz:
                            continue
                        w = (x, y, z)
                        if w in person and w not in done:
                            done.add(w)
                            stack.append(w)
        v = (np.asarray(visited, dtype=np.float64) + 0.5) * s
        pts = np.stack([((m[r][0] * v[:, 0] + m[r][1] * v[:, 1]) + m[r][2] * v[:, 2]) + m[r][3]
                        for r in range(3)], axis=1)
        # b.centroid += p from zero, in order (cumsum is sequential), then / size
        total = np.cumsum(np.vstack([np.zeros((1, 3)), pts]), axis=0)[-1]
        blobs.append((pts, total / float(len(pts))))
    return blobs


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """Eigen's (a - b).norm() of 3-vectors: sqrt((d0^2 + d1^2) + d2^2)."""
    d = [float(a[i]) - float(b[i]) for i in range(3)]
    return float(np.sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2]))


class Motion(Forecaster):
    """motion.cpp, the people-motion baseline: history-vote's forecast, and on top of it each
    person of the last observed frame (a 26-connected component of person voxels) moved on by the
    displacement of its centroid from the nearest-centroid component of the observed frame
    before it (within 1 m, both in the world through their grid poses; none: no move), the
    vertical part zeroed, written into the next grid as person. The vote's own person voxels
    stay (a frame sees only a person's near surface, which the vote over frames fills out).
    Forecasts fed back (predicted) are neither voted on nor moved. Without person voxels it
    forecasts exactly what history-vote does."""

    name = "motion"

    def __init__(self):
        self.vote = HistoryVote()

    def use_classes(self, classes) -> None:
        super().use_classes(classes)
        self.vote.use_classes(classes)

    def reset(self, dims, voxel_size):
        super().reset(dims, voxel_size)
        self.vote.reset(dims, voxel_size)
        self.last = self.before = None  # [labels, grid_to_world, person blobs] of observed frames
        self.seen = 0

    def observe(self, labels, pose, predicted=False):
        self.vote.observe(labels, pose, predicted)
        if predicted:
            return  # moves what it observed, not its own forecasts
        self.before = self.last
        self.last = [np.asarray(labels).copy(), np.asarray(pose[1]), None]
        self.seen += 1

    def _blobs_of(self, frame):
        if frame[2] is None:  # each frame's components found once (C++ finds them per forecast)
            frame[2] = _person_blobs(frame[0], frame[1], self.voxel_size)
        return frame[2]

    def forecast(self, pose):
        if self.seen == 0:
            raise RuntimeError("motion: forecast before any observation")
        out = self.vote.forecast(pose)
        now = self._blobs_of(self.last)
        if not now:
            return out
        prev = self._blobs_of(self.before) if self.seen >= 2 else []
        to_next = _rigid_inverse(_mat(pose[1]))
        s = float(np.float32(self.voxel_size))
        dims = out.shape
        for pts, centroid in now:
            shift = [0.0, 0.0, 0.0]
            best = MOTION_MATCH_M
            for _, c in prev:
                d = _distance(centroid, c)
                if d < best:
                    best = d
                    shift = [float(centroid[i]) - float(c[i]) for i in range(3)]
            v = (pts[:, 0] + shift[0], pts[:, 1] + shift[1], pts[:, 2])  # people walk on the floor
            idx = []
            for r in range(3):
                t = to_next[r]
                q = ((t[0] * v[0] + t[1] * v[1]) + t[2] * v[2]) + t[3]
                idx.append(np.floor(q / s))
            ok = np.ones(len(pts), dtype=bool)
            for a in range(3):
                ok &= (idx[a] >= 0) & (idx[a] < dims[a])
            out[idx[0][ok].astype(np.int64), idx[1][ok].astype(np.int64), idx[2][ok].astype(np.int64)] = PERSON
        return out


BASELINES = {"copy-last": CopyLast, "pose-warp": PoseWarp, "history-vote": HistoryVote,
             "motion": Motion}


def baseline(name: str) -> Forecaster:
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r} (choices: {', '.join(BASELINES)})")
    return BASELINES[name]()


# ---------------------------------------------------------------------------------------------
# The protocol


def evaluate_window(forecaster: Forecaster, scene, start: int, spec: ProtocolSpec,
                    regions: Sequence[str] = ("whole",),
                    mask_cache: Optional[dict] = None) -> Dict[str, List[metrics.Confusion]]:
    """protocol.cpp evaluate_window on frames start .. start + spec.frames_needed - 1 of a scene
    (occwm.train.data.Scene): the forecaster is fed the observed labels and poses of the history
    frames and the observed pose of each target; each forecast is scored against the target's
    ground truth in every region of `regions` -> {region: per-step confusions}. Feedback
    (autoregressive): each forecast is observed (predicted=True) at the target's observed pose;
    otherwise the target's observation is (and becomes history for regions unseen and dynamic).
    mask_cache: see region_mask."""
    need = spec.frames_needed
    if start < 0 or len(scene) - start < need:
        raise ValueError(f"{scene.path}: the window at {start} ({need} frames) runs past its {len(scene)} frames")
    for region in regions:
        if region not in REGIONS:
            raise ValueError(f"unknown region {region!r} (choices: {', '.join(REGIONS)})")
    classes = getattr(scene, "classes", NUM_CLASSES)
    out = {region: [metrics.Confusion(classes) for _ in range(spec.steps)] for region in regions}
    first = start + spec.history

    def pose(p):
        return (scene.observed_cam_to_world[p], scene.observed_grid_to_world[p])

    forecaster.use_classes(classes)
    forecaster.reset(tuple(scene.labels.shape[1:]), scene.voxel_size)
    observed = []
    for h in range(start, first):
        forecaster.observe(scene.observed[h], pose(h), False)
        observed.append(h)
    for s in range(spec.steps):
        pos = first + s
        pred = forecaster.forecast(pose(pos))
        for region in regions:
            out[region][s].add(scene.labels[pos], pred,
                               region_mask(scene, pos, region, observed, mask_cache))
        if s + 1 == spec.steps:
            break
        if spec.feedback:
            forecaster.observe(pred, pose(pos), True)
        else:
            forecaster.observe(scene.observed[pos], pose(pos), False)
            observed.append(pos)
    return out


def window_history(start: int, target: int, spec: ProtocolSpec) -> List[int]:
    """The observed history frames (positions) of a window's target: every frame before it
    (teacher forcing), or the window's history frames only (feedback: forecasts are not history)."""
    return list(range(start, start + spec.history if spec.feedback else target))
