"""The token model's forecasts, decoded to classes, for training and validating token-input
geometry heads (occwm.model.geo, `token_input`).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.geo_tokens \
        --data data/mini --export models/roboocc-small --out runs/geo-tokens [--threads 2]

Writes OUT/train.npy (S, T, X, Y, Z) uint8: for every frame t >= 1 of every train scene, the
world model's teacher-forced forecast of frame t (inputs: the ground-truth frames of its
16-frame window up to t - 1, windows starting at 0, 16, 32, ..., so a forecast has 1..16 frames
of history as in the next-state protocol), decoded by the tokenizer and argmax'd; frame 0 = 0.
OUT/val.npy holds the same for the first 17 frames of every val scene (the next-state protocol)
and OUT/val_ar.npy (S, 6, X, Y, Z) the world model's own 6-step rollout after 6 ground-truth
frames (the autoregressive protocol: argmax tokens fed back), so that a head validated on the
autoregressive task sees only what the token model forecasts itself. The val forecasts are fed
what `occwm eval` feeds (each frame's observation channel: observed labels, believed poses; the
ground truth where the files have none), the train ones the ground truth.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from occwm.evaluate import decode_classes, tokenize
from occwm.export import load_export
from occwm.train.common import set_threads
from occwm.train.data import read_scene, split_files

WINDOW = 16
AR_CONTEXT, AR_STEPS = 6, 6


@torch.no_grad()
def teacher_forced(tok, world, scene, frames: int, observed: bool = False) -> np.ndarray:
    labels = (scene.observed if observed else scene.labels)[:frames]
    tokens = tokenize(tok, labels, "cpu")
    poses = (scene.observed_poses() if observed else scene.poses())[:frames - 1]
    out = np.zeros_like(labels)
    for s in range(0, frames - 1, WINDOW):
        e = min(s + WINDOW, frames - 1)
        logits = world(tokens[None, s:e], poses[None, s:e])
        out[s + 1:e + 1] = decode_classes(tok, logits.argmax(1)[0])
    return out


@torch.no_grad()
def rollout(tok, world, scene) -> np.ndarray:
    """The autoregressive protocol's rollout, fed the observed context at the believed poses."""
    ctx = tokenize(tok, scene.observed[:AR_CONTEXT], "cpu")
    poses = scene.observed_poses()
    state = world.init_state(1, tuple(ctx.shape[-2:]))
    for t in range(AR_CONTEXT):
        logits = world.step(state, ctx[t][None], poses[t][None])
    preds = []
    for s in range(AR_STEPS):
        pred = logits.argmax(1)
        preds.append(pred[0])
        if s + 1 < AR_STEPS:
            logits = world.step(state, pred, poses[AR_CONTEXT + s][None])
    return decode_classes(tok, torch.stack(preds))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--export", required=True, help="reference export directory (model.json + safetensors)")
    p.add_argument("--out", required=True)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--splits", default="train,val")
    a = p.parse_args(argv)
    set_threads(a.threads)
    tok, world, _ = load_export(a.export)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for split in a.splits.split(","):
        t0 = time.perf_counter()
        files = split_files(a.data, split)
        frames = 0 if split == "train" else AR_CONTEXT + 1 + 10  # val: the first 17 frames
        scenes = [read_scene(f, frames) for f in files]
        n = min(len(s) for s in scenes)
        tf = np.stack([teacher_forced(tok, world, s, n, observed=split != "train") for s in scenes])
        np.save(out / f"{split}.npy.tmp.npy", tf)
        (out / f"{split}.npy.tmp.npy").rename(out / f"{split}.npy")
        if split != "train":
            ar = np.stack([rollout(tok, world, s) for s in scenes])
            np.save(out / f"{split}_ar.npy.tmp.npy", ar)
            (out / f"{split}_ar.npy.tmp.npy").rename(out / f"{split}_ar.npy")
        print(f"{split}: {len(scenes)} scenes x {n} frames in {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
