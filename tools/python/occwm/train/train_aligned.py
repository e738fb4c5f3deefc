"""Train the aligned world model (variant `roboocc-aligned`, occwm.model.aligned) on a mix of
benchmark tracks, from the caches of occwm.train.aligned_cache.

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.train_aligned \
        --data runs/aligned-cache --tracks gt,view,mono,people --out runs/aligned \
        --steps 1500 --batch-size 2 --threads 2 [--resume]

--data is the directory of the caches: DATA/<track>-train and DATA/<track>-val hold each
track's train and val split.
A sample is one scene of one track (tracks drawn uniformly) run as one of the two protocols,
every step supervised (cross-entropy over the ground truth's known voxels of frame t+1):
next-state (steps 0..15, the vote of the observed history at every step) with probability
1 - --ar-prob, else autoregressive (6 observed frames, then 5 steps whose vote is frozen to
those 6 frames, warped to each next pose).

Validation (every --eval-every steps and at the end) on each track's val cache: next-state and
autoregressive IoU / mIoU of the model, of its ablation (the world model's output removed: the
vote alone through the same prior) and of history-vote (the vote's argmax, empty x 0.8).
These use the cache's fast warp; the runtime's `occwm eval` gives the reported figures.

Writes RUN_DIR/aligned.pt (the model file), ckpt.pt (--resume), config.json, log.jsonl.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from occwm import metrics
from occwm.model.aligned import AlignedConfig, AlignedWorld
from occwm.model.config import WorldModelConfig, config_from_dict
from occwm.train.aligned_cache import AR_CONTEXT, NEXT_STEPS
from occwm.train.common import (Loop, Progress, RunDir, TrainConfig, arg, atomic_torch_save, check_resume_config,
                                config_dict, grad_norm_clip, make_optimizer, parse_config, read_model_file, say,
                                seed_everything, set_threads, torch_load, train_loop, write_json)

UNKNOWN = 255
# Entry indices of the two protocols in a cache (aligned_cache.ENTRIES).
NEXT_ENTRIES = list(range(NEXT_STEPS))
AR_ENTRIES = list(range(AR_CONTEXT)) + list(range(NEXT_STEPS, NEXT_STEPS + 5))
AR_SCORED = 6  # the autoregressive protocol scores the forecasts of frames 6..11


@dataclass
class AlignedTrainConfig(TrainConfig):
    tracks: str = arg("gt,view,mono,people", "tracks mixed in training (comma-separated)")
    val_tracks: str = arg("", "tracks validated ('' = --tracks)")
    world: str = arg('{"dim": 32, "enc_layers": 2, "mid_blocks": 2, "dec_layers": 2, "num_heads": 2, '
                     '"ffn_dim": 64, "pose_hidden": 32}', "WorldModelConfig fields as JSON")
    aligned: str = arg("{}", "AlignedConfig fields as JSON")
    ar_prob: float = arg(0.3, "probability that a sample runs the autoregressive protocol")
    val_scenes: int = arg(0, "validate on the first N val scenes of each track (0 = all)")
    class_weight_power: float = arg(0.25, "CE class weights (train voxel share)^-p, mean 1 per known voxel "
                                    "(0 = plain CE: it trades occupied voxels for empty ones, IoU falls)")
    init: str = arg("", "start from this aligned.pt's weights (parameters it lacks keep their "
                    "initialisation); the schedule starts afresh")
    decoded_steps: int = arg(8, "steps per sample decoded and supervised (0 = all; the autoregressive "
                             "protocol's 6 scored steps always are); the world model runs every step")


# ---------------------------------------------------------------------------------------------
# Data


class Cache:
    """One track's cache, memory-mapped."""

    def __init__(self, path):
        path = Path(path)
        self.meta = json.loads((path / "meta.json").read_text())
        self.vote = np.load(path / "vote.npy", mmap_mode="r")
        self.pooled = np.load(path / "pooled.npy", mmap_mode="r")
        self.target = np.load(path / "target.npy", mmap_mode="r")
        self.pose = np.load(path / "pose.npy", mmap_mode="r")
        self.classes = int(self.meta["classes"])
        self.data_classes = int(max(12, int(np.max(self.target[:, :, ::4, ::4][self.target[:, :, ::4, ::4]
                                                                               != UNKNOWN], initial=0)) + 1))

    def __len__(self) -> int:
        return self.vote.shape[0]

    def sample(self, s: int, ar: bool, decoded=None):
        """Inputs and targets of scene s under one protocol: pooled (T, ...), poses (T, 18), and
        for the `decoded` steps (default: all) vote (T', ...) in [0, 1] and targets
        (T', X, Y, Z) int64 (-100 = unknown). Step t of either protocol forecasts frame t + 1."""
        idx = AR_ENTRIES if ar else NEXT_ENTRIES
        decoded = list(range(len(idx))) if decoded is None else list(decoded)
        pooled = torch.from_numpy(np.ascontiguousarray(self.pooled[s, idx])).float().div_(255.0)
        vote = torch.from_numpy(np.ascontiguousarray(self.vote[s, [idx[t] for t in decoded]])).float().div_(255.0)
        pose = torch.from_numpy(np.array(self.pose[s, :len(idx)]))
        tgt = torch.from_numpy(np.ascontiguousarray(self.target[s, [t + 1 for t in decoded]])).long()
        return pooled, vote, pose, tgt.masked_fill(tgt == UNKNOWN, -100)


def decoded_steps(rng, ar: bool, n: int) -> list:
    """The steps of a sample that are decoded and supervised: n of them, increasing; under the
    autoregressive protocol its scored steps (forecasts of frames 6..11) and n - 6 others."""
    total = len(AR_ENTRIES) if ar else len(NEXT_ENTRIES)
    if n <= 0 or n >= total:
        return list(range(total))
    keep = list(range(AR_SCORED - 1, total)) if ar else []
    rest = [t for t in range(total) if t not in keep]
    extra = max(0, n - len(keep))
    keep += [int(x) for x in rng.choice(rest, size=min(extra, len(rest)), replace=False)]
    return sorted(keep)


def class_shares(caches, classes: int) -> np.ndarray:
    """Share of each class among the known target voxels of the caches (every 4th frame);
    classes absent from every track get a share of one voxel."""
    counts = np.zeros(classes, dtype=np.float64)
    for c in caches:
        counts += np.bincount(np.asarray(c.target[:, 1::4]).reshape(-1), minlength=256)[:classes]
    return np.maximum(counts, 1.0) / counts.sum()


def stack(items):
    return [torch.stack(x) for x in zip(*items)]


# ---------------------------------------------------------------------------------------------
# Validation


@torch.no_grad()
def validate(model: AlignedWorld, caches: dict, max_scenes: int = 0, regions: bool = False) -> dict:
    """Scores per track: val_<track>_<task>[_abl|_vote]_<iou|miou> (task next | ar), the
    person class's IoU (_person) where the data has it, and with `regions` the same over the
    voxels where no history frame has a known source (region "nosource": the vote's histogram
    is empty there; close to `occwm eval --region unseen`, which resamples by nearest voxel)."""
    model.eval()
    out = {}
    for track, c in caches.items():
        k = c.data_classes
        names = [f"{task}{m}{r}" for task in ("next", "ar") for m in ("", "_abl", "_vote")
                 for r in ([""] + (["_nosource"] if regions else []))]
        conf = {n: metrics.Confusion(k) for n in names}
        n = len(c) if max_scenes <= 0 else min(len(c), max_scenes)
        for s in range(n):
            for ar in (False, True):
                pooled, vote, pose, tgt = c.sample(s, ar)
                preds = {
                    "": model(pooled[None], vote[None], pose[None])[0][:, :k].argmax(1),
                    "_abl": model(pooled[None], vote[None], pose[None], world=False)[0][:, :k].argmax(1),
                }
                v = vote[:, :k].clone()
                v[:, 0] *= model.acfg.empty_scale  # history-vote: 0.8, the model's default
                nosource = v.sum(1) <= 0
                preds["_vote"] = torch.where(nosource, torch.zeros_like(nosource, dtype=torch.long), v.argmax(1))
                gt = tgt.clamp_min(0).to(torch.uint8).numpy()
                gt[tgt.numpy() < 0] = UNKNOWN
                first = AR_SCORED - 1 if ar else 0
                task = "ar" if ar else "next"
                for t in range(first, tgt.shape[0]):
                    for m, pr in preds.items():
                        lab = pr[t].to(torch.uint8).numpy()
                        conf[task + m].add(gt[t], lab)
                        if regions:
                            conf[task + m + "_nosource"].add(gt[t], lab, nosource[t].numpy())
        for name, cf in conf.items():
            sc = metrics.score(cf)
            out[f"val_{track}_{name}_iou"] = 100 * sc.iou
            out[f"val_{track}_{name}_miou"] = 100 * sc.miou
            if k > 12 and sc.present[11]:
                out[f"val_{track}_{name}_person"] = 100 * sc.per_class[11]
    model.train()
    return out


def val_line(v: dict, tracks) -> str:
    parts = []
    for t in tracks:
        parts.append(f"{t}: next {v[f'val_{t}_next_iou']:.2f}/{v[f'val_{t}_next_miou']:.2f} "
                     f"(vote {v[f'val_{t}_next_vote_iou']:.2f}/{v[f'val_{t}_next_vote_miou']:.2f}, "
                     f"abl {v[f'val_{t}_next_abl_iou']:.2f}/{v[f'val_{t}_next_abl_miou']:.2f}) "
                     f"ar {v[f'val_{t}_ar_iou']:.2f}/{v[f'val_{t}_ar_miou']:.2f} "
                     f"(vote {v[f'val_{t}_ar_vote_iou']:.2f}/{v[f'val_{t}_ar_vote_miou']:.2f})")
    return "; ".join(parts)


# ---------------------------------------------------------------------------------------------
# Model file


def configs(cfg: AlignedTrainConfig):
    w = json.loads(cfg.world) if cfg.world else {}
    a = json.loads(cfg.aligned) if cfg.aligned else {}
    return config_from_dict(WorldModelConfig, w), config_from_dict(AlignedConfig, a)


def model_file(model: AlignedWorld, step: int, extra: dict) -> dict:
    """aligned.pt: tensors, ints and JSON text only (loads with weights_only=True)."""
    return {"kind": "aligned_world", "format": 1,
            "world_json": json.dumps(dataclasses.asdict(model.cfg)),
            "aligned_json": json.dumps(dataclasses.asdict(model.acfg)),
            "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
            "step": step, "extra_json": json.dumps(extra)}


def model_from_file(d: dict) -> AlignedWorld:
    """The model of a read aligned.pt (common.read_model_file), in eval mode."""
    m = AlignedWorld(config_from_dict(WorldModelConfig, json.loads(d["world_json"])),
                     config_from_dict(AlignedConfig, json.loads(d["aligned_json"])))
    m.load_state_dict(d["state_dict"])
    return m.eval()


def resize_into(own: dict, src: dict) -> list:
    """For --init across a config change that widens a tensor: each src tensor of the same rank
    as own's but another shape becomes own's shape. Inside the overlap src's values; a new input
    (any dimension after the first: prior_known's known-mass column, the fusion output's new
    hidden columns) starts at zero, so the function is unchanged; a new output row alone (a
    wider fusion hidden layer's weights and biases) keeps own's fresh initialisation, so the new
    units are live (their outgoing weights are zero, so they change nothing at the start).
    Returns the names resized."""
    out = []
    for name, t in list(src.items()):
        o = own.get(name)
        if o is None or o.shape == t.shape or o.dim() != t.dim():
            continue
        z = o.detach().clone()
        for d in range(1, o.dim()):
            if o.shape[d] > t.shape[d]:
                z.narrow(d, t.shape[d], o.shape[d] - t.shape[d]).zero_()
        sl = tuple(slice(0, min(a, b)) for a, b in zip(o.shape, t.shape))
        z[sl] = t[sl]
        src[name] = z
        out.append(f"{name} {tuple(t.shape)} -> {tuple(o.shape)}")
    return out


def load_model(path) -> AlignedWorld:
    return model_from_file(read_model_file(path, "aligned_world"))


# ---------------------------------------------------------------------------------------------
# Training


def main(argv=None) -> None:
    cfg = parse_config(AlignedTrainConfig, argv, __doc__)
    set_threads(cfg.threads)
    seed_everything(cfg.seed)
    run = RunDir(cfg.out, True)
    wcfg, acfg = configs(cfg)
    model = AlignedWorld(wcfg, acfg)
    opt = make_optimizer(model, cfg)
    steps = cfg.steps or 1500
    start, wall = 0, 0.0
    if cfg.init and not (cfg.resume and run.ckpt.exists()):
        src = load_model(cfg.init).state_dict()
        resized = resize_into(model.state_dict(), src)
        if resized:
            say(f"--init: resized: {', '.join(resized)}")
        missing, unexpected = model.load_state_dict(src, strict=False)
        if unexpected:
            raise SystemExit(f"--init {cfg.init}: tensors this model lacks: {unexpected}")
        say(f"initialised from {cfg.init}" + (f" (new: {', '.join(missing)})" if missing else ""))
    if cfg.resume and run.ckpt.exists():
        ck = torch_load(run.ckpt, trusted=True)
        for line in check_resume_config(ck["train_config"], cfg):
            say(f"resume: config changed: {line}")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        torch.set_rng_state(ck["torch_rng"])
        start, wall = ck["step"], ck.get("wall_s", 0.0)
        run.truncate_log(start)
        say(f"resumed at step {start}")
    if (cfg.stop_at > 0 and start >= cfg.stop_at) or start >= steps:
        say(f"{run.path}: already at step {start}; nothing to do")
        return
    run.write_config({"train": config_dict(cfg), "world": dataclasses.asdict(wcfg),
                      "aligned": dataclasses.asdict(acfg)})
    tracks = [t for t in cfg.tracks.split(",") if t]
    val_tracks = [t for t in (cfg.val_tracks or cfg.tracks).split(",") if t]
    train = {t: Cache(Path(cfg.data) / f"{t}-{cfg.split}") for t in tracks}
    val = {t: Cache(Path(cfg.data) / f"{t}-{cfg.val_split}") for t in val_tracks} if cfg.val_split else {}
    for t, c in train.items():
        if c.classes != acfg.num_classes:
            raise SystemExit(f"cache {t}: {c.classes} classes, the model has {acfg.num_classes}")
    say(f"data: {', '.join(f'{t} {len(c)}' for t, c in train.items())} train scenes; "
        f"model {sum(p.numel() for p in model.parameters())} parameters")

    weights = None
    if cfg.class_weight_power > 0:
        share = class_shares(train.values(), acfg.num_classes)
        w = share ** -cfg.class_weight_power
        w = w / float((w * share).sum())
        weights = torch.tensor(w, dtype=torch.float32)
        say("class weights: " + " ".join(f"{x:.3g}" for x in w))
    # The sample stream restarts at each checkpoint from a generator seeded by the step, so a
    # resumed run draws what an uninterrupted one would from there on.
    sample = {"rng": np.random.default_rng(cfg.seed * 7919 + start)}
    t_run = time.perf_counter()

    def step(i: int) -> dict:
        rng = sample["rng"]
        ar = bool(rng.random() < cfg.ar_prob)
        decoded = decoded_steps(rng, ar, cfg.decoded_steps)
        items = []
        for _ in range(cfg.batch_size):
            c = train[tracks[int(rng.integers(len(tracks)))]]
            items.append(c.sample(int(rng.integers(len(c))), ar, decoded))
        pooled, vote, pose, tgt = stack(items)
        logits = model(pooled, vote, pose, steps=decoded)  # (B, T', K, X, Y, Z)
        loss = F.cross_entropy(logits.flatten(0, 1), tgt.flatten(0, 1), weight=weights, ignore_index=-100)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        gn = grad_norm_clip(model, cfg.grad_clip)
        opt.step()
        return {"loss": float(loss), "grad_norm": gn, "ar": float(ar), "prior_scale": float(model.prior_scale)}

    def run_validation(done: int) -> None:
        t0 = time.perf_counter()
        v = validate(model, val, cfg.val_scenes)
        v["step"], v["val_s"] = done, time.perf_counter() - t0
        run.log(v)
        say(f"val @ {done} [{v['val_s']:.0f} s]: {val_line(v, val_tracks)}")

    def checkpoint(done: int) -> None:
        w = wall + time.perf_counter() - t_run
        mf = model_file(model, done, {"train_wall_s": w})
        atomic_torch_save(mf, run.path / "aligned.pt")
        atomic_torch_save({"step": done, "model": model.state_dict(), "optimizer": opt.state_dict(),
                           "torch_rng": torch.get_rng_state(), "train_config": config_dict(cfg),
                           "model_file": mf, "wall_s": w}, run.ckpt)
        sample["rng"] = np.random.default_rng(cfg.seed * 7919 + done)

    res = train_loop(cfg, opt, Loop(step=step, checkpoint=checkpoint, validate=run_validation if val else None),
                     start, steps, run, Progress(steps, start, cfg.batch_size, True))
    if res["stopped"]:
        say(f"stopped at step {res['step']} (--stop-at); --resume continues the {steps}-step schedule")
        return
    write_json(run.path / "done.json", {"steps": steps, "wall_s": wall + time.perf_counter() - t_run})

if __name__ == "__main__":
    main()
