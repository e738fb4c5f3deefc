"""Exports a reference model to ONNX for the ONNX Runtime side of `occwm bench`, with the bench's
inputs and the PyTorch outputs every engine is checked against.

    PYTHONPATH=tools/python /usr/bin/python3 benchmarks/onnx_export.py \
        --export models/roboocc-small --sequence S.occseq --out DIR

DIR receives:
- tokenizer.onnx: labels (1, X, Y, Z) uint8 -> tokens (1, X/2, Y/2) int64 (`OccTokenizer.tokenize`).
- forecast_full.onnx: tokens (1, H, X/2, Y/2) int64 and poses (1, H, pose_dim) -> the last frame's
  argmax codes (1, X/2, Y/2) int64 and classes (1, X, Y, Z) uint8: `forward_full` over the
  window and `decode_tokens`, as the PyTorch full-window path (OccWorld's inference).
- step.onnx: the streaming step (`RoboOccWorld.step`): token frame (1, X/2, Y/2), pose
  (1, pose_dim) and every state tensor (`state_i`, in `manifest.json` order) -> codes, classes and
  the next state (`next_state_i`). The state is the reference's StreamState flattened: each causal
  conv's last k_t - 1 inputs and each attention layer's K and V of the last <= W frames (their
  frame axis is dynamic: it grows from 0 to W, then stays at W).
- *.bin raw little-endian arrays named in manifest.json: the history's labels, tokens and poses,
  the initial (empty) state, and the reference outputs at the check point (predict frame H from
  frames 0..H-1: full window and streaming from a fresh state).

Export notes: opset 17. torch 1.13 writes a LayerNorm without affine parameters with an empty
scale, which the ONNX checker rejects, so the exported copy gives those LayerNorms weight 1 and
bias 0 (the same function). The labels check of `ClassEmbedding.input_indices` is data-dependent
Python and is not part of the graph (the bench feeds valid labels).
"""
from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from occwm.export import load_export
from occwm.train.data import read_scene

OPSET = 17


class Tokenize(nn.Module):
    def __init__(self, tok):
        super().__init__()
        self.tok = tok

    def forward(self, labels):
        return self.tok.tokenize(labels.long())


class Decode(nn.Module):
    """codes (1, h, w) -> classes (1, X, Y, Z) uint8."""

    def __init__(self, tok):
        super().__init__()
        self.tok = tok

    def forward(self, codes):
        return self.tok.decode_tokens(codes).argmax(1).to(torch.uint8)


class ForecastFull(nn.Module):
    def __init__(self, tok, world, uses_pose: bool):
        super().__init__()
        self.world, self.decode, self.uses_pose = world, Decode(tok), uses_pose

    def forward(self, tokens, poses):
        logits = self.world.forward_full(tokens, poses if self.uses_pose else None)
        codes = logits[:, :, -1].argmax(1)
        return codes, self.decode(codes)


def state_layout(world, hw):
    """[(cache key, slot or None)] in a fixed order, and the initial state tensors."""
    init = world.init_state(1, hw)
    layout, tensors = [], []
    for key in sorted(init.cache):
        value = init.cache[key]
        if isinstance(value, tuple):
            for slot, t in enumerate(value):
                layout.append((key, slot))
                tensors.append(t)
        else:
            layout.append((key, None))
            tensors.append(value)
    return layout, tensors


class Step(nn.Module):
    def __init__(self, tok, world, layout, uses_pose: bool):
        super().__init__()
        self.world, self.decode, self.layout, self.uses_pose = world, Decode(tok), layout, uses_pose

    def forward(self, token_frame, pose, *state):
        from occwm.model.world_model import StreamState
        cache = {}
        for (key, slot), t in zip(self.layout, state):
            if slot is None:
                cache[key] = t
            else:
                cache.setdefault(key, [None, None])[slot] = t
        cache = {k: tuple(v) if isinstance(v, list) else v for k, v in cache.items()}
        s = StreamState(frame=0, cache=cache)
        logits = self.world.step(s, token_frame, pose if self.uses_pose else None)
        codes = logits.argmax(1)
        out = []
        for key, slot in self.layout:
            out.append(s.cache[key] if slot is None else s.cache[key][slot])
        return (codes, self.decode(codes), *out)


def affine_layernorms(module: nn.Module) -> int:
    """Replaces every LayerNorm without affine parameters by one with weight 1 and bias 0."""
    n = 0
    for name, child in list(module.named_children()):
        if isinstance(child, nn.LayerNorm) and not child.elementwise_affine:
            setattr(module, name, nn.LayerNorm(child.normalized_shape, eps=child.eps))
            n += 1
        else:
            n += affine_layernorms(child)
    return n


def save(out: Path, manifest: dict, name: str, array: np.ndarray) -> None:
    array = np.ascontiguousarray(array)
    (out / f"{name}.bin").write_bytes(array.tobytes())
    manifest["arrays"][name] = {"dtype": str(array.dtype), "shape": list(array.shape),
                                "file": f"{name}.bin"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--export", required=True, help="reference export dir (model.json + safetensors)")
    ap.add_argument("--sequence", required=True, help=".occseq with >= history + 7 frames")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default="", help="also write a summary of the export here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    tok, world, cfg = load_export(args.export)
    if world is None:
        raise SystemExit(f"{args.export}: tokenizer-only export, nothing to forecast with")
    tok.eval()
    world.eval()
    uses_pose = cfg.world_model.uses_pose
    hist = cfg.world_model.attn_window
    scene = read_scene(args.sequence)
    if len(scene) < hist + 7:
        raise SystemExit(f"{args.sequence}: {len(scene)} frames, need {hist + 7}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    labels = torch.from_numpy(scene.labels[: hist + 7].copy())  # uint8 (T, X, Y, Z)
    poses = scene.poses()[: hist + 6]  # (T - 1, pose_dim) row t: frame t -> t + 1
    manifest = {"history": hist, "uses_pose": uses_pose, "opset": OPSET, "arrays": {},
                "preset": cfg.name, "variant": cfg.world_model.variant}

    with torch.no_grad():
        tokens = tok.tokenize(labels.long())  # (T, h, w)
        hw = tuple(tokens.shape[1:])
        # The reference outputs at the check point: predict frame `hist` from frames 0..hist-1.
        logits = world.forward_full(tokens[None, :hist], poses[None, :hist] if uses_pose else None)
        full_codes = logits[:, :, -1].argmax(1)
        full_classes = tok.decode_tokens(full_codes).argmax(1).to(torch.uint8)
        state = world.init_state(1, hw)
        for t in range(hist - 1):
            world.step(state, tokens[t:t + 1], poses[t:t + 1] if uses_pose else None)
        stream_codes = world.step(state, tokens[hist - 1:hist],
                                  poses[hist - 1:hist] if uses_pose else None).argmax(1)
        stream_classes = tok.decode_tokens(stream_codes).argmax(1).to(torch.uint8)

        ex_tok, ex_world = copy.deepcopy(tok), copy.deepcopy(world)
        fixed = affine_layernorms(ex_world) + affine_layernorms(ex_tok)
        layout, init = state_layout(ex_world, hw)
        manifest["layernorms_given_affine"] = fixed
        manifest["state"] = [{"key": k, "slot": s, "shape": list(t.shape)} for (k, s), t in zip(layout, init)]

        def export(module, inputs, names_in, names_out, file, dynamic=None):
            torch.onnx.export(module, inputs, str(out / file), opset_version=OPSET,
                              input_names=names_in, output_names=names_out,
                              dynamic_axes=dynamic or {}, do_constant_folding=True)

        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the tracer's notes on the labels check
            export(Tokenize(ex_tok), (labels[:1],), ["labels"], ["tokens"], "tokenizer.onnx")
            export(ForecastFull(ex_tok, ex_world, uses_pose), (tokens[None, :hist], poses[None, :hist]),
                   ["tokens", "poses"], ["codes", "classes"], "forecast_full.onnx")
            state_names = [f"state_{i}" for i in range(len(init))]
            next_names = [f"next_state_{i}" for i in range(len(init))]
            dynamic = {}
            for i, (k, s) in enumerate(layout):
                if s is not None:  # K / V: (N, heads, n, head_dim), n dynamic
                    dynamic[state_names[i]] = {2: "frames"}
                    dynamic[next_names[i]] = {2: "frames_next"}
            # Trace with a full-window state, so that the slice to the last W frames is recorded.
            warm = world.init_state(1, hw)
            for t in range(hist):
                world.step(warm, tokens[t:t + 1], poses[t:t + 1] if uses_pose else None)
            warm_tensors = [warm.cache[k] if s is None else warm.cache[k][s] for k, s in layout]
            export(Step(ex_tok, ex_world, layout, uses_pose),
                   (tokens[hist:hist + 1], poses[hist:hist + 1], *warm_tensors),
                   ["token_frame", "pose", *state_names], ["codes", "classes", *next_names],
                   "step.onnx", dynamic)

    import onnx
    for f in ("tokenizer.onnx", "forecast_full.onnx", "step.onnx"):
        onnx.checker.check_model(str(out / f))
    save(out, manifest, "labels", labels.numpy())
    save(out, manifest, "tokens", tokens.numpy().astype(np.int64))
    save(out, manifest, "poses", poses.numpy().astype(np.float32))
    for i, t in enumerate(init):
        save(out, manifest, f"init_state_{i}", t.numpy().astype(np.float32))
    save(out, manifest, "ref_full_codes", full_codes.numpy().astype(np.int64))
    save(out, manifest, "ref_full_classes", full_classes.numpy())
    save(out, manifest, "ref_stream_codes", stream_codes.numpy().astype(np.int64))
    save(out, manifest, "ref_stream_classes", stream_classes.numpy())
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    if args.json:
        summary = {"out": str(out), "state_tensors": len(init), "layernorms_given_affine": fixed,
                   "opset": OPSET, "torch": torch.__version__, "onnx": onnx.__version__}
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    print(f"onnx_export: {out} ({len(init)} state tensors, {fixed} LayerNorms given weight 1 / bias 0)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
