"""Stage 1: train the occupancy scene tokenizer (VQ-VAE).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.train.train_tokenizer \
        --data /data/mini --preset small --out runs/tok --epochs 3 --batch-size 4

Loss = CE + Lovasz-softmax + embedding loss (occwm.model.losses.tokenizer_loss; unknown voxels
ignored). AdamW (wd 0.01), lr 1e-3 with linear warm-up and cosine decay, gradient clipping.
Every --restart-every steps the codebook's dead codes (usage EMA below the threshold,
docs/model.md) are moved onto random encoder outputs of the current batch. Validation: voxel
reconstruction IoU / mIoU (occwm.metrics) on --eval-frames frames of the val split.

Writes RUN_DIR/tokenizer.pt (what train_world / evaluate / export read), ckpt.pt, config.json,
log.jsonl. See docs/training.md.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import torch

from occwm import metrics
from occwm.model.losses import tokenizer_loss
from occwm.model.tokenizer import OccTokenizer, TokenizerOutput
from occwm.train import distributed as ddp
from occwm.train.common import (Loop, Progress, RunDir, TrainConfig, arg, check_resume_config, config_dict,
                                environment, grad_norm_clip, load_extra_buffers, make_optimizer, model_config,
                                model_file_payload, parse_config, rng_state, say, seed_everything, set_rng_state,
                                set_threads, torch_load, total_steps, train_loop, training_state)
from occwm.train.data import EpochSampler, FrameDataset, has_split, split_files, val_frames


@dataclass
class TokenizerTrainConfig(TrainConfig):
    epochs: float = arg(3.0, "passes over all training frames (docs/model.md's mini schedule)")
    batch_size: int = arg(4, "grids per step per process")
    frames_per_scene: int = arg(0, "use the first N frames of each scene (paper: 16; 0 = all)")
    w_ce: float = arg(1.0, "weight of the cross-entropy term")
    w_lovasz: float = arg(1.0, "weight of the Lovasz-softmax term")
    w_embed: float = arg(1.0, "weight of the embedding (codebook + commitment) term")
    restart_every: int = arg(200, "dead-code restart every N steps (0 = never)")
    eval_frames: int = arg(32, "val frames of the reconstruction check")


@torch.no_grad()
def recon_scores(model: OccTokenizer, frames: torch.Tensor, device, batch: int = 8) -> dict:
    """Voxel reconstruction (encode -> nearest code -> decode -> argmax) IoU/mIoU in percent."""
    was_training = model.training
    model.eval()
    conf = metrics.Confusion()
    for i in range(0, len(frames), batch):
        x = frames[i:i + batch].to(device)
        pred = model(x).logits.argmax(1).to(torch.uint8).cpu().numpy()
        conf.add(x.cpu().numpy(), pred)
    model.train(was_training)
    s = metrics.score(conf).as_dict()
    return {"recon_iou": s["iou"], "recon_miou": s["miou"]}


def train(cfg: TokenizerTrainConfig) -> dict:
    info = ddp.setup(cfg.device)
    set_threads(cfg.threads)
    device = info.device
    run = RunDir(cfg.out, info.is_main)
    log = lambda msg: say(msg, info.is_main)  # noqa: E731

    if run.ckpt.exists() and not cfg.resume:
        raise SystemExit(f"{run.ckpt} exists: pass --resume to continue it, or choose another --out")
    mcfg = model_config(cfg.preset, "roboocc", cfg.model_overrides)
    seed_everything(cfg.seed)  # same initial weights on every rank
    model = OccTokenizer(mcfg.tokenizer).to(device)
    opt = make_optimizer(model, cfg)

    files = split_files(cfg.data, cfg.split, cfg.max_scenes)
    data = FrameDataset(files, cfg.frames_per_scene, log=log)
    sampler = EpochSampler(len(data), cfg.batch_size, cfg.seed, info.rank, info.world_size)
    total = total_steps(cfg, sampler.steps_per_epoch)
    val = None
    if cfg.val_split and has_split(cfg.data, cfg.val_split) and info.is_main:
        val = val_frames(split_files(cfg.data, cfg.val_split, cfg.max_scenes), cfg.eval_frames)

    start = 0
    if cfg.resume and run.ckpt.exists():
        ck = torch_load(run.ckpt, trusted=True)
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
    run.write_config({"stage": "tokenizer", "train": config_dict(cfg), "model": mcfg.to_dict(),
                      "parameters": n_params, "world_size": info.world_size, "device": str(device),
                      "steps_per_epoch": sampler.steps_per_epoch, "total_steps": total,
                      "train_frames": len(data), "environment": environment()})
    log(f"tokenizer ({mcfg.name}): {n_params:,} parameters, {len(data)} frames, {sampler.steps_per_epoch} "
        f"steps/epoch, {total} steps, global batch {sampler.global_batch}, {info.world_size} process(es) on {device}")

    def save(step: int) -> None:
        mf = model_file_payload("tokenizer", model, mcfg, step,
                                {"train_config_json": json.dumps(config_dict(cfg), sort_keys=True)})
        rngs = ddp.all_gather_object(rng_state(), info)
        run.save("tokenizer.pt", mf)
        run.save("ckpt.pt", training_state(model, opt, step, cfg, rngs, mf, {"world_size": info.world_size}))

    def validate(step: int) -> None:
        if val is not None:
            s = recon_scores(model, val, device)
            run.log({"step": step, "kind": "val", **s})
            log(f"val step {step}: recon IoU {s['recon_iou']:.2f} mIoU {s['recon_miou']:.2f} ({len(val)} frames)")
        ddp.barrier(info)

    def step(i: int) -> dict:
        labels = data.batch(sampler.indices(i)).to(device)
        # Encode, quantise and decode separately: the encoder output z_e feeds the restart.
        z_e = model.encode(labels)
        quant = model.codebook(z_e)
        out = TokenizerOutput(logits=model.decode(quant.z_q), quant=quant)
        parts = tokenizer_loss(out, labels, cfg.w_ce, cfg.w_lovasz, cfg.w_embed)

        opt.zero_grad(set_to_none=True)
        parts["loss"].backward()
        ddp.sync_gradients_and_buffers(model, info)
        gnorm = grad_norm_clip(model, cfg.grad_clip)
        opt.step()

        if cfg.restart_every > 0 and (i + 1) % cfg.restart_every == 0:
            # Rank 0 decides, everyone receives: ranks must keep identical codebooks.
            restarted = 0
            if info.is_main:
                g = torch.Generator(device=z_e.device).manual_seed(cfg.seed * 7919 + i)
                restarted = model.codebook.restart_dead_codes(z_e.detach(), generator=g)
            ddp.broadcast_([model.codebook.embedding.weight.data, model.codebook.usage], info)
            if restarted:  # rank 0 only: no collective here
                log(f"step {i + 1}: restarted {restarted} dead codes")
                run.log({"step": i + 1, "kind": "restart", "restarted": restarted})
        m = {k: float(v) for k, v in parts.items()}
        m.update(perplexity=float(quant.perplexity), codes_used=quant.codes_used, grad_norm=gnorm)
        return m

    model.train()
    res = train_loop(cfg, opt, Loop(step=step, checkpoint=save, validate=validate,
                                    reduce=lambda m: ddp.reduce_scalars(m, info),
                                    at_log=lambda: {"dead_codes": model.codebook.dead_codes()}),
                     start, total, run, Progress(total, start, sampler.global_batch, info.is_main))
    ddp.check_in_sync(model, info)
    log(f"done: {res['step'] - start} steps in {res['elapsed_s']:.1f} s ({res['steps_per_s']:.3f} steps/s); "
        f"{run.path / 'tokenizer.pt'}")
    return {"model": model, "losses": res["losses"], "step": res["step"], "steps_per_s": res["steps_per_s"]}


def main(argv=None) -> None:
    cfg = parse_config(TokenizerTrainConfig, argv, "Stage 1: train the occupancy tokenizer (VQ-VAE).")
    try:
        train(cfg)
    finally:
        ddp.cleanup()


if __name__ == "__main__":
    main()
