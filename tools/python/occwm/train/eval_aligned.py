"""Score a trained aligned world model on the val caches of every track (development figures;
`occwm eval --model` on the converted model gives the reported ones).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.eval_aligned \
        --model runs/aligned/aligned.pt --data runs/aligned-cache \
        --tracks gt,view,mono,mono-drift,people [--json scores.json]

    ... --exact data/mini-view/val [--scenes N]     # the exact reference, on the files

Prints a markdown table (stdout): per track and task, the model, its ablation (the world
model's output removed: the vote through the same prior) and history-vote, IoU / mIoU in
percent, over the whole grid and the "nosource" region (train_aligned.validate), with the person
class's IoU where the data has it. --exact runs the reference itself on a split's files
instead of the caches: the exact warp (occwm.model.aligned_inputs) and the streaming step, as the
runtime does (the figures the runtime must equal); it prints the model's scores only.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from occwm import metrics
from occwm.model.aligned_inputs import history_inputs
from occwm.model.pose import encode_pose
from occwm.train.aligned_cache import AR_CONTEXT, AR_LAST, FRAMES, HISTORY, NEXT_STEPS
from occwm.train.data import read_scene, split_files
from occwm.train.train_aligned import Cache, load_model, validate

UNKNOWN = 255


@torch.no_grad()
def exact_scene(model, scene, classes: int):
    """The two protocols on one scene with the exact inputs and the streaming step: next-state
    labels of frames 1..16 and autoregressive labels of frames 6..11 (uint8 arrays)."""
    k = model.acfg.num_classes
    obs, g, c = scene.observed, scene.observed_grid_to_world, scene.observed_cam_to_world

    def step(state, sources, t):
        pooled, vote = history_inputs([(obs[i], g[i]) for i in sources], g[t + 1], scene.voxel_size, k)
        pose = encode_pose(torch.from_numpy(c[t]), torch.from_numpy(c[t + 1]),
                           torch.from_numpy(g[t]), torch.from_numpy(g[t + 1])).float()
        logits = model.step(state, pooled[None], vote[None], pose[None])[0]
        return logits[:classes].argmax(0).to(torch.uint8).numpy()

    state = model.init_state(1)
    nxt = [step(state, range(t, max(-1, t - HISTORY), -1), t) for t in range(NEXT_STEPS)]
    state = model.init_state(1)
    ar = []
    for t in range(AR_LAST):
        if t < AR_CONTEXT:
            sources = range(t, max(-1, t - HISTORY), -1)
        else:
            sources = range(AR_CONTEXT - 1, -1, -1)  # a rollout fuses the observed frames only
        out = step(state, sources, t)
        if t >= AR_CONTEXT - 1:
            ar.append(out)
    return nxt, ar


def exact_scores(model, split_dir, scenes: int) -> dict:
    files = split_files(Path(split_dir), "", scenes)
    out = {}
    conf = None
    for f in files:
        scene = read_scene(f, FRAMES)
        classes = max(12, int(scene.classes))
        if conf is None:
            conf = {"next": metrics.Confusion(classes), "ar": metrics.Confusion(classes)}
        nxt, ar = exact_scene(model, scene, classes)
        for t, lab in enumerate(nxt):
            conf["next"].add(scene.labels[t + 1], lab)
        for j, lab in enumerate(ar):
            conf["ar"].add(scene.labels[AR_CONTEXT + j], lab)
        print(f"eval_aligned: {f.name}", file=sys.stderr, flush=True)
    for task, cf in conf.items():
        sc = metrics.score(cf)
        out[f"{task}_iou"], out[f"{task}_miou"] = 100 * sc.iou, 100 * sc.miou
        if cf.classes > 12 and sc.present[11]:
            out[f"{task}_person"] = 100 * sc.per_class[11]
    return out


def table(v: dict, tracks) -> str:
    rows = ["| track | task | region | model | ablation | history-vote |", "|---|---|---|---:|---:|---:|"]
    for t in tracks:
        for task, tname in (("next", "next"), ("ar", "autoregressive")):
            for r, rname in (("", "whole"), ("_nosource", "nosource")):
                cells = []
                for m in ("", "_abl", "_vote"):
                    key = f"val_{t}_{task}{m}{r}"
                    if f"{key}_iou" not in v:
                        break
                    cell = f"{v[key + '_iou']:.2f} / {v[key + '_miou']:.2f}"
                    if f"{key}_person" in v:
                        cell += f" (person {v[key + '_person']:.2f})"
                    cells.append(cell)
                if len(cells) == 3:
                    rows.append(f"| {t} | {tname} | {rname} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", default="runs/aligned-cache")
    ap.add_argument("--tracks", default="gt,view,mono,mono-drift,people")
    ap.add_argument("--split", default="val")
    ap.add_argument("--scenes", type=int, default=0, help="first N scenes of each track (0 = all)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default="")
    ap.add_argument("--exact", default="", help="a split's directory of .occseq files: the exact reference")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    model = load_model(a.model)
    if a.exact:
        v = exact_scores(model, a.exact, a.scenes)
        if a.json:
            Path(a.json).write_text(json.dumps(v, indent=1, sort_keys=True) + "\n")
        print(json.dumps(v, sort_keys=True))
        return
    tracks = [t for t in a.tracks.split(",") if t]
    t0 = time.perf_counter()
    v = validate(model, {t: Cache(Path(a.data) / f"{t}-{a.split}") for t in tracks}, a.scenes, regions=True)
    print(f"eval_aligned: {len(tracks)} tracks in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if a.json:
        Path(a.json).write_text(json.dumps(v, indent=1, sort_keys=True) + "\n")
    print(table(v, tracks))


if __name__ == "__main__":
    main()
