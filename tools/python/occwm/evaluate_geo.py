"""Reference-side scores of the geometry-grounded designs (issue: a forecast that beats pose-warp).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.evaluate_geo --data data/mini \
        [--tokens runs/geo-tokens/val.npy] [--head runs/geo/geo.pt] [--val-scenes N] [--json out.json]

On the val split, with the protocols of docs/metrics.md (next-state: 16 teacher-forced forecasts
of the first 17 frames; autoregressive: 6 ground-truth frames then 6 steps, each method feeding
back its own forecast), IoU / mIoU in percent:
- pose-warp (the C++ baseline's rule, recomputed here through occwm.model.geo's warp);
- with --tokens (occwm.train.geo_tokens: the token model's decoded forecasts, teacher-forced for
  next-state, its own rollout for autoregressive): design (a), the fusion floor: pose-warp where
  the warp has a known source (code < 12), the token model's class elsewhere;
- with --head: the learned head (design (b); a history head fuses its last `history` observed
  frames, and its rollouts fuse the observed frames at every pose).
Markdown on stdout; --json writes every number.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch

from occwm.train.train_geo import NEXT_FRAMES, Frames, load_head, validate


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--split", default="val")
    p.add_argument("--tokens", default="", help="val token forecasts (.npy; *_ar.npy beside it)")
    p.add_argument("--head", default="", help="a geo head (geo.pt)")
    p.add_argument("--val-scenes", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default="")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    frames = Frames(a.data, a.split, a.val_scenes, NEXT_FRAMES)
    tok = tok_ar = None
    if a.tokens:
        tok = np.load(a.tokens, mmap_mode="r")[: frames.labels.shape[0]]
        tok_ar = np.load(a.tokens.replace(".npy", "_ar.npy"), mmap_mode="r")[: frames.labels.shape[0]]
    if a.head:
        head = load_head(a.head)
    else:  # an untrained head is pose-warp; validate() needs one
        from occwm.model.geo import GeoHead, GeoHeadConfig
        head = GeoHead(GeoHeadConfig()).eval()
    v = validate(head, frames, tok, tok_ar)
    rows = [("pose-warp", v["val_next_pw_iou"], v["val_next_pw_miou"], v["val_ar_pw_iou"], v["val_ar_pw_miou"])]
    if tok is not None:
        rows.append(("fusion (a)", v["val_next_fusion_iou"], v["val_next_fusion_miou"],
                     v["val_ar_fusion_iou"], v["val_ar_fusion_miou"]))
    if a.head:
        rows.append((f"head {a.head}", v["val_next_iou"], v["val_next_miou"], v["val_ar_iou"], v["val_ar_miou"]))
    print("| method | next IoU | next mIoU | autoregressive IoU | autoregressive mIoU |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.2f} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(v, fh, indent=2)
    return v


if __name__ == "__main__":
    main(sys.argv[1:])
