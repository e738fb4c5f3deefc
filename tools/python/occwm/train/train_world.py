"""Stage 2: train the world model on cached tokens of the frozen tokenizer.

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.train_world \
        --data /data/mini --tokenizer runs/tok/tokenizer.pt --preset small --variant roboocc \
        --out runs/world --epochs 40

The train split is tokenised once with the tokenizer (eval mode, nearest code) and cached with
its pose encodings (occwm.train.data: keyed by the tokenizer's hash and the data files). Each
sample is a window of 17 consecutive frames: inputs tokens[:16] + poses[:16], targets tokens[1:]
(teacher forcing); loss = CE over the 512 codes (occwm.model.losses.token_ce). The world model's
input embedding is the tokenizer's codebook (a frozen buffer).

Logged: loss, token accuracy and `copy_acc` (the share of targets equal to the input token at
the same cell, i.e. the token-level copy-last baseline the accuracy should beat). Validation:
the same on the first 17 frames of every val scene (the next-state protocol), in eval mode.
Occupancy IoU / mIoU is evaluate.py's job.

Writes RUN_DIR/world.pt, ckpt.pt, config.json, log.jsonl. See docs/training.md.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch

from occwm.model.config import ModelConfig
from occwm.model.losses import token_ce
from occwm.model.tokenizer import OccTokenizer
from occwm.model.world_model import RoboOccWorld
from occwm.train import distributed as ddp
from occwm.train.common import (Loop, Progress, RunDir, TrainConfig, arg, check_resume_config, config_dict,
                                environment, grad_norm_clip, load_extra_buffers, load_model_file, make_optimizer,
                                model_config, model_file_payload, parse_config, rng_state, say, seed_everything,
                                set_rng_state, set_threads, torch_load, total_steps, train_loop, training_state)
from occwm.train.data import (EpochSampler, WindowDataset, build_token_cache, has_split, load_token_cache,
                              split_files)


@dataclass
class WorldTrainConfig(TrainConfig):
    tokenizer: str = arg("", "the stage-1 model file (RUN_DIR/tokenizer.pt)")
    variant: str = arg("roboocc", "roboocc | occworld | ccsa-only | hsta-only")
    epochs: float = arg(40.0, "passes over the scenes (one window per scene per pass)")
    batch_size: int = arg(1, "windows per step per process")
    window: int = arg(17, "frames per training window (16 inputs + 1)")
    windows: str = arg("random", "random: one random window per scene per epoch (paper) | all: every start")
    window_stride: int = arg(1, "start stride for --windows all")
    cache_dir: str = arg("", "token cache directory (default: <tokenizer dir>/token_cache)")


def load_tokenizer(path, device) -> tuple:
    mf = load_model_file(path, "tokenizer")
    tok = OccTokenizer(mf["config"].tokenizer)
    tok.load_state_dict(mf["state_dict"])
    tok.to(device).eval()
    for p in tok.parameters():
        p.requires_grad_(False)
    return tok, mf


def world_config(cfg: WorldTrainConfig, tokenizer_cfg) -> ModelConfig:
    """The preset's world model (variant set, overrides merged) next to the trained tokenizer's
    config, so the model file records both stages."""
    m = model_config(cfg.preset, cfg.variant, cfg.model_overrides)
    return ModelConfig(name=m.name, tokenizer=tokenizer_cfg, world_model=m.world_model)


def token_cache_for(split: str, cfg, tok, tok_mf, info, log) -> dict:
    files = split_files(cfg.data, split, cfg.max_scenes)
    cache_dir = Path(cfg.cache_dir) if cfg.cache_dir else Path(cfg.tokenizer).resolve().parent / "token_cache"
    path = None
    if info.is_main:  # rank 0 tokenises, the others wait and read the same file
        path = build_token_cache(tok, tok_mf["hash"], files, cache_dir, info.device, log=log)
    path = ddp.all_gather_object(str(path) if path else None, info)[0]
    return load_token_cache(path)


@torch.no_grad()
def validate(model: RoboOccWorld, cache: dict, window: int, device) -> dict:
    """Next-state protocol in token space: first `window` frames of every scene, eval mode."""
    was = model.training
    model.eval()
    n = loss = correct = copy = 0.0
    for tokens, poses in zip(cache["tokens"], cache["poses"]):
        if len(tokens) < window:
            continue
        t = tokens[:window].long()[None].to(device)
        p = poses[:window - 1][None].to(device)
        logits = model(t[:, :-1], p)
        loss += float(token_ce(logits, t[:, 1:]))
        correct += float((logits.argmax(1) == t[:, 1:]).float().mean())
        copy += float((t[:, :-1] == t[:, 1:]).float().mean())
        n += 1
    model.train(was)
    return {"val_loss": loss / max(1, n), "val_acc": correct / max(1, n), "val_copy_acc": copy / max(1, n),
            "val_windows": int(n)}


def train(cfg: WorldTrainConfig) -> dict:
    info = ddp.setup(cfg.device)
    set_threads(cfg.threads)
    device = info.device
    run = RunDir(cfg.out, info.is_main)
    log = lambda msg: say(msg, info.is_main)  # noqa: E731

    if run.ckpt.exists() and not cfg.resume:
        raise SystemExit(f"{run.ckpt} exists: pass --resume to continue it, or choose another --out")
    if not cfg.tokenizer:
        raise SystemExit("--tokenizer is required")
    tok, tok_mf = load_tokenizer(cfg.tokenizer, device)
    mcfg = world_config(cfg, tok_mf["config"].tokenizer)

    train_cache = token_cache_for(cfg.split, cfg, tok, tok_mf, info, log)
    val_cache = None
    if cfg.val_split and has_split(cfg.data, cfg.val_split):
        val_cache = token_cache_for(cfg.val_split, cfg, tok, tok_mf, info, log)
    data = WindowDataset(train_cache, cfg.window, cfg.windows, cfg.window_stride, cfg.seed)
    sampler = EpochSampler(len(data), cfg.batch_size, cfg.seed, info.rank, info.world_size)
    total = total_steps(cfg, sampler.steps_per_epoch)

    seed_everything(cfg.seed)  # same initial weights on every rank
    model = RoboOccWorld(mcfg.world_model)
    model.load_codebook(tok.codebook.embedding.weight.detach().cpu())
    model.to(device)
    del tok  # frozen and no longer needed: the tokens are cached
    opt = make_optimizer(model, cfg)

    start = 0
    if cfg.resume and run.ckpt.exists():
        ck = torch_load(run.ckpt, trusted=True)
        if ck.get("tokenizer_hash") != tok_mf["hash"]:
            raise SystemExit(f"{run.ckpt} was trained with another tokenizer than {cfg.tokenizer}")
        model.load_state_dict(ck["model"])
        load_extra_buffers(model, ck["extra_buffers"])
        opt.load_state_dict(ck["optimizer"])
        start = ck["step"]
        set_rng_state(ck["rng"][info.rank if info.rank < len(ck["rng"]) else 0])
        for d in check_resume_config(ck["train_config"], cfg):
            log(f"resume: config changed: {d}")
        if ck.get("world_size", 1) != info.world_size:
            log(f"resume: {ck.get('world_size', 1)} process(es) before, {info.world_size} now: "
                "the data order from here on differs from an uninterrupted run")
        run.truncate_log(start)
        log(f"resume: continuing {run.ckpt} at step {start}/{total}")
    elif cfg.resume:
        log(f"resume: no {run.ckpt} yet, starting fresh")

    n_params = sum(p.numel() for p in model.parameters())
    run.write_config({"stage": "world_model", "train": config_dict(cfg), "model": mcfg.to_dict(),
                      "parameters": n_params, "world_size": info.world_size, "device": str(device),
                      "tokenizer_hash": tok_mf["hash"], "steps_per_epoch": sampler.steps_per_epoch,
                      "total_steps": total, "train_windows_per_epoch": len(data), "environment": environment()})
    log(f"world model ({mcfg.name}, {mcfg.world_model.variant}): {n_params:,} parameters, {len(data)} "
        f"windows/epoch of {cfg.window} frames, {total} steps, global batch {sampler.global_batch}, "
        f"{info.world_size} process(es) on {device}")

    extra = {"tokenizer_hash": tok_mf["hash"], "tokenizer_path": str(Path(cfg.tokenizer).resolve())}

    def save(step: int) -> None:
        mf = model_file_payload("world_model", model, mcfg, step,
                                {**extra, "train_config_json": json.dumps(config_dict(cfg), sort_keys=True)})
        rngs = ddp.all_gather_object(rng_state(), info)
        run.save("world.pt", mf)
        run.save("ckpt.pt", training_state(model, opt, step, cfg, rngs, mf, {**extra, "world_size": info.world_size}))

    def run_validation(step: int) -> None:
        if val_cache is not None and info.is_main:
            s = validate(model, val_cache, cfg.window, device)
            run.log({"step": step, "kind": "val", **s})
            log(f"val step {step}: loss {s['val_loss']:.4f} acc {s['val_acc']:.4f} "
                f"(copy {s['val_copy_acc']:.4f}, {s['val_windows']} windows)")
        ddp.barrier(info)

    def step(i: int) -> dict:
        tokens, poses = data.batch(sampler.indices(i), sampler.epoch_of(i))
        tokens, poses = tokens.to(device), poses.to(device)
        inputs, targets = tokens[:, :-1], tokens[:, 1:]

        logits = model(inputs, poses)  # (B, 512, T, X, Y): frame t's output forecasts frame t+1
        loss = token_ce(logits, targets)

        opt.zero_grad(set_to_none=True)
        loss.backward()
        ddp.sync_gradients_and_buffers(model, info)
        gnorm = grad_norm_clip(model, cfg.grad_clip)
        opt.step()

        with torch.no_grad():
            return {"loss": float(loss), "acc": float((logits.argmax(1) == targets).float().mean()),
                    "copy_acc": float((inputs == targets).float().mean()), "grad_norm": gnorm}

    model.train()
    res = train_loop(cfg, opt, Loop(step=step, checkpoint=save, validate=run_validation,
                                    reduce=lambda m: ddp.reduce_scalars(m, info)),
                     start, total, run, Progress(total, start, sampler.global_batch, info.is_main))
    ddp.check_in_sync(model, info)
    log(f"done: {res['step'] - start} steps in {res['elapsed_s']:.1f} s ({res['steps_per_s']:.3f} steps/s); "
        f"{run.path / 'world.pt'}")
    return {"model": model, "losses": res["losses"], "step": res["step"], "steps_per_s": res["steps_per_s"]}


def main(argv=None) -> None:
    cfg = parse_config(WorldTrainConfig, argv, "Stage 2: train the world model on cached tokens.")
    try:
        train(cfg)
    finally:
        ddp.cleanup()


if __name__ == "__main__":
    main()
