"""Training cache of the aligned world model (occwm.model.aligned): per scene, the history vote
and the newest frame warped into every forecast's grid, computed once.

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.aligned_cache \
        --data data/mini-view --split train --out runs/aligned-cache/view-train [--workers 2]

For each scene of the split (its first 17 frames, the protocols' window, docs/metrics.md) it
writes the inputs of every step of the two protocols as a model fed at evaluation gets them
(the observation channel at the believed poses; the ground truth is the target):
- next-state, step t = 0..15 (forecast of frame t + 1): the vote of frames max(0, t-15)..t and
  frame t itself, each warped into frame t+1's grid;
- autoregressive, step t = 6..10 (forecast of frame t + 1 after 6 observed frames): the vote of
  frames 0..5 and frame 5, warped into frame t+1's grid (steps 0..5 are the next-state ones).

Arrays (numpy .npy, memory-mapped by the trainer), S scenes, E = 21 entries (16 + 5):
- `vote.npy`    (S, E, K, X, Y, Z) uint8: the vote's class histogram (K classes), x 255, rounded
- `pooled.npy`  (S, E, 2 * (K + 2), X/2, Y/2, Z) uint8: the vote's and the newest frame's code
  histograms (K classes, unknown, outside), mean over 2 x 2 voxels in x and y, x 255, rounded
- `target.npy`  (S, 17, X, Y, Z) uint8: ground-truth frames 0..16
- `pose.npy`    (S, 16, 18) float32: pose conditions of steps 0..15 (believed poses)
- `meta.json`: scene ids, class count, data path

The warp is a trilinear resampling of each frame's one-hot codes (torch grid_sample, float32):
the fast twin of occwm.model.geo.warp_features' histogram (max difference ~1e-5, measured),
used for training only; evaluation runs the exact warp.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from occwm.model.aligned_inputs import pool_xy
from occwm.model.geo import source_coords
from occwm.model.pose import encode_pose
from occwm.train.data import read_scene, split_files

FRAMES = 17  # the protocols' window: next-state forecasts frames 1..16
NEXT_STEPS = 16
AR_CONTEXT, AR_LAST = 6, 11  # autoregressive: 6 observed frames, forecasts of frames 6..11
HISTORY = 16
UNKNOWN = 255


def entries():
    """(step t, newest source frame, source frames) of every cache entry, in order."""
    out = [(t, t, list(range(max(0, t - HISTORY + 1), t + 1))) for t in range(NEXT_STEPS)]
    out += [(t, AR_CONTEXT - 1, list(range(AR_CONTEXT))) for t in range(AR_CONTEXT, AR_LAST)]
    return out


ENTRIES = entries()


def one_hot_codes(labels: np.ndarray, classes: int) -> torch.Tensor:
    """(X, Y, Z) labels -> (1, K + 1, X, Y, Z) float32: classes, then unknown."""
    lab = torch.from_numpy(labels.astype(np.int64))
    lab = torch.where(lab == UNKNOWN, torch.full_like(lab, classes), lab)
    return F.one_hot(lab, classes + 1).permute(3, 0, 1, 2).float()[None]


def warp_hist(onehot: torch.Tensor, g_src, g_dst, dims, voxel: float) -> torch.Tensor:
    """Trilinear code histogram of a source frame at the voxel centres of the destination grid:
    (K + 2, X, Y, Z), classes, unknown, outside (corners outside the source grid)."""
    q = source_coords(g_src, g_dst, dims, voxel)
    n = torch.tensor([float(d) for d in dims], dtype=torch.float64)
    grid = (2.0 * q / n - 1.0).flip(-1).float()[None]  # grid_sample wants (z, y, x) order
    h = F.grid_sample(onehot, grid, mode="bilinear", padding_mode="zeros", align_corners=False)[0]
    outside = (1.0 - h.sum(0, keepdim=True)).clamp_min(0.0)
    return torch.cat([h, outside], 0)


def to_u8(x: torch.Tensor) -> np.ndarray:
    return (x.clamp(0, 1) * 255.0).round().to(torch.uint8).numpy()


def scene_entries(scene, classes: int):
    obs = scene.observed[:FRAMES]
    g = scene.observed_grid_to_world[:FRAMES]
    dims = tuple(obs.shape[1:])
    onehots = [one_hot_codes(obs[i], classes) for i in range(FRAMES)]
    k = classes
    vote_out, pooled_out = [], []
    for t, newest, sources in ENTRIES:
        acc = None
        newest_h = None
        for s in sources:
            h = warp_hist(onehots[s], g[s], g[t + 1], dims, scene.voxel_size)
            acc = h.double() if acc is None else acc + h.double()
            if s == newest:
                newest_h = h
        vote = (acc / len(sources)).float()
        vote_out.append(to_u8(vote[:k]))
        pooled_out.append(to_u8(torch.cat([pool_xy(vote), pool_xy(newest_h)], 0)))
    c = scene.observed_cam_to_world[:FRAMES]
    pose = encode_pose(torch.from_numpy(c[:-1]), torch.from_numpy(c[1:]),
                       torch.from_numpy(g[:-1]), torch.from_numpy(g[1:])).float().numpy()
    return np.stack(vote_out), np.stack(pooled_out), scene.labels[:FRAMES], pose


def build(data, split: str, out, classes: int, max_scenes: int = 0, workers: int = 1,
          worker: int = -1) -> None:
    files = split_files(data, split, max_scenes)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    first = read_scene(files[0], FRAMES)
    dims = first.labels.shape[1:]
    s_n, e_n, k = len(files), len(ENTRIES), classes
    shapes = {
        "vote": (s_n, e_n, k) + tuple(dims),
        "pooled": (s_n, e_n, 2 * (k + 2), dims[0] // 2, dims[1] // 2, dims[2]),
        "target": (s_n, FRAMES) + tuple(dims),
    }
    if worker <= 0:  # the parent: create the arrays, then fill them (itself or workers)
        tmp = out / "partial"
        tmp.mkdir(exist_ok=True)
        for name, shape in shapes.items():
            np.lib.format.open_memmap(tmp / f"{name}.npy", "w+", np.uint8, shape)
        np.lib.format.open_memmap(tmp / "pose.npy", "w+", np.float32, (s_n, NEXT_STEPS, 18))
        if workers > 1:
            import subprocess
            procs = [subprocess.Popen([sys.executable, "-m", "occwm.train.aligned_cache", "--data", str(data),
                                       "--split", split, "--out", str(out), "--classes", str(classes),
                                       "--max-scenes", str(max_scenes), "--workers", str(workers),
                                       "--worker", str(w + 1)]) for w in range(workers)]
            if any(p.wait() for p in procs):
                raise SystemExit("aligned_cache: a worker failed")
        else:
            fill(files, tmp, classes, range(s_n))
        ids = [read_scene(f, 1).scene_id for f in files]
        meta = {"data": str(data), "split": split, "classes": classes, "scenes": ids,
                "entries": [[t, n, s] for t, n, s in ENTRIES], "frames": FRAMES}
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        for p in tmp.iterdir():  # complete: move into place
            os.replace(p, out / p.name)
        tmp.rmdir()
    else:
        fill(files, out / "partial", classes, range(worker - 1, s_n, workers))


def fill(files, tmp: Path, classes: int, indices) -> None:
    torch.set_num_threads(1)
    arrays = {n: np.load(tmp / f"{n}.npy", mmap_mode="r+") for n in ("vote", "pooled", "target", "pose")}
    t0 = time.perf_counter()
    for i in indices:
        scene = read_scene(files[i], FRAMES)
        for name, lab in (("labels", scene.labels), ("observed labels", scene.observed)):
            known = lab[lab != UNKNOWN]
            if known.size and int(known.max()) >= classes:
                raise SystemExit(f"{files[i]}: {name} hold class {int(known.max())}, beyond {classes} classes")
        v, p, tg, ps = scene_entries(scene, classes)
        arrays["vote"][i], arrays["pooled"][i], arrays["target"][i], arrays["pose"][i] = v, p, tg, ps
        print(f"aligned_cache: {files[i].name} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    for a in arrays.values():
        a.flush()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="train")
    ap.add_argument("--out", required=True)
    ap.add_argument("--classes", type=int, default=13, help="class count of the vote (13: with person)")
    ap.add_argument("--max-scenes", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--worker", type=int, default=-1, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    build(a.data, a.split, a.out, a.classes, a.max_scenes, a.workers, a.worker)


if __name__ == "__main__":
    main()
