"""Parameter counts and FLOPs per frame of every preset and variant; optional timing.

    PYTHONPATH=tools/python python3 -m occwm.model.flops            # table
    PYTHONPATH=tools/python python3 -m occwm.model.flops --time     # + measured fwd+bwd times

Counting rule: multiply-accumulates of every Conv2d/Conv3d/Linear (via forward hooks, bias
excluded) plus attention's two matmuls (scores and weighted values), FLOPs = 2 x MACs.
Norms, activations, softmax and elementwise ops are left out (a few per cent at most).

"Per frame" means one streaming step at steady state:
- world model: one 30x30 frame through every layer, each attention reading a full window of
  `attn_window` cached frames (the worst case; fewer at the start of a sequence);
- tokenizer: encode one 60x60x36 grid (class embedding, encoder, nearest-code search counted as
  a 512 x 64 matmul per cell) and decode one (decoder + per-voxel classifier).

"state MiB": the streaming state a runtime keeps per sequence (fp32, K/V caches full).
"""
from __future__ import annotations

import argparse
import time
from typing import Dict

import torch
import torch.nn as nn

from .ccsa import CausalStateAttention
from .hsta import CausalConv3d
from .config import PRESETS, VARIANTS, ModelConfig, get_config
from .losses import token_ce, tokenizer_loss
from .tokenizer import OccTokenizer
from .world_model import RoboOccWorld


def count_params(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


class MacCounter:
    """Forward hooks adding up conv/linear MACs per sample (batch dimension divided out)."""

    def __init__(self, module: nn.Module):
        self.macs = 0
        self.attn_cells = []  # (module, number of query tokens per sample) for attention
        self.handles = [m.register_forward_hook(self._hook) for m in module.modules()
                        if isinstance(m, (nn.Conv2d, nn.Conv3d, nn.Linear, CausalStateAttention))]

    def _hook(self, m, inputs, out):
        b = inputs[0].shape[0]
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            k = 1
            for s in m.kernel_size:
                k *= s
            self.macs += out.numel() // b * (m.in_channels // m.groups) * k
        elif isinstance(m, nn.Linear):
            self.macs += out.numel() // out.shape[-1] // b * m.in_features * m.out_features
        else:  # CausalStateAttention: queries = all tokens of the sample
            self.attn_cells.append((m, inputs[0][0, ..., 0].numel()))

    def close(self) -> None:
        for h in self.handles:
            h.remove()


@torch.no_grad()
def world_model_macs_per_frame(model: RoboOccWorld, hw=(30, 30)) -> int:
    model.eval()
    counter = MacCounter(model)
    tokens = torch.zeros(1, 1, *hw, dtype=torch.long)
    model.forward_full(tokens, torch.zeros(1, 1, model.cfg.pose_dim))
    counter.close()
    macs = counter.macs
    for m, cells in counter.attn_cells:
        macs += 2 * cells * m.window * m.num_heads * m.head_dim  # q.k^T and attn @ v, full window
    return macs


@torch.no_grad()
def tokenizer_macs_per_frame(model: OccTokenizer) -> Dict[str, int]:
    model.eval()
    cfg = model.cfg
    labels = torch.zeros(1, *cfg.grid, dtype=torch.uint8)
    counter = MacCounter(model.encoder)
    z_e = model.encode(labels)
    counter.close()
    cells = z_e.shape[2] * z_e.shape[3]
    encode = counter.macs + cells * cfg.codebook_size * cfg.code_dim  # + nearest-code search
    counter = MacCounter(model.decoder)
    model.decode(z_e)
    counter.close()
    return {"encode": encode, "decode": counter.macs}


def stream_state_bytes(model: RoboOccWorld, hw=(30, 30), bytes_per_value: int = 4) -> int:
    """Size of the streaming state at steady state (K/V caches full): what a runtime keeps."""
    values = 0
    for m in model.modules():
        if isinstance(m, CausalStateAttention):
            values += 2 * hw[0] * hw[1] * m.window * m.num_heads * m.head_dim
        elif isinstance(m, CausalConv3d):
            values += m.in_channels * m.time_pad * hw[0] * hw[1]
    return values * bytes_per_value


def report(presets=None, variants=None) -> list:
    rows = []
    for preset in presets or PRESETS:
        cfg = get_config(preset)
        tok = OccTokenizer(cfg.tokenizer)
        tm = tokenizer_macs_per_frame(tok)
        rows.append(dict(preset=preset, part="tokenizer", params=count_params(tok),
                         gflops_encode=2 * tm["encode"] / 1e9, gflops_decode=2 * tm["decode"] / 1e9))
        for variant in variants or VARIANTS:
            wm = RoboOccWorld(get_config(preset, variant).world_model)
            rows.append(dict(preset=preset, part=f"world_model[{variant}]", params=count_params(wm),
                             gflops_frame=2 * world_model_macs_per_frame(wm) / 1e9,
                             state_mib=stream_state_bytes(wm) / 2 ** 20))
    return rows


def _best_time(fn, reps: int) -> float:
    """Minimum over `reps` runs after a warm-up: on a machine shared with other jobs the
    fastest run is the one least disturbed by them (the median drifts with their load)."""
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def measure(cfg: ModelConfig, window: int = 17, tok_batch: int = 4, reps: int = 5, seed: int = 0) -> dict:
    """Seconds for: one world-model fwd+bwd on a `window`-frame window (batch 1, train mode);
    one tokenizer fwd+bwd (losses included) on `tok_batch` grids; tokenizing one grid."""
    g = torch.Generator().manual_seed(seed)
    wm = RoboOccWorld(cfg.world_model).train()
    tokens = torch.randint(0, cfg.world_model.codebook_size, (1, window, 30, 30), generator=g)
    poses = torch.randn(1, window - 1, cfg.world_model.pose_dim, generator=g)

    def wm_step():
        wm.zero_grad(set_to_none=True)
        token_ce(wm.forward_full(tokens[:, :-1], poses), tokens[:, 1:]).backward()

    tok = OccTokenizer(cfg.tokenizer).train()
    labels = torch.randint(0, cfg.tokenizer.num_classes, (tok_batch, *cfg.tokenizer.grid),
                           generator=g).to(torch.uint8)
    labels[torch.rand(labels.shape, generator=g) < 0.6] = cfg.tokenizer.unknown_label

    def tok_step():
        tok.zero_grad(set_to_none=True)
        tokenizer_loss(tok(labels), labels)["loss"].backward()

    def encode_step():
        tok.tokenize(labels[:1])

    return {"world_model_window_s": _best_time(wm_step, reps),
            "tokenizer_batch_s": _best_time(tok_step, reps),
            "tokenizer_batch": tok_batch,
            "tokenize_frame_s": _best_time(encode_step, reps)}


# The `mini` schedule the `small` preset is sized for (docs/model.md): 64 train scenes x 100 frames.
MINI = dict(scenes=64, frames=100, tokenizer_epochs=3, wm_epochs=40)


def estimate_minutes(t: dict, scenes: int, frames: int, tokenizer_epochs: int, wm_epochs: int,
                     speedup_2cores: float = 1.0) -> dict:
    """Stage 1 over all frames, tokenize every frame once, stage 2 with one 17-frame window per
    scene per epoch (the paper's sampling), batch 1. Divided by the measured 2-thread speedup."""
    stage1 = tokenizer_epochs * scenes * frames / t["tokenizer_batch"] * t["tokenizer_batch_s"]
    tokenize = scenes * frames * t["tokenize_frame_s"]
    stage2 = wm_epochs * scenes * t["world_model_window_s"]
    m = {k: v / 60 / speedup_2cores for k, v in
         (("stage1", stage1), ("tokenize", tokenize), ("stage2", stage2))}
    m["total"] = sum(m.values())
    return m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", action="append", choices=list(PRESETS))
    ap.add_argument("--time", action="store_true", help="measure fwd+bwd times and estimate mini training")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"{'preset':8s} {'part':26s} {'params':>12s} {'GFLOP/frame':>24s} {'state MiB':>10s}")
    for r in report(args.preset):
        if r["part"] == "tokenizer":
            fl, st = f"enc {r['gflops_encode']:.3f} dec {r['gflops_decode']:.3f}", ""
        else:
            fl, st = f"{r['gflops_frame']:.3f}", f"{r['state_mib']:.1f}"
        print(f"{r['preset']:8s} {r['part']:26s} {r['params']:12,d} {fl:>24s} {st:>10s}")
    if args.time:
        for preset in args.preset or PRESETS:
            t = measure(get_config(preset))
            print(f"\n{preset} on {args.threads} thread(s): world model 17-frame window fwd+bwd "
                  f"{t['world_model_window_s']:.2f} s; tokenizer batch of {t['tokenizer_batch']} fwd+bwd "
                  f"{t['tokenizer_batch_s']:.2f} s; tokenize one frame {t['tokenize_frame_s']*1e3:.1f} ms")
            est = estimate_minutes(t, **MINI)
            print(f"  mini estimate at this thread count ({MINI}): " +
                  ", ".join(f"{k} {v:.1f} min" for k, v in est.items()))


if __name__ == "__main__":
    main()
