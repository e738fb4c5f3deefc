"""Train the geometry-grounded head (variant `roboocc-geo`, occwm.model.geo) on full-resolution
frames, with the tokenizer and world model frozen (or absent: the head alone).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.train_geo \
        --data data/mini --out runs/geo --steps 3000 --batch-size 2 --threads 2 \
        [--token-forecasts runs/geo-tokens/train.npy --val-token-forecasts runs/geo-tokens/val.npy]

A sample is one step t -> t+1 of a train scene: the last frame (ground truth t, or with
probability --feedback-prob the head's own forecast of t from t-1, so that rollouts see what
they will be fed) is warped into frame t+1's grid (occwm.model.geo.warp_features) and the head's
logits are trained with cross-entropy against frame t+1 on its known voxels. A history head
(GeoHeadConfig.history > 1) gets a random 1..history of the frames up to t instead, each warped
from its own pose and fused (fuse_history); with head_region "unknown" the loss covers only the
voxels no history frame knows. Token-input heads also get the world model's forecast of frame
t+1 (occwm.train.geo_tokens precomputes them).

Validation (every --eval-every steps and at the end), on the val split with the protocols of
docs/metrics.md: next-state (first 17 frames, 16 teacher-forced forecasts) and autoregressive
(6 observed frames, 6 steps, the head warping its own forecasts, or with a history head
fusing the observed frames at every pose), IoU / mIoU in percent,
beside pose-warp on the same frames (the head before training). As in `occwm eval`, what is fed
is each frame's observation channel (observed labels at the believed poses; the ground truth
where the files have none) and the forecasts are scored against the ground truth; training
samples use the ground truth.

Writes RUN_DIR/geo.pt (the head's model file), ckpt.pt (resume with --resume), config.json,
log.jsonl (train loss every --log-every steps, val records with "val_" keys).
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
from occwm import sequence as occseq
from occwm.model.geo import (NUM_CLASSES, GeoHead, GeoHeadConfig, fuse_history, pose_warp_classes,
                             source_coords, warp_features)
from occwm.train.common import (Loop, Progress, RunDir, TrainConfig, arg, atomic_torch_save, check_resume_config,
                                config_dict, grad_norm_clip, parse_config, say, seed_everything, set_threads,
                                torch_load, train_loop, write_json)
from occwm.train.data import read_scene, split_files

NEXT_FRAMES, AR_CONTEXT, AR_STEPS = 17, 6, 6
UNKNOWN = 255


@dataclass
class GeoTrainConfig(TrainConfig):
    head: str = arg("{}", 'GeoHeadConfig fields as JSON, e.g. \'{"hidden": 16, "dilations": [1, 2, 4]}\'')
    feedback_prob: float = arg(0.3, "probability that the last frame is the head's own forecast")
    token_forecasts: str = arg("", "train token forecasts (.npy, [scene][frame] classes) for token-input heads")
    val_token_forecasts: str = arg("", "the same for the val split")
    val_scenes: int = arg(0, "validate on the first N val scenes only (0 = all)")
    class_weight_power: float = arg(0.0, "CE class weights (train voxel share)^-p, normalised to mean 1 per voxel (0 = plain CE)")
    init: str = arg("", "start from this geo.pt's weights (same head config); the schedule starts afresh")


# ---------------------------------------------------------------------------------------------
# Data


class Frames:
    """Every frame of a split in memory: labels (S, T, X, Y, Z) uint8, grid_to_world (S, T, 4, 4),
    the ground truth; observed / obs_g2w, what the robot's perception gave (the observation
    channel of sequence format 1.2, the ground truth itself where the files have none), which
    validation feeds the head as `occwm eval` does. Training uses the ground truth."""

    def __init__(self, data, split: str, max_scenes: int = 0, frames: int = 0):
        files = split_files(data, split, max_scenes)
        scenes = [read_scene(f, frames) for f in files]
        n = min(len(s) for s in scenes)
        self.ids = [s.scene_id for s in scenes]
        self.labels = np.stack([s.labels[:n] for s in scenes])
        self.g2w = np.stack([s.grid_to_world[:n] for s in scenes])
        obs_labels = any(s.observed is not s.labels for s in scenes)
        obs_poses = any(s.observed_grid_to_world is not s.grid_to_world for s in scenes)
        self.observed = np.stack([s.observed[:n] for s in scenes]) if obs_labels else self.labels
        self.obs_g2w = np.stack([s.observed_grid_to_world[:n] for s in scenes]) if obs_poses else self.g2w
        self.dims = tuple(self.labels.shape[2:])
        self.voxel = float(occseq.read_sequence(files[0]).grid.voxel_size)

    def warp(self, last_labels, s: int, t_last: int, t_next: int, observed: bool = False):
        """Warp features of last_labels (frame t_last) into frame t_next's grid, through the true
        grid poses or (observed) the believed ones."""
        g = self.obs_g2w if observed else self.g2w
        q = source_coords(g[s, t_last], g[s, t_next], self.dims, self.voxel)
        return warp_features(last_labels, q)

    def fused(self, sources, s: int, t_next: int, observed: bool = False):
        """The head's input for frame t_next of scene s from `sources`, (labels, frame index)
        pairs newest first (the history), through fuse_history."""
        return fuse_history([self.warp(lab, s, t, t_next, observed) for lab, t in sources])


def batch_features(items):
    code, soft, off = zip(*items)
    return torch.stack(code), torch.stack(soft), torch.stack(off)


def class_shares(labels: np.ndarray, every: int = 7) -> np.ndarray:
    """Share of each class 0..11 among the known voxels of every `every`-th train frame."""
    flat = labels.reshape(-1, labels.shape[-3] * labels.shape[-2] * labels.shape[-1])[::every]
    counts = np.bincount(flat.reshape(-1), minlength=256)[:NUM_CLASSES].astype(np.float64)
    return np.maximum(counts, 1.0) / counts.sum()


def targets(labels: np.ndarray) -> torch.Tensor:
    t = torch.from_numpy(labels).long()
    return t.masked_fill(t == UNKNOWN, -100)


# ---------------------------------------------------------------------------------------------
# Forecasting with the head (used by validation and by occwm.evaluate)


def history_of(labels, t: int, n: int):
    """The last n frames up to t of one scene as (labels, index) pairs, newest first."""
    return [(labels[b], b) for b in range(t, max(-1, t - n), -1)]


@torch.no_grad()
def forecast(head: GeoHead, frames: Frames, s: int, sources, t_next: int,
             token_class=None, observed: bool = False) -> np.ndarray:
    """The head's forecast of frame t_next of scene s from `sources` (history_of), warped through
    the true or (observed) the believed grid poses."""
    code, soft, off = frames.fused(sources, s, t_next, observed)
    tok = None if token_class is None else torch.from_numpy(np.asarray(token_class)).long()[None]
    logits = head(code[None], soft[None], off[None], tok)
    return logits.argmax(1)[0].to(torch.uint8).numpy()


@torch.no_grad()
def validate(head: GeoHead, frames: Frames, tokens=None, tokens_ar=None) -> dict:
    """Next-state and autoregressive scores of the head, pose-warp and (with the token model's
    forecasts: `tokens` teacher-forced for next-state, `tokens_ar` its own rollout) the fusion
    floor of design (a): pose-warp where the warp has a known source, the token model elsewhere.
    The head and pose-warp are fed the observed frames at the believed poses (Frames.observed,
    Frames.obs_g2w) and scored against the ground truth, as `occwm eval` does."""
    head.eval()
    k_hist = head.cfg.history
    nxt, nxt_pw, nxt_fu = metrics.Confusion(), metrics.Confusion(), metrics.Confusion()
    ar = [metrics.Confusion() for _ in range(AR_STEPS)]
    ar_pw = [metrics.Confusion() for _ in range(AR_STEPS)]
    ar_fu = [metrics.Confusion() for _ in range(AR_STEPS)]
    for s in range(frames.labels.shape[0]):
        lab = frames.labels[s]  # scored against
        obs = frames.observed[s]  # fed
        for t in range(NEXT_FRAMES - 1):
            tok = None if tokens is None else tokens[s, t + 1]
            nxt.add(lab[t + 1], forecast(head, frames, s, history_of(obs, t, k_hist), t + 1, tok, True))
            code, _, _ = frames.warp(obs[t], s, t, t + 1, True)
            pw = pose_warp_classes(code).to(torch.uint8).numpy()
            nxt_pw.add(lab[t + 1], pw)
            if tokens is not None:
                nxt_fu.add(lab[t + 1], np.where(code.numpy() < NUM_CLASSES, pw, tokens[s, t + 1]))
        last_pw = last_fu = obs[AR_CONTEXT - 1]
        hist = history_of(obs, AR_CONTEXT - 1, k_hist)
        for k in range(AR_STEPS):
            f = AR_CONTEXT + k
            tok = None if tokens_ar is None else tokens_ar[s, k]  # the token model's own rollout
            last = forecast(head, frames, s, hist, f, tok, True)
            if head.cfg.rollout_feedback:  # else every step fuses the observed frames only
                hist = ([(last, f)] + hist)[:k_hist]
            code, _, _ = frames.warp(last_pw, s, f - 1, f, True)
            last_pw = pose_warp_classes(code).to(torch.uint8).numpy()
            ar[k].add(lab[f], last)
            ar_pw[k].add(lab[f], last_pw)
            if tokens_ar is not None:
                code, _, _ = frames.warp(last_fu, s, f - 1, f, True)
                c = code.numpy()
                last_fu = np.where(c < NUM_CLASSES, c, tokens_ar[s, k]).astype(np.uint8)
                ar_fu[k].add(lab[f], last_fu)
    head.train()

    def pct(c):
        sc = metrics.score(c)
        return 100 * sc.iou, 100 * sc.miou

    out = {}
    out["val_next_iou"], out["val_next_miou"] = pct(nxt)
    out["val_next_pw_iou"], out["val_next_pw_miou"] = pct(nxt_pw)
    steps = [pct(c) for c in ar]
    steps_pw = [pct(c) for c in ar_pw]
    out["val_ar_iou"] = float(np.mean([a for a, _ in steps]))
    out["val_ar_miou"] = float(np.mean([b for _, b in steps]))
    out["val_ar_pw_iou"] = float(np.mean([a for a, _ in steps_pw]))
    out["val_ar_pw_miou"] = float(np.mean([b for _, b in steps_pw]))
    out["val_ar_steps"] = steps
    out["val_ar_pw_steps"] = steps_pw
    if tokens is not None:
        out["val_next_fusion_iou"], out["val_next_fusion_miou"] = pct(nxt_fu)
        steps_fu = [pct(c) for c in ar_fu]
        out["val_ar_fusion_iou"] = float(np.mean([a for a, _ in steps_fu]))
        out["val_ar_fusion_miou"] = float(np.mean([b for _, b in steps_fu]))
        out["val_ar_fusion_steps"] = steps_fu
    return out


# ---------------------------------------------------------------------------------------------
# Training


def head_config(cfg: GeoTrainConfig) -> GeoHeadConfig:
    d = json.loads(cfg.head) if cfg.head else {}
    if cfg.token_forecasts:
        d.setdefault("token_input", True)
    return GeoHeadConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def model_file(head: GeoHead, step: int, extra: dict) -> dict:
    """geo.pt: tensors, ints and JSON text only, so it loads with weights_only=True (PyTorch
    1.13's safe unpickler refuses floats; `extra` travels as JSON)."""
    return {"kind": "geo_head", "format": 1, "config_json": json.dumps(dataclasses.asdict(head.cfg)),
            "state_dict": {k: v.detach().cpu().clone() for k, v in head.state_dict().items()},
            "step": step, "extra_json": json.dumps(extra)}


def load_head(path) -> GeoHead:
    d = torch_load(path, trusted=Path(path).name == "ckpt.pt")
    if "model_file" in d:
        d = d["model_file"]
    if d.get("kind") != "geo_head":
        raise ValueError(f"{path}: is a {d.get('kind')!r} file, expected 'geo_head'")
    c = json.loads(d["config_json"])
    head = GeoHead(GeoHeadConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in c.items()}))
    head.load_state_dict(d["state_dict"])
    return head.eval()


def main(argv=None) -> None:
    cfg = parse_config(GeoTrainConfig, argv, __doc__)
    set_threads(cfg.threads)
    seed_everything(cfg.seed)
    run = RunDir(cfg.out, True)
    hcfg = head_config(cfg)
    head = GeoHead(hcfg)
    opt = torch.optim.AdamW(head.parameters(), lr=cfg.lr, betas=(cfg.beta1, cfg.beta2),
                            weight_decay=cfg.weight_decay)
    steps = cfg.steps or 3000
    start, wall = 0, 0.0
    if cfg.init and not (cfg.resume and run.ckpt.exists()):
        head.load_state_dict(load_head(cfg.init).state_dict())
        say(f"initialised from {cfg.init}")
    if cfg.resume and run.ckpt.exists():
        ck = torch_load(run.ckpt, trusted=True)
        for line in check_resume_config(ck["train_config"], cfg):
            say(f"resume: config changed: {line}")
        head.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        torch.set_rng_state(ck["torch_rng"])
        np.random.set_state(ck["np_rng"])
        start, wall = ck["step"], ck.get("wall_s", 0.0)
        run.truncate_log(start)
        say(f"resumed at step {start}")
    if (cfg.stop_at > 0 and start >= cfg.stop_at) or start >= steps:
        say(f"{run.path}: already at step {start}; nothing to do")
        return
    run.write_config({"train": config_dict(cfg), "head": dataclasses.asdict(hcfg)})

    t_load = time.perf_counter()
    train = Frames(cfg.data, cfg.split, cfg.max_scenes)
    val = Frames(cfg.data, cfg.val_split, cfg.val_scenes, NEXT_FRAMES) if cfg.val_split else None
    tok_train = np.load(cfg.token_forecasts, mmap_mode="r") if cfg.token_forecasts else None
    tok_val = np.load(cfg.val_token_forecasts, mmap_mode="r") if cfg.val_token_forecasts else None
    tok_val_ar = None
    if cfg.val_token_forecasts:  # val.npy -> val_ar.npy beside it
        tok_val_ar = np.load(str(cfg.val_token_forecasts).replace(".npy", "_ar.npy"), mmap_mode="r")
    if hcfg.token_input and (tok_train is None or (val is not None and tok_val is None)):
        raise SystemExit("a token-input head needs --token-forecasts and --val-token-forecasts")
    say(f"data: {train.labels.shape[0]} train scenes x {train.labels.shape[1]} frames "
        f"({time.perf_counter() - t_load:.0f} s); head {sum(p.numel() for p in head.parameters())} parameters")

    weights = None
    if cfg.class_weight_power > 0:
        share = class_shares(train.labels)
        w = share ** -cfg.class_weight_power
        w = w / float((w * share).sum())  # mean weight 1 over the known voxels
        weights = torch.tensor(w, dtype=torch.float32)
        say("class weights: " + " ".join(f"{x:.3g}" for x in w))
    n_scenes, n_frames = train.labels.shape[:2]
    # The sample stream restarts at each checkpoint from a generator seeded by the step, so a
    # resumed run draws what an uninterrupted one would from there on.
    sample = {"rng": np.random.default_rng(cfg.seed * 7919 + start)}
    t_run = time.perf_counter()

    def step(i: int) -> dict:
        rng = sample["rng"]
        items, tgts, toks = [], [], []
        for _ in range(cfg.batch_size):
            s = int(rng.integers(n_scenes))
            t = int(rng.integers(1, n_frames - 1))  # last frame t, target t + 1
            # A stream's history fills up frame by frame: train on every length it will see.
            n_hist = int(rng.integers(1, hcfg.history + 1)) if hcfg.history > 1 else 1
            sources = history_of(train.labels[s], t, n_hist)
            if hcfg.rollout_feedback and rng.random() < cfg.feedback_prob:
                # the head's own forecast of t, from the history before it
                tok = None if tok_train is None else tok_train[s, t]
                own = forecast(head, train, s, history_of(train.labels[s], t - 1, n_hist), t, tok)
                sources[0] = (own, t)
            feats = train.fused(sources, s, t + 1)
            items.append(feats)
            tgt = targets(train.labels[s, t + 1])
            if hcfg.head_region == "unknown":  # the prior alone decides where a source is known
                tgt = tgt.masked_fill(~head.unknown_mask(feats[1][None])[0], -100)
            tgts.append(tgt)
            if tok_train is not None:
                toks.append(torch.from_numpy(np.asarray(tok_train[s, t + 1])).long())
        code, soft, off = batch_features(items)
        tgt = torch.stack(tgts)
        logits = head(code, soft, off, torch.stack(toks) if toks else None)
        if bool((tgt != -100).any()):
            loss = F.cross_entropy(logits, tgt, weight=weights, ignore_index=-100)
        else:  # nothing the head decides in this batch: a zero step keeps the schedule
            loss = logits.sum() * 0.0
        opt.zero_grad(set_to_none=True)
        loss.backward()
        gn = grad_norm_clip(head, cfg.grad_clip)
        opt.step()
        return {"loss": float(loss), "grad_norm": gn, "prior_scale": float(head.prior_scale)}

    def run_validation(done: int) -> None:
        t0 = time.perf_counter()
        v = validate(head, val, tok_val, tok_val_ar)
        v["step"], v["val_s"] = done, time.perf_counter() - t0
        run.log(v)
        say(f"val @ {done}: next {v['val_next_iou']:.2f} / {v['val_next_miou']:.2f} "
            f"(pose-warp {v['val_next_pw_iou']:.2f} / {v['val_next_pw_miou']:.2f}), "
            f"autoregressive {v['val_ar_iou']:.2f} / {v['val_ar_miou']:.2f} "
            f"(pose-warp {v['val_ar_pw_iou']:.2f} / {v['val_ar_pw_miou']:.2f}) [{v['val_s']:.0f} s]")

    def checkpoint(done: int) -> None:
        w = wall + time.perf_counter() - t_run
        mf = model_file(head, done, {"train_wall_s": w})
        atomic_torch_save(mf, run.path / "geo.pt")
        atomic_torch_save({"step": done, "model": head.state_dict(), "optimizer": opt.state_dict(),
                           "torch_rng": torch.get_rng_state(), "np_rng": np.random.get_state(),
                           "train_config": config_dict(cfg), "model_file": mf, "wall_s": w}, run.ckpt)
        sample["rng"] = np.random.default_rng(cfg.seed * 7919 + done)

    res = train_loop(cfg, opt, Loop(step=step, checkpoint=checkpoint,
                                    validate=run_validation if val is not None else None),
                     start, steps, run, Progress(steps, start, cfg.batch_size, True))
    if res["stopped"]:
        say(f"stopped at step {res['step']} (--stop-at); --resume continues the {steps}-step schedule")
        return
    write_json(run.path / "done.json", {"steps": steps, "wall_s": wall + time.perf_counter() - t_run})

if __name__ == "__main__":
    main()
