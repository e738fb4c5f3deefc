"""Datasets over .occseq directories, and the stage-2 token cache.

Stage 1 (`FrameDataset`): every frame (or the first N of each scene, the paper's 16) of every
scene, held in memory as one uint8 array (the `mini` train split is 6,400 x 129,600 bytes =
0.83 GB); a sample is one (60, 60, 36) label grid.

Stage 2 (`WindowDataset`): windows of `window` (17) consecutive frames of cached tokens and pose
conditions; a sample is tokens (17, 30, 30) int64 and poses (16, 18) float32: inputs are
tokens[:16] with poses[:16], targets tokens[1:]. Per epoch each scene gives one window at a
random start (the paper's sampling, `windows="random"`), or every start on a stride
(`windows="all"`).

Token cache: the frozen tokenizer tokenises the split once; tokens (int16) and the per-frame pose
encodings (occwm.model.pose, t -> t+1) are saved to
    <cache_dir>/tokens-<key>.pt,   key = sha256(tokenizer hash, pose encoding, data files)
where the tokenizer hash covers its config and weights (common.state_dict_hash) and the data
part covers each file's name and content hash. A changed tokenizer or dataset gives a new key,
never a stale cache.

`EpochSampler` decides which samples a process sees at a global step: the permutation of epoch
e is drawn from (seed, e), the global batch of step s is a slice of it and each rank takes its
own part (DistributedSampler's sharding). Being a function of the step, it needs no state to
resume; random window starts are likewise drawn from (seed, epoch, scene).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np
import torch

from occwm import sequence as occseq
from occwm.model.pose import POSE_ENCODING, sequence_poses


# ---------------------------------------------------------------------------------------------
# Files


def split_files(data, split: str = "", max_scenes: int = 0) -> List[Path]:
    """Resolves --data like `occwm eval`: DIR/<split>/ when it is a directory, otherwise DIR's
    own .occseq files (or DIR itself if it is a file). Sorted by name."""
    d = Path(data)
    if split and (d / split).is_dir():
        d = d / split
    files = occseq.list_sequence_files(d)
    if not files:
        raise FileNotFoundError(f"{d}: no {occseq.EXTENSION} files")
    return files[:max_scenes] if max_scenes > 0 else files


def has_split(data, split: str) -> bool:
    return bool(split) and (Path(data) / split).is_dir()


@dataclass
class Scene:
    """One scene in memory. labels / cam_to_world / grid_to_world are the ground truth (what is
    trained on and scored against); observed / observed_cam_to_world / observed_grid_to_world are
    what a method is fed at evaluation (the observation channel of sequence format 1.2, per frame
    the ground truth where the frame has none: occwm.sequence.observed_labels and friends)."""

    scene_id: str
    path: Path
    labels: np.ndarray  # (T, X, Y, Z) uint8
    cam_to_world: np.ndarray  # (T, 4, 4) float64
    grid_to_world: np.ndarray  # (T, 4, 4) float64
    in_view: Optional[np.ndarray]  # (T, X, Y, Z) bool, or None when any frame lacks a mask
    frame_index: np.ndarray  # (T,) the frames' Frame::index
    observed: Optional[np.ndarray] = None  # (T, X, Y, Z) uint8; None: labels
    observed_cam_to_world: Optional[np.ndarray] = None  # (T, 4, 4) float64; None: cam_to_world
    observed_grid_to_world: Optional[np.ndarray] = None  # (T, 4, 4) float64; None: grid_to_world
    voxel_size: float = 0.08  # the grid's (float32 value, as a double)
    classes: int = 12  # the class count of the file's class table (13 with the people track's person)

    def __post_init__(self):
        if self.observed is None:
            self.observed = self.labels
        if self.observed_cam_to_world is None:
            self.observed_cam_to_world = self.cam_to_world
        if self.observed_grid_to_world is None:
            self.observed_grid_to_world = self.grid_to_world

    def __len__(self) -> int:
        return self.labels.shape[0]

    @property
    def has_observation(self) -> bool:
        """True when any frame's fed input differs in source from its ground truth."""
        return (self.observed is not self.labels or self.observed_cam_to_world is not self.cam_to_world
                or self.observed_grid_to_world is not self.grid_to_world)

    def poses(self) -> torch.Tensor:
        """(T-1, 18) float32 pose conditions: row t encodes frame t+1 relative to frame t (true poses)."""
        return sequence_poses(torch.from_numpy(self.cam_to_world), torch.from_numpy(self.grid_to_world)).float()

    def observed_poses(self) -> torch.Tensor:
        """poses() of the believed (observed) poses: what a method is conditioned on at evaluation."""
        return sequence_poses(torch.from_numpy(self.observed_cam_to_world),
                              torch.from_numpy(self.observed_grid_to_world)).float()


def read_scene(path, frames: int = 0) -> Scene:
    seq = occseq.read_sequence(path)
    fr = seq.frames[:frames] if frames > 0 else seq.frames
    masks = [f.in_view for f in fr]
    labels = np.stack([f.labels for f in fr])
    c2w = np.stack([f.cam_to_world for f in fr]).astype(np.float64)
    g2w = np.stack([f.grid_to_world for f in fr]).astype(np.float64)
    # The observation channel: arrays of their own only where some frame has one (else the
    # ground-truth arrays themselves, so a 1.1 file costs nothing extra).
    obs = (np.stack([occseq.observed_labels(f) for f in fr])
           if any(f.observed is not None for f in fr) else None)
    has_pose = any(f.observed_cam_to_world is not None for f in fr)
    oc2w = np.stack([occseq.observed_cam_to_world(f) for f in fr]).astype(np.float64) if has_pose else None
    og2w = np.stack([occseq.observed_grid_to_world(f) for f in fr]).astype(np.float64) if has_pose else None
    return Scene(
        scene_id=seq.scene_id or Path(path).stem,
        path=Path(path),
        labels=labels,
        cam_to_world=c2w,
        grid_to_world=g2w,
        in_view=np.stack(masks) if all(m is not None for m in masks) else None,
        frame_index=np.array([f.index for f in fr], dtype=np.int64),
        observed=obs,
        observed_cam_to_world=oc2w,
        observed_grid_to_world=og2w,
        voxel_size=float(np.float32(seq.grid.voxel_size)),
        classes=occseq.class_count(seq),
    )


def file_digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ---------------------------------------------------------------------------------------------
# Sampling


class EpochSampler:
    """Indices of the samples a rank trains on at a global step (see the module docstring).

    steps_per_epoch = n // global_batch (drop_last), at least 1; a dataset smaller than one
    global batch repeats its permutation to fill it.
    """

    def __init__(self, n: int, batch_size: int, seed: int, rank: int = 0, world_size: int = 1):
        if n <= 0:
            raise ValueError("empty dataset")
        self.n, self.batch_size, self.seed = n, batch_size, seed
        self.rank, self.world_size = rank, world_size
        self.global_batch = batch_size * world_size
        self.steps_per_epoch = max(1, n // self.global_batch)
        self._epoch, self._perm = -1, None

    def permutation(self, epoch: int) -> torch.Tensor:
        if epoch != self._epoch:
            g = torch.Generator().manual_seed(self.seed * 1_000_003 + epoch)
            perm = torch.randperm(self.n, generator=g)
            need = self.steps_per_epoch * self.global_batch
            if need > self.n:
                perm = perm.repeat((need + self.n - 1) // self.n)[:need]
            self._epoch, self._perm = epoch, perm
        return self._perm

    def epoch_of(self, step: int) -> int:
        return step // self.steps_per_epoch

    def indices(self, step: int) -> List[int]:
        epoch, i = divmod(step, self.steps_per_epoch)
        perm = self.permutation(epoch)
        batch = perm[i * self.global_batch:(i + 1) * self.global_batch]
        return batch[self.rank * self.batch_size:(self.rank + 1) * self.batch_size].tolist()


# ---------------------------------------------------------------------------------------------
# Stage 1


class FrameDataset:
    """All frames of the given scenes (the first `frames_per_scene` of each when > 0)."""

    def __init__(self, files: Sequence[Path], frames_per_scene: int = 0, log=print):
        t0 = time.perf_counter()
        arrays, self.origin = [], []
        for path in files:
            s = read_scene(path, frames_per_scene)
            arrays.append(s.labels)
            self.origin += [(s.scene_id, int(i)) for i in s.frame_index]
        self.labels = np.concatenate(arrays)  # (N, X, Y, Z) uint8
        log(f"data: {len(self)} frames from {len(files)} scenes ({self.labels.nbytes / 1e6:.0f} MB) "
            f"in {time.perf_counter() - t0:.1f} s")

    def __len__(self) -> int:
        return self.labels.shape[0]

    def batch(self, indices: Sequence[int]) -> torch.Tensor:
        return torch.from_numpy(self.labels[np.asarray(indices)])


def val_frames(files: Sequence[Path], count: int) -> torch.Tensor:
    """`count` frames spread evenly over the given scenes (for quick reconstruction checks)."""
    scenes = [read_scene(p).labels for p in files]
    allf = np.concatenate(scenes)
    pick = np.linspace(0, len(allf) - 1, num=min(count, len(allf))).round().astype(np.int64)
    return torch.from_numpy(allf[np.unique(pick)])


# ---------------------------------------------------------------------------------------------
# Stage 2: token cache


@torch.no_grad()
def tokenize_labels(tokenizer, labels: torch.Tensor, device, batch: int = 16) -> torch.Tensor:
    """(T, X, Y, Z) uint8 -> (T, X/2, Y/2) int64 tokens, in chunks of `batch` frames."""
    tokenizer.eval()
    out = [tokenizer.tokenize(labels[i:i + batch].to(device)).cpu() for i in range(0, len(labels), batch)]
    return torch.cat(out)


def cache_key(tokenizer_hash: str, files: Sequence[Path]) -> str:
    h = hashlib.sha256(f"occwm-token-cache-v1|{tokenizer_hash}|{POSE_ENCODING}".encode())
    for p in files:
        h.update(f"|{Path(p).name}|{file_digest(p)}".encode())
    return h.hexdigest()


def build_token_cache(tokenizer, tokenizer_hash: str, files: Sequence[Path], cache_dir, device,
                      log=print) -> Path:
    """Tokenises every scene of `files` once (if not cached yet) and returns the cache path."""
    from occwm.train.common import atomic_torch_save  # (late: common imports the model package)

    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    key = cache_key(tokenizer_hash, files)
    path = cache_dir / f"tokens-{key[:24]}.pt"
    if path.exists():
        log(f"token cache: {path} (hit)")
        return path
    t0 = time.perf_counter()
    scene_ids, tokens, poses = [], [], []
    for i, p in enumerate(files):
        s = read_scene(p)
        scene_ids.append(s.scene_id)
        tokens.append(tokenize_labels(tokenizer, torch.from_numpy(s.labels), device).to(torch.int16))
        poses.append(s.poses())
        log(f"token cache: {i + 1}/{len(files)} scenes tokenised ({time.perf_counter() - t0:.0f} s)")
    atomic_torch_save({"key": key, "tokenizer_hash": tokenizer_hash, "pose_encoding": POSE_ENCODING,
                       "files": [Path(p).name for p in files], "scene_ids": scene_ids,
                       "tokens": tokens, "poses": poses}, path)
    log(f"token cache: wrote {path} in {time.perf_counter() - t0:.1f} s")
    return path


def load_token_cache(path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)


class WindowDataset:
    """Windows of `window` consecutive frames of cached tokens + poses (see the module docstring)."""

    def __init__(self, cache: dict, window: int = 17, windows: str = "random", stride: int = 1, seed: int = 0):
        if windows not in ("random", "all"):
            raise ValueError("windows must be 'random' or 'all'")
        self.window, self.mode, self.seed = window, windows, seed
        self.tokens = [t.long() for t in cache["tokens"]]
        self.poses = cache["poses"]
        self.scene_ids = cache["scene_ids"]
        usable = [i for i, t in enumerate(self.tokens) if len(t) >= window]
        if not usable:
            raise ValueError(f"no scene has the {window} frames a window needs")
        self.scenes = usable
        if windows == "all":
            self.items = [(s, start) for s in usable for start in range(0, len(self.tokens[s]) - window + 1, stride)]
        else:
            self.items = [(s, -1) for s in usable]

    def __len__(self) -> int:
        return len(self.items)

    def start_of(self, index: int, epoch: int) -> tuple:
        scene, start = self.items[index]
        if start < 0:  # random start, a function of (seed, epoch, scene)
            g = torch.Generator().manual_seed((self.seed * 1_000_003 + epoch) * 1_000_033 + scene)
            start = int(torch.randint(0, len(self.tokens[scene]) - self.window + 1, (1,), generator=g))
        return scene, start

    def get(self, index: int, epoch: int):
        scene, start = self.start_of(index, epoch)
        w = self.window
        return self.tokens[scene][start:start + w], self.poses[scene][start:start + w - 1]

    def batch(self, indices: Sequence[int], epoch: int):
        items = [self.get(i, epoch) for i in indices]
        return torch.stack([t for t, _ in items]), torch.stack([p for _, p in items])
