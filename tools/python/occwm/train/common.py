"""What the trainers share: config -> command line, optimizer, lr schedule, the training loop
(`train_loop`), checkpoints, resume, logging, seeds, threads.

Configs are dataclasses (`TrainConfig` and one subclass per stage) passed whole; the command line
is generated from their fields (`--batch-size 4`, `--resume`, `--no-resume`), so a field added to
a config is a flag with no other change. The resolved config is written to RUN_DIR/config.json.

Run directory (rank 0 writes everything):
    config.json      resolved training config + model config + environment
    log.jsonl        one JSON object per logged step (and per evaluation)
    ckpt.pt          full training state for --resume (model, optimizer, step, RNG states, ...)
    tokenizer.pt / world.pt   the model file: config + weights, what evaluate/export read

Resume is exact: the data order and every random draw of the loop are functions of (seed, step),
the lr is a function of step, and the checkpoint holds model, optimizer, non-persistent buffers
(the codebook usage EMA) and the RNG states of every rank. A run resumed from step k therefore
computes the same steps k, k+1, ... as an uninterrupted one (bit-identical on CPU, tested).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import io
import json
import math
import platform
import random
import sys
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Optional

import numpy as np
import torch
import torch.nn as nn

from occwm.fileio import write_bytes_atomic
from occwm.model.config import ModelConfig, get_config

CKPT_NAME = "ckpt.pt"
CKPT_FORMAT = 1


def arg(default, help: str):
    """A config field with its --help text."""
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata={"help": help})
    return field(default=default, metadata={"help": help})


@dataclass
class TrainConfig:
    """Fields common to both stages. Defaults follow the paper where it says something
    (AdamW, weight decay 0.01, lr 1e-3 cosine) and docs/model.md's `mini` schedule otherwise."""

    data: str = arg("", "dataset: a synth output dir (DIR/<split>/ used) or a dir of .occseq files")
    out: str = arg("", "run directory (checkpoints, logs, model file)")
    preset: str = arg("small", "model preset: small | paper")
    model_overrides: str = arg("", 'JSON merged into the preset, e.g. \'{"tokenizer": {"channels": [8, 16]}}\'')
    split: str = arg("train", "split directory used under --data")
    val_split: str = arg("val", "split used for the periodic validation ('' = none)")
    max_scenes: int = arg(0, "use only the first N scenes (0 = all); for smoke runs")
    epochs: float = arg(0.0, "training length in passes over the sampler (used when --steps is 0)")
    steps: int = arg(0, "training length in optimizer steps (overrides --epochs)")
    batch_size: int = arg(1, "samples per step per process (global batch = this x processes)")
    lr: float = arg(1e-3, "peak learning rate (paper: 1e-3)")
    min_lr: float = arg(1e-5, "learning rate at the end of the cosine")
    warmup_steps: int = arg(100, "linear warm-up steps from 0 to --lr")
    weight_decay: float = arg(0.01, "AdamW weight decay (paper: 0.01), on conv/linear weights only")
    beta1: float = arg(0.9, "AdamW beta1")
    beta2: float = arg(0.999, "AdamW beta2 (PyTorch default, as OccWorld)")
    grad_clip: float = arg(1.0, "clip the global gradient norm to this (0 = off)")
    seed: int = arg(0, "seed of the initialisation, the data order and every random draw")
    ckpt_every: int = arg(500, "write ckpt.pt + the model file every N steps (and at the end)")
    log_every: int = arg(10, "progress line + log.jsonl record every N steps")
    eval_every: int = arg(0, "validation every N steps (0 = only at the end; needs --val-split)")
    resume: bool = arg(False, "continue RUN_DIR/ckpt.pt exactly where it stopped (fresh start if none)")
    stop_at: int = arg(0, "stop after this many steps as if interrupted, keeping the schedule (0 = off)")
    device: str = arg("auto", "auto | cpu | cuda | cuda:N")
    threads: int = arg(1, "torch CPU threads per process (the shared machine has 2 cores)")


# ---------------------------------------------------------------------------------------------
# Config <-> command line


def _field_type(cls, f) -> type:
    t = typing.get_type_hints(cls)[f.name]
    return t


def parse_config(cls, argv=None, description: str = ""):
    """Builds an argparse parser from the dataclass fields and returns a filled config."""
    p = argparse.ArgumentParser(description=description,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    for f in dataclasses.fields(cls):
        t = _field_type(cls, f)
        flag = "--" + f.name.replace("_", "-")
        help_ = f.metadata.get("help", "")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if t is bool:
            p.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=default, help=help_)
        else:
            p.add_argument(flag, dest=f.name, type=t, default=default, help=help_)
    ns = p.parse_args(argv)
    cfg = cls(**vars(ns))
    if not cfg.data or not cfg.out:
        p.error("--data and --out are required")
    return cfg


def config_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            if k not in out:
                raise ValueError(f"model override: unknown key {k!r}")
            out[k] = v
    return out


def model_config(preset: str, variant: str = "roboocc", overrides: str = "") -> ModelConfig:
    """The preset's ModelConfig with the variant set and the JSON overrides merged in."""
    cfg = get_config(preset, variant)
    if overrides:
        cfg = ModelConfig.from_dict(_merge(cfg.to_dict(), json.loads(overrides)))
    return cfg


# ---------------------------------------------------------------------------------------------
# Seeds, threads, environment


def set_threads(n: int) -> None:
    # Explicit: the default would take every core of a machine shared with other jobs.
    torch.set_num_threads(max(1, n))


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def rng_state() -> dict:
    s = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        s["cuda"] = torch.cuda.get_rng_state_all()
    return s


def set_rng_state(s: dict) -> None:
    random.setstate(s["python"])
    np.random.set_state(s["numpy"])
    torch.set_rng_state(s["torch"])
    if "cuda" in s and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(s["cuda"])


def environment() -> dict:
    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "host": platform.node(),
        "argv": sys.argv,
        "cuda": torch.version.cuda if torch.cuda.is_available() else None,
    }


# ---------------------------------------------------------------------------------------------
# Optimizer and schedule


def make_optimizer(model: nn.Module, cfg: TrainConfig) -> torch.optim.AdamW:
    """AdamW; weight decay on conv and linear weights only (nanoGPT's rule: biases, norm
    affines, the class embedding and the codebook are not pulled towards zero, the codebook
    being moved by its own codebook loss)."""
    no_decay_ids = set()
    for m in model.modules():
        if isinstance(m, nn.Embedding):
            no_decay_ids.update(id(p) for p in m.parameters(recurse=False))
    decay, no_decay = [], []
    for p in model.parameters():
        if not p.requires_grad:
            continue
        (decay if p.dim() >= 2 and id(p) not in no_decay_ids else no_decay).append(p)
    groups = [{"params": decay, "weight_decay": cfg.weight_decay},
              {"params": no_decay, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(cfg.beta1, cfg.beta2))


def lr_at(step: int, cfg: TrainConfig, total_steps: int) -> float:
    """Linear warm-up then cosine decay to min_lr. A pure function of the step, so the
    "scheduler state" of a checkpoint is its step."""
    warmup = min(cfg.warmup_steps, max(0, total_steps - 1))
    if step < warmup:
        return cfg.lr * (step + 1) / warmup
    progress = (step - warmup) / max(1, total_steps - warmup)
    return cfg.min_lr + 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress))) * (cfg.lr - cfg.min_lr)


def set_lr(opt: torch.optim.Optimizer, lr: float) -> None:
    for g in opt.param_groups:
        g["lr"] = lr


def total_steps(cfg: TrainConfig, steps_per_epoch: int) -> int:
    if cfg.steps > 0:
        return cfg.steps
    if cfg.epochs <= 0:
        raise ValueError("give --steps or --epochs")
    return max(1, int(round(cfg.epochs * steps_per_epoch)))


def grad_norm_clip(model: nn.Module, max_norm: float) -> float:
    params = [p for p in model.parameters() if p.grad is not None]
    if max_norm > 0:
        return float(torch.nn.utils.clip_grad_norm_(params, max_norm))
    return float(torch.norm(torch.stack([p.grad.detach().norm() for p in params])))


# ---------------------------------------------------------------------------------------------
# Files: atomic writes, model files, checkpoints


# One implementation of atomic writes for the whole package.
atomic_write_bytes = write_bytes_atomic


def atomic_torch_save(obj, path) -> None:
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def write_json(path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def torch_load(path, trusted: bool = False):
    """Model files hold only tensors, strings and numbers: loadable with weights_only=True
    (PyTorch 2.6+'s default). Training checkpoints also hold pickled RNG states: trusted=True
    (our own files only)."""
    return torch.load(path, map_location="cpu", weights_only=not trusted)


def state_dict_hash(state_dict: Dict[str, torch.Tensor], config: dict) -> str:
    """sha256 over the config JSON and every tensor (name, dtype, shape, bytes), sorted by name.
    Identifies a trained tokenizer independently of how the file was written."""
    h = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.view(torch.int16).numpy().tobytes())
    return h.hexdigest()


def model_file_payload(kind: str, model: nn.Module, mcfg: ModelConfig, step: int, extra: dict) -> dict:
    """The model file (tokenizer.pt / world.pt): config as JSON text + weights + ints and
    strings only (PyTorch 1.13's weights_only unpickler refuses even floats; JSON text carries
    everything else), so it loads with weights_only=True."""
    sd = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    cfg = mcfg.to_dict()
    return {"kind": kind, "format": CKPT_FORMAT, "config_json": json.dumps(cfg, sort_keys=True),
            "state_dict": sd, "step": step, "hash": state_dict_hash(sd, cfg), **extra}


def read_model_file(path, expect_kind: Optional[str] = None) -> dict:
    """A model file as saved (any kind), or the one a training checkpoint (ckpt.pt) embeds."""
    d = torch_load(path, trusted=Path(path).name == CKPT_NAME)
    if "model_file" in d:  # a training checkpoint embeds its model file
        d = d["model_file"]
    if expect_kind and d.get("kind") != expect_kind:
        raise ValueError(f"{path}: is a {d.get('kind')!r} file, expected {expect_kind!r}")
    return d


def load_model_file(path, expect_kind: Optional[str] = None) -> dict:
    """Reads tokenizer.pt / world.pt; adds 'config' (a ModelConfig). Also accepts ckpt.pt."""
    d = read_model_file(path, expect_kind)
    d["config"] = ModelConfig.from_dict(json.loads(d["config_json"]))
    return d


def extra_buffers(model: nn.Module) -> Dict[str, torch.Tensor]:
    """Non-persistent buffers the training state needs but state_dict() leaves out (the
    codebook usage EMA that drives dead-code restarts)."""
    persistent = set(model.state_dict().keys())
    return {n: b.detach().cpu().clone() for n, b in model.named_buffers() if n not in persistent}


def load_extra_buffers(model: nn.Module, bufs: Dict[str, torch.Tensor]) -> None:
    named = dict(model.named_buffers())
    with torch.no_grad():
        for n, b in bufs.items():
            named[n].copy_(b)


class RunDir:
    """The run directory, written by rank 0 only (every method is a no-op elsewhere)."""

    def __init__(self, path, is_main: bool):
        self.path = Path(path)
        self.is_main = is_main
        if is_main:
            self.path.mkdir(parents=True, exist_ok=True)

    @property
    def ckpt(self) -> Path:
        return self.path / CKPT_NAME

    def write_config(self, cfg: dict) -> None:
        if self.is_main:
            write_json(self.path / "config.json", cfg)

    def truncate_log(self, after_step: int) -> None:
        """On resume, forget the log records of steps that will be recomputed."""
        log = self.path / "log.jsonl"
        if not self.is_main or not log.exists():
            return
        keep = [ln for ln in log.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= after_step]
        atomic_write_bytes(log, ("\n".join(keep) + "\n" if keep else "").encode())

    def log(self, record: dict) -> None:
        if self.is_main:
            with open(self.path / "log.jsonl", "a") as fh:
                fh.write(json.dumps(record, sort_keys=True) + "\n")

    def save(self, name: str, payload: dict) -> None:
        if self.is_main:
            atomic_torch_save(payload, self.path / name)


def training_state(model, opt, step: int, cfg, rng_states: list, model_file: dict, extra: dict) -> dict:
    return {
        "format": CKPT_FORMAT,
        "step": step,  # steps completed
        "model": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "extra_buffers": extra_buffers(model),
        "optimizer": opt.state_dict(),
        "rng": rng_states,  # one entry per rank
        "train_config": config_dict(cfg),
        "model_file": model_file,
        **extra,
    }


def check_resume_config(saved: dict, cfg, ignore=("resume", "stop_at", "threads", "device", "log_every",
                                                  "ckpt_every", "eval_every", "out", "data")) -> list:
    """Fields whose value differs from the checkpoint's (resume still proceeds; they are printed)."""
    now = config_dict(cfg)
    return [f"{k}: {saved.get(k)!r} -> {v!r}" for k, v in now.items() if k not in ignore and saved.get(k) != v]


# ---------------------------------------------------------------------------------------------
# Progress


class Progress:
    """A progress line every log_every steps: step, losses, lr, throughput, ETA."""

    def __init__(self, total: int, start: int, samples_per_step: int, enabled: bool):
        self.total, self.samples_per_step, self.enabled = total, samples_per_step, enabled
        self.t0 = self.t_last = time.perf_counter()
        self.start = self.step_last = start

    def rate(self, step: int) -> float:
        now = time.perf_counter()
        r = (step - self.step_last) / max(1e-9, now - self.t_last)
        self.t_last, self.step_last = now, step
        return r

    def line(self, step: int, metrics: dict, lr: float) -> str:
        rate = self.rate(step)
        overall = (step - self.start) / max(1e-9, time.perf_counter() - self.t0)
        eta = (self.total - step) / max(1e-9, overall)
        parts = [f"step {step}/{self.total}"]
        parts += [f"{k} {v:.4g}" for k, v in metrics.items()]
        parts += [f"lr {lr:.2e}", f"{rate:.2f} steps/s", f"{rate * self.samples_per_step:.1f} samples/s",
                  f"eta {_hms(eta)}"]
        return " | ".join(parts)

    def print(self, msg: str) -> None:
        if self.enabled:
            print(msg, flush=True)


# ---------------------------------------------------------------------------------------------
# The training loop


@dataclass
class Loop:
    """What a trainer plugs into `train_loop`.

    step(i): one optimisation step at schedule index i (its batch, forward, loss, backward, clip,
        optimizer step); returns the step's scalar metrics, "loss" first. The lr is already set.
    checkpoint(done): write the model file and the training state after `done` steps.
    validate(done): score the validation set and log it (None: no validation).
    reduce(metrics): the mean of the logged metrics over processes (DDP; default: as they are).
    at_log(): metrics read at log time rather than averaged (e.g. the codebook's dead codes).
    """

    step: Callable[[int], Dict[str, float]]
    checkpoint: Callable[[int], None]
    validate: Optional[Callable[[int], None]] = None
    reduce: Callable[[Dict[str, float]], Dict[str, float]] = lambda m: m
    at_log: Optional[Callable[[], Dict[str, float]]] = None


def train_loop(cfg: TrainConfig, opt: torch.optim.Optimizer, loop: Loop, start: int, total: int,
               run: "RunDir", progress: Progress) -> dict:
    """Steps start .. min(total, --stop-at) - 1 of a `total`-step schedule, the lr of each set by
    `lr_at`. Every log_every steps (and at the last) the metrics averaged since the previous log go
    to the progress line and to log.jsonl (kind "train", with lr and steps/s); every ckpt_every
    steps and at the last, a checkpoint; every eval_every steps before the last, and at the end
    of the schedule, a validation (before that step's checkpoint). The same conditions hold on
    every process, so collectives inside the hooks stay in step.

    Returns {"step": the last step done, "losses": each step's loss, "steps_per_s", "elapsed_s",
    "stopped": True when --stop-at ended the run before the schedule's end}."""
    last = max(start, min(total, cfg.stop_at)) if cfg.stop_at > 0 else max(start, total)
    sums: Dict[str, float] = {}
    n_sum, losses = 0, []
    t0 = time.perf_counter()
    for step in range(start, last):
        lr = lr_at(step, cfg, total)
        set_lr(opt, lr)
        metrics = loop.step(step)
        losses.append(float(metrics["loss"]))
        for k, v in metrics.items():
            sums[k] = sums.get(k, 0.0) + float(v)
        n_sum += 1
        done = step + 1
        final = done == last
        if done % cfg.log_every == 0 or final:
            m = loop.reduce({k: v / n_sum for k, v in sums.items()})
            if loop.at_log is not None:
                m.update(loop.at_log())
            progress.print(progress.line(done, m, lr))
            run.log({"step": done, "kind": "train", "lr": lr,
                     "steps_per_s": (done - start) / max(1e-9, time.perf_counter() - t0), **m})
            sums, n_sum = {}, 0
        if loop.validate is not None and ((cfg.eval_every and done % cfg.eval_every == 0 and not final)
                                          or (final and done == total)):
            loop.validate(done)
        if done % cfg.ckpt_every == 0 or final:
            loop.checkpoint(done)
    elapsed = time.perf_counter() - t0
    return {"step": last, "losses": losses, "steps_per_s": (last - start) / max(1e-9, elapsed),
            "elapsed_s": elapsed, "stopped": last < total}


def _hms(s: float) -> str:
    s = int(max(0, s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def say(msg: str, is_main: bool = True) -> None:
    if is_main:
        print(msg, flush=True)
